//! Per-machine metrics of a run, computed from the sampled trajectory.
//!
//! All metrics are taken over the rows with t ≥ t₀, t₀ the onset of the first disturbance
//! (0 for a run without disturbance):
//! - `max_rel_angle_rad` = max |δ_k − δ_COI|, δ_COI = Σ H_j δ_j / Σ H_j;
//! - `max_swing_rad` = max |(δ_k − δ_COI)(t) − (δ_k − δ_COI)(0)|, the excursion from the
//!   pre-disturbance relative angle;
//! - `peak_dw` = max |Δω_k| [rad/s], Δω = ω − ω0;
//! - `settling_time_s` (2 % band): with Δω_f the mean of Δω over the last second of the
//!   run (the final value — without governors and with D = 0 it is the common frequency
//!   offset the system drifts to, not 0) and e(t) = Δω(t) − Δω_f, the band is
//!   2 % of max |e| over t ≥ t₀; the settling time is T − t₀ with T the last time |e(t)|
//!   exceeds the band (linear interpolation between rows). `None` when T falls in the last
//!   second of the run (not settled within the run);
//! - `min_vt` = min Vt [pu];
//! - `time_at_field_limit_s`: time with the exciter held at a limit (exact, from the
//!   simulator's limit modes);
//! - `time_near_field_limit_s`: time with Efd within [`FIELD_LIMIT_BAND`] of a limit of
//!   a first-order exciter, held or not (exact up to the location of the band's
//!   crossings on the integrator's dense output; 0 for a machine without such a limit). A controller that bounds the predicted field voltage
//!   (FBL-CMPC `field`) rides its ceiling from below without engaging the limiter: it is
//!   at the limit by this measure and not by the previous one;
//! - `vc_sq_integral` = ∫ Vc² dt [pu²·s] (trapezoid rule on the rows).

use serde::Serialize;

use crate::criteria::CriteriaAccumulator;
use crate::trajectory::Trajectory;

/// Metrics of one machine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MachineMetrics {
    pub name: String,
    pub max_rel_angle_rad: f64,
    pub max_swing_rad: f64,
    pub peak_dw: f64,
    pub settling_time_s: Option<f64>,
    pub min_vt: f64,
    pub time_at_field_limit_s: f64,
    pub time_near_field_limit_s: f64,
    pub vc_sq_integral: f64,
}

/// Length of the final window that defines the settled value [s].
pub const FINAL_WINDOW_S: f64 = 1.0;
/// Settling band, relative to the peak deviation from the final value.
pub const SETTLING_BAND: f64 = 0.02;
/// Distance from a field-voltage limit within which Efd counts as at the limit for
/// `time_near_field_limit_s` [pu] (0.02 % of the paper's 5 pu).
pub const FIELD_LIMIT_BAND: f64 = 1e-3;

/// Centre-of-inertia angle δ_COI = Σ H_k δ_k / Σ H_k [rad] of (H_k [s], δ_k [rad])
/// pairs; 0 without inertia. The one COI computation of the workbench: of a state
/// ([`crate::PlantModel::coi_angle`]), of the machines still in step (loss detection)
/// and of a trajectory row ([`coi_angle`]).
pub fn coi(pairs: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (num, den) = pairs.fold((0.0, 0.0), |(n, d), (h, delta)| (n + h * delta, d + h));
    if den > 0.0 { num / den } else { 0.0 }
}

/// δ_COI [rad] of row `row` of a trajectory (H [s] in the trajectory's machine order).
pub fn coi_angle(traj: &Trajectory, h: &[f64], row: usize) -> f64 {
    coi(h
        .iter()
        .zip(&traj.machines)
        .map(|(&h, m)| (h, m.delta[row])))
}

/// δ_COI [rad] of the rows `rows` ([`coi_angle`]).
pub fn coi_series(traj: &Trajectory, h: &[f64], rows: std::ops::Range<usize>) -> Vec<f64> {
    rows.map(|row| coi_angle(traj, h, row)).collect()
}

