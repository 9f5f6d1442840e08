//! The zero dynamics of a speed output at the operating point: what the plant does while
//! a feedback-linearizing law holds the outputs y = Δω of the controlled machines at 0.
//!
//! Linearize ẋ = f(x) + g(x)·Vc at the equilibrium: A = ∂f/∂x ([`super::jacobian`]),
//! B = ∂f/∂Vc (the controlled machines' inputs, forward-mode AD), y = C x (their Δω).
//! With relative degree 3 per output (C B = 0, C A B = 0, D = C A² B invertible — the
//! linearized decoupling matrix), the law Vc = −D⁻¹ C A³ x + … that holds y ≡ 0 leaves
//! Ã = A − B D⁻¹ C A³ acting on the subspace where y = ẏ = ÿ = 0, the kernel of
//! O = [C; C A; C A²] (Ã maps it into itself: O Ã x = 0 for O x = 0). With N an
//! orthonormal basis of ker O, the zero dynamics are Z = Nᵀ Ã N, of dimension n − 3m;
//! their eigenvalues are the transmission zeros of C (sI − A)⁻¹ B.
//!
//! Participation of state k in mode λ: with the right eigenvector r = N v of Ã (v Z's
//! eigenvector) and the left one l (l Ã = λ l: lᴴ is the left singular vector of Ã − λI
//! for its smallest singular value), p_k = |l_k|·|r_k| / Σ_k |l_k|·|r_k| — scale-invariant, and
//! summing to 1, like the plant modes' participation factors.

use nalgebra::{DMatrix, SymmetricEigen};
use num_complex::Complex64;
use num_dual::Dual64;
use serde::Serialize;

use super::ModalError;
use crate::model::{NetworkSolution, PlantModel};

/// Relative tolerance of the relative-degree checks (C B, C A B against ‖C‖‖A‖^k‖B‖).
pub const RELATIVE_DEGREE_TOLERANCE: f64 = 1e-9;

/// One mode of the zero dynamics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZeroMode {
    pub re: f64,
    pub im: f64,
    /// The states with the largest participation factors, as (state index, factor).
    pub shape: Vec<(usize, f64)>,
}

/// Why the zero dynamics could not be formed.
#[derive(Debug, Clone, PartialEq)]
pub enum ZeroError {
    /// The output does not have relative degree 3 for machine `machine` (G-order):
    /// C A^k B ≠ 0 for k = `k` < 2.
    RelativeDegree {
        machine: usize,
        k: usize,
        value: f64,
    },
    /// D = C A² B is singular (reciprocal condition `rcond`).
    SingularDecoupling { rcond: f64 },
    /// The eigen-solver failed.
    Modal(ModalError),
}

impl std::fmt::Display for ZeroError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ZeroError::RelativeDegree { machine, k, value } => write!(
                f,
                "the speed output of machine {} does not have relative degree 3 at the \
                 operating point (C·A^{k}·B = {value:e})",
                machine + 1
            ),
            ZeroError::SingularDecoupling { rcond } => write!(
                f,
                "the linearized decoupling matrix C·A²·B is singular (reciprocal condition \
                 {rcond:e})"
            ),
            ZeroError::Modal(e) => write!(f, "{e}"),
        }
    }
}

/// ∂f/∂Vc at x: column i for the input of machine `machines[i]`.
pub fn input_matrix(model: &PlantModel, x: &[f64], machines: &[usize]) -> DMatrix<f64> {
    let n = x.len();
    let xd: Vec<Dual64> = x.iter().map(|&v| Dual64::from(v)).collect();
    let mut vc = vec![Dual64::from(0.0); model.n_machines()];
    let mut dx = vec![Dual64::from(0.0); n];
    let mut sol = NetworkSolution::new(model.n_machines());
    let mut b = DMatrix::zeros(n, machines.len());
    for (i, &k) in machines.iter().enumerate() {
        vc[k].eps = 1.0;
        model.rhs_generic_with(&xd, &vc, &mut dx, &mut sol);
        for r in 0..n {
            b[(r, i)] = dx[r].eps;
        }
        vc[k].eps = 0.0;
    }
    b
}

/// The zero dynamics of the speed outputs of `machines` (G-order) at the equilibrium x,
/// least stable first; each mode keeps its `top` largest shares.
pub fn zero_dynamics(
    model: &PlantModel,
    x: &[f64],
    machines: &[usize],
    top: usize,
) -> Result<Vec<ZeroMode>, ZeroError> {
    zero_dynamics_of(model, x, machines, 0.0, top)
}

