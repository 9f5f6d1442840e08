//! Feedback-linearizing excitation control: FBL-LQR and the analytic (unconstrained)
//! Laguerre FBL-MPC, on the input–output linearization of h_i = ω_i − ω_ref.
//!
//! # Coordinates and the linearizing input
//! For every controlled machine i (relative degree 3 from Vc to Δω):
//!
//! ```text
//! z̃_i = [h_i, L_f h_i, L_f² h_i],   ż̃_i,3 = L_f³ h_i + Σ_j L_{g_j} L_f² h_i · Vc_j,
//! Vc = D⁻¹ (ṽ − a),   D_ij = L_{g_j} L_f² h_i,   a_i = L_f³ h_i               (L1)
//! ```
//!
//! so that ż̃_i = Am z̃_i + Bm ṽ_i with the chain of three integrators (Am, Bm, Cm). The
//! Lie derivatives come from one of two sources ([`LieSource`]):
//! - `exact` ([`super::lie_exact`]): the full multimachine model by automatic
//!   differentiation; D is the full m × m decoupling matrix (MIMO input–output
//!   linearization, all controlled inputs solved at once);
//! - `paper` ([`super::lie_paper`]): the published decentralized expressions from local
//!   measurements; D is diagonal.
//!
//! **Equilibrium of the paper law.** The paper's L_f² Δω is not 0 at the pre-fault
//! equilibrium x0. The controller therefore feeds back deviations from x0: it uses
//! z̃_i(x) − [0, z̃_i,2(x0), z̃_i,3(x0)] (z̃_i,2(x0) = 0 up to the initialisation residual;
//! z̃_i,1 = ω_i − ω_ref is the regulated output and is not shifted). Since f1 … f5 vanish
//! at x0, so does the paper's L_f³ Δω, and with ṽ = 0 the law gives Vc = 0: x0 stays an
//! equilibrium of the closed loop. The exact z̃ vanishes at x0 by itself (no shift).
//!
//! # Linear laws
//! - FBL-LQR: ṽ_i = −K_lqr z̃_i.
//! - FBL-MPC: the controller state ṽ_i integrates dṽ_i/dt = −K_mpc Z_i with
//!   Z_i = [ż̃_i; y_i] = [z̃_i,2, z̃_i,3, ṽ_i, z̃_i,1] (receding horizon; the Laguerre
//!   expansion is of the input derivative), ṽ_i(0) = 0.
//!
//! # Singularities (the guard)
//! D can become singular (e.g. I_q → 0, or ∂Pe/∂E'_q = 0 during a bolted terminal
//! fault). Policy: while |det D| < ρ·|det D(x0)| (exact, MIMO) — or, for the diagonal
//! paper D, while |D_ii| < ρ·|D_ii(x0)| for machine i — the affected inputs hold the last
//! Vc applied at the end of an accepted step (memory updated in
//! [`Controller::on_step_accepted`]); ρ = `singular_ratio`. Entries into the guard are
//! counted per machine at accepted steps, with the time spent in it.
//!
//! # Anti-windup of the MPC state (option `anti_windup`)
//! Conditional integration: dṽ_i/dt is set to 0 (a) while the guard holds machine i's
//! input (ṽ_i has no effect then), and (b) while machine i's exciter is held at a field
//! limit and the change of Vc that dṽ/dt would cause, δVc = D⁻¹ dṽ/dt, pushes machine i's
//! Vc further into that limit (δVc_i > 0 at the upper, < 0 at the lower limit). Off: ṽ
//! integrates −K_mpc Z unconditionally (the paper's law).
//!
//! The field-voltage limit of the plant stays in force; the time each controlled machine
//! spends at a limit is reported in the diagnostics.

// Dense small-matrix kernels read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use std::cell::RefCell;

use excite_design::{LinearModel, LqrGains, MpcGains};
use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, DimMin, DimName, OMatrix, OVector};
use serde::{Deserialize, Serialize};

use super::diagnostics::{ControllerDiagnostics, FblDiagnostics, FblMonitor};
use super::lie_exact::{ExactLie, LieDerivatives};
use super::lie_paper::{PaperParams, local_drift, paper_lie};
use super::{Controller, PlantView};
use crate::SimError;
use crate::exciter::FieldLimitState;
use crate::model::PlantModel;

/// Largest number of controlled machines (stack workspaces of the input solve).
pub const MAX_CONTROLLED: usize = 16;

/// Default guard ratio ρ: hold the input while the decoupling term is below 5 % of its
/// value at the operating point.
pub const DEFAULT_SINGULAR_RATIO: f64 = 0.05;

