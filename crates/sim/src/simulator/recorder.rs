//! The output rows of a run: the [`Trajectory`] under construction (sized once for the
//! whole run, or for its window when the run is streamed), the output grid, the largest
//! angle from the centre of inertia, the metrics accumulated row by row, and the
//! [`RowObserver`] shown every row (and, in a streamed run, every block of rows before it
//! is dropped).

use crate::MachineModel as _;
use crate::criteria::{Criteria, CriteriaAccumulator};
use crate::metrics::MetricsAccumulator;
use crate::model::PlantModel;
use crate::trajectory::{LineSeries, MachineSeries, Trajectory};

use super::RowObserver;
use super::closed_loop::ClosedLoop;
use super::local_stability::LocalSampler;

/// Output rows under construction.
pub(super) struct Recorder<'o> {
    pub(super) traj: Trajectory,
    observer: &'o mut dyn RowObserver,
    output_dt: f64,
    /// The next row of the output grid is at `next_k · output_dt`.
    pub(super) next_k: u64,
    line_buf: Vec<f64>,
    pub(super) max_rel_angle: f64,
    /// The metrics, row by row.
    pub(super) metrics: MetricsAccumulator,
    /// A streamed run keeps at most twice this many rows: at 2·w, the oldest w are shown
    /// to the observer ([`RowObserver::evicting`]) and dropped. None: every row is kept.
    window: Option<usize>,
    /// The local stability's sampler, if the run records it.
    pub(super) local: Option<LocalSampler>,
    /// Rows of a verdict-only run: the plant is observed without the control law
    /// ([`crate::SimSettings::verdict_only`]).
    pub(super) verdict_only: bool,
}

impl<'o> Recorder<'o> {
    /// An empty trajectory of `model`'s machines and lines and `nc` controller states,
    /// for `rows` rows (kept all, or streamed through a window of `window` rows), on the
    /// output grid of interval `output_dt`; the metrics from the first disturbance `t0`,
    /// the stability `criteria` with the last network switching at `t_last_switch` [s].
    pub(super) fn new(
        model: &PlantModel,
        nc: usize,
        rows: usize,
        window: Option<usize>,
        output_dt: f64,
        (t0, t_last_switch, criteria): (f64, f64, &Criteria),
        observer: &'o mut dyn RowObserver,
    ) -> Self {
        let window = window.map(|w| w.max(1));
        let h: Vec<f64> = (0..model.n_machines())
            .map(|k| model.machine(k).data().h)
            .collect();
        let judge = CriteriaAccumulator::new(
            criteria,
            model.machine_names(),
            &h,
            model.omega0(),
            t0,
            t_last_switch,
        );
        let mut metrics = MetricsAccumulator::new(model.n_machines(), &h, t0).with_criteria(judge);
        metrics.reserve(rows);
        let rows = window.map_or(rows, |w| rows.min(2 * w));
        let nx = model.n_states();
        let names = model.machine_names();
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
            first_row: 0,
            local_stability: None,
        };
        let n_lines = traj.lines.len();
        Recorder {
            traj,
            observer,
            output_dt,
            next_k: 0,
            line_buf: vec![0.0; n_lines],
            max_rel_angle: 0.0,
            metrics,
            window,
            local: None,
            verdict_only: false,
        }
    }
}

impl Recorder<'_> {
    pub(super) fn next_grid_time(&self) -> f64 {
        self.next_k as f64 * self.output_dt
    }

    /// Record a row at (t, y); false if a value is not finite (nothing recorded then).
    pub(super) fn record(&mut self, t: f64, y: &[f64], cl: &mut ClosedLoop) -> bool {
        if self.verdict_only {
            cl.observe_plant(y);
        } else {
            cl.observe(t, y);
        }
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
        cl.model.phase().line_flows(&cl.sol, &mut self.line_buf);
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
        if let Some(ls) = &mut self.local
            && ls.due(t)
        {
            let row = tr.first_row + tr.t.len() - 1;
            let sample = ls.sample(cl, t, y, row);
            tr.local_stability.get_or_insert_with(Vec::new).push(sample);
        }
        self.track_angle(&cl.model, &y[..cl.nx]);
        self.metrics.set_tripped(&cl.model.phase().tripped);
        self.metrics.push(&self.traj, self.traj.len() - 1);
        self.observer.recorded(&self.traj);
        if let Some(w) = self.window
            && self.traj.len() >= 2 * w
        {
            self.observer.evicting(&self.traj, self.traj.first_row + w);
            self.traj.drop_front(w);
        }
        true
    }

    pub(super) fn track_angle(&mut self, model: &PlantModel, x: &[f64]) {
        let coi = model.coi_angle(x);
        let tripped = &model.phase().tripped;
        for (s, _) in model
            .layout()
            .machines
            .iter()
            .zip(tripped)
            .filter(|(_, t)| !**t)
        {
            self.max_rel_angle = self.max_rel_angle.max((x[s.delta] - coi).abs());
        }
    }
}
