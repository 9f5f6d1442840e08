//! One run in progress: the breakpoints (network switchings, sample instants, the end),
//! the integrator's steps between them, the events inside a step (field-limit
//! switchings and losses of synchronism, cut at the first), the output rows on the way
//! and the run's summary.

use std::time::Instant;

use crate::SimError;
use crate::control::Controller;
use crate::criteria::LossFacts;
use crate::device::LimitState;
use crate::integrate::{Dopri5, OdeRhs, Rk4, StepFailure, Stepper, reaches};
use crate::machine::MachineModel;
use crate::metrics::FIELD_LIMIT_BAND;
use crate::model::{INIT_DERIVATIVE_TOLERANCE, Measurement};
use crate::settings::IntegratorSettings;
use crate::trajectory::{EventKind, EventMark, LossRecord, RunSummary, SimStatus};

use super::closed_loop::ClosedLoop;
use super::guards::{Guard, crossed, locate};
use super::recorder::Recorder;
use super::{RowObserver, SimResult, Simulation};

/// Whether a and b are the same instant (b finite), up to rounding of accumulated times.
fn near(a: f64, b: f64) -> bool {
    b.is_finite() && (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// One run in progress.
pub(super) struct Run<'s, 'c> {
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
    /// The limit guards that switch at the cut of the current step.
    cut: Vec<Guard>,
    time_at_limit: Vec<f64>,
    /// Per machine with a first-order exciter: (index of Efd in the state, Efd_min,
    /// Efd_max) [pu], for `time_near_limit`.
    field_bands: Vec<Option<(usize, f64, f64)>>,
    time_near_limit: Vec<f64>,
    limit_switches: usize,
    losses: Vec<LossRecord>,
    status: SimStatus,
}

impl<'s, 'c> Run<'s, 'c> {
    pub(super) fn new(
        sim: &'s Simulation,
        controller: &'c mut dyn Controller,
        observer: &'c mut dyn RowObserver,
        window: Option<usize>,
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
        let rows =
            (sim.t_end / sim.settings.output_dt).ceil() as usize + 2 * sim.switches.len() + 4;
        let t0 = sim.switches.first().map_or(0.0, |s| s.t);
        let t_last_switch = sim.switches.last().map_or(0.0, |s| s.t);
        let lines = model.phase().lines.len();
        match window {
            // Every row is kept: the whole trajectory must fit (a streamed run keeps a
            // window, and the metrics' tape, checked in `Simulation::new`).
            None => {
                let row_bytes = 8 * (1 + 11 * n + lines + nx + nc);
                sim.settings.check_budget(sim.t_end, row_bytes, None)?;
            }
            // Streamed: the rows go to a file (trajectory.csv: t, 8 signals per
            // machine, the lines), which must stay within its budget too.
            Some(_) => {
                let row_bytes = crate::settings::CSV_VALUE_BYTES * (1 + 8 * n + lines);
                sim.settings.check_rows(
                    sim.t_end,
                    row_bytes,
                    crate::settings::MAX_FILE_BYTES,
                    "in trajectory.csv",
                )?;
            }
        }
        let rec = Recorder::new(
            &model,
            nc,
            rows,
            window,
            sim.settings.output_dt,
            (t0, t_last_switch, &sim.settings.criteria),
            observer,
        );
        let mut y = sim.x0.clone();
        y.resize(ny, 0.0);
        let field_bands = (0..n)
            .map(|k| {
                let i = model.layout().machines[k].efd?;
                model
                    .first_order_field(k)
                    .map(|e| (i, e.efd_min, e.efd_max))
            })
            .collect();
        controller.set_verdict_only(sim.settings.verdict_only);
        let cl = ClosedLoop::new(model, controller);
        let mut rec = rec;
        rec.verdict_only = sim.settings.verdict_only;
        if let Some(dt) = sim.settings.local_stability_dt {
            rec.local = Some(super::local_stability::LocalSampler::new(
                dt,
                sim.settings.local_stability_from,
                &cl,
            ));
            rec.traj.local_stability = Some(Vec::new());
        }
        let n_guards = cl.guard_layout.len();
        Ok(Run {
            sim,
            cl,
            stepper,
            rec,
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
            field_bands,
            time_near_limit: vec![0.0; n],
            limit_switches: 0,
            losses: Vec::new(),
            status: SimStatus::Completed,
        })
    }

    /// Whether the network switches at t = 0 (before the first row).
    fn switches_at_start(&self) -> bool {
        self.sim.switches.first().is_some_and(|s| s.t == 0.0)
    }

    fn controller_error(&self, message: String) -> SimError {
        SimError::Controller {
            controller: self.cl.controller.name().to_string(),
            message,
        }
    }

    /// Initialise the controller, sample at t = 0 (unless the network switches at t = 0:
    /// then the first sample follows the switchings, in [`Self::execute`], as at any
    /// later instant where both fall), check the closed-loop equilibrium.
    fn start(&mut self) -> Result<Option<f64>, SimError> {
        let mut y = std::mem::take(&mut self.y);
        self.cl
            .with_view(0.0, &mut y, |c, v, xc| c.initialize(v, xc))?;
        let period = self.cl.controller.sample_period();
        if let Some(p) = period
            && !(p.is_finite() && p > 0.0)
        {
            self.y = y;
            return Err(self.controller_error(format!("sample period {p} s must be > 0")));
        }
        if let Some(p) = period
            && let Err(e) = self.sim.settings.check_budget(self.sim.t_end, 0, Some(p))
        {
            self.y = y;
            return Err(e);
        }
        if let Some(p) = period
            && p > self.sim.t_end
        {
            self.y = y;
            return Err(SimError::InvalidSetting {
                key: "[cmpc] sample_dt / --sample-dt".into(),
                value: p.to_string(),
                reason: format!(
                    "the control period is longer than the run ({} s): the law would act \
                     once, at t = 0",
                    crate::error::readable_value(self.sim.t_end)
                ),
            });
        }
        if period.is_some() && !self.switches_at_start() {
            self.cl.with_view(0.0, &mut y, |c, v, xc| c.sample(v, xc))?;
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
            let cause = self.cl.model.equilibrium_cause(k);
            self.y = y;
            return Err(SimError::NotAnEquilibrium {
                state,
                derivative: d,
                limit: INIT_DERIVATIVE_TOLERANCE,
                cause,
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
        let v = self.cl.guard(i, t, &y, &mut g);
        self.y_tmp = y;
        self.g_tmp = g;
        v
    }

    /// Time in [t, t_cut] (part of the current step) with Efd = y[i] within
    /// [`FIELD_LIMIT_BAND`] of lo or hi [pu]: the step's dense output in eight parts, each
    /// band crossing located on it. Only a step with an end within 1 pu of a limit is
    /// examined (a step is far shorter than a swing of Efd over the last pu).
    fn time_in_band(&mut self, (i, lo, hi): (usize, f64, f64), t: f64, t_cut: f64) -> f64 {
        const PARTS: usize = 8;
        const WATCH: f64 = 1.0;
        let (e0, e1) = (self.y[i], self.y_cut[i]);
        let watch = |e: f64| e >= hi - WATCH || e <= lo + WATCH;
        if !(watch(e0) || watch(e1)) || t_cut <= t {
            return 0.0;
        }
        // g ≥ 0 inside the band: the upper one, then the lower one.
        let gs = [(1.0, hi - FIELD_LIMIT_BAND), (-1.0, lo + FIELD_LIMIT_BAND)];
        let mut total = 0.0;
        let (mut sa, mut ea) = (t, e0);
        for j in 1..=PARTS {
            let (sb, eb) = if j == PARTS {
                (t_cut, e1)
            } else {
                let s = t + (t_cut - t) * j as f64 / PARTS as f64;
                self.stepper.dense(s, &mut self.y_tmp);
                (s, self.y_tmp[i])
            };
            for (dir, c) in gs {
                let (ga, gb) = (dir * (ea - c), dir * (eb - c));
                total += match (ga >= 0.0, gb >= 0.0) {
                    (true, true) => sb - sa,
                    (false, false) => 0.0,
                    (inside_a, _) => {
                        // The root of ±g, oriented so that it rises through 0.
                        let sign = if inside_a { -1.0 } else { 1.0 };
                        let root = locate(sa, sb, sign * ga, sign * gb, |s| {
                            self.stepper.dense(s, &mut self.y_tmp);
                            sign * dir * (self.y_tmp[i] - c)
                        });
                        if inside_a { root - sa } else { sb - root }
                    }
                };
            }
            (sa, ea) = (sb, eb);
        }
        total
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

    /// Apply the limit switchings of the guards in `self.cut` at the state y_cut.
    fn apply_limit_switches(&mut self) {
        let cut = std::mem::take(&mut self.cut);
        for &guard in &cut {
            match guard {
                // A loss of synchronism switches no mode (and never cuts a step).
                Guard::Loss(_) => {}
                Guard::Device { limit, which } => self.switch_device_limit(limit, which),
            }
        }
        self.cut = cut;
    }

    /// Switch device limit j after its guard `which` crossed zero at y_cut; a lag's
    /// state is set to its bound ([`crate::device::Limiter::switched`]).
    fn switch_device_limit(&mut self, j: usize, which: usize) {
        let nx = self.cl.nx;
        let mut y = std::mem::take(&mut self.y_cut);
        self.cl.model.solve_network(&y[..nx], &mut self.cl.sol);
        let from = self.cl.dev_modes[j];
        let to = crate::device::Limiter::after_crossing(from, which);
        let (i, lim) = self.cl.model.device_limiter(
            j,
            &y[..nx],
            &self.cl.sol,
            &self.cl.dev_modes,
            &self.cl.dv_t,
            &self.cl.vc,
        );
        if let (Some(v), crate::device::LimitKind::Lag { state }) =
            (lim.switched(from, to), lim.kind)
        {
            y[self.cl.model.devices()[i].offset + state] = v;
        }
        self.y_cut = y;
        self.cl.dev_modes[j] = to;
        self.cl.sync_field_modes();
        self.limit_switches += 1;
    }

    /// The divergence status if the step-end measurements are outside the physical
    /// range ([`super::DIVERGENCE_VT`], |Δω| > ω0).
    fn divergence(&self, t: f64) -> Option<SimStatus> {
        let omega0 = self.cl.model.omega0();
        self.meas_end.iter().enumerate().find_map(|(k, m)| {
            // (Non-finite values never reach an accepted step.)
            if m.v_t > super::DIVERGENCE_VT {
                Some(SimStatus::Diverged {
                    t,
                    quantity: "v_t",
                    machine: k,
                    value: m.v_t,
                })
            } else if m.dw.abs() > omega0 {
                Some(SimStatus::Diverged {
                    t,
                    quantity: "dw",
                    machine: k,
                    value: m.dw.abs(),
                })
            } else {
                None
            }
        })
    }

    /// The status of a non-finite value at t: a voltage collapse when the network
    /// equations had no solution there (the algebraic formulation names the bus), else
    /// `NonFinite`.
    fn non_finite(&self, t: f64) -> SimStatus {
        match self.cl.sol.failure() {
            Some((bus, v)) => SimStatus::VoltageCollapse { t, bus, v },
            None => SimStatus::NonFinite { t },
        }
    }

    fn fail(&mut self, f: StepFailure) {
        self.status = match f {
            StepFailure::StepSizeTooSmall { t, h } => SimStatus::StepSizeTooSmall { t, h },
            StepFailure::NonFinite { t } => self.non_finite(t),
        };
    }

    /// Integrate from the current (t, y) to the breakpoint t_bp. Returns the time reached
    /// and whether the run goes on.
    fn integrate_to(&mut self, mut t: f64, t_bp: f64) -> (f64, bool) {
        let n = self.cl.model.n_machines();
        let layout = self.cl.guard_layout;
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
            // `i` is a position in both g_old and g_new.
            #[allow(clippy::needless_range_loop)]
            for i in 0..g_new.len() {
                if !crossed(self.g_old[i], g_new[i]) {
                    continue;
                }
                let root = locate(t, t_new, self.g_old[i], g_new[i], |c| self.guard_at(i, c));
                let guard = layout.guard(i);
                if let Guard::Loss(k) = guard {
                    self.mark_lost(k, root);
                    t_stop_loss = t_stop_loss.min(root);
                } else if root < t_cut - 1e-12 {
                    t_cut = root;
                    self.cut.clear();
                    self.cut.push(guard);
                } else if root <= t_cut + 1e-12 {
                    self.cut.push(guard);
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
            // A non-physical solution (|Vt| > 10 pu, |Δω| > ω0) ends the run at the
            // step's end: after it nothing the model says is meaningful.
            if let Some(status) = self.divergence(t_new) {
                if !self.emit_grid(t, t_new, t_bp) {
                    self.status = self.non_finite(t_new);
                    return (t, false);
                }
                self.y.copy_from_slice(&self.y_end);
                self.status = status;
                self.record_now(t_new);
                return (t_new, false);
            }
            if !self.emit_grid(t, t_cut, t_bp) {
                self.status = self.non_finite(t_cut);
                return (t, false);
            }
            // A criterion violated on the rows so far decides the verdict: a run that
            // only needs its verdict ends at that row.
            if self.sim.settings.stop_on_violation
                && self
                    .rec
                    .metrics
                    .criteria()
                    .is_some_and(|c| c.decided_unstable())
            {
                let t_row = self.rec.traj.t.last().copied().unwrap_or(t);
                self.status = SimStatus::StoppedAtViolation { t: t_row };
                return (t_row, false);
            }
            for k in 0..n {
                if self.cl.modes[k] != LimitState::Free {
                    self.time_at_limit[k] += t_cut - t;
                    self.time_near_limit[k] += t_cut - t;
                } else if let Some(band) = self.field_bands[k] {
                    self.time_near_limit[k] += self.time_in_band(band, t, t_cut);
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
                self.cl
                    .with_observed_view(t, &mut y, |c, v, xc| c.on_step_accepted(v, xc, dt));
            } else {
                self.cl
                    .with_view(t, &mut y, |c, v, xc| c.on_step_accepted(v, xc, dt));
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
                        self.g_old[layout.index(Guard::Loss(k))] = f64::NEG_INFINITY;
                    }
                }
            } else {
                self.refresh_guards(t);
            }
        }
        (t_bp, true)
    }

    pub(super) fn execute(mut self) -> Result<SimResult, SimError> {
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
            // The first sample sees the network after the switchings at t = 0, as at any
            // later instant of both (a run that starts at its fault takes the same first
            // sample as one with a flat interval before it).
            let r = match period {
                Some(_) => self.cl.with_view(0.0, &mut y, |c, v, xc| c.sample(v, xc)),
                None => Ok(()),
            };
            if r.is_ok() {
                self.limit_switches += self.cl.settle_modes(0.0, &mut y);
            }
            self.y = y;
            r?;
        }
        ok = ok && self.record_now(0.0);
        self.rec.next_k = 1;
        self.refresh_guards(0.0);
        if !ok {
            self.status = self.non_finite(0.0);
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
                        self.status = self.non_finite(t);
                        break;
                    }
                    while sw < switches.len() && near(switches[sw].t, t) {
                        self.switch_network(sw);
                        sw += 1;
                    }
                }
                if is_samp {
                    let mut y = std::mem::take(&mut self.y);
                    let r = self.cl.with_view(t, &mut y, |c, v, xc| c.sample(v, xc));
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
                        self.status = self.non_finite(t);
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
        let metrics =
            self.rec
                .metrics
                .finish(&self.rec.traj, &self.time_at_limit, &self.time_near_limit);
        let t_loss = self.losses.iter().map(|l| l.t).reduce(f64::min);
        let judge = self
            .rec
            .metrics
            .criteria()
            .expect("the recorder judges criteria");
        let first_loss = self
            .losses
            .iter()
            .find(|l| Some(l.t) == t_loss)
            .map(|l| (l.t, l.machine.as_str()));
        let settling: Vec<Option<f64>> = metrics.iter().map(|m| m.settling_time_s).collect();
        let criteria = judge.results(
            LossFacts {
                first_loss,
                max_rel_angle_rad: self.rec.max_rel_angle,
            },
            &settling,
        );
        let final_frequency_offset_hz = judge.final_frequency_offset_hz();
        let summary = RunSummary {
            case: self.sim.case.clone(),
            controller: self.cl.controller.name().to_string(),
            status: self.status,
            stable: criteria.iter().all(|c| c.ok) && !self.status.failed(),
            criteria,
            final_frequency_offset_hz,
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
        let layout = self.cl.guard_layout;
        loop {
            let y = std::mem::take(&mut self.y);
            let mut g = std::mem::take(&mut self.g_tmp);
            self.cl.guards(t, &y, &mut g);
            self.y = y;
            let newly: Vec<usize> = (0..n)
                .filter(|&k| g[layout.index(Guard::Loss(k))] >= 0.0)
                .collect();
            self.g_tmp = g;
            if newly.is_empty() {
                break;
            }
            for k in newly {
                self.mark_lost(k, t);
            }
        }
    }

    /// Machine k is out of step from t on: flag it (its guard is −∞ from the next
    /// evaluation on), record the loss and its event.
    fn mark_lost(&mut self, k: usize, t: f64) {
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