/// Where the Lie derivatives come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LieSource {
    /// The published decentralized expressions (local measurements).
    Paper,
    /// The exact derivatives of the full multimachine model (automatic differentiation).
    Exact,
}

impl LieSource {
    /// `paper` or `exact`.
    pub fn as_str(self) -> &'static str {
        match self {
            LieSource::Paper => "paper",
            LieSource::Exact => "exact",
        }
    }
}

impl std::str::FromStr for LieSource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(LieSource::Paper),
            "exact" => Ok(LieSource::Exact),
            _ => Err(format!(
                "`{s}` is not a Lie-derivative source (paper | exact)"
            )),
        }
    }
}

fn default_ratio() -> f64 {
    DEFAULT_SINGULAR_RATIO
}

/// The `[control]` section: settings shared by the feedback-linearizing controllers.
///
/// ```toml
/// [control]
/// machines = ["G3", "G4"]        # controlled machines (names of the machine table)
/// lie = "paper"                  # "paper" | "exact"
/// omega_ref = 376.99111843077515 # speed reference [rad/s]; default: the system's ω0
/// singular_ratio = 0.05          # guard: hold Vc while |D| < ratio·|D(x0)|, 0 < ratio < 1
/// anti_windup = false            # conditional integration of the MPC state ṽ
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FblSettings {
    /// Controlled machines by name.
    pub machines: Vec<String>,
    /// Lie-derivative source.
    pub lie: LieSource,
    /// Speed reference ω_ref [rad/s] of the output h = ω − ω_ref (None: the system's ω0).
    #[serde(default)]
    pub omega_ref: Option<f64>,
    /// Guard ratio ρ (see the module documentation).
    #[serde(default = "default_ratio")]
    pub singular_ratio: f64,
    /// Conditional integration of the MPC state (see the module documentation).
    #[serde(default)]
    pub anti_windup: bool,
}

impl FblSettings {
    /// Settings for `machines` with the given source and the defaults otherwise.
    pub fn new(machines: &[&str], lie: LieSource) -> Self {
        FblSettings {
            machines: machines.iter().map(|s| s.to_string()).collect(),
            lie,
            omega_ref: None,
            singular_ratio: DEFAULT_SINGULAR_RATIO,
            anti_windup: false,
        }
    }

    /// Check the settings on their own (names are resolved against a plant by
    /// [`FblCore::new`]). Keys are named as in the `[control]` section.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |key: &str, value: String, reason: &str| SimError::InvalidSetting {
            key: format!("control.{key}"),
            value,
            reason: reason.into(),
        };
        if self.machines.is_empty() {
            return Err(bad(
                "machines",
                "[]".into(),
                "name at least one controlled machine",
            ));
        }
        if self.machines.len() > MAX_CONTROLLED {
            return Err(bad(
                "machines",
                format!("{} machines", self.machines.len()),
                &format!("at most {MAX_CONTROLLED} controlled machines"),
            ));
        }
        for (k, name) in self.machines.iter().enumerate() {
            if self.machines[..k].contains(name) {
                return Err(bad(
                    "machines",
                    format!("{:?}", self.machines),
                    &format!("`{name}` is named twice"),
                ));
            }
        }
        if let Some(w) = self.omega_ref
            && !(w.is_finite() && w > 0.0)
        {
            return Err(bad(
                "omega_ref",
                w.to_string(),
                "must be a finite speed > 0 [rad/s]",
            ));
        }
        let r = self.singular_ratio;
        if !(r.is_finite() && r > 0.0 && r < 1.0) {
            return Err(bad("singular_ratio", r.to_string(), "must lie in (0, 1)"));
        }
        Ok(())
    }
}

/// Check that the design's linear model is the chain the linearization produces:
/// Am = [[0,1,0],[0,0,1],[0,0,0]], Bm = [0,0,1]ᵀ, Cm = [1,0,0] (exactly).
pub fn check_chain(model: &LinearModel) -> Result<(), SimError> {
    let chain = LinearModel::triple_integrator();
    for (key, got, want) in [
        ("plant.am", &model.am, &chain.am),
        ("plant.bm", &model.bm, &chain.bm),
        ("plant.cm", &model.cm, &chain.cm),
    ] {
        if got != want {
            return Err(SimError::InvalidSetting {
                key: key.into(),
                value: format!(
                    "{:?}",
                    got.row_iter()
                        .map(|r| r.iter().copied().collect::<Vec<_>>())
                        .collect::<Vec<_>>()
                ),
                reason: format!(
                    "feedback linearization of Δω (relative degree 3) gives the chain of three \
                     integrators; expected {:?}",
                    want.row_iter()
                        .map(|r| r.iter().copied().collect::<Vec<_>>())
                        .collect::<Vec<_>>()
                ),
            });
        }
    }
    Ok(())
}

