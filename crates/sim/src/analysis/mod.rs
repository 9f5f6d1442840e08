//! Small-signal analysis: the exact plant Jacobian, its full eigendecomposition and the
//! modes with participation factors, classification and mode shapes.
//!
//! - [`jacobian`]: ∂f/∂x of the plant (forward-mode AD through the scalar-generic
//!   right-hand side, Vc = 0, field limits not active). The closed loop with a
//!   controller is linearized by central differences instead
//!   ([`crate::simulator::closed_loop_jacobian`]): controllers are written for f64.
//! - [`eigendecomposition`]: eigenvalues, right eigenvectors (faer's general real
//!   eigensolver) and left eigenvectors as the rows of R⁻¹ (LU of R), L·R = I checked to
//!   [`NORMALISATION_TOLERANCE`] and κ(R) to [`CONDITION_LIMIT`]; a defective matrix is
//!   an error, not a panic.
//! - [`modal_analysis`]: one [`Mode`] per complex pair (Im λ > 0) and per real
//!   eigenvalue, least damped first (largest σ first; equal σ: lower frequency first),
//!   with participation factors, a [`ModeKind`] and, for electromechanical modes, the
//!   shape on the speed states.
//! - [`zero_dynamics`]: the zero dynamics of the controlled machines' speed outputs
//!   (relative degree 3), the internal dynamics a feedback-linearizing law leaves free.
//! - [`match_design`]: which closed-loop modes of a feedback-linearizing design are the
//!   designed linear loop's poles, and which are the zero dynamics (or other modes).
//!
//! # Definitions
//!
//! Participation factor of state k in mode i (right eigenvector r_i, left l_i):
//! p_ki = |l_ik|·|r_ki| / Σ_k |l_ik|·|r_ki| — magnitudes, so they are ≥ 0 and sum to 1
//! per mode, whatever the scaling of r_i. A mode keeps its `top` largest, in descending
//! order ([`ModalOptions::top`]).
//!
//! Classification ([`ModeKind`]), in this order:
//! 1. `reference`: |λ| < [`REFERENCE_TOLERANCE`]. The angle reference: δ enters the
//!    model only through angle differences, so a uniform shift of every δ is an exact
//!    zero eigenvalue. Without damping (D = 0) and governors the frequency drift (a
//!    uniform Δω) is a second one, and the two form a 2×2 Jordan block (see below).
//! 2. `electromechanical`: 0.1 Hz ≤ f ≤ 2.5 Hz ([`ELECTROMECHANICAL_BAND_HZ`]) and the
//!    largest participation factor is in a rotor angle δ or a speed Δω state (local and
//!    inter-area swing modes). These modes carry a [`Mode::shape`].
//! 3. `oscillatory`: any other mode with Im λ > 0 (exciter, flux, controller modes).
//! 4. `real`: any other mode with Im λ = 0.
//!
//! # A defective zero eigenvalue
//!
//! With the Jordan block of the reference and the drift, R is singular (the solver
//! returns the pair as ±ε, ε ~ √(eps·‖J‖) ≈ 1e-6, with nearly parallel eigenvectors:
//! κ(R) ≈ 5e8 and L·R = I fails for the IEEE 39-bus plant with the AVRs). Then, if the
//! states are a plant's ([`StateLabels::of_plant`]), the analysis is made on the
//! system in relative angles δ_k − δ_ref (ref: the machine with the largest H), which
//! has the drift as a simple eigenvalue, and every mode with λ ≠ 0 is lifted exactly
//! back to the full state, so its participation factors and shape are the full
//! system's ([`ReferenceElimination`], `reference.rs`). The two zero modes have no
//! participation factors in the full state (no left eigenvector of J there); by
//! convention the reference mode (λ = 0) lists every δ alike (its right eigenvector) and
//! the drift mode lists its participations in relative angles.
//!
//! Mode shape of an electromechanical mode: the right eigenvector's entries on the speed
//! states Δω_k, per machine, magnitude divided by the largest one and angle in degrees
//! relative to it (in (−180°, 180°]): machines at ≈ 180° from the largest swing
//! against it.

mod eigen;
mod reference;
#[cfg(test)]
mod tests;
mod zero;

