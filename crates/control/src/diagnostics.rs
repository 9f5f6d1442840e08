//! Controller diagnostics as types: what a controller reports about a run, read by field
//! access downstream (report, comparison, viewer). `summary.json`'s
//! `controller_diagnostics` is their serde form (keys as before:
//! `law`, `lie`, `omega_ref`, `singular_ratio`, `anti_windup`, `machines`,
//! `paper_vs_exact`; sampled laws add `sampled`, `sample_dt`, `max_field_violation_pu`,
//! `clipped_instants`; the constrained law adds `qp`, `qp_total_ms`,
//! `qp_clarabel_calls`, `qp_warm_starts`, `field_limits`).
//!
//! [`FblMonitor`] is the per-machine step bookkeeping every FBL law shares: the input
//! held by the singularity guard, guard entries and time, largest |Vc|, time at a field
//! limit and time with the MPC state frozen.

use serde::Serialize;

use excite_sim::LimitState;
use excite_sim::{ControllerDiagnostics, Diagnostics};

use crate::cmpc::settings::Constraint;
use crate::fbl::LieSource;

/// The FBL laws' record read back from a run summary's diagnostics.
pub trait FblDiagnosticsExt {
    /// The FBL record, if the run was an FBL law.
    fn fbl(&self) -> Option<&FblDiagnostics>;
    /// The sampled-law part, if any.
    fn sampled(&self) -> Option<&SampledDiagnostics> {
        self.fbl()?.sampled.as_ref()
    }
    /// The constrained MPC's QP part, if any.
    fn qp(&self) -> Option<&QpDiagnostics> {
        self.sampled()?.qp.as_ref()
    }
    /// The per-instant records of a sampled law (empty otherwise): what a viewer logs
    /// under `/<case>/<controller>/qp/G<k>/…`.
    fn qp_log(&self) -> &[QpLog] {
        self.sampled().map_or(&[], |s| &s.log)
    }
}

impl FblDiagnosticsExt for ControllerDiagnostics {
    fn fbl(&self) -> Option<&FblDiagnostics> {
        self.get::<FblDiagnostics>()
    }
}

impl Diagnostics for FblDiagnostics {
    fn to_json(&self) -> serde_json::Value {
        // Plain numbers, strings and vectors: serialization cannot fail (a NaN is `null`).
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

/// Diagnostics of an FBL law.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FblDiagnostics {
    /// `lqr`, `mpc` or `cmpc`.
    pub law: &'static str,
    pub lie: LieSource,
    /// Speed reference ω_ref [rad/s].
    pub omega_ref: f64,
    pub singular_ratio: f64,
    pub anti_windup: bool,
    pub machines: Vec<MachineFblDiagnostics>,
    /// The paper's against the exact Lie derivatives along the run (paper source only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub paper_vs_exact: Vec<PaperVsExact>,
    /// Sampled laws only.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub sampled: Option<SampledDiagnostics>,
}

/// Diagnostics of a sampled FBL-MPC.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampledDiagnostics {
    /// Always true (the JSON marker of a sampled law).
    pub sampled: bool,
    /// Control period [s].
    pub sample_dt: f64,
    /// Largest violation of the commanded-field interval at a control instant [pu].
    pub max_field_violation_pu: f64,
    /// Instants at which the applied Vc was clipped (`limit_handling = "saturate"`).
    pub clipped_instants: usize,
    /// The constrained law only.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub qp: Option<QpDiagnostics>,
    /// The per-instant records, per controlled machine (not in `summary.json`).
    #[serde(skip)]
    pub log: Vec<QpLog>,
}

/// Aggregate statistics of the constrained MPC's QP.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QpDiagnostics {
    pub qp: QpSummary,
    /// Wall time of all QP calls [ms].
    pub qp_total_ms: f64,
    /// Calls that reached Clarabel (interior point, polished, fallback).
    pub qp_clarabel_calls: usize,
    /// Calls certified from the previous instant's active set.
    pub qp_warm_starts: usize,
    /// [Efd_min, Efd_max] imposed per controlled machine [pu].
    pub field_limits: Vec<(f64, f64)>,
    /// The constraint sets the QP imposed.
    pub constraints: Vec<Constraint>,
    /// Predicted against realised Efd (the `field` set only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub efd_prediction: Option<EfdPrediction>,
}

/// Predicted against realised field voltage, 1 and 5 control periods ahead [pu]: RMS
/// and largest |error| over the QP instants of every controlled machine, and per machine.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EfdPredictionStats {
    pub rms_1: f64,
    pub max_1: f64,
    pub rms_5: f64,
    pub max_5: f64,
    /// Predictions compared (1 and 5 periods ahead).
    pub n_1: usize,
    pub n_5: usize,
}

/// [`EfdPredictionStats`] of all controlled machines together and of each.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EfdPrediction {
    #[serde(flatten)]
    pub all: EfdPredictionStats,
    pub machines: Vec<(String, EfdPredictionStats)>,
}

