//! The simulator: integrates plant and controller together through a scenario.
//!
//! The run is a hybrid system. Continuous state: `[x; xc]` (plant, controller). Discrete
//! state: the active network phase and each exciter's field-limit mode. The integration
//! restarts exactly at
//! - every network switching (fault applied/cleared, line opened/reclosed),
//! - every sample instant of a sampled-data controller (after [`Controller::sample`]),
//! - every field-limit switching, located on the integrator's dense output as the root
//!   of the mode's switching function ([`crate::exciter::Exciter::guards`]).
//!
//! Loss of synchronism: a machine is out of step when |δ_k − δ_COI| reaches π; the
//! instant is located on the dense output as well (and the run stops there if
//! `stop_on_loss`). δ_COI is the inertia-weighted mean angle of the machines still in
//! step: a machine that slipped is removed from the reference of the others, so that one
//! runaway machine does not drag the reference past π from all the rest. Output rows: every multiple of the output interval, two rows at each
//! network event (left and right limits), and the final instant. Nothing non-finite is
//! ever recorded: a step with a non-finite value is rejected, and if the step size
//! collapses the run ends with a failure status at the last good state.

use std::time::Instant;

use crate::SimError;
use crate::control::{Controller, PlantView};
use crate::exciter::FieldLimitState;
use crate::integrate::{Dopri5, OdeRhs, Rk4, StepFailure, Stepper, reaches};
use crate::machine::MachineModel;
use crate::metrics::machine_metrics;
use crate::model::{INIT_DERIVATIVE_TOLERANCE, Measurement, NetworkSolution, PlantModel};
use crate::scenario::{PhaseSwitch, Scenario};
use crate::settings::{IntegratorSettings, SimSettings};
use crate::system::PowerSystem;
use crate::trajectory::{
    EventKind, EventMark, LineSeries, LossRecord, MachineSeries, RunSummary, SimStatus, Trajectory,
};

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

/// Whether a guard went from "inactive" (g < 0) to "active" (g ≥ 0) over a step, or
/// left the switching surface it started on (g = 0 → g > 0). The second case is the
/// exciter just released at its limit: Efd = Efd_max exactly makes its Free-mode guard
/// Efd − Efd_max zero at the start of the next step, and a command that turns back up
/// within that step must capture it again instead of letting Efd run past the limit.
fn crossed(g_old: f64, g_new: f64) -> bool {
    (g_old < 0.0 && g_new >= 0.0) || (g_old == 0.0 && g_new > 0.0)
}

/// Whether a and b are the same instant (b finite), up to rounding of accumulated times.
fn near(a: f64, b: f64) -> bool {
    b.is_finite() && (a - b).abs() <= 1e-9 * b.abs().max(1.0)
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
        Run::new(self, controller, &mut NoObserver)?.execute()
    }

    /// Run with a controller, showing `observer` every output row as it is recorded (to
    /// stream the run to a viewer while it goes on). The result is the same as
    /// [`Self::run`]'s.
    pub fn run_observed(
        &self,
        controller: &mut dyn Controller,
        observer: &mut dyn RowObserver,
    ) -> Result<SimResult, SimError> {
        Run::new(self, controller, observer)?.execute()
    }
}

/// Watches the output rows of a run as the simulator records them.
///
/// [`RowObserver::recorded`] is called on the simulation thread after every row, with the
/// trajectory so far: rows are only ever appended, never changed; events are appended
/// when they happen (a network event between its left- and right-limit rows, a loss of
/// synchronism at its located time), so an observer that keeps its own cursors over
/// `t` and `events` sees everything once. It should return quickly: the run waits.
pub trait RowObserver {
    /// Row `trajectory.len() - 1` was just recorded.
    fn recorded(&mut self, trajectory: &Trajectory);
}

/// The observer of [`Simulation::run`]: none.
struct NoObserver;

impl RowObserver for NoObserver {
    fn recorded(&mut self, _: &Trajectory) {}
}

