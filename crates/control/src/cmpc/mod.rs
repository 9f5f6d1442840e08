//! Sampled-data FBL-MPC: the analytic Laguerre law or the constrained one (FBL-CMPC, a
//! QP with the exciter's field limits solved by Clarabel), evaluated every Δt.
//!
//! # Sampled-data law
//! At every control instant tᵢ = t0 + iΔt the linearizing transform of [`FblCore`] gives,
//! per controlled machine, z̃ and the augmented state Z = [z̃₂, z̃₃, ṽ, z̃₁]. The rate of
//! the new input is then computed once and **held** until tᵢ₊₁:
//!
//! ```text
//! analytic:     dṽ/dt = −K_mpc Z(tᵢ) = −L₀ Ω⁻¹ Ψ Z(tᵢ)
//! constrained:  dṽ/dt = L₀ η,  η = argmin ηᵀΩη + 2ηᵀΨZ(tᵢ)  s.t. the field limits below
//! ```
//!
//! ṽ is a controller state integrated with the plant, and the input applied between the
//! instants is the continuous linearizing law Vc = D⁻¹(ṽ − a) (L1 of [`super::fbl`]), so
//! only the MPC's decision is sampled; the simulator restarts the integration at each
//! instant.
//!
//! # Constraint sets (`[cmpc] constraints`, combinable)
//! - `field` (default) — the physical limit on the **field voltage** Efd, the exciter's
//!   state, which its non-windup limiter holds in [Efd_min, Efd_max]. Efd enters
//!   L_f²Δω: z̃₃ = α + β Efd ([`field_map`]: β = (TA/KA) D_ii, α, β frozen at tᵢ), so
//!   Efd_min ≤ Efd(tᵢ + τ_j) ≤ Efd_max is a pair of bounds on the predicted z̃₃(τ_j) =
//!   e^{Aτ_j}[z̃₃,:] Z + Φ(τ_j)[z̃₃,:] η — a state constraint of the QP
//!   ([`excite_design::StateRow`]). The order of the bounds follows the sign of β.
//!   Forcing the field to its limit stays allowed: the command may exceed it, the
//!   limiter holds Efd there. The prediction is checked against the realised Efd one and
//!   five periods ahead ([`QpLog::efd_pred`], `efd_prediction` in the diagnostics).
//! - `command` — a regulator-output limit: the commanded field voltage
//!   u = KA (Vref + Vc − Vt) [pu] (before the exciter's lag and limiter) within
//!   [Efd_min, Efd_max]. With Vt, a and D frozen at tᵢ this is c_lo ≤ Vc ≤ c_hi with
//!   c = Efd/KA − Vref + Vt, and through ṽ = a + D Vc an interval [v_lo, v_hi] on ṽ
//!   ([`command_bounds`]). It forbids forcing: a stricter limit than the
//!   physical one.
//! - `vc` — |Vc| ≤ `vc_max`, a limit on the supplementary signal, as an interval on ṽ.
//!
//! With a full decoupling matrix (exact Lie derivatives, m > 1) the interval of input i
//! is taken with the other inputs' ṽ_j held at their values at tᵢ: Vc_i = (D⁻¹)_ii ṽ_i +
//! const, i.e. b = 1/(D⁻¹)_ii; β with the other machines' Efd frozen. Combinations that
//! make sense: `field` (the physical limit alone), `field` + `vc` (the physical limit and
//! a bounded supplementary signal), `command` (+ `vc`) to model a regulator whose output
//! saturates before the field does. In `field` + `command` the command bound alone
//! already keeps the plant's Efd inside its limits (Efd lags the command), but the two
//! rows bound different predictions (ṽ through the transform frozen at tᵢ, z̃₃ through
//! the chain), so the QP's solutions differ from `command` alone.
//!
//! **Enforcement at the instant** (`limit_handling`, for the `command` and `vc` sets; with
//! `field` alone the exciter's own limiter is the enforcement): the QP can only shape the
//! future of ṽ; its present value ṽ(tᵢ) is a state, and between instants the plant moves
//! (and jumps at network switchings), so ṽ(tᵢ) may leave the interval of tᵢ. Three
//! policies (with [c_lo, c_hi] the Vc interval of the sets):
//! - `saturate` (default): ṽ is kept, and the applied Vc is clipped to [c_lo, c_hi] at
//!   every evaluation (Vt of that moment). The commanded field voltage is then within the
//!   limits at every instant (indeed at all times); the QP, started from the true ṽ(tᵢ),
//!   uses its exact-penalty slack when ṽ(tᵢ) itself is outside (counted).
//! - `project`: at each instant Vc(tᵢ) is mapped onto [c_lo, c_hi] and ṽ(tᵢ) reset to
//!   a + D Vc (the held Vc is clipped while the guard holds an input). Also within the
//!   limits at every instant, but the reset uses the fault-on transform during a fault,
//!   and on case 1 (terminal fault of G3) this loses synchronism where `saturate` does not.
//! - `qp_only`: nothing but the QP; the violation at the instants is reported.
//!
//! While the singularity guard holds an input, dṽ/dt is the analytic rate (or 0 with
//! `[control] anti_windup`), as in the continuous FBL-MPC, and the QP is not solved.
//!
//! # Diagnostics
//! [`SampledMpc::qp_log`] (and the diagnostics' `log`) holds, per machine, the per-instant record (time, solve time,
//! iterations, active rows, slack, method, bounds, commanded field) — the data a viewer
//! logs as `/<case>/cmpc/qp/G<k>/…`. [`Controller::diagnostics`] summarises it with the
//! keys `qp` (`solves`, `median_us`, `p99_us`, `max_us`, `iterations_mean`, `fallbacks`,
//! `slack_activations`), `max_field_violation_pu` (of the command with the `command`
//! set, of Efd itself otherwise), `constraints` and `efd_prediction`.

