//! Continuous-time LQR: the stabilizing solution of the algebraic Riccati equation
//!
//! ```text
//! Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0,   K = R⁻¹ Bᵀ P,   u = −K x.           (CARE)
//! ```
//!
//! **Method.** The matrix sign function of the Hamiltonian
//! H = [[A, −G], [−Q, −Aᵀ]], G = B R⁻¹ Bᵀ (Roberts 1971; Byers 1987), by the Newton
//! iteration Z ← (μZ + (μZ)⁻¹)/2 with determinant scaling μ = |det Z|^{−1/2n}. The stable
//! invariant subspace [I; P] of H is the null space of sign(H) + I, so P solves the
//! overdetermined system [W₁₂; W₂₂ + I] P = −[W₁₁ + I; W₂₁] (least squares by SVD).
//! P is then polished by Newton–Kleinman steps (Kleinman 1968): with K = R⁻¹BᵀP and
//! A_K = A − BK, solve the Lyapunov equation A_Kᵀ P + P A_K = −(Q + Kᵀ R K).
//!
//! Before solving, (A, B) is checked for stabilizability by the PBH test: every mode λ
//! with Re λ ≥ 0 must have rank [A − λI, B] = n.

use nalgebra::{Complex, DMatrix, Schur};

use crate::analysis::closed_loop_poles;
use crate::error::DesignError;
use crate::expm::{check_finite, norm1};
use crate::weights::{check_pd, check_psd};

/// Iteration cap of the sign-function Newton iteration.
const SIGN_MAX_ITER: usize = 100;
/// Newton–Kleinman polishing steps at most.
const NK_MAX_STEPS: usize = 4;
/// Largest accepted relative Riccati residual.
const MAX_REL_RESIDUAL: f64 = 1e-9;
/// Largest state dimension accepted (the Lyapunov solves are dense Kronecker systems).
pub const MAX_STATES: usize = 30;

/// An LQR design.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrGains {
    /// K = R⁻¹ Bᵀ P, m × n: u = −K x.
    pub k: DMatrix<f64>,
    /// The stabilizing solution P = Pᵀ ⪰ 0 of (CARE), n × n.
    pub p: DMatrix<f64>,
    /// ‖Aᵀ P + P A − P G P + Q‖_F (absolute).
    pub riccati_residual: f64,
    /// The residual relative to ‖Q‖_F + 2‖A‖_F‖P‖_F + ‖P‖_F²‖G‖_F.
    pub riccati_residual_rel: f64,
}

/// LQR gain for ẋ = A x + B u with cost ∫ (xᵀQx + uᵀRu) dt.
///
/// A n × n, B n × m, Q n × n symmetric PSD, R m × m symmetric PD, (A, B) stabilizable and
/// H without eigenvalues on the imaginary axis (no unobservable mode of (Q, A) on it).
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrGains, DesignError> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(DesignError::Dimension {
            what: "A".into(),
            expected: "a non-empty square matrix".into(),
            found: format!("{}×{}", a.nrows(), a.ncols()),
        });
    }
    if n > MAX_STATES {
        return Err(DesignError::Dimension {
            what: "A".into(),
            expected: format!("at most {MAX_STATES} states"),
            found: format!("{n}×{n}"),
        });
    }
    let m = b.ncols();
    if b.nrows() != n || m == 0 {
        return Err(DesignError::Dimension {
            what: "B".into(),
            expected: format!("{n}×m with m ≥ 1"),
            found: format!("{}×{}", b.nrows(), b.ncols()),
        });
    }
    check_finite("A", a)?;
    check_finite("B", b)?;
    check_psd("Q", q, n)?;
    check_pd("R", r, m)?;
    check_stabilizable(a, b)?;

    let r_chol = r
        .clone()
        .cholesky()
        .ok_or_else(|| DesignError::NotDefinite {
            what: "R".into(),
            kind: "definite",
            min_eigenvalue: 0.0,
        })?;
    let r_inv_bt = r_chol.solve(&b.transpose()); // R⁻¹ Bᵀ
    let g = b * &r_inv_bt;
    let g = (&g + g.transpose()) * 0.5;

    let mut p = sign_function_solution(a, &g, q)?;
    let mut res = residual(a, &g, q, &p);
    // Newton–Kleinman polishing, kept only while it reduces the residual.
    for _ in 0..NK_MAX_STEPS {
        if res == 0.0 {
            break;
        }
        let k = &r_inv_bt * &p;
        let ak = a - b * &k;
        let rhs = -(q + k.transpose() * r * &k);
        let Ok(p_next) = lyapunov(&ak, &rhs) else {
            break;
        };
        let res_next = residual(a, &g, q, &p_next);
        if res_next < res {
            p = p_next;
            res = res_next;
        } else {
            break;
        }
    }
    let k = &r_inv_bt * &p;
    let scale = q.norm() + 2.0 * a.norm() * p.norm() + p.norm().powi(2) * g.norm();
    let rel = if scale > 0.0 { res / scale } else { res };
    if rel > MAX_REL_RESIDUAL {
        return Err(DesignError::Riccati(format!(
            "relative residual {rel:e} exceeds {MAX_REL_RESIDUAL:e}"
        )));
    }
    let poles = closed_loop_poles(a, b, &k)?;
    let worst = poles.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max);
    if worst >= 0.0 {
        return Err(DesignError::Riccati(format!(
            "the solution is not stabilizing (closed-loop pole with Re λ = {worst:e})"
        )));
    }
    Ok(LqrGains {
        k,
        p,
        riccati_residual: res,
        riccati_residual_rel: rel,
    })
}

