//! The simulator: integrates plant and controller together through a scenario.
//!
//! The run is a hybrid system. Continuous state: `[x; xc]` (plant, controller). Discrete
//! state: the active network phase and the mode of every device limit (the first-order
//! exciters' field limits among them). The integration restarts exactly at
//! - every network switching (fault applied/cleared, line opened/reclosed),
//! - every sample instant of a sampled-data controller (after [`Controller::sample`]),
//! - every limit switching, located on the integrator's dense output as the root of the
//!   mode's switching function ([`crate::device::Limiter::guards`]).
//!
//! Loss of synchronism: a machine is out of step when |δ_k − δ_COI| reaches π; the
//! instant is located on the dense output as well (and the run stops there if
//! `stop_on_loss`). δ_COI is the inertia-weighted mean angle of the machines still in
//! step: a machine that slipped is removed from the reference of the others, so that one
//! runaway machine does not drag the reference past π from all the rest. Output rows:
//! every multiple of the output interval, two rows at each network event (left and right
//! limits), and the final instant. Nothing non-finite is ever recorded: a step with a
//! non-finite value is rejected, and if the step size collapses the run ends with a
//! failure status at the last good state.
//!
//! # Layout
//! - this file: the public API ([`Simulation`], [`SimResult`], [`RowObserver`]);
//! - `closed_loop`: the closed loop `[x; xc]` the integrator evaluates, with its
//!   workspace, the controller's view of the plant and the settling of the limit modes;
//! - `guards`: the switching functions (device limits, loss of synchronism), their
//!   layout in the guard vector (`GuardLayout`, `Guard`) and the location of a crossing;
//! - `recorder`: the output rows;
//! - `run`: one run in progress: breakpoints, steps, events and the summary;
//! - `local_stability`: the closed loop linearized at rows along the run
//!   ([`crate::SimSettings::local_stability_dt`]).

mod closed_loop;
mod guards;
mod linearize;
mod local_stability;
mod recorder;
mod run;

use crate::SimError;
use crate::control::Controller;
use crate::model::PlantModel;
use crate::scenario::{PhaseSwitch, Scenario};
use crate::settings::SimSettings;
use crate::system::PowerSystem;
use crate::trajectory::{RunSummary, Trajectory};
use run::Run;

pub use linearize::{FD_STEP, Linearization, closed_loop_jacobian};
pub use local_stability::LOCAL_STABILITY_TOP;

/// Terminal voltage above which a solution is outside the physical range [pu]
/// ([`SimStatus::Diverged`](crate::SimStatus::Diverged)).
pub const DIVERGENCE_VT: f64 = 10.0;

/// Angle relative to the centre of inertia at which a machine is out of step [rad].
pub const LOSS_OF_SYNCHRONISM_ANGLE: f64 = std::f64::consts::PI;

/// The result of a run.
#[derive(Debug, Clone)]
pub struct SimResult {
    pub trajectory: Trajectory,
    pub summary: RunSummary,
}

/// A prepared simulation: plant with its network phases, initial state, schedule and
/// settings. [`Simulation::run`] can be called many times (e.g. with other controllers).
#[derive(Debug, Clone)]
pub struct Simulation {
    model: PlantModel,
    x0: Vec<f64>,
    switches: Vec<PhaseSwitch>,
    settings: SimSettings,
    t_end: f64,
    case: String,
}