/// The linear law on the linearized chain of each machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FblLaw {
    /// ṽ = −K z̃ (K = K_lqr, 1 × 3).
    Lqr { k: [f64; 3] },
    /// dṽ/dt = −K Z, Z = [z̃₂, z̃₃, ṽ, z̃₁] (K = K_mpc, 1 × 4).
    Mpc { k: [f64; 4] },
}

impl FblLaw {
    /// FBL-LQR from the LQR design of the chain (K must be 1 × 3).
    pub fn lqr(g: &LqrGains) -> Result<Self, SimError> {
        if g.k.shape() != (1, 3) {
            return Err(SimError::Dimension {
                what: "K_lqr columns (1 × 3 expected for the chain)".into(),
                expected: 3,
                got: g.k.len(),
            });
        }
        Ok(FblLaw::Lqr {
            k: [g.k[(0, 0)], g.k[(0, 1)], g.k[(0, 2)]],
        })
    }

    /// FBL-MPC from the Laguerre design of the chain (K_mpc must be 1 × 4).
    pub fn mpc(g: &MpcGains) -> Result<Self, SimError> {
        if g.k_mpc.shape() != (1, 4) {
            return Err(SimError::Dimension {
                what: "K_mpc columns (1 × 4 expected for the augmented chain)".into(),
                expected: 4,
                got: g.k_mpc.len(),
            });
        }
        let k = &g.k_mpc;
        Ok(FblLaw::Mpc {
            k: [k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(0, 3)]],
        })
    }

    /// `lqr` or `mpc`.
    pub fn name(&self) -> &'static str {
        match self {
            FblLaw::Lqr { .. } => "lqr",
            FblLaw::Mpc { .. } => "mpc",
        }
    }
}

/// The linearizing transform at one state: coordinates, a, D and the guard.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// z̃_i = [h_i, L_f h_i, L_f² h_i] per controlled machine (paper: deviation form).
    pub z: Vec<[f64; 3]>,
    /// a_i = L_f³ h_i.
    pub a: Vec<f64>,
    /// D, row-major m × m (diagonal for the paper source).
    pub d: Vec<f64>,
    /// det D.
    pub det: f64,
    /// Whether D is diagonal by construction (decentralized source).
    pub decoupled: bool,
    /// Per machine: whether the guard holds its input.
    pub guarded: Vec<bool>,
}

impl Linearization {
    /// Storage for m machines.
    pub fn new(m: usize) -> Self {
        Linearization {
            z: vec![[0.0; 3]; m],
            a: vec![0.0; m],
            d: vec![0.0; m * m],
            det: 0.0,
            decoupled: false,
            guarded: vec![false; m],
        }
    }

    /// Number of controlled machines m.
    pub fn len(&self) -> usize {
        self.a.len()
    }
    /// Whether m = 0.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
    /// D_ij.
    pub fn d(&self, i: usize, j: usize) -> f64 {
        self.d[i * self.len() + j]
    }
    /// Whether the guard holds any input.
    pub fn any_guarded(&self) -> bool {
        self.guarded.iter().any(|&g| g)
    }

    /// The augmented MPC state Z_i = [z̃_i,2, z̃_i,3, ṽ_i, z̃_i,1] (X = [ẋm; y]).
    pub fn augmented(&self, i: usize, v_tilde: f64) -> [f64; 4] {
        let z = self.z[i];
        [z[1], z[2], v_tilde, z[0]]
    }

    /// det D, by nalgebra's LU with partial pivoting.
    fn set_det(&mut self) {
        self.det = lu_det_solve(&self.d, self.len(), None);
    }

    /// y = D⁻¹ r, by nalgebra's LU with partial pivoting on the stack (allocation-free;
    /// y all NaN if D is singular).
    pub fn solve(&self, r: &[f64], y: &mut [f64]) {
        lu_det_solve(&self.d, self.len(), Some((r, y)));
    }

    /// The linearizing input (L1), Vc = D⁻¹ (ṽ − a), with the guard: guarded machines get
    /// `held[i]` (for a full D any guard holds every input).
    pub fn input(&self, v_tilde: &[f64], held: &[f64], vc: &mut [f64]) {
        let m = self.len();
        if self.decoupled {
            for i in 0..m {
                vc[i] = if self.guarded[i] {
                    held[i]
                } else {
                    (v_tilde[i] - self.a[i]) / self.d[i * m + i]
                };
            }
        } else if self.any_guarded() {
            vc[..m].copy_from_slice(&held[..m]);
        } else {
            let mut r = [0.0; MAX_CONTROLLED];
            for i in 0..m {
                r[i] = v_tilde[i] - self.a[i];
            }
            self.solve(&r[..m], vc);
        }
    }
}

