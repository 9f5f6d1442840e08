//! Multimachine dynamics, exciters, integrators, controllers and scenarios.
//!
//! Layers (problem data, settings, solver, solution — kept apart):
//! - data: [`MachineTable`] (machine and exciter parameters), [`PowerSystem`] (network,
//!   power flow, reduction), [`Scenario`] (timed disturbances), [`PlantModel`] (the
//!   initialised plant with one [`NetworkPhase`] per disturbance phase);
//! - settings: [`SimSettings`] (integrator, output interval), validated up front;
//! - solver: [`Simulation`] with a [`Controller`] (the AVR alone: [`AvrOnly`]);
//! - solution: [`SimResult`] = [`Trajectory`] + [`RunSummary`] (with a [`SimStatus`] for
//!   the numerical outcome), and [`metrics`].
//!
//! Units: pu on the system base (100 MVA), angles in rad, ω in rad/s (ω0 = 2π·60), time
//! in s. Machines are in the machine table's order (G1…Gn) everywhere.

pub mod analysis;
pub mod control;
pub mod controls_table;
pub mod criteria;
mod csv_table;
pub mod device;
pub mod device_table;
pub mod error;
pub mod integrate;
pub mod load_table;
pub mod loads;
pub mod machine;
pub mod machine_table;
pub mod metrics;
pub mod model;
pub mod network;
pub mod scenario;
pub mod serde_exact;
pub mod settings;
pub mod simulator;
pub mod state;
pub mod system;
pub mod trajectory;

pub use control::{AvrOnly, Controller, ControllerDiagnostics, Diagnostics, PlantView};
pub use controls_table::ControlsTable;
pub use device::{FirstOrderField, LimitState};
pub use device_table::DeviceTable;
pub use error::SimError;
pub use load_table::LoadTable;
pub use loads::{LoadCharacteristic, LoadModel};
pub use machine::MachineData;
pub use machine::{Machine, MachineKind, MachineModel, Scalar};
pub use machine_table::{ClassicalDefaults, MachineTable};
pub use model::{
    Measurement, ModelOptions, NetworkSolution, PlantModel, StateLayout, TerminalPoint,
};
pub use network::NetworkPhase;
pub use scenario::{PhaseSwitch, Scenario, TimedDisturbance};
pub use settings::{IntegratorSettings, SimSettings};
pub use simulator::{LOSS_OF_SYNCHRONISM_ANGLE, RowObserver, SimResult, Simulation, Tee};
pub use system::{NetworkFormulation, NetworkModel, PowerSystem};
pub use trajectory::{
    EventKind, EventMark, LineSeries, LocalStability, MachineSeries, RunSummary, SimStatus,
    Trajectory,
};
