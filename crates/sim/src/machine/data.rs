//! A machine's data and the declaration of machine-model parameters.
//!
//! Every model declares the parameters it reads once ([`super::MachineFamily::PARAMS`]:
//! column name, unit, plausible range, default, one line of doc, and the field of
//! [`MachineData`] it fills); the shaft's parameters are shared by all ([`SWING_PARAMS`]).
//! The machine table (`crate::machine_table`) reads and validates its columns from these
//! declarations, the union over the registered models ([`super::table_params`]): the
//! model is chosen per machine by the table's optional `model` column, else per design
//! (`[system] machine_model`).
//!
//! Column names: the parameter's name, with `_s` for a time in seconds (`H_s`,
//! `Tdo_p_s`); `_p` marks a transient quantity (`xd_p` = x'_d).

use crate::device::DeviceData;

/// One machine's data, pu on the system base.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineData {
    /// Name, e.g. `G3`.
    pub name: String,
    /// Terminal bus (external bus number).
    pub bus: u32,
    /// Inertia constant H [s] on the system base.
    pub h: f64,
    /// Damping D [pu power per rad/s]: swing term −D/(2H)·Δω.
    pub d: f64,
    /// Synchronous reactance x_d [pu].
    pub x_d: f64,
    /// Transient reactance x'_d [pu].
    pub x_d_prime: f64,
    /// Synchronous reactance x_q [pu].
    pub x_q: f64,
    /// Transient reactance x'_q [pu] as tabulated (the models take x'_q := x'_d).
    pub x_q_prime: f64,
    /// d-axis open-circuit transient time constant T'_do [s].
    pub t_do_prime: f64,
    /// q-axis open-circuit transient time constant T'_qo [s]; 0 = no q-axis circuit.
    pub t_qo_prime: f64,
    /// Its machine model (`model` column of the machine table); None: the design's
    /// `[system] machine_model`.
    pub model: Option<super::MachineKind>,
    /// Device components ([`crate::device`]): at most one exciter (none: constant field
    /// voltage; the table's `exciter = type2` is a [`crate::device::type2`] device), one
    /// governor (none: constant Pm) and one stabilizer.
    pub devices: Vec<DeviceData>,
}

/// One declared machine parameter.
#[derive(Debug, Clone, Copy)]
pub struct MachineParam {
    /// Column of the machine table (`xd_p`).
    pub column: &'static str,
    /// Unit (`pu` on the 100 MVA system base, `s`, `pu/(rad/s)`).
    pub unit: &'static str,
    /// Plausible values [lo, hi] (beyond any machine in service on the 100 MVA base: a
    /// value outside is a typo or a unit slip, refused naming the column).
    pub range: (f64, f64),
    /// Whether 0 is admissible besides the range (it switches a circuit off: T'_qo = 0,
    /// no q-axis circuit; D = 0, no damping).
    pub zero: bool,
    /// The value every machine takes when the table has no such column (None: the
    /// column is required). A present but empty cell is an error, never the default.
    pub default: Option<f64>,
    /// One line: what it is (named in errors).
    pub doc: &'static str,
    /// Its field of [`MachineData`].
    pub get: fn(&MachineData) -> f64,
    /// Sets that field.
    pub set: fn(&mut MachineData, f64),
}

impl MachineParam {
    /// Check `value` against the declaration: Err(the rule it breaks).
    pub fn check(&self, value: f64) -> Result<f64, String> {
        let (lo, hi) = self.range;
        if !value.is_finite() {
            return Err("not a finite number".into());
        }
        if (self.zero && value == 0.0) || (lo..=hi).contains(&value) {
            return Ok(value);
        }
        let zero = if self.zero { " (or 0)" } else { "" };
        if value <= 0.0 && lo > 0.0 {
            return Err(format!(
                "{} must be > 0{zero}, within [{lo:e}, {hi:e}] {}",
                self.doc, self.unit
            ));
        }
        Err(format!(
            "{} must be within [{lo:e}, {hi:e}] {}{zero} (outside any machine's range on the \
             100 MVA base: a typo or a unit slip?)",
            self.doc, self.unit
        ))
    }
}

