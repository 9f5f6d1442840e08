//! The full eigendecomposition of a real square matrix: eigenvalues, right eigenvectors
//! (faer's general real eigensolver: Hessenberg reduction, Francis double-shift QR,
//! eigenvectors from the real Schur form) and left eigenvectors as the rows of R⁻¹
//! (faer's partially pivoted LU of R), so that L·R = I by construction — checked.

use faer::Mat;
use faer::linalg::solvers::{PartialPivLu, Solve};
use nalgebra::DMatrix;
use num_complex::Complex64;

/// Largest |(L·R − I)_ij| accepted.
pub const NORMALISATION_TOLERANCE: f64 = 1e-9;

/// Largest condition number κ₁(R) = ‖R‖₁·‖R⁻¹‖₁ accepted. The LU solve makes L·R = I
/// to rounding even for a nearly singular R (an exact Jordan block gives κ ≈ 1e16 and
/// L·R = I exactly), so the residual alone cannot tell a defective matrix: above this
/// bound the left eigenvectors, hence the participation factors, have lost half of
/// their 16 digits (relative error ~ κ·eps ≥ 1e-8) and R counts as numerically
/// singular. A Jordan pair split by rounding (the reference and drift modes of an
/// undamped system, split by ~1e-6) gives κ ~ 1e8–1e10; a diagonalizable plant
/// Jacobian, κ ~ 10–1e4.
pub const CONDITION_LIMIT: f64 = 1e6;

/// Why an eigendecomposition could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModalError {
    /// The matrix is not square, or empty.
    #[error("the matrix is {rows}×{cols}: an eigendecomposition needs a non-empty square matrix")]
    NotSquare { rows: usize, cols: usize },
    /// The state labels do not match the matrix.
    #[error("{labels} state labels for a {states}×{states} matrix")]
    Labels { labels: usize, states: usize },
    /// An entry is NaN or infinite.
    #[error("entry ({row}, {col}) of the matrix is {value}: not finite")]
    NotFinite { row: usize, col: usize, value: f64 },
    /// The QR iteration did not converge.
    #[error("the eigenvalue iteration did not converge ({0})")]
    NoConvergence(String),
    /// The right eigenvectors are (numerically) linearly dependent: the matrix is
    /// defective, left eigenvectors and participation factors do not exist.
    #[error(
        "the matrix is defective (numerically): the right eigenvectors are linearly \
         dependent, κ₁(R) = {condition:.3e} (limit {condition_limit:.0e}), max |L·R − I| = \
         {residual:.3e} (limit {residual_limit:.0e})"
    )]
    Defective {
        condition: f64,
        condition_limit: f64,
        residual: f64,
        residual_limit: f64,
    },
}

/// A ≈ R·diag(λ)·L with L = R⁻¹.
#[derive(Debug, Clone)]
pub struct Eigendecomposition {
    /// The eigenvalues λ_i, in the solver's order (a complex pair is adjacent, the one
    /// with Im λ > 0 first; real eigenvalues have Im λ = 0 exactly).
    pub values: Vec<Complex64>,
    /// Right eigenvectors: column i is r_i (A r_i = λ_i r_i), unit 2-norm.
    pub right: DMatrix<Complex64>,
    /// Left eigenvectors: row i is l_i (l_i A = λ_i l_i), normalised l_i r_i = 1.
    pub left: DMatrix<Complex64>,
    /// max |(L·R − I)_ij| as computed (≤ [`NORMALISATION_TOLERANCE`]).
    pub residual: f64,
    /// κ₁(R) = ‖R‖₁·‖L‖₁ (≤ [`CONDITION_LIMIT`]).
    pub condition: f64,
}

impl Eigendecomposition {
    /// The participation factors of mode i in every state k, p_ki = |l_ik|·|r_ki| /
    /// Σ_k |l_ik|·|r_ki| (they sum to 1).
    pub fn participation(&self, i: usize) -> Vec<f64> {
        let n = self.values.len();
        let raw: Vec<f64> = (0..n)
            .map(|k| self.left[(i, k)].norm() * self.right[(k, i)].norm())
            .collect();
        let total: f64 = raw.iter().sum();
        if total > 0.0 && total.is_finite() {
            raw.iter().map(|p| p / total).collect()
        } else {
            vec![1.0 / n as f64; n]
        }
    }
}

/// The eigendecomposition of a real square matrix with right and left eigenvectors.
///
/// Errors (never a panic): a non-square or non-finite matrix, no convergence of the QR
/// iteration, or a numerically singular R (defective matrix: κ₁(R) above
/// [`CONDITION_LIMIT`], or max |L·R − I| above [`NORMALISATION_TOLERANCE`]).
pub fn eigendecomposition(a: &DMatrix<f64>) -> Result<Eigendecomposition, ModalError> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(ModalError::NotSquare {
            rows: a.nrows(),
            cols: a.ncols(),
        });
    }
    for j in 0..n {
        for i in 0..n {
            let value = a[(i, j)];
            if !value.is_finite() {
                return Err(ModalError::NotFinite {
                    row: i,
                    col: j,
                    value,
                });
            }
        }
    }
    let m = Mat::<f64>::from_fn(n, n, |i, j| a[(i, j)]);
    let evd = m
        .eigen()
        .map_err(|e| ModalError::NoConvergence(format!("{e:?}")))?;
    let s = evd.S().column_vector();
    let u = evd.U();
    let values: Vec<Complex64> = (0..n).map(|i| s[i]).collect();
    // Right eigenvectors scaled to unit 2-norm (the solver's scaling is not documented).
    let mut r = Mat::<Complex64>::from_fn(n, n, |i, j| u[(i, j)]);
    for j in 0..n {
        let norm = (0..n).map(|i| r[(i, j)].norm_sqr()).sum::<f64>().sqrt();
        if norm > 0.0 && norm.is_finite() {
            for i in 0..n {
                r[(i, j)] /= norm;
            }
        }
    }
    let lu = PartialPivLu::new(r.as_ref());
    let zero_pivot = (0..n).any(|i| lu.U()[(i, i)].norm() == 0.0);
    let l = if zero_pivot {
        None
    } else {
        Some(lu.solve(Mat::<Complex64>::identity(n, n)))
    };
    let norm1 = |m: &Mat<Complex64>| {
        (0..n)
            .map(|j| (0..n).map(|i| m[(i, j)].norm()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    let (condition, residual) = match &l {
        None => (f64::INFINITY, f64::INFINITY),
        Some(l) => {
            let lr = l * &r;
            let mut residual = 0.0f64;
            for j in 0..n {
                for i in 0..n {
                    let target = if i == j { 1.0 } else { 0.0 };
                    let d = (lr[(i, j)] - Complex64::new(target, 0.0)).norm();
                    // NaN counts as a failure.
                    residual = if d.is_nan() {
                        f64::INFINITY
                    } else {
                        residual.max(d)
                    };
                }
            }
            let condition = norm1(&r) * norm1(l);
            (
                if condition.is_nan() {
                    f64::INFINITY
                } else {
                    condition
                },
                residual,
            )
        }
    };
    let Some(l) = l.filter(|_| condition <= CONDITION_LIMIT && residual <= NORMALISATION_TOLERANCE)
    else {
        return Err(ModalError::Defective {
            condition,
            condition_limit: CONDITION_LIMIT,
            residual,
            residual_limit: NORMALISATION_TOLERANCE,
        });
    };
    Ok(Eigendecomposition {
        values,
        right: DMatrix::from_fn(n, n, |i, j| r[(i, j)]),
        left: DMatrix::from_fn(n, n, |i, j| l[(i, j)]),
        residual,
        condition,
    })
}