// Dense small-matrix kernels read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use std::cell::RefCell;
use std::time::Instant;

use excite_design::{ConstrainedMpc, MpcGains, QpStatus};

use excite_sim::model::PlantModel;
use excite_sim::{Controller, ControllerDiagnostics, PlantView, SimError};

use crate::diagnostics::{
    EfdPrediction, EfdPredictionStats, FblDiagnostics, FblMonitor, InstantMethod,
    MachineFblDiagnostics, QpDiagnostics, QpLog, QpSummary, SampledDiagnostics,
};
use crate::fbl::{FblCore, FblLaw, FblSettings, Linearization, MAX_CONTROLLED};

pub mod settings;
pub use settings::*;

/// The law evaluated at each instant.
enum SampledLaw {
    /// dṽ/dt = −K_mpc Z.
    Analytic,
    /// The QP, one per controlled machine (single input each).
    Constrained(Box<Constrained>),
}

/// The constrained law's QPs, constraint sets and Efd prediction rows.
struct Constrained {
    qps: Vec<ConstrainedMpc>,
    sets: Vec<Constraint>,
    vc_max: f64,
    /// Rows of z̃₃ (augmented index [`Z3`]) in e^{Aτ} and Φ(τ) at τ = Δt and 5Δt: the
    /// prediction z̃₃(tᵢ + τ) = e^{Aτ}[Z3,:] Z + Φ(τ)[Z3,:] η.
    pred: [(Vec<f64>, Vec<f64>); 2],
}

/// Bounds [v_lo, v_hi] on the new input ṽ of the `command` set: the exciter's command
/// Efd_min ≤ KA (Vref + Vc − Vt) ≤ Efd_max with Vc = (ṽ − a)/b, a, b, Vt frozen at tᵢ:
///
/// ```text
/// c_lo = Efd_min / KA − Vref + Vt ≤ Vc ≤ c_hi = Efd_max / KA − Vref + Vt,
/// ṽ = a + b Vc  ⇒  [a + b c_lo, a + b c_hi] for b > 0,  [a + b c_hi, a + b c_lo] for b < 0.
/// ```
///
/// Errors (the message names the quantity): b = 0 (the input has no effect: relative
/// degree lost), KA ≤ 0, Efd_min > Efd_max, or a non-finite argument.
pub fn command_bounds(
    a: f64,
    b: f64,
    ka: f64,
    v_ref: f64,
    v_t: f64,
    efd_min: f64,
    efd_max: f64,
) -> Result<(f64, f64), String> {
    for (name, v) in [
        ("a (drift of the linearizing transform)", a),
        ("b (input gain of the linearizing transform)", b),
        ("KA", ka),
        ("Vref", v_ref),
        ("Vt", v_t),
        ("Efd_min", efd_min),
        ("Efd_max", efd_max),
    ] {
        if !v.is_finite() {
            return Err(format!("{name} = {v}: must be finite"));
        }
    }
    if b == 0.0 {
        return Err(
            "b (input gain of the linearizing transform) = 0: Vc has no effect on ṽ, the \
             linearizing transform is singular"
                .into(),
        );
    }
    if ka <= 0.0 {
        return Err(format!("KA = {ka}: the exciter gain must be positive"));
    }
    if efd_min > efd_max {
        return Err(format!("Efd_min = {efd_min} exceeds Efd_max = {efd_max}"));
    }
    let c_lo = efd_min / ka - v_ref + v_t;
    let c_hi = efd_max / ka - v_ref + v_t;
    let (x, y) = (a + b * c_lo, a + b * c_hi);
    Ok(if b > 0.0 { (x, y) } else { (y, x) })
}

