//! The controller interface: supplementary excitation control Vc for some machines.
//!
//! The simulator integrates the controller's own states `xc` together with the plant
//! (one state vector `[x; xc]`, one error control), calls [`Controller::evaluate`] at
//! every right-hand-side evaluation and at every output point, and — for sampled-data
//! controllers — restarts the integration at every sample instant after calling
//! [`Controller::sample`]. Between sample instants a sampled controller typically holds
//! a value computed in `sample` (e.g. the input rate dṽ/dt of an MPC) and integrates it
//! through `dxc`.
//!
//! The controller sees the measured quantities of every machine ([`Measurement`]) and the
//! whole plant (state, parameters, the active network phase, the exciters' limit modes),
//! so both decentralized laws (local measurements only) and full-state laws (exact Lie
//! derivatives through [`PlantModel::rhs_generic`]) can be written against it.

use std::any::Any;
use std::fmt::Debug;
use std::sync::Arc;

use serde::{Serialize, Serializer};

use crate::SimError;
use crate::device::LimitState;
use crate::model::{Measurement, PlantModel};

/// What a controller sees of the plant at time t.
#[derive(Debug, Clone, Copy)]
pub struct PlantView<'a> {
    /// Time [s].
    pub t: f64,
    /// The full plant state (layout: [`PlantModel::layout`]).
    pub x: &'a [f64],
    /// Measured quantities per machine (G-order).
    pub meas: &'a [Measurement],
    /// The plant: parameters, layout, exciters and the active network phase.
    pub model: &'a PlantModel,
    /// Field-limit mode of each machine's exciter ([`PlantModel::field_limit`]; Free for
    /// machines without an exciter or whose exciter has no limit on Efd itself).
    pub limits: &'a [LimitState],
}

/// A supplementary excitation controller.
pub trait Controller {
    /// Short name (`avr`, `lqr`, `mpc`, …), used in outputs.
    fn name(&self) -> &str;
    /// Number of the controller's own continuous states.
    fn n_states(&self) -> usize;
    /// Initialise at the plant's initial equilibrium: write the initial states into `xc`.
    /// The simulator checks afterwards that the plant, with this controller's Vc, is at
    /// rest there (every |dx/dt| below 1e-9), and refuses to run otherwise.
    fn initialize(&mut self, plant: &PlantView, xc: &mut [f64]) -> Result<(), SimError>;
    /// Sample period [s] of a sampled-data controller; None for a continuous one.
    fn sample_period(&self) -> Option<f64> {
        None
    }
    /// Called at each sample instant (t0 + k·period, including t0) before the integration
    /// restarts; may update held values and the controller states `xc`.
    fn sample(&mut self, _plant: &PlantView, _xc: &mut [f64]) -> Result<(), SimError> {
        Ok(())
    }
    /// The control law: write Vc per machine into `vc` (G-order; the simulator zeroes it
    /// before the call, so uncontrolled machines can be left alone) and the controller
    /// state derivatives into `dxc`. Called at every right-hand-side evaluation: must not
    /// allocate.
    fn evaluate(&self, plant: &PlantView, xc: &[f64], vc: &mut [f64], dxc: &mut [f64]);
    /// Called after each accepted integration step ending at `plant.t` (diagnostics,
    /// memory such as the last applied input). `dt` is the step length.
    fn on_step_accepted(&mut self, _plant: &PlantView, _xc: &[f64], _dt: f64) {}
    /// Called once before the run with `true` when the run is judged, not read
    /// ([`crate::SimSettings::verdict_only`]): the controller may then skip the
    /// diagnostics that do not act on the plant. Nothing that changes Vc may depend on it.
    fn set_verdict_only(&mut self, _on: bool) {}
    /// What the controller reports about the run (the run summary's
    /// `controller_diagnostics`): its own typed record ([`ControllerDiagnostics::Typed`]),
    /// or free JSON ([`ControllerDiagnostics::Custom`]).
    fn diagnostics(&self) -> ControllerDiagnostics {
        ControllerDiagnostics::None
    }
}

/// A controller family's own typed diagnostics. The plant knows only that they can be
/// written as JSON; readers downstream get the concrete type back with
/// [`ControllerDiagnostics::get`].
pub trait Diagnostics: Any + Debug + Send + Sync {
    /// The `summary.json` form.
    fn to_json(&self) -> serde_json::Value;
}

/// What a controller reports about a run (`summary.json`'s `controller_diagnostics`).
#[derive(Debug, Clone, Default)]
pub enum ControllerDiagnostics {
    /// Nothing to report (the AVR alone); `null` in JSON.
    #[default]
    None,
    /// A controller family's typed record (the FBL laws' is `excite_control`'s).
    Typed(Arc<dyn Diagnostics>),
    /// Free JSON, for a controller that keeps no type of its own.
    Custom(serde_json::Value),
}

impl ControllerDiagnostics {
    /// Wrap a typed record.
    pub fn typed(d: impl Diagnostics) -> Self {
        ControllerDiagnostics::Typed(Arc::new(d))
    }

    /// The typed record, if it is a `T`.
    pub fn get<T: Diagnostics>(&self) -> Option<&T> {
        match self {
            ControllerDiagnostics::Typed(d) => (d.as_ref() as &dyn Any).downcast_ref::<T>(),
            _ => None,
        }
    }

    /// The JSON form (`null` for [`ControllerDiagnostics::None`]).
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            ControllerDiagnostics::None => serde_json::Value::Null,
            ControllerDiagnostics::Typed(d) => d.to_json(),
            ControllerDiagnostics::Custom(v) => v.clone(),
        }
    }
}

/// Equal when their JSON forms are equal (what `summary.json` would show).
impl PartialEq for ControllerDiagnostics {
    fn eq(&self, other: &Self) -> bool {
        self.to_json() == other.to_json()
    }
}

impl Serialize for ControllerDiagnostics {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            ControllerDiagnostics::None => s.serialize_none(),
            ControllerDiagnostics::Typed(d) => d.to_json().serialize(s),
            ControllerDiagnostics::Custom(v) => v.serialize(s),
        }
    }
}

/// The AVR alone: no supplementary control (Vc = 0), no states.
#[derive(Debug, Clone, Copy, Default)]
pub struct AvrOnly;

impl Controller for AvrOnly {
    fn name(&self) -> &str {
        "avr"
    }
    fn n_states(&self) -> usize {
        0
    }
    fn initialize(&mut self, _plant: &PlantView, _xc: &mut [f64]) -> Result<(), SimError> {
        Ok(())
    }
    fn evaluate(&self, _plant: &PlantView, _xc: &[f64], _vc: &mut [f64], _dxc: &mut [f64]) {}
}