/// The closed loop as an ODE, with its workspace.
struct ClosedLoop<'c> {
    model: PlantModel,
    controller: &'c mut dyn Controller,
    modes: Vec<FieldLimitState>,
    lost: Vec<bool>,
    nx: usize,
    sol: NetworkSolution<f64>,
    meas: Vec<Measurement>,
    vc: Vec<f64>,
    dxc_scratch: Vec<f64>,
    rhs_evals: usize,
    aux_evals: usize,
}

impl ClosedLoop<'_> {
    /// Network solution, measurements and the controller's Vc at (t, y); the controller
    /// state derivatives go to `dxc`.
    #[inline]
    fn observe_into(&mut self, t: f64, y: &[f64], dxc: &mut [f64]) {
        let (x, xc) = y.split_at(self.nx);
        self.model.solve_network(x, &mut self.sol);
        self.model.measure(x, &self.sol, &mut self.meas);
        self.vc.fill(0.0);
        let view = PlantView {
            t,
            x,
            meas: &self.meas,
            model: &self.model,
            limits: &self.modes,
        };
        self.controller.evaluate(&view, xc, &mut self.vc, dxc);
    }

    fn observe(&mut self, t: f64, y: &[f64]) {
        self.aux_evals += 1;
        let mut scratch = std::mem::take(&mut self.dxc_scratch);
        self.observe_into(t, y, &mut scratch);
        self.dxc_scratch = scratch;
    }

    /// Commanded field voltage of machine k after `observe`.
    fn commanded(&self, k: usize) -> Option<f64> {
        self.model
            .exciter(k)
            .map(|e| e.commanded(self.meas[k].v_t, self.vc[k]))
    }

    /// Guard values at (t, y): [2k, 2k+1] field-limit guards of machine k, [2n + k] its
    /// loss-of-synchronism guard (−∞ where not applicable).
    fn guards(&mut self, t: f64, y: &[f64], g: &mut [f64]) {
        self.observe(t, y);
        self.guards_observed(y, g);
    }

    /// [`Self::guards`] from the quantities of the last evaluation, which must have been
    /// at (t, y) — e.g. the integrator's last stage, at the end of an accepted step.
    fn guards_observed(&self, y: &[f64], g: &mut [f64]) {
        let n = self.model.n_machines();
        for k in 0..n {
            let [a, b] = match (self.model.exciter(k), self.commanded(k)) {
                (Some(e), Some(u)) => e.guards(self.modes[k], self.meas[k].efd, u),
                _ => [f64::NEG_INFINITY; 2],
            };
            g[2 * k] = a;
            g[2 * k + 1] = b;
        }
        // Centre of inertia of the machines still in synchronism: once a machine slips,
        // it no longer drags the reference of the others.
        let x = &y[..self.nx];
        let coi = crate::metrics::coi((0..n).filter(|&k| !self.lost[k]).map(|k| {
            (
                self.model.machine(k).data().h,
                x[self.model.layout().machines[k].delta],
            )
        }));
        for k in 0..n {
            g[2 * n + k] = if self.lost[k] {
                f64::NEG_INFINITY
            } else {
                (self.meas[k].delta - coi).abs() - LOSS_OF_SYNCHRONISM_ANGLE
            };
        }
    }

    /// Make the limit modes consistent with the state at (t, y) (after a restart):
    /// release a held exciter whose command has left the limit, capture a free one that
    /// sits on a limit with the command beyond it. Returns the number of switchings.
    fn settle_modes(&mut self, t: f64, y: &mut [f64]) -> usize {
        let mut switched = 0;
        for _ in 0..4 {
            self.observe(t, y);
            let mut changed = false;
            for k in 0..self.model.n_machines() {
                let (Some(e), Some(u), Some(i)) = (
                    self.model.exciter(k).copied(),
                    self.commanded(k),
                    self.model.layout().machines[k].efd,
                ) else {
                    continue;
                };
                let efd = y[i];
                let new = match self.modes[k] {
                    m @ (FieldLimitState::AtUpper | FieldLimitState::AtLower)
                        if e.releases(m, u) =>
                    {
                        FieldLimitState::Free
                    }
                    FieldLimitState::Free if efd >= e.efd_max && u > e.efd_max => {
                        y[i] = e.efd_max;
                        FieldLimitState::AtUpper
                    }
                    FieldLimitState::Free if efd <= e.efd_min && u < e.efd_min => {
                        y[i] = e.efd_min;
                        FieldLimitState::AtLower
                    }
                    m => m,
                };
                if new != self.modes[k] {
                    self.modes[k] = new;
                    changed = true;
                    switched += 1;
                }
            }
            if !changed {
                break;
            }
        }
        switched
    }
}