/// The field voltage in z̃₃ of controlled machine `i` at a linearization:
/// z̃₃ = α + β·Efd_i with β = ∂L_f²Δω_i/∂Efd_i (the other machines' Efd held) and α the
/// rest, returned as (α, β).
///
/// Both Lie-derivative sources have β = (TA/KA)·D_ii: the input vector field is
/// g_i = (KA/TA)·∂f/∂Efd_i (the exciter TA Ėfd = −Efd + KA (Vref + Vc − Vt)), and
/// ∂f_ω/∂Efd ≡ 0, so ∂(Df_ω[f])/∂Efd_i = Df_ω[∂f/∂Efd_i] = (TA/KA) L_{g_i}L_f²Δω_i. For
/// `paper` this is ∂(P2)/∂Efd = −γ I_q exactly, and (P2) is affine in Efd. For `exact`,
/// L_f²Δω_i is quadratic in Efd_i (through ∂²Pe/∂E'_q² ≠ 0 where the reduced network has
/// conductance), so α + β Efd is its tangent at tᵢ; the prediction error is reported.
pub fn field_map(
    lin: &Linearization,
    i: usize,
    exciter: &excite_sim::FirstOrderField,
    efd: f64,
) -> (f64, f64) {
    let beta = lin.d(i, i) * exciter.t_a / exciter.k_a;
    (lin.z[i][2] - beta * efd, beta)
}

/// Index of z̃₃ = L_f² Δω in the augmented state Z = [z̃₂, z̃₃, ṽ, z̃₁].
const Z3: usize = 1;
/// The prediction horizons of the Efd prediction record, in control periods.
pub const EFD_PREDICTION_PERIODS: [usize; 2] = [1, 5];

/// Sampled-data FBL-MPC (analytic or constrained), see the module documentation.
pub struct SampledMpc {
    core: FblCore,
    k_mpc: [f64; 4],
    sample_dt: f64,
    law: SampledLaw,
    /// Field limits [Efd_min, Efd_max] imposed per controlled machine [pu].
    field_limits: Vec<(f64, f64)>,
    handling: LimitHandling,
    /// Freeze ṽ while the guard holds the input (`[control] anti_windup`).
    anti_windup: bool,
    slack_tol: f64,
    lin: RefCell<Linearization>,
    /// Held rate dṽ/dt per controlled machine.
    v_dot: Vec<f64>,
    /// Step bookkeeping (the guard's memory, per-machine diagnostics).
    monitor: FblMonitor,
    log: Vec<QpLog>,
    /// Wall times of every QP call [µs] and the sums for the summary.
    solve_us: Vec<f64>,
    iterations_sum: u64,
    fallbacks: usize,
    slack_activations: usize,
    clipped_instants: usize,
    max_field_violation: f64,
}

impl std::fmt::Debug for SampledMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SampledMpc")
            .field("name", &self.name())
            .field("machines", &self.core.names())
            .field("sample_dt", &self.sample_dt)
            .finish()
    }
}

impl SampledMpc {
    /// The analytic Laguerre law dṽ/dt = −K_mpc Z sampled every `sample_dt` seconds.
    pub fn analytic(
        model: &PlantModel,
        fbl: &FblSettings,
        gains: &MpcGains,
        sample_dt: f64,
    ) -> Result<Self, SimError> {
        validate_sample_dt("sample_dt", sample_dt)?;
        Self::build(
            model,
            fbl,
            gains,
            sample_dt,
            SampledLaw::Analytic,
            None,
            LimitHandling::QpOnly,
            0.0,
        )
    }