impl EfdPredictionStats {
    /// From (predicted, realised) pairs 1 and 5 periods ahead.
    pub fn from_pairs(one: &[(f64, f64)], five: &[(f64, f64)]) -> Self {
        let stats = |p: &[(f64, f64)]| {
            let n = p.len();
            let sq: f64 = p.iter().map(|(a, b)| (a - b) * (a - b)).sum();
            let max = p.iter().map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            (if n > 0 { (sq / n as f64).sqrt() } else { 0.0 }, max, n)
        };
        let (rms_1, max_1, n_1) = stats(one);
        let (rms_5, max_5, n_5) = stats(five);
        EfdPredictionStats {
            rms_1,
            max_1,
            rms_5,
            max_5,
            n_1,
            n_5,
        }
    }
}

/// The QP's per-call statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct QpSummary {
    /// QP calls (all machines; instants with the unconstrained short-cut included).
    pub solves: usize,
    /// Median, 99th percentile (nearest rank) and maximum wall time per call [µs].
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// Mean interior-point iterations per call.
    pub iterations_mean: f64,
    /// Calls that fell back to the clipped analytic law.
    pub fallbacks: usize,
    /// Calls in which a slack exceeded its tolerance.
    pub slack_activations: usize,
}

/// How the input rate of one control instant of a sampled law was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InstantMethod {
    /// The QP's unconstrained optimum satisfied every limit (Clarabel not called).
    Unconstrained,
    /// Certified from the previous instant's active set (Clarabel not called).
    WarmStart,
    /// Clarabel's interior-point solution.
    InteriorPoint,
    /// Clarabel's solution refined by active-set polishing.
    Polished,
    /// The clipped analytic law replaced the QP.
    Fallback,
    /// The analytic law (no QP).
    Analytic,
    /// The singularity guard held the input.
    Guard,
}

impl InstantMethod {
    /// Whether Clarabel was called.
    pub fn called_solver(self) -> bool {
        matches!(
            self,
            InstantMethod::InteriorPoint | InstantMethod::Polished | InstantMethod::Fallback
        )
    }

    /// Whether the instant was a QP instant (not the analytic law, not the guard).
    pub fn is_qp(self) -> bool {
        !matches!(self, InstantMethod::Analytic | InstantMethod::Guard)
    }
}

impl From<excite_design::QpMethod> for InstantMethod {
    fn from(m: excite_design::QpMethod) -> Self {
        use excite_design::QpMethod as Q;
        match m {
            Q::Unconstrained => InstantMethod::Unconstrained,
            Q::WarmStart => InstantMethod::WarmStart,
            Q::InteriorPoint => InstantMethod::InteriorPoint,
            Q::Polished => InstantMethod::Polished,
            Q::Fallback => InstantMethod::Fallback,
        }
    }
}

/// Running RMS / max of a difference, with the RMS of the reference for scale.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DiffStats {
    /// Time-RMS of the difference over the run.
    pub rms: f64,
    /// Largest |difference|.
    pub max: f64,
    /// Time-RMS of the exact value (the scale the difference is judged against).
    pub rms_exact: f64,
    #[serde(skip)]
    sq: f64,
    #[serde(skip)]
    sq_ref: f64,
    #[serde(skip)]
    time: f64,
}

impl DiffStats {
    pub(crate) fn add(&mut self, approx: f64, exact: f64, dt: f64) {
        let e = approx - exact;
        self.sq += e * e * dt;
        self.sq_ref += exact * exact * dt;
        self.time += dt;
        self.max = self.max.max(e.abs());
        if self.time > 0.0 {
            self.rms = (self.sq / self.time).sqrt();
            self.rms_exact = (self.sq_ref / self.time).sqrt();
        }
    }
}

/// Paper-versus-exact Lie derivatives of one machine along a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PaperVsExact {
    pub name: String,
    /// L_f² Δω: the paper's deviation form (as fed back) against the exact value.
    pub lf2: DiffStats,
    /// L_f³ Δω.
    pub lf3: DiffStats,
    /// L_g L_f² Δω (the paper's against the exact diagonal entry D_ii).
    pub lglf2: DiffStats,
    /// The paper's raw L_f² Δω at the pre-fault equilibrium (the offset removed).
    pub lf2_raw_at_x0: f64,
}

/// Per-machine diagnostics of an FBL run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MachineFblDiagnostics {
    pub name: String,
    /// Largest |Vc| applied at the end of an accepted step [pu].
    pub max_abs_vc: f64,
    /// Time with the exciter held at a field limit [s] (accepted steps, mode at step end).
    pub time_at_field_limit_s: f64,
    /// Entries into the singularity guard (counted at accepted steps).
    pub singular_guard_entries: usize,
    /// Time with the input held by the guard [s].
    pub time_in_guard_s: f64,
    /// The guard threshold (on |D_ii| for the paper source, on |det D| for exact).
    pub guard_threshold: f64,
    /// Time with the MPC state frozen by the anti-windup [s].
    pub time_anti_windup_s: f64,
}

/// The per-machine step bookkeeping of the FBL laws (see the module documentation).
#[derive(Debug, Clone, Default)]
pub struct FblMonitor {
    /// Per controlled machine.
    pub machines: Vec<MachineFblDiagnostics>,
    /// The input held while the guard is active (the last unguarded Vc) [pu].
    held: Vec<f64>,
    guard_prev: Vec<bool>,
}