pub use eigen::{
    CONDITION_LIMIT, Eigendecomposition, ModalError, NORMALISATION_TOLERANCE, eigendecomposition,
};
pub use zero::{ZeroError, ZeroMode, input_matrix, zero_dynamics, zero_dynamics_of};

use nalgebra::DMatrix;
use num_complex::Complex64;
use num_dual::Dual64;
use serde::Serialize;

use crate::machine::MachineModel;
use crate::model::{NetworkSolution, PlantModel};

/// |λ| [1/s] below which a mode is the angle reference (and frequency drift) mode: a
/// time constant above 10⁴ s, far outside any transient.
pub const REFERENCE_TOLERANCE: f64 = 1e-4;

/// The band [Hz] of electromechanical (swing) modes.
pub const ELECTROMECHANICAL_BAND_HZ: (f64, f64) = (0.1, 2.5);

/// Participation factors kept per mode by default.
pub const DEFAULT_TOP: usize = 5;

/// The Jacobian ∂f/∂x of the plant (active network phase) at x with Vc = 0: one Dual64
/// pass per column — or, for a plant that is not differentiable by dual numbers (the
/// algebraic network with voltage-dependent loads), central differences with
/// h_j = 1e-6·max(1, |x_j|) (entries good to ~1e-8 of the Jacobian's scale).
pub fn jacobian(model: &PlantModel, x: &[f64]) -> DMatrix<f64> {
    let n = x.len();
    if !model.phase().is_linear() {
        let vc = vec![0.0; model.n_machines()];
        let mut sol = NetworkSolution::new(model.n_machines());
        let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
        let mut xs = x.to_vec();
        let mut jac = DMatrix::zeros(n, n);
        for j in 0..n {
            let h = 1e-6 * x[j].abs().max(1.0);
            xs[j] = x[j] + h;
            model.rhs_generic_with(&xs, &vc, &mut plus, &mut sol);
            xs[j] = x[j] - h;
            model.rhs_generic_with(&xs, &vc, &mut minus, &mut sol);
            xs[j] = x[j];
            for i in 0..n {
                jac[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
        return jac;
    }
    let mut jac = DMatrix::zeros(n, n);
    let mut xd: Vec<Dual64> = x.iter().map(|&v| Dual64::from(v)).collect();
    let vc = vec![Dual64::from(0.0); model.n_machines()];
    let mut dx = vec![Dual64::from(0.0); n];
    let mut sol = NetworkSolution::new(model.n_machines());
    for j in 0..n {
        xd[j].eps = 1.0;
        model.rhs_generic_with(&xd, &vc, &mut dx, &mut sol);
        for i in 0..n {
            jac[(i, j)] = dx[i].eps;
        }
        xd[j].eps = 0.0;
    }
    jac
}

/// What a mode is (see the module documentation for the rules).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeKind {
    /// |λ| < [`REFERENCE_TOLERANCE`]: angle reference (and frequency drift).
    Reference,
    /// 0.1–2.5 Hz with the largest participation in a δ or Δω state.
    Electromechanical,
    /// Any other complex pair.
    Oscillatory,
    /// Any other real eigenvalue.
    Real,
}

impl ModeKind {
    /// The name used in JSON and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            ModeKind::Reference => "reference",
            ModeKind::Electromechanical => "electromechanical",
            ModeKind::Oscillatory => "oscillatory",
            ModeKind::Real => "real",
        }
    }
}

/// The participation factor of one state in a mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Participation {
    /// State name, e.g. `G9.dw` ([`crate::StateLayout::name`]).
    pub state: String,
    /// p_ki ∈ [0, 1].
    pub p: f64,
}

/// One machine's entry of a mode shape (on the speed states).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeEntry {
    /// Machine name, e.g. `G9`.
    pub machine: String,
    /// |r_Δω,k| / max_k |r_Δω,k|.
    pub magnitude: f64,
    /// arg(r_Δω,k / r_Δω,max) [°], in (−180, 180].
    pub angle_deg: f64,
}

/// Where a closed-loop mode of a feedback-linearizing design comes from
/// ([`match_design`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// One of the designed linear loop's poles (the output chains).
    Designed,
    /// Not matched to a designed pole: the zero dynamics of the linearized outputs, the
    /// uncontrolled machines and anything else.
    ZeroDynamicsOrOther,
}