    /// The constrained law (FBL-CMPC) with the `[cmpc]` settings.
    pub fn constrained(
        model: &PlantModel,
        fbl: &FblSettings,
        gains: &MpcGains,
        settings: &CmpcSettings,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        let mut qp_settings = settings.qp_settings();
        // Bounds on ṽ only for the sets that bound the input.
        qp_settings.amplitude_bounds = settings
            .constraints
            .iter()
            .any(|c| matches!(c, Constraint::Command | Constraint::Vc));
        if settings.constraints.contains(&Constraint::Field) {
            // z̃₃ = α + β Efd: the field limit as bounds on the predicted z̃₃ (module docs).
            qp_settings.state_rows = vec![excite_design::StateRow::unit(gains.a.nrows(), Z3)];
        }
        let n = fbl.machines.len();
        let mut qps = Vec::with_capacity(n);
        for _ in 0..n {
            qps.push(ConstrainedMpc::new(gains, &qp_settings).map_err(|e| {
                SimError::Controller {
                    controller: "cmpc".into(),
                    message: format!("cannot build the QP: {e}"),
                }
            })?);
        }
        let pred_row = |periods: usize| {
            let (e, phi) = gains
                .state_prediction(periods as f64 * settings.sample_dt)
                .map_err(|e| SimError::Controller {
                    controller: "cmpc".into(),
                    message: format!("cannot compute the Efd prediction: {e}"),
                })?;
            Ok::<_, SimError>((
                e.row(Z3).iter().copied().collect(),
                phi.row(Z3).iter().copied().collect(),
            ))
        };
        let pred = [
            pred_row(EFD_PREDICTION_PERIODS[0])?,
            pred_row(EFD_PREDICTION_PERIODS[1])?,
        ];
        Self::build(
            model,
            fbl,
            gains,
            settings.sample_dt,
            SampledLaw::Constrained(Box::new(Constrained {
                qps,
                sets: settings.constraints.clone(),
                vc_max: settings.vc_max.unwrap_or(f64::INFINITY),
                pred,
            })),
            settings.field_limits.map(|[lo, hi]| (lo, hi)),
            settings.limit_handling,
            settings.slack_tol,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        model: &PlantModel,
        fbl: &FblSettings,
        gains: &MpcGains,
        sample_dt: f64,
        law: SampledLaw,
        field_override: Option<(f64, f64)>,
        handling: LimitHandling,
        slack_tol: f64,
    ) -> Result<Self, SimError> {
        let k_mpc = match FblLaw::mpc(gains)? {
            FblLaw::Mpc { k } => k,
            FblLaw::Lqr { .. } => unreachable!("FblLaw::mpc returns the MPC law"),
        };
        let core = FblCore::new(model, fbl)?;
        let m = core.len();
        let mut field_limits = Vec::with_capacity(m);
        for &k in core.machines() {
            // FblCore::new has checked that every controlled machine has an exciter.
            let ex = model
                .first_order_field(k)
                .ok_or_else(|| SimError::InvalidSetting {
                    key: "control.machines".into(),
                    value: model.machine_names()[k].clone(),
                    reason: "this machine has no exciter".into(),
                })?;
            field_limits.push(field_override.unwrap_or((ex.efd_min, ex.efd_max)));
        }
        let monitor = FblMonitor::new(core.names());
        let n_eta = match law {
            SampledLaw::Analytic => 0,
            SampledLaw::Constrained(_) => gains.n_eta(),
        };
        let log = core.names().iter().map(|n| QpLog::new(n, n_eta)).collect();
        Ok(SampledMpc {
            lin: RefCell::new(Linearization::new(m)),
            v_dot: vec![0.0; m],
            monitor,
            log,
            solve_us: Vec::new(),
            iterations_sum: 0,
            fallbacks: 0,
            slack_activations: 0,
            clipped_instants: 0,
            max_field_violation: 0.0,
            core,
            k_mpc,
            sample_dt,
            law,
            field_limits,
            handling,
            anti_windup: fbl.anti_windup,
            slack_tol,
        })
    }

    /// The shared transform.
    pub fn core(&self) -> &FblCore {
        &self.core
    }
    /// Control period Δt [s].
    pub fn sample_dt(&self) -> f64 {
        self.sample_dt
    }
    /// Whether the law is the constrained one.
    pub fn is_constrained(&self) -> bool {
        matches!(self.law, SampledLaw::Constrained(_))
    }
    /// The per-instant record of every controlled machine (controller order).
    pub fn qp_log(&self) -> &[QpLog] {
        &self.log
    }
    /// Per-machine diagnostics (field limit, guard) so far.
    pub fn machine_diagnostics(&self) -> &[MachineFblDiagnostics] {
        &self.monitor.machines
    }
    /// Largest violation of the commanded-field constraint at a control instant [pu].
    pub fn max_field_violation(&self) -> f64 {
        self.max_field_violation
    }
    /// Control instants at which the input had to be clipped (saturate) or ṽ reset
    /// (project) to keep the commanded field within the limits.
    pub fn clipped_instants(&self) -> usize {
        self.clipped_instants
    }

    /// Predicted against realised Efd of every machine (`field` set; see [`QpLog::efd_pred`]).
    pub fn efd_prediction(&self) -> EfdPrediction {
        let pairs = |l: &QpLog, slot: usize| -> Vec<(f64, f64)> {
            let k = EFD_PREDICTION_PERIODS[slot];
            l.efd_pred[slot]
                .iter()
                .zip(l.efd.iter().skip(k))
                .filter(|(p, _)| p.is_finite())
                .map(|(&p, &r)| (p, r))
                .collect()
        };
        let (mut one, mut five) = (Vec::new(), Vec::new());
        let mut machines = Vec::new();
        for l in &self.log {
            let (a, b) = (pairs(l, 0), pairs(l, 1));
            machines.push((l.name.clone(), EfdPredictionStats::from_pairs(&a, &b)));
            one.extend(a);
            five.extend(b);
        }
        EfdPrediction {
            all: EfdPredictionStats::from_pairs(&one, &five),
            machines,
        }
    }

    /// The aggregate QP statistics (zeros for the analytic law).
    pub fn qp_summary(&self) -> QpSummary {
        let n = self.solve_us.len();
        if n == 0 {
            return QpSummary::default();
        }
        let mut t = self.solve_us.clone();
        t.sort_by(f64::total_cmp);
        // Nearest rank: the ⌈p n⌉-th smallest.
        let rank = |p: f64| t[((p * n as f64).ceil() as usize).clamp(1, n) - 1];
        let median = if n % 2 == 1 {
            t[n / 2]
        } else {
            0.5 * (t[n / 2 - 1] + t[n / 2])
        };
        QpSummary {
            solves: n,
            median_us: median,
            p99_us: rank(0.99),
            max_us: t[n - 1],
            iterations_mean: self.iterations_sum as f64 / n as f64,
            fallbacks: self.fallbacks,
            slack_activations: self.slack_activations,
        }
    }

    /// Vc bounds [c_lo, c_hi] of controlled machine i at terminal voltage v_t:
    /// c = Efd/KA − Vref + Vt.
    fn vc_bounds(&self, plant: &PlantView, i: usize) -> (f64, f64, f64) {
        let k = self.core.machines()[i];
        let ex = plant
            .model
            .first_order_field(k)
            .expect("controlled machines have exciters (checked in new)");
        let (lo, hi) = self.field_limits[i];
        let v_t = plant.meas[k].v_t;
        (
            lo / ex.k_a - ex.v_ref + v_t,
            hi / ex.k_a - ex.v_ref + v_t,
            ex.k_a,
        )
    }

    /// Vc = D⁻¹(ṽ − a) with the guard (held values), into `vc`.
    fn input(&self, plant: &PlantView, lin: &Linearization, v: &[f64], vc: &mut [f64]) {
        lin.input(v, self.monitor.held_all(), vc);
        if self.handling == LimitHandling::Saturate {
            for i in 0..self.core.len() {
                let (lo, hi, _) = self.vc_bounds(plant, i);
                vc[i] = vc[i].clamp(lo, hi);
            }
        }
    }

    /// Whether input i is held by the guard (any guard holds every input of a full D).
    fn guarded(lin: &Linearization, i: usize) -> bool {
        if lin.decoupled {
            lin.guarded[i]
        } else {
            lin.any_guarded()
        }
    }

    fn sample_impl(&mut self, plant: &PlantView, xc: &mut [f64]) -> Result<(), SimError> {
        let m = self.core.len();
        let mut lin = std::mem::replace(self.lin.get_mut(), Linearization::new(0));
        self.core.linearize(plant, &mut lin);
        let mut c_lo = [0.0; MAX_CONTROLLED];
        let mut c_hi = [0.0; MAX_CONTROLLED];
        let mut ka = [0.0; MAX_CONTROLLED];
        for i in 0..m {
            (c_lo[i], c_hi[i], ka[i]) = self.vc_bounds(plant, i);
        }
        // The interval the applied Vc is held in at the instant (`limit_handling`): the
        // command set's, the vc set's, both, or none (the field set alone: the exciter's
        // own limiter holds Efd).
        let (sets, vc_max): (&[Constraint], f64) = match &self.law {
            SampledLaw::Analytic => (&[Constraint::Command], f64::INFINITY),
            SampledLaw::Constrained(c) => (&c.sets, c.vc_max),
        };
        let (command, vc_set) = (
            sets.contains(&Constraint::Command),
            sets.contains(&Constraint::Vc),
        );
        let mut h_lo = [f64::NEG_INFINITY; MAX_CONTROLLED];
        let mut h_hi = [f64::INFINITY; MAX_CONTROLLED];
        for i in 0..m {
            if command {
                (h_lo[i], h_hi[i]) = (c_lo[i], c_hi[i]);
            }
            if vc_set {
                h_lo[i] = h_lo[i].max(-vc_max);
                h_hi[i] = h_hi[i].min(vc_max);
            }
            if h_lo[i] > h_hi[i] {
                // Disjoint sets: the command limit (the physical side) wins.
                (h_lo[i], h_hi[i]) = (c_lo[i], c_hi[i]);
            }
        }
        // 1. The input at tᵢ: Vc = D⁻¹(ṽ − a) (raw), then the enforcement of the limits.
        let mut vc_raw = [0.0; MAX_CONTROLLED];
        lin.input(&xc[..m], self.monitor.held_all(), &mut vc_raw[..m]);
        let mut vc = vc_raw;
        let mut changed = false;
        if self.handling != LimitHandling::QpOnly {
            for i in 0..m {
                let c = vc[i].clamp(h_lo[i], h_hi[i]);
                if c != vc[i] {
                    changed = true;
                    vc[i] = c;
                    if Self::guarded(&lin, i) && self.handling == LimitHandling::Project {
                        self.monitor.set_held(i, c);
                    }
                }
            }
        }
        if changed {
            self.clipped_instants += 1;
        }
        if changed && self.handling == LimitHandling::Project {
            // ṽ = a + D Vc for the inputs the law acts on.
            for i in 0..m {
                if !Self::guarded(&lin, i) {
                    let mut v = lin.a[i];
                    for j in 0..m {
                        v += lin.d(i, j) * vc[j];
                    }
                    xc[i] = v;
                }
            }
            vc_raw = vc;
        }
        // 2. The law per input.
        let mut dinv_ii = [0.0; MAX_CONTROLLED];
        if !lin.decoupled && !lin.any_guarded() {
            let mut e = [0.0; MAX_CONTROLLED];
            let mut y = [0.0; MAX_CONTROLLED];
            for i in 0..m {
                e[..m].fill(0.0);
                e[i] = 1.0;
                lin.solve(&e[..m], &mut y[..m]);
                dinv_ii[i] = y[i];
            }
        }
        let t = plant.t;
        for i in 0..m {
            let k = self.core.machines()[i];
            let ex = plant.model.first_order_field(k).expect("checked in new");
            let (lo, hi) = self.field_limits[i];
            let u = ex.commanded(plant.meas[k].v_t, vc[i]);
            let efd = plant.meas[k].efd;
            // The constrained quantity's violation: the command (command set, or the
            // analytic law) or the field voltage itself (field set alone).
            let constrained = if command { u } else { efd };
            let violation = (constrained - hi).max(lo - constrained).max(0.0);
            self.max_field_violation = self.max_field_violation.max(violation);
            let log = &mut self.log[i];
            log.t.push(t);
            log.field_command.push(u);
            log.efd.push(efd);
            log.efd_pred[0].push(f64::NAN);
            log.efd_pred[1].push(f64::NAN);
            let z = lin.augmented(i, xc[i]);
            log.z.push(z);
            if Self::guarded(&lin, i) {
                // ṽ has no effect while the guard holds Vc: the analytic rate (as the
                // continuous FBL-MPC), or 0 with the anti-windup.
                let kz = &self.k_mpc;
                self.v_dot[i] = if self.anti_windup {
                    0.0
                } else {
                    -(kz[0] * z[0] + kz[1] * z[1] + kz[2] * z[2] + kz[3] * z[3])
                };
                log.solve_us.push(0.0);
                log.iterations.push(0);
                log.active.push(0);
                log.slack.push(0.0);
                log.method.push(InstantMethod::Guard);
                log.v_lo.push(f64::NEG_INFINITY);
                log.v_hi.push(f64::INFINITY);
                log.v_tilde.push(xc[i]);
                log.v_dot.push(self.v_dot[i]);
                let n_eta = log.n_eta;
                log.eta.extend(std::iter::repeat_n(0.0, n_eta));
                continue;
            }
            match &mut self.law {
                SampledLaw::Analytic => {
                    let kz = &self.k_mpc;
                    self.v_dot[i] = -(kz[0] * z[0] + kz[1] * z[1] + kz[2] * z[2] + kz[3] * z[3]);
                    log.solve_us.push(0.0);
                    log.iterations.push(0);
                    log.active.push(0);
                    log.slack.push(0.0);
                    log.method.push(InstantMethod::Analytic);
                    log.v_lo.push(f64::NEG_INFINITY);
                    log.v_hi.push(f64::INFINITY);
                }
                SampledLaw::Constrained(c) => {
                    let Constrained {
                        qps, sets, pred, ..
                    } = &mut **c;
                    let fail = |what: &str, e: String| SimError::Controller {
                        controller: "cmpc".into(),
                        message: format!(
                            "t = {t} s, machine {}: cannot map {what}: {e}",
                            self.core.names()[i]
                        ),
                    };
                    // ṽ = a + b Vc_i with the other inputs frozen (exact when decoupled).
                    let (a, b) = if lin.decoupled {
                        (lin.a[i], lin.d(i, i))
                    } else {
                        let b = 1.0 / dinv_ii[i];
                        (xc[i] - b * vc_raw[i], b)
                    };
                    let (mut v_lo, mut v_hi) = (f64::NEG_INFINITY, f64::INFINITY);
                    if command {
                        (v_lo, v_hi) =
                            command_bounds(a, b, ka[i], ex.v_ref, plant.meas[k].v_t, lo, hi)
                                .map_err(|e| fail("the field limits to ṽ", e))?;
                    }
                    if vc_set {
                        let w = b.abs() * vc_max;
                        v_lo = v_lo.max(a - w);
                        v_hi = v_hi.min(a + w);
                        if v_lo > v_hi {
                            // Disjoint with the command interval: the command wins.
                            (v_lo, v_hi) =
                                command_bounds(a, b, ka[i], ex.v_ref, plant.meas[k].v_t, lo, hi)
                                    .map_err(|e| fail("the field limits to ṽ", e))?;
                        }
                    }
                    // The field set: z̃₃ = α + β Efd with β = ∂L_f²Δω/∂Efd = (TA/KA) D_ii
                    // (the other machines' Efd frozen) and α, β frozen at tᵢ.
                    let field = sets.contains(&Constraint::Field);
                    let (alpha, beta) = field_map(&lin, i, ex, efd);
                    let state_bounds = [if beta > 0.0 {
                        (alpha + beta * lo, alpha + beta * hi)
                    } else {
                        (alpha + beta * hi, alpha + beta * lo)
                    }];
                    if field && !(beta.is_finite() && beta != 0.0 && alpha.is_finite()) {
                        return Err(fail(
                            "the field limits to z̃₃",
                            format!("β = ∂L_f²Δω/∂Efd = {beta}, α = {alpha}"),
                        ));
                    }
                    let t0 = Instant::now();
                    let out = qps[i].solve_with_states(
                        &z,
                        &[xc[i]],
                        &[v_lo],
                        &[v_hi],
                        if field { &state_bounds } else { &[] },
                    );
                    let us = t0.elapsed().as_secs_f64() * 1e6;
                    if field {
                        for (slot, (free, phi)) in pred.iter().enumerate() {
                            let z3 = free.iter().zip(&z).map(|(r, x)| r * x).sum::<f64>()
                                + phi.iter().zip(out.eta).map(|(r, e)| r * e).sum::<f64>();
                            *log.efd_pred[slot].last_mut().expect("pushed above") =
                                (z3 - alpha) / beta;
                        }
                    }
                    self.v_dot[i] = out.v_dot[0];
                    self.solve_us.push(us);
                    self.iterations_sum += u64::from(out.iterations);
                    if matches!(out.status, QpStatus::Fallback(_)) {
                        self.fallbacks += 1;
                    }
                    if out.slack_max > self.slack_tol {
                        self.slack_activations += 1;
                    }
                    log.solve_us.push(us);
                    log.iterations.push(out.iterations);
                    log.active.push(out.active);
                    log.slack.push(out.slack_max);
                    log.method.push(out.method.into());
                    log.v_lo.push(v_lo);
                    log.v_hi.push(v_hi);
                    log.eta.extend_from_slice(out.eta);
                }
            }
            log.v_tilde.push(xc[i]);
            log.v_dot.push(self.v_dot[i]);
        }
        *self.lin.get_mut() = lin;
        Ok(())
    }
}

impl SampledMpc {
    fn law_name(&self) -> &'static str {
        match self.law {
            SampledLaw::Analytic => "mpc",
            SampledLaw::Constrained(_) => "cmpc",
        }
    }
}