/// [`zero_dynamics`] of the outputs y_i = Δω_i + c·Δδ_i (c = `angle_gain` [1/s], the FBL
/// output `speed_angle`; c = 0 is the speed output): C gets c in each controlled
/// machine's δ column. Relative degree 3 still (δ̇ = Δω: the δ row of A·B is 0).
pub fn zero_dynamics_of(
    model: &PlantModel,
    x: &[f64],
    machines: &[usize],
    angle_gain: f64,
    top: usize,
) -> Result<Vec<ZeroMode>, ZeroError> {
    let n = x.len();
    let m = machines.len();
    let a = super::jacobian(model, x);
    let b = input_matrix(model, x, machines);
    let mut c = DMatrix::zeros(m, n);
    for (i, &k) in machines.iter().enumerate() {
        let s = model.layout().machines[k];
        c[(i, s.dw)] = 1.0;
        c[(i, s.delta)] += angle_gain;
    }
    let ca = &c * &a;
    let ca2 = &ca * &a;
    let ca3 = &ca2 * &a;
    let (na, nb) = (a.norm().max(1e-300), b.norm().max(1e-300));
    for (k, ck) in [(0usize, &c), (1, &ca)] {
        let cb = ck * &b;
        let scale = na.powi(k as i32) * nb;
        for i in 0..m {
            let v = cb[(i, i)];
            if v.abs() > RELATIVE_DEGREE_TOLERANCE * scale {
                return Err(ZeroError::RelativeDegree {
                    machine: machines[i],
                    k,
                    value: v,
                });
            }
        }
    }
    let d = &ca2 * &b;
    let svd = d.clone().svd(false, false);
    let (smax, smin) = (svd.singular_values.max(), svd.singular_values.min());
    let rcond = if smax > 0.0 { smin / smax } else { 0.0 };
    if rcond < 1e-12 {
        return Err(ZeroError::SingularDecoupling { rcond });
    }
    let d_inv = d
        .try_inverse()
        .ok_or(ZeroError::SingularDecoupling { rcond })?;
    let a_zero = &a - &b * d_inv * &ca3;
    // ker O from the orthogonal projector I − Oᵀ(O Oᵀ)⁻¹O (its eigenvalues are 0 and 1).
    let mut o = DMatrix::zeros(3 * m, n);
    o.rows_mut(0, m).copy_from(&c);
    o.rows_mut(m, m).copy_from(&ca);
    o.rows_mut(2 * m, m).copy_from(&ca2);
    let oot_inv = (&o * o.transpose())
        .try_inverse()
        .ok_or(ZeroError::SingularDecoupling { rcond: 0.0 })?;
    let p = DMatrix::identity(n, n) - o.transpose() * oot_inv * &o;
    let eig = SymmetricEigen::new(0.5 * (&p + p.transpose()));
    let mut cols: Vec<usize> = (0..n).collect();
    cols.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let nz = n - 3 * m;
    let basis = DMatrix::from_fn(n, nz, |r, j| eig.eigenvectors[(r, cols[j])]);
    let z = basis.transpose() * &a_zero * &basis;
    let zm = faer::Mat::<f64>::from_fn(nz, nz, |i, j| z[(i, j)]);
    let evd = zm
        .eigen()
        .map_err(|e| ZeroError::Modal(ModalError::NoConvergence(format!("{e:?}"))))?;
    let values = evd.S().column_vector();
    let vectors = evd.U();
    let a_c = a_zero.map(|v| Complex64::new(v, 0.0));
    let mut out: Vec<ZeroMode> = (0..nz)
        .filter(|&i| values[i].im >= 0.0)
        .map(|i| {
            let lambda = values[i];
            let right: Vec<Complex64> = (0..n)
                .map(|r| {
                    let mut s = Complex64::new(0.0, 0.0);
                    for j in 0..nz {
                        s += vectors[(j, i)] * basis[(r, j)];
                    }
                    s
                })
                .collect();
            // l (Ã − λI) = 0: lᴴ is the left singular vector of Ã − λI for its smallest
            // singular value (uᴴ (Ã − λI) = σ_min vᴴ ≈ 0).
            let shifted = &a_c - DMatrix::<Complex64>::identity(n, n) * lambda;
            let svd = shifted.svd(true, false);
            let k_min = (0..svd.singular_values.len())
                .min_by(|&p, &q| svd.singular_values[p].total_cmp(&svd.singular_values[q]))
                .unwrap_or(0);
            let u = svd.u.as_ref().expect("requested");
            let raw: Vec<f64> = (0..n)
                .map(|r| u[(r, k_min)].norm() * right[r].norm())
                .collect();
            let total: f64 = raw.iter().sum();
            let mut idx: Vec<usize> = (0..n).collect();
            idx.sort_by(|&p, &q| raw[q].total_cmp(&raw[p]));
            ZeroMode {
                re: lambda.re,
                im: lambda.im,
                shape: idx
                    .into_iter()
                    .take(top)
                    .map(|k| (k, if total > 0.0 { raw[k] / total } else { 0.0 }))
                    .collect(),
            }
        })
        .collect();
    out.sort_by(|p, q| q.re.total_cmp(&p.re).then(p.im.total_cmp(&q.im)));
    Ok(out)
}