impl FblMonitor {
    /// A monitor for the controlled machines `names`.
    pub fn new(names: &[String]) -> Self {
        FblMonitor {
            machines: names
                .iter()
                .map(|n| MachineFblDiagnostics {
                    name: n.clone(),
                    ..Default::default()
                })
                .collect(),
            held: vec![0.0; names.len()],
            guard_prev: vec![false; names.len()],
        }
    }

    /// Start a run: counters zeroed, held inputs 0, the guard thresholds recorded.
    pub fn reset(&mut self, thresholds: &[f64]) {
        for (d, &t) in self.machines.iter_mut().zip(thresholds) {
            *d = MachineFblDiagnostics {
                name: std::mem::take(&mut d.name),
                guard_threshold: t,
                ..Default::default()
            };
        }
        self.held.iter_mut().for_each(|v| *v = 0.0);
        self.guard_prev.iter_mut().for_each(|g| *g = false);
    }

    /// The inputs the guard holds, per controlled machine [pu].
    pub fn held_all(&self) -> &[f64] {
        &self.held
    }

    /// The input the guard holds for machine i [pu].
    pub fn held(&self, i: usize) -> f64 {
        self.held[i]
    }

    /// Hold `vc` for machine i (e.g. a clipped value at a control instant).
    pub fn set_held(&mut self, i: usize, vc: f64) {
        self.held[i] = vc;
    }

    /// Book an accepted step of length `dt` [s] ending with input `vc` on machine i:
    /// `guarded` whether the guard holds it, `limit` the exciter's mode, `frozen`
    /// whether the MPC state was frozen by the anti-windup.
    pub fn step(
        &mut self,
        i: usize,
        guarded: bool,
        vc: f64,
        limit: LimitState,
        frozen: bool,
        dt: f64,
    ) {
        let d = &mut self.machines[i];
        if guarded && !self.guard_prev[i] {
            d.singular_guard_entries += 1;
        }
        if guarded {
            d.time_in_guard_s += dt;
        } else {
            self.held[i] = vc;
        }
        self.guard_prev[i] = guarded;
        d.max_abs_vc = d.max_abs_vc.max(vc.abs());
        if limit != LimitState::Free {
            d.time_at_field_limit_s += dt;
        }
        if frozen {
            d.time_anti_windup_s += dt;
        }
    }
}

/// Per-instant record of one controlled machine (vectors of equal length, one entry per
/// control instant).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct QpLog {
    /// Machine name.
    pub name: String,
    /// Control instant tᵢ [s].
    pub t: Vec<f64>,
    /// Wall time of the QP call [µs] (0 for the analytic law and guarded instants).
    pub solve_us: Vec<f64>,
    /// Interior-point iterations.
    pub iterations: Vec<u32>,
    /// Limit rows active at the solution.
    pub active: Vec<usize>,
    /// max(σ_v, σ_r) of the solution (units of ṽ).
    pub slack: Vec<f64>,
    /// How each instant's rate was found.
    pub method: Vec<InstantMethod>,
    /// Interval [v_lo, v_hi] imposed on ṽ (±∞ for the analytic law and guarded instants).
    pub v_lo: Vec<f64>,
    pub v_hi: Vec<f64>,
    /// ṽ(tᵢ) (after the reset of `project`).
    pub v_tilde: Vec<f64>,
    /// The held rate dṽ/dt on [tᵢ, tᵢ₊₁).
    pub v_dot: Vec<f64>,
    /// Commanded field voltage KA (Vref + Vc − Vt) at tᵢ [pu].
    pub field_command: Vec<f64>,
    /// Augmented state Z(tᵢ) = [z̃₂, z̃₃, ṽ, z̃₁] the law was evaluated at.
    pub z: Vec<[f64; 4]>,
    /// Constrained law only: the Laguerre coefficients η of every instant, flattened
    /// with stride `n_eta` (zeros at guarded instants); empty for the analytic law.
    pub eta: Vec<f64>,
    /// The field voltage Efd(tᵢ) [pu] (the exciter's state).
    pub efd: Vec<f64>,
    /// Constrained law with the `field` set: the predicted Efd(tᵢ + kΔt) [pu] for
    /// k = 1 and 5 ([`EFD_PREDICTION_PERIODS`]) from the QP's solution with α, β frozen
    /// at tᵢ; NaN at the other instants.
    pub efd_pred: [Vec<f64>; 2],
    /// Stride of `eta` (ΣN of the design).
    pub n_eta: usize,
}

impl QpLog {
    /// An empty record of machine `name` (η stride `n_eta`).
    pub fn new(name: &str, n_eta: usize) -> Self {
        QpLog {
            name: name.into(),
            n_eta,
            ..Default::default()
        }
    }

    /// η at instant `i` (constrained law).
    pub fn eta_at(&self, i: usize) -> &[f64] {
        &self.eta[i * self.n_eta..(i + 1) * self.n_eta]
    }
}