impl Controller for SampledMpc {
    fn name(&self) -> &str {
        self.law_name()
    }

    fn n_states(&self) -> usize {
        self.core.len()
    }

    fn initialize(&mut self, plant: &PlantView, xc: &mut [f64]) -> Result<(), SimError> {
        self.core.initialize(plant)?;
        xc.iter_mut().for_each(|v| *v = 0.0);
        self.v_dot.fill(0.0);
        self.monitor.reset(self.core.thresholds());
        for l in &mut self.log {
            *l = QpLog::new(&l.name, l.n_eta);
        }
        self.solve_us.clear();
        self.iterations_sum = 0;
        self.fallbacks = 0;
        self.slack_activations = 0;
        self.clipped_instants = 0;
        self.max_field_violation = 0.0;
        Ok(())
    }

    fn sample_period(&self) -> Option<f64> {
        Some(self.sample_dt)
    }

    fn sample(&mut self, plant: &PlantView, xc: &mut [f64]) -> Result<(), SimError> {
        if !self.core.is_initialized() {
            return Err(SimError::Controller {
                controller: self.name().into(),
                message: "sampled before initialize".into(),
            });
        }
        self.sample_impl(plant, xc)
    }

    fn evaluate(&self, plant: &PlantView, xc: &[f64], vc: &mut [f64], dxc: &mut [f64]) {
        let m = self.core.len();
        if !self.core.is_initialized() {
            dxc.iter_mut().for_each(|d| *d = 0.0);
            return;
        }
        let mut lin = self.lin.borrow_mut();
        self.core.linearize(plant, &mut lin);
        let mut out = [0.0; MAX_CONTROLLED];
        self.input(plant, &lin, &xc[..m], &mut out[..m]);
        for (i, &k) in self.core.machines().iter().enumerate() {
            vc[k] = out[i];
        }
        dxc[..m].copy_from_slice(&self.v_dot);
    }