impl OdeRhs for ClosedLoop<'_> {
    #[inline]
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.rhs_evals += 1;
        let nx = self.nx;
        let (dx, dxc) = dy.split_at_mut(nx);
        self.observe_into(t, y, dxc);
        self.model
            .derivatives_limited(&y[..nx], &self.sol, &self.vc, &self.modes, dx);
    }
}

/// Output rows under construction.
struct Recorder<'o> {
    traj: Trajectory,
    observer: &'o mut dyn RowObserver,
    output_dt: f64,
    next_k: u64,
    line_buf: Vec<f64>,
    max_rel_angle: f64,
}

impl Recorder<'_> {
    fn next_grid_time(&self) -> f64 {
        self.next_k as f64 * self.output_dt
    }

    /// Record a row at (t, y); false if a value is not finite (nothing recorded then).
    fn record(&mut self, t: f64, y: &[f64], cl: &mut ClosedLoop) -> bool {
        cl.observe(t, y);
        let finite = y.iter().all(|v| v.is_finite())
            && cl.vc.iter().all(|v| v.is_finite())
            && cl.meas.iter().all(|m| {
                [m.v_t, m.p_e, m.q_e, m.i_d, m.i_q]
                    .iter()
                    .all(|v| v.is_finite())
            });
        if !finite {
            return false;
        }
        cl.model
            .phase()
            .line_flows(&cl.sol.e_re, &cl.sol.e_im, &mut self.line_buf);
        let tr = &mut self.traj;
        tr.t.push(t);
        for (s, (m, vc)) in tr.machines.iter_mut().zip(cl.meas.iter().zip(&cl.vc)) {
            s.delta.push(m.delta);
            s.omega.push(m.omega);
            s.dw.push(m.dw);
            s.vt.push(m.v_t);
            s.efd.push(m.efd);
            s.vc.push(*vc);
            s.pe.push(m.p_e);
            s.qe.push(m.q_e);
            s.e_q_prime.push(m.e_q_prime);
            s.e_d_prime.push(m.e_d_prime);
        }
        for (l, p) in tr.lines.iter_mut().zip(&self.line_buf) {
            l.p_mw.push(*p);
        }
        tr.plant_states.extend_from_slice(&y[..cl.nx]);
        tr.controller_states.extend_from_slice(&y[cl.nx..]);
        self.track_angle(&cl.model, &y[..cl.nx]);
        self.observer.recorded(&self.traj);
        true
    }

    fn track_angle(&mut self, model: &PlantModel, x: &[f64]) {
        let coi = model.coi_angle(x);
        for s in &model.layout().machines {
            self.max_rel_angle = self.max_rel_angle.max((x[s.delta] - coi).abs());
        }
    }
}

/// One run in progress.
struct Run<'s, 'c> {
    sim: &'s Simulation,
    cl: ClosedLoop<'c>,
    stepper: Stepper,
    rec: Recorder<'c>,
    y: Vec<f64>,
    y_cut: Vec<f64>,
    y_end: Vec<f64>,
    meas_end: Vec<Measurement>,
    y_tmp: Vec<f64>,
    g_old: Vec<f64>,
    g_new: Vec<f64>,
    g_tmp: Vec<f64>,
    cut: Vec<usize>,
    time_at_limit: Vec<f64>,
    limit_switches: usize,
    losses: Vec<LossRecord>,
    status: SimStatus,
}