/// ‖Aᵀ P + P A − P G P + Q‖_F.
fn residual(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let pa = p * a;
    (pa.transpose() + &pa - p * g * p + q).norm()
}

/// P from the matrix sign function of the Hamiltonian (see the module documentation).
fn sign_function_solution(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    let n = a.nrows();
    let mut z = DMatrix::<f64>::zeros(2 * n, 2 * n);
    z.view_mut((0, 0), (n, n)).copy_from(a);
    z.view_mut((0, n), (n, n)).copy_from(&(-g));
    z.view_mut((n, 0), (n, n)).copy_from(&(-q));
    z.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));

    let imaginary_axis = || {
        DesignError::Riccati(
            "the Hamiltonian has eigenvalues on (or too near) the imaginary axis: no \
             stabilizing solution (is there an unobservable mode of (Q, A) on the axis?)"
                .into(),
        )
    };
    let mut converged = false;
    let mut scaled = true;
    for _ in 0..SIGN_MAX_ITER {
        let lu = z.clone().lu();
        let Some(z_inv) = lu.try_inverse() else {
            return Err(imaginary_axis());
        };
        let next = if scaled {
            // μ = |det Z|^{−1/(2n)} from the LU diagonal (log form avoids overflow).
            let lu = z.clone().lu();
            let u = lu.u();
            let log_det: f64 = (0..2 * n).map(|i| u[(i, i)].abs().ln()).sum();
            let mu = (-log_det / (2 * n) as f64).exp();
            (&z * mu + z_inv / mu) * 0.5
        } else {
            (&z + z_inv) * 0.5
        };
        let change = norm1(&(&next - &z));
        let size = norm1(&next);
        z = next;
        if !size.is_finite() {
            return Err(imaginary_axis());
        }
        if change <= 1e-2 * size {
            // Close to convergence the scaling only slows the quadratic phase.
            scaled = false;
        }
        if change <= 1e3 * f64::EPSILON * size {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(imaginary_axis());
    }
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(z.view((n, n), (n, n)) + DMatrix::<f64>::identity(n, n)));
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(z.view((0, 0), (n, n)) + DMatrix::<f64>::identity(n, n))));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-z.view((n, 0), (n, n))));
    let svd = lhs.svd(true, true);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    // (NaN-safe: a NaN singular value also fails the test.)
    if smin.is_nan() || smin <= 1e-10 * smax {
        return Err(DesignError::Riccati(format!(
            "the stable invariant subspace of the Hamiltonian is not a graph [I; P] \
             (σ_min/σ_max = {:e}): (A, B) is not stabilizable or Q, R are too badly scaled",
            smin / smax
        )));
    }
    let p = svd
        .solve(&rhs, 0.0)
        .map_err(|e| DesignError::Numerical(format!("least-squares solve for P: {e}")))?;
    Ok((&p + p.transpose()) * 0.5)
}

/// Solution X of Aᵀ X + X A = C (dense Kronecker form, n ≤ [`MAX_STATES`]).
///
/// vec(Aᵀ X + X A) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec X.
pub fn lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    let n = a.nrows();
    if a.ncols() != n || c.shape() != (n, n) {
        return Err(DesignError::Dimension {
            what: "Lyapunov equation data (A, C)".into(),
            expected: format!("A n×n and C n×n with n = {n}"),
            found: format!("A {}×{}, C {}×{}", n, a.ncols(), c.nrows(), c.ncols()),
        });
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let at = a.transpose();
    let big = eye.kronecker(&at) + at.kronecker(&eye);
    let rhs = DMatrix::from_column_slice(n * n, 1, c.as_slice());
    let sol = big.lu().solve(&rhs).ok_or_else(|| {
        DesignError::Numerical(
            "the Lyapunov equation is singular (A has eigenvalues λᵢ + λⱼ = 0)".into(),
        )
    })?;
    let x = DMatrix::from_column_slice(n, n, sol.as_slice());
    Ok((&x + x.transpose()) * 0.5)
}

/// PBH test: every mode λ of A with Re λ ≥ −δ must satisfy rank [A − λI, B] = n,
/// judged by σ_min([A − λI, B]) > 10⁻⁷ (‖A‖ + ‖B‖).
pub fn check_stabilizable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(), DesignError> {
    let n = a.nrows();
    let m = b.ncols();
    let scale = a.norm() + b.norm();
    let schur = Schur::try_new(a.clone(), f64::EPSILON, 10_000).ok_or_else(|| {
        DesignError::Numerical("the Schur decomposition of A did not converge".into())
    })?;
    for lam in schur.complex_eigenvalues().iter() {
        if lam.re < -1e-6 * scale.max(1.0) {
            continue;
        }
        let mut pbh = DMatrix::<Complex<f64>>::zeros(n, n + m);
        for i in 0..n {
            for j in 0..n {
                pbh[(i, j)] = Complex::new(a[(i, j)], 0.0);
            }
            pbh[(i, i)] -= *lam;
            for j in 0..m {
                pbh[(i, n + j)] = Complex::new(b[(i, j)], 0.0);
            }
        }
        let sv = pbh.singular_values();
        let sigma = sv.iter().copied().fold(f64::INFINITY, f64::min);
        if sigma <= 1e-7 * scale {
            return Err(DesignError::NotStabilizable {
                re: lam.re,
                im: lam.im,
                sigma,
            });
        }
    }
    Ok(())
}