/// A mode: an eigenvalue λ = σ + jω of the Jacobian (one of a complex pair, ω > 0) with
/// what the eigenvectors say about it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    /// σ [1/s].
    pub re: f64,
    /// ω [rad/s].
    pub im: f64,
    /// Frequency ω/2π [Hz].
    pub freq_hz: f64,
    /// Damping ratio ζ = −σ/|λ| (1 for λ = 0).
    pub zeta: f64,
    /// The classification.
    pub kind: ModeKind,
    /// The largest participation factors, descending (empty from [`modes`]).
    pub participation: Vec<Participation>,
    /// Mode shape on the speed states (electromechanical modes only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shape: Option<Vec<ShapeEntry>>,
    /// Designed pole or zero dynamics (after [`match_design`] only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin: Option<Origin>,
    /// The designed pole [re, im] this mode matched (after [`match_design`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub designed_pole: Option<[f64; 2]>,
    /// Index of the eigenvalue in [`ModalAnalysis::eigen`] (None from [`modes`]).
    #[serde(skip)]
    pub index: Option<usize>,
}

impl Mode {
    /// A mode of eigenvalue λ with nothing known but λ (kind from λ alone: reference,
    /// oscillatory or real).
    fn from_eigenvalue(l: Complex64) -> Self {
        let mag = l.norm();
        Mode {
            re: l.re,
            im: l.im,
            freq_hz: l.im / (2.0 * std::f64::consts::PI),
            zeta: if mag > 0.0 { -l.re / mag } else { 1.0 },
            kind: if mag < REFERENCE_TOLERANCE {
                ModeKind::Reference
            } else if l.im > 0.0 {
                ModeKind::Oscillatory
            } else {
                ModeKind::Real
            },
            participation: Vec::new(),
            shape: None,
            origin: None,
            designed_pole: None,
            index: None,
        }
    }

    /// λ as a complex number.
    pub fn eigenvalue(&self) -> Complex64 {
        Complex64::new(self.re, self.im)
    }
}

/// Least damped first: largest σ first; equal σ, lower frequency first.
fn least_damped_first(a: &Mode, b: &Mode) -> std::cmp::Ordering {
    b.re.total_cmp(&a.re).then(a.im.total_cmp(&b.im))
}

/// The eigenvalues of a Jacobian as modes with ω ≥ 0 (one of each complex pair), least
/// damped first — eigenvalues only (nalgebra's Schur form): no participation, no shape,
/// and a kind from λ alone (no electromechanical class without eigenvectors; see
/// [`modal_analysis`] for the full analysis).
pub fn modes(jac: &DMatrix<f64>) -> Vec<Mode> {
    let mut out: Vec<Mode> = jac
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im >= 0.0)
        .map(|&l| Mode::from_eigenvalue(l))
        .collect();
    out.sort_by(least_damped_first);
    out
}

/// A machine's mechanical states in a Jacobian.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineStates {
    /// Machine name, e.g. `G3`.
    pub name: String,
    /// Index of δ.
    pub delta: usize,
    /// Index of Δω.
    pub dw: usize,
    /// Inertia constant H [s] (the reference of [`ReferenceElimination`] is the largest).
    pub h: f64,
}

/// Names of the states of a Jacobian, which of them are mechanical (δ, Δω) and where
/// each machine's are.
#[derive(Debug, Clone, PartialEq)]
pub struct StateLabels {
    names: Vec<String>,
    mechanical: Vec<bool>,
    machines: Vec<MachineStates>,
}

impl StateLabels {
    /// The plant's states ([`crate::StateLayout`]).
    pub fn of_plant(model: &PlantModel) -> Self {
        let layout = model.layout();
        let n = layout.len();
        let mut mechanical = vec![false; n];
        let mut machines = Vec::with_capacity(model.n_machines());
        for (k, s) in layout.machines.iter().enumerate() {
            mechanical[s.delta] = true;
            mechanical[s.dw] = true;
            let data = model.machine(k).data();
            machines.push(MachineStates {
                name: data.name.clone(),
                delta: s.delta,
                dw: s.dw,
                h: data.h,
            });
        }
        StateLabels {
            names: (0..n).map(|k| layout.name(k).to_string()).collect(),
            mechanical,
            machines,
        }
    }

