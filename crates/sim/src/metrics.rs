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

/// Relative angles δ_k − δ_COI of row `row`.
fn relative_angles(traj: &Trajectory, h: &[f64], row: usize, out: &mut [f64]) {
    let coi = coi_angle(traj, h, row);
    for (o, m) in out.iter_mut().zip(&traj.machines) {
        *o = m.delta[row] - coi;
    }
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
/// the simulator, whole run).
pub fn machine_metrics(
    traj: &Trajectory,
    h: &[f64],
    t0: f64,
    time_at_limit: &[f64],
    time_near_limit: &[f64],
) -> Vec<MachineMetrics> {
    let n_m = traj.machines.len();
    let mut rel = vec![0.0; n_m];
    let mut rel0 = vec![0.0; n_m];
    let mut max_rel = vec![0.0f64; n_m];
    let mut max_swing = vec![0.0f64; n_m];
    if !traj.is_empty() {
        relative_angles(traj, h, 0, &mut rel0);
    }
    for row in 0..traj.len() {
        if traj.t[row] < t0 {
            continue;
        }
        relative_angles(traj, h, row, &mut rel);
        for k in 0..n_m {
            max_rel[k] = max_rel[k].max(rel[k].abs());
            max_swing[k] = max_swing[k].max((rel[k] - rel0[k]).abs());
        }
    }
    traj.machines
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let after = || (0..traj.len()).filter(|&r| traj.t[r] >= t0);
            let mut vc2 = 0.0;
            for r in 1..traj.len() {
                vc2 += 0.5 * (traj.t[r] - traj.t[r - 1]) * (m.vc[r].powi(2) + m.vc[r - 1].powi(2));
            }
            MachineMetrics {
                name: m.name.clone(),
                max_rel_angle_rad: max_rel[k],
                max_swing_rad: max_swing[k],
                peak_dw: after().map(|r| m.dw[r].abs()).fold(0.0, f64::max),
                settling_time_s: settling_time(&traj.t, &m.dw, t0),
                min_vt: after().map(|r| m.vt[r]).fold(f64::INFINITY, f64::min),
                time_at_field_limit_s: time_at_limit[k],
                time_near_field_limit_s: time_near_limit[k],
                vc_sq_integral: vc2,
            }
        })
        .collect()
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
