//! Exact finite-horizon Gramian integrals by the Van Loan block exponential.
//!
//! For a square F and a symmetric Q, Van Loan (IEEE TAC 23(3), 1978, Theorem 1) gives
//!
//! ```text
//! exp([[−Fᵀ, Q], [0, F]] T) = [[e^{−FᵀT}, e^{−FᵀT} W(T)], [0, e^{FT}]],
//! W(T) = ∫₀^T e^{Fᵀτ} Q e^{Fτ} dτ.                                         (VL)
//! ```
//!
//! Exponentiating the 2d × 2d block matrix directly loses accuracy when F has stable
//! modes: the e^{−FᵀT} block grows like e^{pT} while W(T) stays bounded. We therefore
//! evaluate (VL) by scaling and squaring *restricted to the bounded blocks*: on a step
//! h = T / 2^s with ν h ≤ 1/2, ν = max(‖F‖₁, ‖F‖∞), the Taylor series of the block exponential gives
//!
//! ```text
//! E(h) = Σ_k (Fh)^k / k!,    W(h) = Σ_k h^{k+1} / (k+1)! · M_k,
//! M_0 = Q,  M_{k+1} = Fᵀ M_k + M_k F      (M_k = d^k/dτ^k [e^{Fᵀτ} Q e^{Fτ}] at τ = 0),
//! ```
//!
//! each truncated where an a-priori bound of the remainder is below the round-off; squaring the
//! block matrix s times is exactly the doubling
//!
//! ```text
//! W(2h) = W(h) + E(h)ᵀ W(h) E(h),    E(2h) = E(h)².
//! ```
//!
//! Every term of the Taylor series and of the doubling is a congruence of Q, so the
//! result is accurate to a small multiple of the round-off relative to ‖W(T)‖.

use nalgebra::DMatrix;

use crate::error::DesignError;
use crate::expm::{check_finite, norm1};

/// Largest ‖F‖₁ h of the Taylor step.
const STEP_NORM: f64 = 0.5;
/// Safety cap on Taylor terms (with ν h ≤ 1/2 at most 19 terms reach the round-off).
const MAX_TERMS: usize = 40;
/// Truncation target of the Taylor series, 2⁻⁵⁵ (a quarter of the unit round-off).
const ROUNDOFF: f64 = 2.775_557_561_562_891_4e-17;

/// E(T) = e^{FT} and W(T) = ∫₀^T e^{Fᵀτ} Q e^{Fτ} dτ (equation VL above).
///
/// `f` is d × d, `q` is d × d symmetric, `t` ≥ 0 is the horizon. Returns `(E, W)`; W is
/// symmetrised.
pub fn exp_and_gramian(
    f: &DMatrix<f64>,
    q: &DMatrix<f64>,
    t: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DesignError> {
    let d = f.nrows();
    if f.ncols() != d {
        return Err(DesignError::Dimension {
            what: "F of the Gramian integral".into(),
            expected: "a square matrix".into(),
            found: format!("{}×{}", d, f.ncols()),
        });
    }
    if q.shape() != (d, d) {
        return Err(DesignError::Dimension {
            what: "Q of the Gramian integral".into(),
            expected: format!("{d}×{d}"),
            found: format!("{}×{}", q.nrows(), q.ncols()),
        });
    }
    if !(t.is_finite() && t >= 0.0) {
        return Err(DesignError::Parameter {
            name: "horizon T".into(),
            value: t,
            reason: "must be finite and ≥ 0".into(),
        });
    }
    check_finite("F", f)?;
    check_finite("Q", q)?;

    // ‖Fᵀ M + M F‖₁ ≤ 2 ν ‖M‖₁ with ν = max(‖F‖₁, ‖F‖∞).
    let nu = norm1(f).max(norm1(&f.transpose()));
    let s = if nu * t > STEP_NORM {
        ((nu * t) / STEP_NORM).log2().ceil() as i32
    } else {
        0
    };
    let h = t * 2f64.powi(-s);
    let x = nu * h; // ≤ 1/2

    // Taylor series on the step h, truncated by the a-priori bounds
    // ‖term_k(E)‖ ≤ x^k / k!  and  ‖term_k(W)‖ ≤ h ‖Q‖ (2x)^k / (k+1)!.
    let fh = f * h;
    let mut e = DMatrix::<f64>::identity(d, d);
    let mut term = DMatrix::<f64>::identity(d, d);
    let mut bound = 1.0;
    for k in 1..MAX_TERMS {
        bound *= x / k as f64;
        term = &term * &fh / k as f64;
        e += &term;
        if bound <= ROUNDOFF {
            break;
        }
    }
    let ft = f.transpose();
    let mut m = q.clone();
    let mut w = q * h;
    let mut coef = h; // h^{k+1} / (k+1)!
    let mut bound = 1.0;
    for k in 1..MAX_TERMS {
        bound *= 2.0 * x / (k + 1) as f64;
        m = &ft * &m + &m * f;
        coef *= h / (k + 1) as f64;
        w += &m * coef;
        if bound <= ROUNDOFF {
            break;
        }
    }

    // Doubling: W(2h) = W(h) + E(h)ᵀ W(h) E(h), E(2h) = E(h)².
    for _ in 0..s {
        let we = &w * &e;
        w += e.transpose() * we;
        e = &e * &e;
    }
    let w = (&w + w.transpose()) * 0.5;
    Ok((e, w))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_case_is_closed_form() {
        // F = a (1×1), Q = 1: W(T) = (e^{2aT} − 1) / (2a).
        for &(a, t) in &[(-1.5, 4.0), (-0.2, 30.0), (0.7, 3.0), (-40.0, 0.5)] {
            let f = DMatrix::from_element(1, 1, a);
            let q = DMatrix::from_element(1, 1, 1.0);
            let (e, w) = exp_and_gramian(&f, &q, t).unwrap();
            let exact = ((2.0 * a * t).exp() - 1.0) / (2.0 * a);
            assert!((w[(0, 0)] - exact).abs() <= 1e-14 * exact.abs(), "a = {a}");
            assert!((e[(0, 0)] - (a * t).exp()).abs() <= 1e-14 * (a * t).exp());
        }
    }

    #[test]
    fn double_integrator_is_polynomial() {
        // F = [[0, 1], [0, 0]], Q = e1 e1ᵀ: e^{Fτ} = [[1, τ], [0, 1]],
        // W = ∫ [[1, τ], [τ, τ²]] = [[T, T²/2], [T²/2, T³/3]].
        let f = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let q = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        let t = 7.5;
        let (_, w) = exp_and_gramian(&f, &q, t).unwrap();
        let exact = DMatrix::from_row_slice(2, 2, &[t, t * t / 2.0, t * t / 2.0, t.powi(3) / 3.0]);
        assert!((&w - &exact).abs().max() <= 1e-14 * exact.abs().max());
    }
}