    /// States that are all non-mechanical, by name (a Jacobian from elsewhere).
    pub fn from_names(names: Vec<String>) -> Self {
        let n = names.len();
        StateLabels {
            names,
            mechanical: vec![false; n],
            machines: Vec::new(),
        }
    }

    /// The labels without the states `removed` (ascending indices; a machine whose δ
    /// or Δω is removed is no longer listed as a machine).
    pub fn without(&self, removed: &[usize]) -> StateLabels {
        let keep: Vec<usize> = (0..self.names.len())
            .filter(|k| removed.binary_search(k).is_err())
            .collect();
        let new_index = |old: usize| keep.binary_search(&old).ok();
        StateLabels {
            names: keep.iter().map(|&k| self.names[k].clone()).collect(),
            mechanical: keep.iter().map(|&k| self.mechanical[k]).collect(),
            machines: self
                .machines
                .iter()
                .filter_map(|m| {
                    Some(MachineStates {
                        delta: new_index(m.delta)?,
                        dw: new_index(m.dw)?,
                        ..m.clone()
                    })
                })
                .collect(),
        }
    }

    /// Append a state that is not mechanical (e.g. a controller state).
    pub fn push_state(&mut self, name: String) {
        self.names.push(name);
        self.mechanical.push(false);
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether there are no states.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Name of state k.
    pub fn name(&self, k: usize) -> &str {
        &self.names[k]
    }

    /// Whether state k is a rotor angle or a speed.
    pub fn is_mechanical(&self, k: usize) -> bool {
        self.mechanical[k]
    }

    /// The machines' mechanical states (empty for [`StateLabels::from_names`]).
    pub fn machines(&self) -> &[MachineStates] {
        &self.machines
    }
}

/// Options of [`modal_analysis`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModalOptions {
    /// Participation factors kept per mode, largest first (`usize::MAX`: all).
    pub top: usize,
}

impl Default for ModalOptions {
    fn default() -> Self {
        ModalOptions { top: DEFAULT_TOP }
    }
}

/// The modes of a Jacobian with the eigendecomposition they come from.
#[derive(Debug, Clone)]
pub struct ModalAnalysis {
    /// One per complex pair (Im λ > 0) and per real eigenvalue, least damped first.
    pub modes: Vec<Mode>,
    /// The eigendecomposition made ([`Mode::index`] points into it): of the Jacobian
    /// itself, or of the relative-angle Jacobian J_r when the angle reference had to be
    /// eliminated (`reference` is then Some).
    pub eigen: Eigendecomposition,
    /// Set when the Jacobian's zero eigenvalue was defective and the analysis was made
    /// in relative angles (see the module documentation).
    pub reference: Option<ReferenceElimination>,
}

/// How a defective zero eigenvalue (angle reference and frequency drift) was handled.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceElimination {
    /// The reference machine (the largest H): angles are taken relative to its δ.
    pub machine: String,
    /// Why the Jacobian itself could not be decomposed.
    pub defect: ModalError,
}