/// The settling time of a signal sampled at `t` (see the module documentation).
pub fn settling_time(t: &[f64], y: &[f64], t0: f64) -> Option<f64> {
    let n = t.len();
    if n == 0 {
        return None;
    }
    let t_end = t[n - 1];
    let w0 = (t_end - FINAL_WINDOW_S).max(t0);
    // Mean over the final window (trapezoid).
    let (mut area, mut span) = (0.0, 0.0);
    for k in 1..n {
        if t[k - 1] >= w0 {
            let dt = t[k] - t[k - 1];
            area += 0.5 * dt * (y[k] + y[k - 1]);
            span += dt;
        }
    }
    let y_f = if span > 0.0 { area / span } else { y[n - 1] };
    let peak = (0..n)
        .filter(|&k| t[k] >= t0)
        .map(|k| (y[k] - y_f).abs())
        .fold(0.0, f64::max);
    if peak == 0.0 {
        return Some(0.0);
    }
    let band = SETTLING_BAND * peak;
    let last = (0..n)
        .rev()
        .find(|&k| t[k] >= t0 && (y[k] - y_f).abs() > band)?;
    let t_exit = if last + 1 < n {
        let (e0, e1) = ((y[last] - y_f).abs(), (y[last + 1] - y_f).abs());
        let s = if e0 > e1 {
            (e0 - band) / (e0 - e1)
        } else {
            0.0
        };
        t[last] + s.clamp(0.0, 1.0) * (t[last + 1] - t[last])
    } else {
        t[last]
    };
    (t_exit < t_end - FINAL_WINDOW_S).then_some(t_exit - t0)
}

/// Metrics of every machine. `h` are the inertia constants (G-order), `t0` the onset of
/// the first disturbance, `time_at_limit` the exact time each exciter spent at a limit,
/// `time_near_limit` the time each spent within [`FIELD_LIMIT_BAND`] of one (both from
/// the simulator, whole run). The same computation as [`MetricsAccumulator`] fed every
/// row of `traj` (which the simulator does while it records, so that a streamed run,
/// which does not keep its rows, has the same metrics).
pub fn machine_metrics(
    traj: &Trajectory,
    h: &[f64],
    t0: f64,
    time_at_limit: &[f64],
    time_near_limit: &[f64],
) -> Vec<MachineMetrics> {
    let mut acc = MetricsAccumulator::new(traj.machines.len(), h, t0);
    for row in 0..traj.len() {
        acc.push(traj, row);
    }
    acc.finish(traj, time_at_limit, time_near_limit)
}

/// The metrics of a run accumulated row by row, as the rows are recorded: every metric
/// is a running maximum, minimum or sum except the settling time, whose final value is
/// known only at the end; for it the accumulator keeps t and Δω of every row (8·(1 +
/// machines) bytes per row, not the whole row).
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    h: Vec<f64>,
    t0: f64,
    rel: Vec<f64>,
    rel0: Option<Vec<f64>>,
    max_rel: Vec<f64>,
    max_swing: Vec<f64>,
    peak_dw: Vec<f64>,
    min_vt: Vec<f64>,
    vc2: Vec<f64>,
    /// The previous row's (t, Vc per machine), for the trapezoid of ∫Vc².
    last: Option<(f64, Vec<f64>)>,
    tape_t: Vec<f64>,
    tape_dw: Vec<Vec<f64>>,
    /// The stability criteria, judged on the same rows ([`crate::criteria`]).
    criteria: Option<CriteriaAccumulator>,
    /// Per machine: tripped (out of the COI and the metrics from then on).
    out: Vec<bool>,
    /// Inertias with 0 for a tripped machine [s].
    h_in: Vec<f64>,
}

impl MetricsAccumulator {
    /// An accumulator for `n_machines` machines of inertia `h` [s] (G-order), with the
    /// first disturbance at `t0` [s].
    pub fn new(n_machines: usize, h: &[f64], t0: f64) -> Self {
        let z = vec![0.0; n_machines];
        MetricsAccumulator {
            h: h.to_vec(),
            t0,
            rel: z.clone(),
            rel0: None,
            max_rel: z.clone(),
            max_swing: z.clone(),
            peak_dw: z.clone(),
            min_vt: vec![f64::INFINITY; n_machines],
            vc2: z,
            last: None,
            tape_t: Vec::new(),
            tape_dw: vec![Vec::new(); n_machines],
            criteria: None,
            out: vec![false; n_machines],
            h_in: h.to_vec(),
        }
    }

    /// From the next row on, the machines with `tripped[k]` are disconnected: they leave
    /// the centre of inertia, the metrics and the criteria.
    pub fn set_tripped(&mut self, tripped: &[bool]) {
        if tripped == self.out.as_slice() {
            return;
        }
        self.out.copy_from_slice(tripped);
        for (k, h) in self.h_in.iter_mut().enumerate() {
            *h = if tripped[k] { 0.0 } else { self.h[k] };
        }
        if let Some(c) = &mut self.criteria {
            c.set_tripped(tripped);
        }
    }