/// det D of the row-major m × m matrix `d` and, with `rhs = Some((r, y))`, y = D⁻¹ r (y
/// all NaN if D is singular), by nalgebra's fixed-size LU with partial pivoting
/// ([`nalgebra::linalg::LU`], on the stack). m is known only at run time (1 …
/// [`MAX_CONTROLLED`]): D is padded with the identity to the next of N = 1, 2, 4, 8,
/// [`MAX_CONTROLLED`] ([`padded_lu_det_solve`]), so the usual one or two controlled
/// machines cost an m × m LU, not a [`MAX_CONTROLLED`]-sized one.
fn lu_det_solve(d: &[f64], m: usize, rhs: Option<(&[f64], &mut [f64])>) -> f64 {
    match m {
        0 | 1 => padded_lu_det_solve::<Const<1>>(d, m, rhs),
        2 => padded_lu_det_solve::<Const<2>>(d, m, rhs),
        3 | 4 => padded_lu_det_solve::<Const<4>>(d, m, rhs),
        5..=8 => padded_lu_det_solve::<Const<8>>(d, m, rhs),
        _ => padded_lu_det_solve::<Const<MAX_CONTROLLED>>(d, m, rhs),
    }
}

/// [`lu_det_solve`] on diag(D, I) of size N ≥ m. The padding rows are zero in D's
/// columns and the padding columns zero in D's rows, so partial pivoting never picks a
/// padding row and the identity block stays as it is: the factors, det and solution are
/// those of D itself.
fn padded_lu_det_solve<N: DimName + DimMin<N, Output = N>>(
    d: &[f64],
    m: usize,
    rhs: Option<(&[f64], &mut [f64])>,
) -> f64
where
    DefaultAllocator: Allocator<N, N> + Allocator<N>,
{
    let mut a = OMatrix::<f64, N, N>::identity();
    for i in 0..m {
        for j in 0..m {
            a[(i, j)] = d[i * m + j];
        }
    }
    let lu = a.lu();
    if let Some((r, y)) = rhs {
        let mut x = OVector::<f64, N>::zeros();
        x.as_mut_slice()[..m].copy_from_slice(&r[..m]);
        if lu.solve_mut(&mut x) {
            y[..m].copy_from_slice(&x.as_slice()[..m]);
        } else {
            y[..m].fill(f64::NAN);
        }
    }
    lu.determinant()
}

/// The feedback-linearizing transform of the controlled machines (shared by every FBL
/// controller, the constrained MPC included): Lie derivatives from the chosen source,
/// coordinates z̃, a, D, and the singularity guard.
#[derive(Debug)]
pub struct FblCore {
    machines: Vec<usize>,
    names: Vec<String>,
    lie: LieSource,
    omega_ref: f64,
    omega0: f64,
    singular_ratio: f64,
    paper: Vec<PaperParams>,
    /// Subtracted from z̃ (paper: [0, z̃₂(x0), z̃₃(x0)]; exact: 0).
    z_offset: Vec<[f64; 3]>,
    /// Guard thresholds: per machine on |D_ii| (paper) or one on |det D| (exact).
    threshold: Vec<f64>,
    /// D(x0) (row-major) and det D(x0).
    d0: Vec<f64>,
    det0: f64,
    exact: RefCell<ExactLie>,
    exact_out: RefCell<LieDerivatives>,
    initialized: bool,
}

impl FblCore {
    /// Resolve the settings against the plant (machine names, exciters).
    pub fn new(model: &PlantModel, settings: &FblSettings) -> Result<Self, SimError> {
        settings.validate()?;
        let names = model.machine_names();
        let mut machines = Vec::with_capacity(settings.machines.len());
        let mut paper = Vec::with_capacity(settings.machines.len());
        for name in &settings.machines {
            let k = model
                .machine_index(name)
                .ok_or_else(|| SimError::UnknownMachine {
                    name: name.clone(),
                    known: names.join(", "),
                })?;
            let p = PaperParams::of_machine(model, k).ok_or_else(|| SimError::InvalidSetting {
                key: "control.machines".into(),
                value: name.clone(),
                reason: "this machine has no exciter (or no field winding): Vc cannot act on it"
                    .into(),
            })?;
            machines.push(k);
            paper.push(p);
        }
        let m = machines.len();
        Ok(FblCore {
            exact: RefCell::new(ExactLie::new(model, &machines)?),
            exact_out: RefCell::new(LieDerivatives::new(m)),
            names: settings.machines.clone(),
            machines,
            lie: settings.lie,
            omega_ref: settings.omega_ref.unwrap_or(model.omega0()),
            omega0: model.omega0(),
            singular_ratio: settings.singular_ratio,
            paper,
            z_offset: vec![[0.0; 3]; m],
            threshold: vec![0.0; m],
            d0: vec![0.0; m * m],
            det0: 0.0,
            initialized: false,
        })
    }

