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

use super::fbl::{LieSource, MachineFblDiagnostics, PaperVsExact};
use crate::exciter::LimitState;

/// A controller's diagnostics.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ControllerDiagnostics {
    /// Nothing to report (the AVR alone); `null` in JSON.
    #[default]
    None,
    /// A feedback-linearizing law (continuous or sampled).
    Fbl(Box<FblDiagnostics>),
    /// A controller from outside the workbench, in its own words.
    Custom(serde_json::Value),
}

impl ControllerDiagnostics {
    /// The FBL part, if any.
    pub fn fbl(&self) -> Option<&FblDiagnostics> {
        match self {
            ControllerDiagnostics::Fbl(f) => Some(f),
            _ => None,
        }
    }

    /// The constrained MPC's QP part, if any.
    pub fn qp(&self) -> Option<&QpDiagnostics> {
        self.fbl()?.sampled.as_ref()?.qp.as_ref()
    }

    /// The sampled-law part, if any.
    pub fn sampled(&self) -> Option<&SampledDiagnostics> {
        self.fbl()?.sampled.as_ref()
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
    pub constraints: Vec<crate::control::cmpc::Constraint>,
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