    /// The same accumulator judging the stability criteria `criteria` on its rows too.
    pub fn with_criteria(mut self, criteria: CriteriaAccumulator) -> Self {
        self.criteria = Some(criteria);
        self
    }

    /// The criteria judged so far (None without criteria).
    pub fn criteria(&self) -> Option<&CriteriaAccumulator> {
        self.criteria.as_ref()
    }

    /// Room for `rows` more rows of the settling-time tape.
    pub fn reserve(&mut self, rows: usize) {
        self.tape_t.reserve(rows);
        for d in &mut self.tape_dw {
            d.reserve(rows);
        }
    }

    /// Take row `row` of `traj` (the rows of a run in order, each once).
    pub fn push(&mut self, traj: &Trajectory, row: usize) {
        let t = traj.t[row];
        let coi = coi_angle(traj, &self.h_in, row);
        for (o, m) in self.rel.iter_mut().zip(&traj.machines) {
            *o = m.delta[row] - coi;
        }
        let rel0 = self.rel0.get_or_insert_with(|| self.rel.clone());
        if t >= self.t0 {
            for (k, m) in traj.machines.iter().enumerate() {
                if self.out[k] {
                    continue;
                }
                self.max_rel[k] = self.max_rel[k].max(self.rel[k].abs());
                self.max_swing[k] = self.max_swing[k].max((self.rel[k] - rel0[k]).abs());
                self.peak_dw[k] = self.peak_dw[k].max(m.dw[row].abs());
                self.min_vt[k] = self.min_vt[k].min(m.vt[row]);
            }
        }
        match &mut self.last {
            Some((t_prev, vc_prev)) => {
                for (k, m) in traj.machines.iter().enumerate() {
                    let vc = m.vc[row];
                    self.vc2[k] += 0.5 * (t - *t_prev) * (vc.powi(2) + vc_prev[k].powi(2));
                    vc_prev[k] = vc;
                }
                *t_prev = t;
            }
            None => self.last = Some((t, traj.machines.iter().map(|m| m.vc[row]).collect())),
        }
        self.tape_t.push(t);
        for (d, m) in self.tape_dw.iter_mut().zip(&traj.machines) {
            d.push(m.dw[row]);
        }
        if let Some(c) = &mut self.criteria {
            c.push(traj, row);
        }
    }

    /// The metrics (machine names from `traj`; the limit times as in [`machine_metrics`]).
    pub fn finish(
        &self,
        traj: &Trajectory,
        time_at_limit: &[f64],
        time_near_limit: &[f64],
    ) -> Vec<MachineMetrics> {
        traj.machines
            .iter()
            .enumerate()
            .map(|(k, m)| MachineMetrics {
                name: m.name.clone(),
                max_rel_angle_rad: self.max_rel[k],
                max_swing_rad: self.max_swing[k],
                peak_dw: self.peak_dw[k],
                settling_time_s: settling_time(&self.tape_t, &self.tape_dw[k], self.t0),
                min_vt: self.min_vt[k],
                time_at_field_limit_s: time_at_limit[k],
                time_near_field_limit_s: time_near_limit[k],
                vc_sq_integral: self.vc2[k],
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settling_time_of_a_damped_oscillation_with_offset() {
        // y = c + A e^{−σ(t−1)} cos(ω(t−1)) for t ≥ 1: the envelope A e^{−σ s} crosses 2 %
        // of A at s = ln(50)/σ; the last exceedance of the band lies within one half
        // period before that.
        let (c, a, sigma, w) = (0.3, 1.0, 0.5, 2.0 * std::f64::consts::PI);
        let t: Vec<f64> = (0..=3000).map(|k| k as f64 * 0.01).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < 1.0 {
                    c
                } else {
                    c + a * (-sigma * (t - 1.0)).exp() * (w * (t - 1.0)).cos()
                }
            })
            .collect();
        let ts = settling_time(&t, &y, 1.0).unwrap();
        let envelope = 50f64.ln() / sigma;
        assert!(ts <= envelope && ts > envelope - 0.5, "{ts} vs {envelope}");
        // A signal still oscillating at the end is not settled.
        let y2: Vec<f64> = t.iter().map(|&t| (w * t).sin()).collect();
        assert_eq!(settling_time(&t, &y2, 1.0), None);
    }
}