    /// Controlled machines (G-order indices).
    pub fn machines(&self) -> &[usize] {
        &self.machines
    }
    /// Whether [`Self::initialize`] has run.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }
    /// Controlled machines by name.
    pub fn names(&self) -> &[String] {
        &self.names
    }
    /// Number of controlled machines m.
    pub fn len(&self) -> usize {
        self.machines.len()
    }
    /// Whether m = 0 (never, after a successful `new`).
    pub fn is_empty(&self) -> bool {
        self.machines.is_empty()
    }
    /// The Lie-derivative source.
    pub fn lie(&self) -> LieSource {
        self.lie
    }
    /// Speed reference ω_ref [rad/s].
    pub fn omega_ref(&self) -> f64 {
        self.omega_ref
    }
    /// Guard ratio ρ.
    pub fn singular_ratio(&self) -> f64 {
        self.singular_ratio
    }
    /// The guard thresholds (per machine on |D_ii| for the paper source; the same value,
    /// on |det D|, for every machine with the exact source).
    pub fn thresholds(&self) -> &[f64] {
        &self.threshold
    }
    /// The deviation offsets subtracted from z̃ (paper source; zeros for exact).
    pub fn z_offsets(&self) -> &[[f64; 3]] {
        &self.z_offset
    }
    /// D(x0), row-major, and det D(x0).
    pub fn decoupling_at_x0(&self) -> (&[f64], f64) {
        (&self.d0, self.det0)
    }

    /// Prepare at the initial equilibrium: the exact evaluator's constant directions, the
    /// paper law's deviation offsets, D(x0) and the guard thresholds. Fails if D(x0) is
    /// singular (the operating point cannot be linearized).
    pub fn initialize(&mut self, plant: &PlantView) -> Result<(), SimError> {
        self.exact.get_mut().prepare(plant.model, plant.x)?;
        self.initialized = true;
        let m = self.len();
        // Offsets: none for the raw evaluation below.
        self.z_offset.iter_mut().for_each(|z| *z = [0.0; 3]);
        let mut lin = Linearization::new(m);
        self.raw(plant, &mut lin);
        if self.lie == LieSource::Paper {
            for i in 0..m {
                self.z_offset[i] = [0.0, lin.z[i][1], lin.z[i][2]];
            }
        }
        self.d0.copy_from_slice(&lin.d);
        self.det0 = lin.det;
        let fail = |what: String| SimError::Controller {
            controller: "fbl".into(),
            message: format!(
                "the decoupling matrix ({} Lie derivatives) is singular at the operating \
                 point: {what}",
                self.lie.as_str()
            ),
        };
        match self.lie {
            LieSource::Paper => {
                for i in 0..m {
                    let d = lin.d(i, i).abs();
                    if !(d.is_finite() && d > 0.0) {
                        return Err(fail(format!("L_g L_f² Δω of {} = {d}", self.names[i])));
                    }
                    self.threshold[i] = self.singular_ratio * d;
                }
            }
            LieSource::Exact => {
                let d = lin.det.abs();
                if !(d.is_finite() && d > 0.0) {
                    return Err(fail(format!("det D = {d}")));
                }
                self.threshold
                    .iter_mut()
                    .for_each(|t| *t = self.singular_ratio * d);
            }
        }
        Ok(())
    }