impl<'s, 'c> Run<'s, 'c> {
    fn new(
        sim: &'s Simulation,
        controller: &'c mut dyn Controller,
        observer: &'c mut dyn RowObserver,
    ) -> Result<Self, SimError> {
        let model = sim.model.clone();
        let n = model.n_machines();
        let nx = model.n_states();
        let nc = controller.n_states();
        let ny = nx + nc;
        let stepper = match sim.settings.integrator {
            IntegratorSettings::Dopri5 { rtol, atol, h_max } => {
                Stepper::Dopri5(Dopri5::new(ny, rtol, atol, h_max))
            }
            IntegratorSettings::Rk4 { dt } => Stepper::Rk4(Rk4::new(ny, dt)),
        };
        let names = model.machine_names();
        let rows =
            (sim.t_end / sim.settings.output_dt).ceil() as usize + 2 * sim.switches.len() + 4;
        let series = |name: &String| MachineSeries {
            name: name.clone(),
            delta: Vec::with_capacity(rows),
            omega: Vec::with_capacity(rows),
            dw: Vec::with_capacity(rows),
            vt: Vec::with_capacity(rows),
            efd: Vec::with_capacity(rows),
            vc: Vec::with_capacity(rows),
            pe: Vec::with_capacity(rows),
            qe: Vec::with_capacity(rows),
            e_q_prime: Vec::with_capacity(rows),
            e_d_prime: Vec::with_capacity(rows),
        };
        let lines: Vec<LineSeries> = model.phases()[0]
            .lines
            .iter()
            .map(|l| LineSeries {
                from: l.from,
                to: l.to,
                p_mw: Vec::with_capacity(rows),
            })
            .collect();
        let traj = Trajectory {
            t: Vec::with_capacity(rows),
            machines: names.iter().map(series).collect(),
            lines,
            events: Vec::new(),
            plant_states: Vec::with_capacity(rows * nx),
            n_plant_states: nx,
            controller_states: Vec::with_capacity(rows * nc),
            n_controller_states: nc,
        };
        let n_lines = traj.lines.len();
        let mut y = sim.x0.clone();
        y.resize(ny, 0.0);
        let cl = ClosedLoop {
            model,
            controller,
            modes: vec![FieldLimitState::Free; n],
            lost: vec![false; n],
            nx,
            sol: NetworkSolution::new(n),
            meas: vec![Measurement::default(); n],
            vc: vec![0.0; n],
            dxc_scratch: vec![0.0; nc],
            rhs_evals: 0,
            aux_evals: 0,
        };
        let n_guards = 3 * n;
        Ok(Run {
            sim,
            cl,
            stepper,
            rec: Recorder {
                traj,
                observer,
                output_dt: sim.settings.output_dt,
                next_k: 0,
                line_buf: vec![0.0; n_lines],
                max_rel_angle: 0.0,
            },
            y,
            y_cut: vec![0.0; ny],
            y_end: vec![0.0; ny],
            meas_end: vec![Measurement::default(); n],
            y_tmp: vec![0.0; ny],
            g_old: vec![0.0; n_guards],
            g_new: vec![0.0; n_guards],
            g_tmp: vec![0.0; n_guards],
            cut: Vec::with_capacity(n_guards),
            time_at_limit: vec![0.0; n],
            limit_switches: 0,
            losses: Vec::new(),
            status: SimStatus::Completed,
        })
    }

    /// View of the plant at (t, y) for controller calls.
    fn with_view<R>(
        cl: &mut ClosedLoop,
        t: f64,
        y: &mut [f64],
        f: impl FnOnce(&mut dyn Controller, &PlantView, &mut [f64]) -> R,
    ) -> R {
        cl.observe(t, y);
        Self::with_observed_view(cl, t, y, f)
    }

    /// [`Self::with_view`] when `cl.meas` already holds the measurements at (t, y).
    fn with_observed_view<R>(
        cl: &mut ClosedLoop,
        t: f64,
        y: &mut [f64],
        f: impl FnOnce(&mut dyn Controller, &PlantView, &mut [f64]) -> R,
    ) -> R {
        let (x, xc) = y.split_at_mut(cl.nx);
        let view = PlantView {
            t,
            x,
            meas: &cl.meas,
            model: &cl.model,
            limits: &cl.modes,
        };
        f(&mut *cl.controller, &view, xc)
    }

    fn controller_error(&self, message: String) -> SimError {
        SimError::Controller {
            controller: self.cl.controller.name().to_string(),
            message,
        }
    }