/// Plausible inertia constants H [s] (a large unit or an equivalent of a neighbouring
/// system included: H = 500 s; an infinite bus may be written as a machine of very
/// large H, e.g. 1e12 s).
pub const H_RANGE: (f64, f64) = (1e-3, 1e15);
/// Damping D [pu torque / pu speed] at most this (it scales with H: an infinite bus
/// written as a machine of very large H has a large D too).
pub const D_MAX: f64 = 1e15;
/// The damping rate D/(2H) at most this [1/s].
pub const DAMPING_RATE_MAX: f64 = 1e3;
/// Reactances x_d, x'_d, x_q, x'_q [pu].
pub const X_RANGE: (f64, f64) = (1e-6, 1e3);
/// Open-circuit time constants T'_do, T'_qo (when > 0) [s].
pub const T_RANGE: (f64, f64) = (1e-3, 1e4);

/// The shaft's parameters, shared by every model (the swing equation
/// dΔω/dt = [−D·Δω + ω0·(Pm − Pe)]/(2H)).
pub const SWING_PARAMS: [MachineParam; 2] = [
    MachineParam {
        column: "H_s",
        unit: "s",
        range: H_RANGE,
        zero: false,
        default: None,
        doc: "the inertia constant H (system base)",
        get: |m| m.h,
        set: |m, v| m.h = v,
    },
    MachineParam {
        column: "D",
        unit: "pu torque / pu speed",
        range: (0.0, D_MAX),
        zero: true,
        default: Some(0.0),
        doc: "the damping D",
        get: |m| m.d,
        set: |m, v| m.d = v,
    },
];

/// x'_d, read by every model (the source reactance of the transient models).
pub const X_D_PRIME: MachineParam = MachineParam {
    column: "xd_p",
    unit: "pu",
    range: X_RANGE,
    zero: false,
    default: None,
    doc: "the transient reactance x'_d",
    get: |m| m.x_d_prime,
    set: |m, v| m.x_d_prime = v,
};
/// x_d (models with a field winding).
pub const X_D: MachineParam = MachineParam {
    column: "xd",
    unit: "pu",
    range: X_RANGE,
    zero: false,
    default: None,
    doc: "the synchronous reactance x_d",
    get: |m| m.x_d,
    set: |m, v| m.x_d = v,
};
/// T'_do (models with a field winding).
pub const T_DO_PRIME: MachineParam = MachineParam {
    column: "Tdo_p_s",
    unit: "s",
    range: T_RANGE,
    zero: false,
    default: None,
    doc: "the time constant T'_do",
    get: |m| m.t_do_prime,
    set: |m, v| m.t_do_prime = v,
};

/// The rules of the shaft's parameters together: D/(2H) ≤ [`DAMPING_RATE_MAX`] (a
/// damping time below 1 ms would need explicit steps far below a millisecond). Err:
/// (column, reason).
pub fn check_swing(m: &MachineData) -> Result<(), (&'static str, String)> {
    if m.d / (2.0 * m.h) > DAMPING_RATE_MAX {
        return Err((
            "D",
            format!(
                "D / 2H = {:.3e} 1/s with H = {} s: at most {DAMPING_RATE_MAX:e} 1/s \
                 (a damping time 2H/D below 1 ms; machines have seconds)",
                m.d / (2.0 * m.h),
                crate::error::readable_value(m.h)
            ),
        ));
    }
    Ok(())
}

/// x'_d ≤ x_d (models with a field winding). Err: (column, reason).
pub fn check_transient_d(m: &MachineData) -> Result<(), (&'static str, String)> {
    if m.x_d_prime > m.x_d {
        return Err(("xd_p", format!("x'_d must not exceed x_d = {}", m.x_d)));
    }
    Ok(())
}