    /// z̃, a, D and det D at the plant state, before the guard (no offsets if called
    /// before the offsets are set).
    fn raw(&self, plant: &PlantView, lin: &mut Linearization) {
        assert!(self.initialized, "FblCore::initialize not called");
        let m = self.len();
        match self.lie {
            LieSource::Exact => {
                let mut out = self.exact_out.borrow_mut();
                self.exact
                    .borrow_mut()
                    .evaluate(plant.model, plant.x, &mut out);
                for i in 0..m {
                    let k = self.machines[i];
                    lin.z[i] = [plant.meas[k].omega - self.omega_ref, out.lf1[i], out.lf2[i]];
                    lin.a[i] = out.lf3[i];
                }
                lin.d.copy_from_slice(&out.lglf2);
                lin.decoupled = m == 1;
            }
            LieSource::Paper => {
                lin.d.iter_mut().for_each(|d| *d = 0.0);
                for i in 0..m {
                    let k = self.machines[i];
                    let meas = &plant.meas[k];
                    let f = local_drift(plant.model, k, plant.x, meas);
                    let p = paper_lie(&self.paper[i], meas, &f);
                    let off = self.z_offset[i];
                    lin.z[i] = [meas.omega - self.omega_ref, p.lf1 - off[1], p.lf2 - off[2]];
                    lin.a[i] = p.lf3;
                    lin.d[i * m + i] = p.lglf2;
                }
                lin.decoupled = true;
            }
        }
        lin.set_det();
    }

    /// The linearizing transform at the plant state with the guard flags set.
    /// Allocation-free.
    pub fn linearize(&self, plant: &PlantView, lin: &mut Linearization) {
        self.raw(plant, lin);
        let m = self.len();
        match self.lie {
            LieSource::Paper => {
                for i in 0..m {
                    let d = lin.d[i * m + i];
                    lin.guarded[i] = d.is_nan() || d.abs() < self.threshold[i];
                }
            }
            LieSource::Exact => {
                let g = lin.det.is_nan() || lin.det.abs() < self.threshold[0];
                lin.guarded.iter_mut().for_each(|x| *x = g);
            }
        }
    }

    /// The exact Lie derivatives at the plant state (for diagnostics of the paper source;
    /// allocates nothing). Requires [`Self::initialize`].
    pub fn exact_lie(&self, plant: &PlantView, out: &mut LieDerivatives) {
        self.exact.borrow_mut().evaluate(plant.model, plant.x, out);
    }

    /// The paper's raw (unshifted) z̃₃ = L_f² Δω of machine i at the operating point.
    pub fn paper_lf2_at_x0(&self, i: usize) -> f64 {
        self.z_offset[i][2]
    }