    /// Initialise the controller, check the closed-loop equilibrium, sample at t = 0.
    fn start(&mut self) -> Result<Option<f64>, SimError> {
        let mut y = std::mem::take(&mut self.y);
        Self::with_view(&mut self.cl, 0.0, &mut y, |c, v, xc| c.initialize(v, xc))?;
        let period = self.cl.controller.sample_period();
        if let Some(p) = period
            && !(p.is_finite() && p > 0.0)
        {
            self.y = y;
            return Err(self.controller_error(format!("sample period {p} s must be > 0")));
        }
        if period.is_some() {
            Self::with_view(&mut self.cl, 0.0, &mut y, |c, v, xc| c.sample(v, xc))?;
        }
        // The plant must be at rest with the controller's Vc applied (the controller's
        // own states may move, e.g. a quadrature of a diagnostic).
        let mut dy = vec![0.0; y.len()];
        self.cl.eval(0.0, &y, &mut dy);
        self.cl.rhs_evals -= 1;
        if let Some((k, d)) = dy[..self.cl.nx]
            .iter()
            .enumerate()
            .map(|(k, d)| (k, d.abs()))
            .find(|(_, d)| d.is_nan() || *d >= INIT_DERIVATIVE_TOLERANCE)
        {
            let state = self.cl.model.layout().name(k).to_string();
            self.y = y;
            return Err(SimError::NotAnEquilibrium {
                state,
                derivative: d,
                limit: INIT_DERIVATIVE_TOLERANCE,
            });
        }
        self.limit_switches += self.cl.settle_modes(0.0, &mut y);
        self.y = y;
        Ok(period)
    }

    /// Value of guard `i` at time `t` inside the last step (dense output).
    fn guard_at(&mut self, i: usize, t: f64) -> f64 {
        self.stepper.dense(t, &mut self.y_tmp);
        let y = std::mem::take(&mut self.y_tmp);
        let mut g = std::mem::take(&mut self.g_tmp);
        self.cl.guards(t, &y, &mut g);
        let v = g[i];
        self.y_tmp = y;
        self.g_tmp = g;
        v
    }