/// The full modal analysis of a Jacobian whose states are `labels` (see the module
/// documentation for the definitions).
///
/// If the Jacobian is defective and its states are a plant's whose angle reference is a
/// null vector, the analysis is made in relative angles and lifted back (see the module
/// documentation); otherwise a defective Jacobian is [`ModalError::Defective`].
pub fn modal_analysis(
    jac: &DMatrix<f64>,
    labels: &StateLabels,
    options: &ModalOptions,
) -> Result<ModalAnalysis, ModalError> {
    if labels.len() != jac.nrows() {
        return Err(ModalError::Labels {
            labels: labels.len(),
            states: jac.nrows(),
        });
    }
    let defect = match eigendecomposition(jac) {
        Ok(eigen) => {
            let mut modes = Vec::new();
            for (i, &l) in eigen.values.iter().enumerate() {
                if l.im >= 0.0 {
                    let r: Vec<Complex64> = eigen.right.column(i).iter().copied().collect();
                    modes.push(make_mode(
                        l,
                        Some(i),
                        &eigen.participation(i),
                        &r,
                        labels,
                        options,
                    ));
                }
            }
            modes.sort_by(least_damped_first);
            return Ok(ModalAnalysis {
                modes,
                eigen,
                reference: None,
            });
        }
        Err(e @ ModalError::Defective { .. }) => e,
        Err(e) => return Err(e),
    };
    let Some(red) = reference::reduce(jac, labels) else {
        return Err(defect);
    };
    let eigen = eigendecomposition(&red.jr).map_err(|_| defect.clone())?;
    let n = jac.nrows();
    let mut modes = Vec::new();
    for (i, &l) in eigen.values.iter().enumerate() {
        if l.im < 0.0 {
            continue;
        }
        if l.norm() < REFERENCE_TOLERANCE {
            // The drift (the Jordan partner of the reference): no eigenvector of J; its
            // participations are J_r's, in relative angles (δ_ref: 0).
            let mut p = vec![0.0; n];
            for (k, pk) in red.keep.iter().zip(eigen.participation(i)) {
                p[*k] = pk;
            }
            modes.push(make_mode(l, Some(i), &p, &[], labels, options));
            continue;
        }
        let r_hat: Vec<Complex64> = eigen.right.column(i).iter().copied().collect();
        let l_hat: Vec<Complex64> = eigen.left.row(i).iter().copied().collect();
        let (r, lv) = red.lift(l, &r_hat, &l_hat);
        let raw: Vec<f64> = r
            .iter()
            .zip(&lv)
            .map(|(a, b)| a.norm() * b.norm())
            .collect();
        let total: f64 = raw.iter().sum();
        let p: Vec<f64> = raw.iter().map(|v| v / total).collect();
        modes.push(make_mode(l, Some(i), &p, &r, labels, options));
    }
    // The angle reference itself: λ = 0, r0 = every δ alike; its left eigenvector is
    // orthogonal to r0 (Jordan block), so by convention the participation is r0's own
    // (every δ alike).
    let m = labels.machines.len() as f64;
    let mut p = vec![0.0; n];
    for ms in &labels.machines {
        p[ms.delta] = 1.0 / m;
    }
    modes.push(make_mode(
        Complex64::new(0.0, 0.0),
        None,
        &p,
        &[],
        labels,
        options,
    ));
    modes.sort_by(least_damped_first);
    Ok(ModalAnalysis {
        modes,
        eigen,
        reference: Some(ReferenceElimination {
            machine: labels.machines[red.machine].name.clone(),
            defect,
        }),
    })
}

/// A mode of eigenvalue l with the full participation vector p and the full right
/// eigenvector r (empty: no shape), classified.
fn make_mode(
    l: Complex64,
    index: Option<usize>,
    p: &[f64],
    r: &[Complex64],
    labels: &StateLabels,
    options: &ModalOptions,
) -> Mode {
    let (lo, hi) = ELECTROMECHANICAL_BAND_HZ;
    let mut mode = Mode::from_eigenvalue(l);
    mode.index = index;
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[b].total_cmp(&p[a]).then(a.cmp(&b)));
    if mode.kind == ModeKind::Oscillatory
        && (lo..=hi).contains(&mode.freq_hz)
        && order.first().is_some_and(|&k| labels.is_mechanical(k))
        && !r.is_empty()
    {
        mode.kind = ModeKind::Electromechanical;
        mode.shape = Some(speed_shape(r, labels));
    }
    mode.participation = order
        .iter()
        .take(options.top)
        .map(|&k| Participation {
            state: labels.name(k).to_string(),
            p: p[k],
        })
        .collect();
    mode
}

/// The modal analysis of the plant at x (exact Jacobian, Vc = 0).
pub fn plant_modes(
    model: &PlantModel,
    x: &[f64],
    options: &ModalOptions,
) -> Result<ModalAnalysis, ModalError> {
    modal_analysis(&jacobian(model, x), &StateLabels::of_plant(model), options)
}

