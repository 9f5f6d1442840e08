//! Typed errors of the simulation crate.
//!
//! `SimError` is for bad data and for set-up failures (a machine table that does not
//! parse, a scenario that names a bus that does not exist, an initial field voltage
//! outside its limits, …). Numerical outcomes of a valid run (loss of synchronism, a
//! step size that collapsed) are not errors: they are reported by
//! [`crate::SimStatus`] in the run summary.

use excite_grid::GridError;

/// A failure to set up or start a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The machine table could not be read.
    #[error("{file}: cannot read machine table: {message}")]
    Io { file: String, message: String },
    /// A syntax or value error in the machine table (line is 1-based).
    #[error("{file}:{line}: column `{field}` = {value:?}: {reason}")]
    MachineTable {
        file: String,
        line: usize,
        field: String,
        value: String,
        reason: String,
    },
    /// The machine table and the network do not match.
    #[error("{file}: {reason}")]
    MachineMatch { file: String, reason: String },
    /// An invalid setting (integrator, tolerances, limits, …), by its dotted key.
    #[error("setting `{key}` = {}: {reason}", readable_value(value))]
    InvalidSetting {
        key: String,
        value: String,
        reason: String,
    },
    /// An invalid scenario (event times, buses, lines), by its dotted key.
    #[error("scenario `{scenario}`: `{key}` = {}: {reason}", readable_value(value))]
    InvalidScenario {
        scenario: String,
        key: String,
        value: String,
        reason: String,
    },
    /// A machine name that is not in the system.
    #[error("unknown machine `{name}` (the system has {known})")]
    UnknownMachine { name: String, known: String },
    /// Inconsistent dimensions of hand-built model data.
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    Dimension {
        what: String,
        expected: usize,
        got: usize,
    },
    /// The power flow did not converge or the network could not be reduced.
    #[error("{context}: {source}")]
    Grid {
        context: String,
        #[source]
        source: GridError,
    },
    /// The initial field voltage of a machine lies outside the exciter's limits.
    #[error(
        "machine {machine}: initial field voltage Efd = {efd:.6} pu is outside the limits \
         [{efd_min}, {efd_max}] pu"
    )]
    InitialFieldOutOfLimits {
        machine: String,
        efd: f64,
        efd_min: f64,
        efd_max: f64,
    },
    /// The reduced network does not reproduce the power-flow generator currents.
    #[error(
        "machine {machine}: the reduced network gives a stator current that differs from \
         the power flow's by {mismatch:.3e} pu (limit {limit:.0e})"
    )]
    InitialCurrentMismatch {
        machine: String,
        mismatch: f64,
        limit: f64,
    },
    /// The initial state is not an equilibrium.
    #[error(
        "initial state is not an equilibrium: d({state})/dt = {derivative:.3e} \
         (limit {limit:.0e}){cause}"
    )]
    NotAnEquilibrium {
        state: String,
        derivative: f64,
        limit: f64,
        /// What in the data sets that state's equation (`""` if nothing is suspect),
        /// starting with `"; "`.
        cause: String,
    },
    /// A device parameter outside its declared range, or inconsistent with the others.
    #[error(
        "machine {machine}: {device} parameter `{parameter}` = {}: {reason}",
        readable_value(value)
    )]
    DeviceParameter {
        machine: String,
        device: &'static str,
        parameter: &'static str,
        value: f64,
        reason: String,
    },
    /// A device cannot be initialised at the machine's operating point (e.g. a regulator
    /// output outside its limits), or a device configuration the model cannot take.
    #[error("machine {machine}: {device}: {reason}")]
    DeviceInit {
        machine: String,
        device: String,
        reason: String,
    },
    /// A controller failed to initialise or to sample.
    #[error("controller `{controller}`: {message}")]
    Controller { controller: String, message: String },
}

impl SimError {
    /// Whether the error is bad input (a file, a setting, a scenario, a machine that
    /// does not exist, an initial field outside its limits) rather than a failure of
    /// valid data (the operating point not an equilibrium, a controller refusing it).
    pub fn is_input(&self) -> bool {
        match self {
            SimError::Grid { source, .. } => source.is_input(),
            SimError::NotAnEquilibrium { .. }
            | SimError::InitialCurrentMismatch { .. }
            | SimError::Controller { .. }
            | SimError::Dimension { .. } => false,
            _ => true,
        }
    }
}

/// A number as an error message shows it: Rust's shortest round-trip form, or scientific
/// notation when that is shorter by more than two characters (`1e-9`, `1e300`, not
/// `0.000000001` or 301 digits; `0.001` and `1000` stay). Text that is not a number is
/// returned as it is.
pub fn readable_value(value: impl ToString) -> String {
    let s = value.to_string();
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => {
            let e = format!("{v:e}");
            if e.len() + 2 < s.len() { e } else { s }
        }
        _ => s,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn long_numbers_are_shown_in_scientific_notation() {
        use super::readable_value as r;
        assert_eq!(r(1e-15), "1e-15");
        assert_eq!(r(1e300), "1e300");
        assert_eq!(r(-2.5e-9), "-2.5e-9");
        assert_eq!(r(0.01), "0.01");
        assert_eq!(r(40.0), "40");
        assert_eq!(r(1e-9), "1e-9");
        assert_eq!(r(0.001), "0.001");
        assert_eq!(r(1000.0), "1000");
        assert_eq!(r(1e5), "1e5");
        assert_eq!(r(f64::NAN), "NaN");
        assert_eq!(r("\"G3\""), "\"G3\"");
        assert_eq!(r(123456u64), "123456");
    }
}