    /// First time in (a, b] at which guard `i` is ≥ 0, given g(a) ≤ 0 ≤ g(b) (Illinois;
    /// with g(a) = 0 the first step bisects).
    fn locate(&mut self, i: usize, mut a: f64, mut b: f64, mut fa: f64, mut fb: f64) -> f64 {
        let mut side = 0i8;
        for _ in 0..200 {
            if b - a <= 1e-12 * b.abs().max(1.0) {
                break;
            }
            let mut c = (a * fb - b * fa) / (fb - fa);
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
            }
            let fc = self.guard_at(i, c);
            if fc >= 0.0 {
                b = c;
                fb = fc;
                if side == -1 {
                    fa *= 0.5;
                }
                side = -1;
            } else {
                a = c;
                fa = fc;
                if side == 1 {
                    fb *= 0.5;
                }
                side = 1;
            }
        }
        b
    }

    /// Record the grid rows in (t_from, t_to]; a row at `t_defer` (a breakpoint the caller
    /// handles) is left for later. Values come from the dense output, or from `y_cut` at
    /// t_to exactly.
    fn emit_grid(&mut self, t_from: f64, t_to: f64, t_defer: f64) -> bool {
        loop {
            let tk = self.rec.next_grid_time();
            if tk > t_to && !near(tk, t_to) {
                return true;
            }
            if near(tk, t_defer) && near(t_to, t_defer) {
                return true;
            }
            if tk <= t_from && !near(tk, t_to) {
                self.rec.next_k += 1;
                continue;
            }
            let ok = if near(tk, t_to) {
                let y = std::mem::take(&mut self.y_cut);
                let ok = self.rec.record(tk, &y, &mut self.cl);
                self.y_cut = y;
                ok
            } else {
                self.stepper.dense(tk, &mut self.y_tmp);
                let y = std::mem::take(&mut self.y_tmp);
                let ok = self.rec.record(tk, &y, &mut self.cl);
                self.y_tmp = y;
                ok
            };
            self.rec.next_k += 1;
            if !ok {
                return false;
            }
        }
    }

    fn record_now(&mut self, t: f64) -> bool {
        let y = std::mem::take(&mut self.y);
        let ok = self.rec.record(t, &y, &mut self.cl);
        self.y = y;
        ok
    }

    fn refresh_guards(&mut self, t: f64) {
        let y = std::mem::take(&mut self.y);
        let mut g = std::mem::take(&mut self.g_old);
        self.cl.guards(t, &y, &mut g);
        self.g_old = g;
        self.y = y;
    }

    /// Apply the field-limit switchings of the guards in `self.cut` at the state y_cut.
    fn apply_limit_switches(&mut self) {
        for &i in &self.cut {
            let k = i / 2;
            let Some(e) = self.cl.model.exciter(k).copied() else {
                continue;
            };
            let idx = self.cl.model.layout().machines[k]
                .efd
                .expect("an exciter has an Efd state");
            self.cl.modes[k] = match (self.cl.modes[k], i % 2) {
                (FieldLimitState::Free, 0) => {
                    self.y_cut[idx] = e.efd_max;
                    FieldLimitState::AtUpper
                }
                (FieldLimitState::Free, _) => {
                    self.y_cut[idx] = e.efd_min;
                    FieldLimitState::AtLower
                }
                (FieldLimitState::AtUpper, _) => {
                    self.y_cut[idx] = self.y_cut[idx].min(e.efd_max);
                    FieldLimitState::Free
                }
                (FieldLimitState::AtLower, _) => {
                    self.y_cut[idx] = self.y_cut[idx].max(e.efd_min);
                    FieldLimitState::Free
                }
            };
            self.limit_switches += 1;
        }
    }

    fn fail(&mut self, f: StepFailure) {
        self.status = match f {
            StepFailure::StepSizeTooSmall { t, h } => SimStatus::StepSizeTooSmall { t, h },
            StepFailure::NonFinite { t } => SimStatus::NonFinite { t },
        };
    }

    /// Integrate from the current (t, y) to the breakpoint t_bp. Returns the time reached
    /// and whether the run goes on.
    fn integrate_to(&mut self, mut t: f64, t_bp: f64) -> (f64, bool) {
        let n = self.cl.model.n_machines();
        let stop_on_loss = self.sim.settings.stop_on_loss;
        while !reaches(t, t_bp) {
            if self.stepper.stats().steps >= self.sim.settings.max_steps {
                self.status = SimStatus::MaxSteps { t };
                return (t, false);
            }
            let y = std::mem::take(&mut self.y);
            let step = self.stepper.step(&mut self.cl, t, &y, t_bp);
            self.y = y;
            let t_new = match step {
                Ok(t_new) => t_new,
                Err(f) => {
                    self.fail(f);
                    return (t, false);
                }
            };
            // Guards at the end of the step, from the integrator's last evaluation (at
            // (t_new, y_new) for both methods).
            let mut y_new = std::mem::take(&mut self.y_end);
            y_new.copy_from_slice(self.stepper.y_new());
            let mut g_new = std::mem::take(&mut self.g_new);
            self.cl.guards_observed(&y_new, &mut g_new);
            self.meas_end.copy_from_slice(&self.cl.meas);
            self.cut.clear();
            let mut t_cut = t_new;
            let mut t_stop_loss = f64::INFINITY;
            // `i` names the guard (machine and kind), not just a position.
            #[allow(clippy::needless_range_loop)]
            for i in 0..g_new.len() {
                if !crossed(self.g_old[i], g_new[i]) {
                    continue;
                }
                let root = self.locate(i, t, t_new, self.g_old[i], g_new[i]);
                if i >= 2 * n {
                    let k = i - 2 * n;
                    self.cl.lost[k] = true;
                    let name = self.cl.model.machine(k).data().name.clone();
                    self.losses.push(LossRecord {
                        machine: name.clone(),
                        t: root,
                    });
                    self.rec.traj.events.push(EventMark {
                        t: root,
                        kind: EventKind::LossOfSynchronism,
                        label: format!("{name} lost synchronism (|δ − δ_COI| = π)"),
                    });
                    t_stop_loss = t_stop_loss.min(root);
                } else if root < t_cut - 1e-12 {
                    t_cut = root;
                    self.cut.clear();
                    self.cut.push(i);
                } else if root <= t_cut + 1e-12 {
                    self.cut.push(i);
                }
            }
            self.g_new = g_new;
            let stop = stop_on_loss && t_stop_loss.is_finite();
            if stop && t_stop_loss <= t_cut {
                t_cut = t_stop_loss;
                self.cut.clear();
            }
            if t_cut < t_new {
                let mut yc = std::mem::take(&mut self.y_cut);
                self.stepper.dense(t_cut, &mut yc);
                self.y_cut = yc;
            } else {
                self.y_cut.copy_from_slice(&y_new);
            }
            self.y_end = y_new;
            if !self.emit_grid(t, t_cut, t_bp) {
                self.status = SimStatus::NonFinite { t: t_cut };
                return (t, false);
            }
            for k in 0..n {
                if self.cl.modes[k] != FieldLimitState::Free {
                    self.time_at_limit[k] += t_cut - t;
                }
            }
            let dt = t_cut - t;
            t = t_cut;
            self.y.copy_from_slice(&self.y_cut);
            let nx = self.cl.nx;
            self.rec.track_angle(&self.cl.model, &self.y[..nx]);
            let mut y = std::mem::take(&mut self.y);
            if t == t_new {
                // The step-end measurements (taken before the output rows) are current.
                self.cl.meas.copy_from_slice(&self.meas_end);
                Self::with_observed_view(&mut self.cl, t, &mut y, |c, v, xc| {
                    c.on_step_accepted(v, xc, dt)
                });
            } else {
                Self::with_view(&mut self.cl, t, &mut y, |c, v, xc| {
                    c.on_step_accepted(v, xc, dt)
                });
            }
            self.y = y;
            if stop && t_stop_loss <= t_cut {
                self.status = SimStatus::StoppedAtLoss { t };
                self.record_now(t);
                return (t, false);
            }
            if t_stop_loss.is_finite() {
                // The reference of the remaining machines changed: a machine already
                // beyond π from it is out of step now.
                self.mark_losses_at(t);
            }
            if !self.cut.is_empty() {
                self.apply_limit_switches();
                self.y.copy_from_slice(&self.y_cut);
                let mut y = std::mem::take(&mut self.y);
                self.limit_switches += self.cl.settle_modes(t, &mut y);
                self.y = y;
                self.stepper.restart();
                self.refresh_guards(t);
            } else if t == t_new {
                // Same modes, same state: the guards at the step's end carry over (a guard
                // of a machine that just lost synchronism is retired).
                std::mem::swap(&mut self.g_old, &mut self.g_new);
                for k in 0..n {
                    if self.cl.lost[k] {
                        self.g_old[2 * n + k] = f64::NEG_INFINITY;
                    }
                }
            } else {
                self.refresh_guards(t);
            }
        }
        (t_bp, true)
    }

    fn execute(mut self) -> Result<SimResult, SimError> {
        let started = Instant::now();
        let period = self.start()?;
        let t_end = self.sim.t_end;
        let switches = &self.sim.switches;
        let mut sw = 0usize;
        let mut j_sample = 1u64;
        let mut t = 0.0;
        // Network switchings at t = 0 act before the first row.
        let mut ok = true;
        if switches.first().is_some_and(|s| s.t == 0.0) {
            ok = self.record_now(0.0);
        }
        while sw < switches.len() && switches[sw].t == 0.0 {
            self.switch_network(sw);
            sw += 1;
        }
        if sw > 0 {
            let mut y = std::mem::take(&mut self.y);
            self.limit_switches += self.cl.settle_modes(0.0, &mut y);
            self.y = y;
        }
        ok = ok && self.record_now(0.0);
        self.rec.next_k = 1;
        self.refresh_guards(0.0);
        if !ok {
            self.status = SimStatus::NonFinite { t: 0.0 };
        }
        // Every exit of the loop is a `break`.
        if ok {
            loop {
                let t_net = switches.get(sw).map_or(f64::INFINITY, |s| s.t);
                let t_samp = period.map_or(f64::INFINITY, |p| j_sample as f64 * p);
                let t_bp = t_net.min(t_samp).min(t_end);
                let (t_reached, go) = self.integrate_to(t, t_bp);
                t = t_reached;
                if !go {
                    break;
                }
                t = t_bp;
                let is_net = near(t, t_net);
                // No sample at the end of the run: nothing is integrated after it.
                let is_samp = near(t, t_samp) && !near(t, t_end);
                let grid_here = near(self.rec.next_grid_time(), t);
                if is_net {
                    if !self.record_now(t) {
                        self.status = SimStatus::NonFinite { t };
                        break;
                    }
                    while sw < switches.len() && near(switches[sw].t, t) {
                        self.switch_network(sw);
                        sw += 1;
                    }
                }
                if is_samp {
                    let mut y = std::mem::take(&mut self.y);
                    let r = Self::with_view(&mut self.cl, t, &mut y, |c, v, xc| c.sample(v, xc));
                    self.y = y;
                    r?;
                    j_sample += 1;
                }
                if is_net || is_samp {
                    let mut y = std::mem::take(&mut self.y);
                    self.limit_switches += self.cl.settle_modes(t, &mut y);
                    self.y = y;
                    self.stepper.restart();
                }
                if is_net || grid_here || near(t, t_end) {
                    if !self.record_now(t) {
                        self.status = SimStatus::NonFinite { t };
                        break;
                    }
                    if grid_here {
                        self.rec.next_k += 1;
                    }
                }
                if near(t, t_end) {
                    break;
                }
                self.refresh_guards(t);
            }
        }
        let wall_s = started.elapsed().as_secs_f64();
        // The last row is the state the run ended in.
        if self.rec.traj.t.last().is_none_or(|&tl| tl < t) && self.status.failed() {
            self.record_now(t);
        }
        let stats = self.stepper.stats();
        let h: Vec<f64> = (0..self.cl.model.n_machines())
            .map(|k| self.cl.model.machine(k).data().h)
            .collect();
        let t0 = self.sim.switches.first().map_or(0.0, |s| s.t);
        let metrics = machine_metrics(&self.rec.traj, &h, t0, &self.time_at_limit);
        let t_loss = self.losses.iter().map(|l| l.t).reduce(f64::min);
        let summary = RunSummary {
            case: self.sim.case.clone(),
            controller: self.cl.controller.name().to_string(),
            status: self.status,
            stable: self.losses.is_empty() && !self.status.failed(),
            t_loss,
            lost: self.losses.clone(),
            max_rel_angle_rad: self.rec.max_rel_angle,
            t_final: t,
            wall_s,
            steps: stats.steps,
            rejected_steps: stats.rejected,
            rhs_evals: self.cl.rhs_evals,
            aux_evals: self.cl.aux_evals,
            limit_switches: self.limit_switches,
            integrator: self.sim.settings.integrator.describe(),
            machines: metrics,
            controller_diagnostics: self.cl.controller.diagnostics(),
        };
        Ok(SimResult {
            trajectory: self.rec.traj,
            summary,
        })
    }

    /// Mark every machine that is at least π from the centre of inertia of the machines
    /// still in step as out of step at t (repeated until none is).
    fn mark_losses_at(&mut self, t: f64) {
        let n = self.cl.model.n_machines();
        loop {
            let y = std::mem::take(&mut self.y);
            let mut g = std::mem::take(&mut self.g_tmp);
            self.cl.guards(t, &y, &mut g);
            self.y = y;
            let newly: Vec<usize> = (0..n).filter(|&k| g[2 * n + k] >= 0.0).collect();
            self.g_tmp = g;
            if newly.is_empty() {
                break;
            }
            for k in newly {
                self.cl.lost[k] = true;
                let name = self.cl.model.machine(k).data().name.clone();
                self.losses.push(LossRecord {
                    machine: name.clone(),
                    t,
                });
                self.rec.traj.events.push(EventMark {
                    t,
                    kind: EventKind::LossOfSynchronism,
                    label: format!("{name} lost synchronism (|δ − δ_COI| = π)"),
                });
            }
        }
    }

    fn switch_network(&mut self, sw: usize) {
        let s = &self.sim.switches[sw];
        self.cl.model.set_active_phase(s.phase);
        self.rec.traj.events.push(EventMark {
            t: s.t,
            kind: EventKind::Network,
            label: s.label.clone(),
        });
    }
}