/// The shape of a mode (full right eigenvector r) on the speed states.
fn speed_shape(r: &[Complex64], labels: &StateLabels) -> Vec<ShapeEntry> {
    let w: Vec<Complex64> = labels.machines.iter().map(|m| r[m.dw]).collect();
    let largest = w
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.norm().total_cmp(&b.1.norm()))
        .map(|(k, _)| k)
        .unwrap_or(0);
    let reference = w.get(largest).copied().unwrap_or(Complex64::new(1.0, 0.0));
    labels
        .machines
        .iter()
        .zip(&w)
        .map(|(m, &v)| {
            let rel = if reference.norm() > 0.0 {
                v / reference
            } else {
                Complex64::new(0.0, 0.0)
            };
            let mut angle_deg = rel.arg().to_degrees();
            if angle_deg <= -180.0 {
                angle_deg += 360.0;
            }
            ShapeEntry {
                machine: m.name.clone(),
                magnitude: rel.norm(),
                angle_deg,
            }
        })
        .collect()
}

/// The result of [`match_design`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignMatch {
    /// The designed poles looked for [re, im] (both of each pair), with their
    /// multiplicity (one chain per controlled machine).
    pub designed: Vec<[f64; 2]>,
    /// Relative tolerance: an eigenvalue matches pole p when |λ − p| ≤ tolerance·max(1, |p|).
    pub tolerance: f64,
    /// How many designed poles found a closed-loop eigenvalue.
    pub matched: usize,
    /// The largest |λ − p| over the matches (0 without any).
    pub max_distance: f64,
}

/// Mark the closed-loop modes of a feedback-linearizing design that are the designed
/// linear loop's poles `designed` (every pole of A − B K of the output chain, both of
/// each complex pair, repeated once per controlled machine).
///
/// If the linearizing transform is exact at the equilibrium, the closed loop in the
/// coordinates [z̃; η] is block-triangular, so its eigenvalues are those of the chains
/// (designed) and those of the zero dynamics η. Matching is on eigenvalues, a mode
/// standing for λ and, if Im λ > 0, λ̄ (a double real pole may come out of the
/// numerical Jacobian as a pair −1 ± 1e-7j): every (pole, eigenvalue) pair within
/// `rel_tol`·max(1, |p|), closest pairs first, each pole and each eigenvalue used once.
/// Matched modes get [`Origin::Designed`] and the pole; every other mode
/// [`Origin::ZeroDynamicsOrOther`] — which also holds the uncontrolled machines' modes
/// and, with an approximate transform (the paper's decentralized Lie derivatives), the
/// designed modes that the approximation moved beyond the tolerance.
pub fn match_design(modes: &mut [Mode], designed: &[Complex64], rel_tol: f64) -> DesignMatch {
    // Every eigenvalue with the mode it belongs to.
    let eigenvalues: Vec<(Complex64, usize)> = modes
        .iter()
        .enumerate()
        .flat_map(|(b, m)| {
            let l = m.eigenvalue();
            let conj = (m.im > 0.0).then(|| (l.conj(), b));
            std::iter::once((l, b)).chain(conj)
        })
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (a, p) in designed.iter().enumerate() {
        for (e, (l, _)) in eigenvalues.iter().enumerate() {
            let d = (l - p).norm();
            if d <= rel_tol * p.norm().max(1.0) {
                pairs.push((d, a, e));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut pole_used = vec![false; designed.len()];
    let mut eigen_used = vec![false; eigenvalues.len()];
    let mut pole_of_mode: Vec<Option<Complex64>> = vec![None; modes.len()];
    let mut matched = 0;
    let mut max_distance = 0.0f64;
    for (d, a, e) in pairs {
        if pole_used[a] || eigen_used[e] {
            continue;
        }
        pole_used[a] = true;
        eigen_used[e] = true;
        matched += 1;
        max_distance = max_distance.max(d);
        let b = eigenvalues[e].1;
        // The mode's own λ (Im ≥ 0): the pole itself, or the conjugate of the pole that
        // matched λ̄.
        let p = designed[a];
        let own = if p.im < 0.0 { p.conj() } else { p };
        pole_of_mode[b].get_or_insert(own);
    }
    for (m, p) in modes.iter_mut().zip(pole_of_mode) {
        m.origin = Some(if p.is_some() {
            Origin::Designed
        } else {
            Origin::ZeroDynamicsOrOther
        });
        m.designed_pole = p.map(|p| [p.re, p.im]);
    }
    DesignMatch {
        designed: designed.iter().map(|p| [p.re, p.im]).collect(),
        tolerance: rel_tol,
        matched,
        max_distance,
    }
}