    /// Speed deviation of the regulated output from ω0: ω0 − ω_ref [rad/s].
    pub fn reference_offset(&self) -> f64 {
        self.omega0 - self.omega_ref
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
    fn add(&mut self, approx: f64, exact: f64, dt: f64) {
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

/// A feedback-linearizing controller: FBL-LQR or the analytic FBL-MPC.
#[derive(Debug)]
pub struct FblController {
    core: FblCore,
    law: FblLaw,
    anti_windup: bool,
    lin: RefCell<Linearization>,
    /// Step bookkeeping (the guard's memory, per-machine diagnostics).
    monitor: FblMonitor,
    paper_diag: Vec<PaperVsExact>,
    exact_scratch: LieDerivatives,
}

/// Output of the law at one state (stack storage, m ≤ [`MAX_CONTROLLED`]).
struct LawOutput {
    vc: [f64; MAX_CONTROLLED],
    dv: [f64; MAX_CONTROLLED],
    frozen: [bool; MAX_CONTROLLED],
}

impl FblController {
    /// A controller with the given law on the plant's controlled machines.
    pub fn new(model: &PlantModel, settings: &FblSettings, law: FblLaw) -> Result<Self, SimError> {
        let core = FblCore::new(model, settings)?;
        let m = core.len();
        Ok(FblController {
            lin: RefCell::new(Linearization::new(m)),
            monitor: FblMonitor::new(core.names()),
            paper_diag: Vec::new(),
            exact_scratch: LieDerivatives::new(m),
            anti_windup: settings.anti_windup,
            core,
            law,
        })
    }

    /// The shared transform.
    pub fn core(&self) -> &FblCore {
        &self.core
    }
    /// The linear law.
    pub fn law(&self) -> FblLaw {
        self.law
    }
    /// Per-machine diagnostics so far.
    pub fn machine_diagnostics(&self) -> &[MachineFblDiagnostics] {
        &self.monitor.machines
    }
    /// Paper-versus-exact statistics so far (empty for the exact source).
    pub fn paper_vs_exact(&self) -> &[PaperVsExact] {
        &self.paper_diag
    }

    /// ṽ, Vc and dṽ/dt at the plant state, with the guard and the anti-windup.
    fn law_at(&self, plant: &PlantView, xc: &[f64], lin: &mut Linearization) -> LawOutput {
        self.core.linearize(plant, lin);
        let m = self.core.len();
        let mut v = [0.0; MAX_CONTROLLED];
        let mut out = LawOutput {
            vc: [0.0; MAX_CONTROLLED],
            dv: [0.0; MAX_CONTROLLED],
            frozen: [false; MAX_CONTROLLED],
        };
        match self.law {
            FblLaw::Lqr { k } => {
                for i in 0..m {
                    let z = lin.z[i];
                    v[i] = -(k[0] * z[0] + k[1] * z[1] + k[2] * z[2]);
                }
            }
            FblLaw::Mpc { k } => {
                for i in 0..m {
                    v[i] = xc[i];
                    let zz = lin.augmented(i, v[i]);
                    out.dv[i] = -(k[0] * zz[0] + k[1] * zz[1] + k[2] * zz[2] + k[3] * zz[3]);
                }
            }
        }
        lin.input(&v[..m], self.monitor.held_all(), &mut out.vc[..m]);
        if self.anti_windup && matches!(self.law, FblLaw::Mpc { .. }) {
            let mut dvc = [0.0; MAX_CONTROLLED];
            if lin.decoupled {
                for i in 0..m {
                    dvc[i] = out.dv[i] / lin.d(i, i);
                }
            } else if !lin.any_guarded() {
                lin.solve(&out.dv[..m], &mut dvc[..m]);
            }
            for i in 0..m {
                let pushes = match plant.limits[self.core.machines[i]] {
                    FieldLimitState::Free => false,
                    FieldLimitState::AtUpper => dvc[i] > 0.0,
                    FieldLimitState::AtLower => dvc[i] < 0.0,
                };
                if lin.guarded[i] || pushes {
                    out.dv[i] = 0.0;
                    out.frozen[i] = true;
                }
            }
        }
        out
    }

    fn typed_diagnostics(&self) -> ControllerDiagnostics {
        ControllerDiagnostics::Fbl(Box::new(FblDiagnostics {
            law: self.law.name(),
            lie: self.core.lie(),
            omega_ref: self.core.omega_ref(),
            singular_ratio: self.core.singular_ratio(),
            anti_windup: self.anti_windup,
            machines: self.monitor.machines.clone(),
            paper_vs_exact: self.paper_diag.clone(),
            sampled: None,
        }))
    }
}

impl Controller for FblController {
    fn name(&self) -> &str {
        self.law.name()
    }

    fn n_states(&self) -> usize {
        match self.law {
            FblLaw::Lqr { .. } => 0,
            FblLaw::Mpc { .. } => self.core.len(),
        }
    }

    fn initialize(&mut self, plant: &PlantView, xc: &mut [f64]) -> Result<(), SimError> {
        self.core.initialize(plant)?;
        xc.iter_mut().for_each(|v| *v = 0.0);
        self.monitor.reset(self.core.thresholds());
        self.paper_diag = if self.core.lie() == LieSource::Paper {
            self.core
                .names()
                .iter()
                .enumerate()
                .map(|(i, n)| PaperVsExact {
                    name: n.clone(),
                    lf2_raw_at_x0: self.core.paper_lf2_at_x0(i),
                    ..Default::default()
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(())
    }

    fn evaluate(&self, plant: &PlantView, xc: &[f64], vc: &mut [f64], dxc: &mut [f64]) {
        if !self.core.is_initialized() {
            // The simulator may observe the plant before `initialize`: no control yet.
            dxc.iter_mut().for_each(|d| *d = 0.0);
            return;
        }
        let mut lin = self.lin.borrow_mut();
        let out = self.law_at(plant, xc, &mut lin);
        for (i, &k) in self.core.machines().iter().enumerate() {
            vc[k] = out.vc[i];
        }
        if let FblLaw::Mpc { .. } = self.law {
            dxc[..self.core.len()].copy_from_slice(&out.dv[..self.core.len()]);
        }
    }

    fn on_step_accepted(&mut self, plant: &PlantView, xc: &[f64], dt: f64) {
        let m = self.core.len();
        let mut lin = std::mem::replace(self.lin.get_mut(), Linearization::new(0));
        let out = self.law_at(plant, xc, &mut lin);
        for i in 0..m {
            let k = self.core.machines()[i];
            self.monitor.step(
                i,
                lin.guarded[i],
                out.vc[i],
                plant.limits[k],
                out.frozen[i],
                dt,
            );
        }
        if self.core.lie() == LieSource::Paper {
            self.core.exact_lie(plant, &mut self.exact_scratch);
            let ex = &self.exact_scratch;
            for i in 0..m {
                let p = &mut self.paper_diag[i];
                p.lf2.add(lin.z[i][2], ex.lf2[i], dt);
                p.lf3.add(lin.a[i], ex.lf3[i], dt);
                p.lglf2.add(lin.d(i, i), ex.lglf2(i, i), dt);
            }
        }
        *self.lin.get_mut() = lin;
    }

    fn diagnostics(&self) -> ControllerDiagnostics {
        self.typed_diagnostics()
    }
}

/// Jacobian of the closed loop [ẋ; ẋc] = F(x, xc) of the plant (without field limits) and
/// a controller at (x, xc), by central differences (step 1e-6·max(1, |y_k|)) of the f64
/// right-hand side — the controller's law may contain the paper's expressions, which are
/// not written for dual numbers. `controller` must be initialised; the field-limit modes
/// are all free. Returns an (n + nc) × (n + nc) matrix (small-signal analysis of the
/// closed-loop equilibrium, e.g. with [`crate::analysis::modes`]).
pub fn closed_loop_jacobian(
    model: &PlantModel,
    x: &[f64],
    xc: &[f64],
    controller: &dyn Controller,
) -> nalgebra::DMatrix<f64> {
    let n = model.n_states();
    let nc = xc.len();
    let free = vec![FieldLimitState::Free; model.n_machines()];
    let mut sol = crate::model::NetworkSolution::new(model.n_machines());
    let mut meas = vec![crate::model::Measurement::default(); model.n_machines()];
    let mut vc = vec![0.0; model.n_machines()];
    let mut eval = |y: &[f64], dy: &mut [f64]| {
        let (x, xc) = y.split_at(n);
        model.solve_network(x, &mut sol);
        model.measure(x, &sol, &mut meas);
        vc.iter_mut().for_each(|v| *v = 0.0);
        let (dx, dxc) = dy.split_at_mut(n);
        let view = PlantView {
            t: 0.0,
            x,
            meas: &meas,
            model,
            limits: &free,
        };
        controller.evaluate(&view, xc, &mut vc, dxc);
        model.derivatives(x, &sol, &vc, dx);
    };
    let m = n + nc;
    let mut y: Vec<f64> = x.iter().chain(xc).copied().collect();
    let (mut fp, mut fm) = (vec![0.0; m], vec![0.0; m]);
    let mut jac = nalgebra::DMatrix::zeros(m, m);
    for k in 0..m {
        let y0 = y[k];
        let h = 1e-6 * y0.abs().max(1.0);
        y[k] = y0 + h;
        eval(&y, &mut fp);
        y[k] = y0 - h;
        eval(&y, &mut fm);
        y[k] = y0;
        for i in 0..m {
            jac[(i, k)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

#[cfg(test)]
mod tests {
    use super::{MAX_CONTROLLED, lu_det_solve};

    /// Every padded size (m = 1 … MAX_CONTROLLED): det D equals nalgebra's dense
    /// determinant, D y = r to round-off; a singular D (a zero row) gives det 0 and y all
    /// NaN.
    #[test]
    fn lu_det_solve_matches_the_dense_determinant_and_solves() {
        for m in 1..=MAX_CONTROLLED {
            // Entries in −5 … 5, plus 20 on the cyclic subdiagonal: pivoting swaps rows.
            let d: Vec<f64> = (0..m * m)
                .map(|k| {
                    let (i, j) = (k / m, k % m);
                    ((i * 7 + j * 3) % 11) as f64 - 5.0 + if i == (j + 1) % m { 20.0 } else { 0.0 }
                })
                .collect();
            let dense = nalgebra::DMatrix::from_row_slice(m, m, &d);
            let det = lu_det_solve(&d, m, None);
            let want = dense.determinant();
            assert!(
                (det - want).abs() <= 1e-12 * want.abs(),
                "m = {m}: {det} vs {want}"
            );
            let r: Vec<f64> = (0..m).map(|i| i as f64 - 1.5).collect();
            let mut y = vec![0.0; m];
            assert_eq!(lu_det_solve(&d, m, Some((&r, &mut y))), det);
            let res = &dense * nalgebra::DVector::from_column_slice(&y);
            for i in 0..m {
                assert!(
                    (res[i] - r[i]).abs() <= 1e-12 * 20.0 * m as f64,
                    "m = {m}, row {i}"
                );
            }
            if m > 1 {
                let mut s = d.clone();
                s[m..2 * m].fill(0.0);
                assert_eq!(lu_det_solve(&s, m, Some((&r, &mut y))), 0.0, "m = {m}");
                assert!(y.iter().all(|v| v.is_nan()), "m = {m}: {y:?}");
            }
        }
        assert_eq!(lu_det_solve(&[], 0, None), 1.0);
    }
}