    fn on_step_accepted(&mut self, plant: &PlantView, xc: &[f64], dt: f64) {
        let m = self.core.len();
        let mut lin = std::mem::replace(self.lin.get_mut(), Linearization::new(0));
        self.core.linearize(plant, &mut lin);
        let mut vc = [0.0; MAX_CONTROLLED];
        self.input(plant, &lin, &xc[..m], &mut vc[..m]);
        for i in 0..m {
            let k = self.core.machines()[i];
            let g = Self::guarded(&lin, i);
            self.monitor.step(i, g, vc[i], plant.limits[k], false, dt);
        }
        *self.lin.get_mut() = lin;
    }

    fn diagnostics(&self) -> ControllerDiagnostics {
        let count = |f: fn(InstantMethod) -> bool| {
            self.log
                .iter()
                .map(|l| l.method.iter().filter(|m| f(**m)).count())
                .sum::<usize>()
        };
        let qp = match &self.law {
            SampledLaw::Analytic => None,
            SampledLaw::Constrained(c) => Some(QpDiagnostics {
                qp: self.qp_summary(),
                qp_total_ms: self.solve_us.iter().sum::<f64>() * 1e-3,
                qp_clarabel_calls: count(InstantMethod::called_solver),
                qp_warm_starts: count(|m| m == InstantMethod::WarmStart),
                field_limits: self.field_limits.clone(),
                constraints: c.sets.clone(),
                efd_prediction: c
                    .sets
                    .contains(&Constraint::Field)
                    .then(|| self.efd_prediction()),
            }),
        };
        ControllerDiagnostics::typed(FblDiagnostics {
            law: self.law_name(),
            lie: self.core.lie(),
            omega_ref: self.core.omega_ref(),
            singular_ratio: self.core.singular_ratio(),
            anti_windup: self.anti_windup,
            machines: self.monitor.machines.clone(),
            paper_vs_exact: Vec::new(),
            sampled: Some(SampledDiagnostics {
                sampled: true,
                sample_dt: self.sample_dt,
                max_field_violation_pu: self.max_field_violation,
                clipped_instants: self.clipped_instants,
                qp,
                log: self.log.clone(),
            }),
        })
    }
}
