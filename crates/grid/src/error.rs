//! Typed errors of the grid crate.
//!
//! Every error about data names its source (the case file, or the network name for a
//! network built in code), the line of the offending row when it is known (line 0 means
//! "not from a file") and the MATPOWER field.

/// `file:line` or just `file` when the line is unknown (0).
fn loc(file: &str, line: usize) -> String {
    if line == 0 {
        file.to_string()
    } else {
        format!("{file}:{line}")
    }
}

fn list(ids: &[u32]) -> String {
    const MAX: usize = 20;
    let mut s: Vec<String> = ids.iter().take(MAX).map(u32::to_string).collect();
    if ids.len() > MAX {
        s.push(format!("… ({} in all)", ids.len()));
    }
    s.join(", ")
}

/// A failure to read, validate or solve a network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// The case file could not be read.
    #[error("{file}: cannot read case file: {message}")]
    Io { file: String, message: String },

    /// A syntax or value error in a case file (or in a network built in code).
    #[error("{}: {field}: {message}", loc(.file, *.line))]
    Parse {
        file: String,
        line: usize,
        field: String,
        message: String,
    },

    /// A branch or generator refers to a bus number that is not in `mpc.bus`.
    #[error("{}: {field}: bus {bus} is not in mpc.bus", loc(.file, *.line))]
    UnknownBus {
        file: String,
        line: usize,
        field: String,
        bus: u32,
    },

    /// No slack (type 3) bus in the file and no slack override.
    #[error("{file}: no slack bus: no bus of type 3 in mpc.bus and no slack override given")]
    NoSlack { file: String },

    /// A second slack bus in a file taken as is (no slack override).
    #[error(
        "{}: mpc.bus column 2 (BUS_TYPE): bus {second} is a second slack bus (bus {first} is \
         already of type 3); give a slack override to choose one",
        loc(.file, *.line)
    )]
    TwoSlacks {
        file: String,
        line: usize,
        first: u32,
        second: u32,
    },

    /// A branch whose data cannot be modelled (zero impedance, negative resistance, …).
    #[error("{}: branch {from}-{to}: {field}: {message}", loc(.file, *.line))]
    InvalidBranch {
        file: String,
        line: usize,
        from: u32,
        to: u32,
        field: String,
        message: String,
    },

    /// Generator data that cannot be used (e.g. conflicting voltage set-points on one bus).
    #[error("{}: generator at bus {bus}: {field}: {message}", loc(.file, *.line))]
    InvalidGenerator {
        file: String,
        line: usize,
        bus: u32,
        field: String,
        message: String,
    },

    /// A bus named in a request (slack override, fault) is not in the network.
    #[error("{context}: bus {bus} is not in network `{network}`")]
    NoSuchBus {
        network: String,
        bus: u32,
        context: String,
    },

    /// A branch named in a request (fault, opening) is not in the network, or is ambiguous.
    #[error("{context}: {message} (network `{network}`, branch {from}-{to})")]
    NoSuchBranch {
        network: String,
        from: u32,
        to: u32,
        context: String,
        message: String,
    },

    /// Invalid settings or arguments (tolerances, reactances, fault data, …).
    #[error("invalid {field} = {value}: {message}")]
    InvalidArgument {
        field: String,
        value: String,
        message: String,
    },

    /// The Newton iteration did not reach the tolerance.
    #[error(
        "power flow diverged: max mismatch {mismatch:.3e} pu after {iterations} iterations \
         (no solution near the starting point, or the case is infeasible)"
    )]
    Diverged { iterations: usize, mismatch: f64 },

    /// The power-flow Jacobian is singular (voltage collapse point or ill-posed network).
    #[error("power flow: singular Jacobian at iteration {iteration}: {message}")]
    SingularJacobian { iteration: usize, message: String },

    /// Part of the network is disconnected from the main island.
    #[error(
        "{context}: the network is islanded: bus(es) {} are disconnected from the main island{}",
        list(.buses),
        if .gen_buses.is_empty() { String::new() } else {
            format!(" (with the generator(s) at bus(es) {})", list(.gen_buses))
        }
    )]
    Islanded {
        context: String,
        /// External ids of the buses outside the main island.
        buses: Vec<u32>,
        /// Bus ids of the in-service generators outside the main island.
        gen_buses: Vec<u32>,
    },

    /// A network admittance matrix to be factorised is singular.
    #[error("{context}: singular network admittance matrix: {message}")]
    Singular { context: String, message: String },
}

impl GridError {
    /// Whether the error is bad input (a file, a value, a bus or branch that does not
    /// exist, a disturbance that islands the system) rather than a numerical failure of
    /// valid data (a power flow that diverges, a singular Jacobian).
    pub fn is_input(&self) -> bool {
        !matches!(
            self,
            GridError::Diverged { .. } | GridError::SingularJacobian { .. }
        )
    }
}