impl Simulation {
    /// A simulation of `model` from `x0` over [0, t_end] with the network switchings
    /// `switches` (phase indices into `model.phases()`, times in [0, t_end]).
    pub fn new(
        model: PlantModel,
        x0: Vec<f64>,
        switches: Vec<PhaseSwitch>,
        settings: &SimSettings,
        t_end: f64,
        case: &str,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(SimError::InvalidSetting {
                key: "t_end".into(),
                value: t_end.to_string(),
                reason: "must be a finite number > 0".into(),
            });
        }
        // What any run holds per output row: t and Δω per machine, for the settling time
        // (a streamed run; a run that keeps every row is checked for its whole rows when
        // it starts).
        let row_bytes = 8 * (1 + model.n_machines());
        settings.check_budget(t_end, row_bytes, None)?;
        if let crate::IntegratorSettings::Rk4 { dt } = settings.integrator {
            check_rk4_stability(&model, &x0, dt)?;
        }
        if x0.len() != model.n_states() {
            return Err(SimError::Dimension {
                what: "initial state".into(),
                expected: model.n_states(),
                got: x0.len(),
            });
        }
        for (k, s) in switches.iter().enumerate() {
            let ordered = k == 0 || switches[k - 1].t <= s.t;
            if !(s.t >= 0.0 && s.t <= t_end && ordered && s.phase < model.phases().len()) {
                return Err(SimError::InvalidScenario {
                    scenario: case.into(),
                    key: format!("switch[{k}]"),
                    value: format!("t = {}, phase {}", s.t, s.phase),
                    reason: "switchings must be in time order inside the run, to existing phases"
                        .into(),
                });
            }
        }
        Ok(Simulation {
            model,
            x0,
            switches,
            settings: settings.clone(),
            t_end,
            case: case.into(),
        })
    }

    /// Prepare a scenario on a power system (validates it, reduces the network for every
    /// disturbance phase once, initialises the plant).
    pub fn from_scenario(
        system: &PowerSystem,
        scenario: &Scenario,
        settings: &SimSettings,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        let (model, x0, switches) = system.plant(scenario)?;
        Self::new(
            model,
            x0,
            switches,
            settings,
            scenario.t_end,
            &scenario.name,
        )
    }

    /// The plant (phase 0 active).
    pub fn model(&self) -> &PlantModel {
        &self.model
    }
    /// The initial plant state.
    pub fn initial_state(&self) -> &[f64] {
        &self.x0
    }
    /// The network switchings.
    pub fn switches(&self) -> &[PhaseSwitch] {
        &self.switches
    }
    /// End time [s].
    pub fn t_end(&self) -> f64 {
        self.t_end
    }
    /// The settings.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// Run with a controller.
    pub fn run(&self, controller: &mut dyn Controller) -> Result<SimResult, SimError> {
        Run::new(self, controller, &mut NoObserver, None)?.execute()
    }

    /// Run with a controller, showing `observer` every output row as it is recorded (to
    /// stream the run to a viewer while it goes on). The result is the same as
    /// [`Self::run`]'s.
    pub fn run_observed(
        &self,
        controller: &mut dyn Controller,
        observer: &mut dyn RowObserver,
    ) -> Result<SimResult, SimError> {
        Run::new(self, controller, observer, None)?.execute()
    }

    /// Run with a controller, streaming the rows: the simulator keeps at most
    /// 2·`window` rows, and shows the oldest `window` to `observer`
    /// ([`RowObserver::evicting`]) before it drops them, so that memory does not grow
    /// with the run (but for the metrics' tape of t and Δω, 8·(1 + machines) bytes per
    /// row). The summary is the same as [`Self::run`]'s; the trajectory holds the run's
    /// last rows (`first_row` says where they start), and the observer saw every row
    /// before them.
    pub fn run_streamed(
        &self,
        controller: &mut dyn Controller,
        observer: &mut dyn RowObserver,
        window: usize,
    ) -> Result<SimResult, SimError> {
        Run::new(self, controller, observer, Some(window))?.execute()
    }
}

/// RK4 with step `dt` must be stable at the operating point: |dt·λ| < 2.785
/// ([`crate::settings::RK4_STABILITY`]) for the eigenvalue of largest modulus of the
/// plant's Jacobian at x0 (e.g. −1/TA of the fastest exciter). Beyond it the solution
/// blows up (and the limit modes chatter on the way): refused, naming the key.
fn check_rk4_stability(model: &PlantModel, x0: &[f64], dt: f64) -> Result<(), SimError> {
    if x0.len() != model.n_states() {
        return Ok(()); // reported by the caller
    }
    let jac = crate::analysis::jacobian(model, x0);
    let rho = jac
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    let limit = crate::settings::RK4_STABILITY / rho;
    if rho.is_finite() && dt > limit {
        return Err(SimError::InvalidSetting {
            key: "simulation.rk4_dt".into(),
            value: dt.to_string(),
            reason: format!(
                "exceeds RK4's stability limit 2.785/|λ|max = {limit:.4} s at the operating \
                 point (fastest mode |λ| = {rho:.4} 1/s): the solution would blow up — use \
                 rk4_dt ≤ {limit:.4} or dopri5"
            ),
        });
    }
    Ok(())
}

/// Watches the output rows of a run as the simulator records them.
///
/// [`RowObserver::recorded`] is called on the simulation thread after every row, with the
/// trajectory so far: rows are only ever appended, never changed; events are appended
/// when they happen (a network event between its left- and right-limit rows, a loss of
/// synchronism at its located time), so an observer that keeps its own cursors over
/// `t` and `events` sees everything once. It should return quickly: the run waits.
pub trait RowObserver {
    /// Row `trajectory.len() - 1` (of the run: `trajectory.end_row() - 1`) was just
    /// recorded.
    fn recorded(&mut self, trajectory: &Trajectory);
    /// A streamed run ([`Simulation::run_streamed`]) is about to drop the rows of the
    /// run before `upto` (`trajectory.first_row..upto`): an observer that needs them
    /// takes them now. Never called by a run that keeps its rows.
    fn evicting(&mut self, trajectory: &Trajectory, upto: usize) {
        let _ = (trajectory, upto);
    }
}

/// Several observers, each shown every row and every eviction, in order.
pub struct Tee<'a>(pub Vec<&'a mut dyn RowObserver>);

impl RowObserver for Tee<'_> {
    fn recorded(&mut self, trajectory: &Trajectory) {
        for o in &mut self.0 {
            o.recorded(trajectory);
        }
    }
    fn evicting(&mut self, trajectory: &Trajectory, upto: usize) {
        for o in &mut self.0 {
            o.evicting(trajectory, upto);
        }
    }
}

/// The observer of [`Simulation::run`]: none.
struct NoObserver;

impl RowObserver for NoObserver {
    fn recorded(&mut self, _: &Trajectory) {}
}
