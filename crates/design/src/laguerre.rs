//! Continuous-time Laguerre functions (L. Wang, *Model Predictive Control System Design
//! and Implementation Using MATLAB*, Springer 2009, §6.2).
//!
//! With a pole p > 0 [1/s] and N terms, the vector L(τ) = [l₁(τ) … l_N(τ)]ᵀ satisfies
//!
//! ```text
//! dL/dτ = Ap L,   L(0) = √(2p) · [1 … 1]ᵀ,   L(τ) = e^{Ap τ} L(0),
//! Ap = [[−p, 0, …, 0], [−2p, −p, …, 0], …, [−2p, …, −2p, −p]],
//! ```
//!
//! i.e. lᵢ(τ) = √(2p) e^{−pτ} L_{i−1}(2pτ) with L_k the Laguerre polynomials; the set is
//! orthonormal on [0, ∞): ∫₀^∞ L Lᵀ dτ = I.

use nalgebra::{DMatrix, DVector};

use crate::error::DesignError;
use crate::expm::expm;

/// A Laguerre basis with pole `p` [1/s] and `n` terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaguerreBasis {
    /// Pole (time-scaling factor) p > 0 [1/s].
    pub p: f64,
    /// Number of terms N ≥ 1.
    pub n: usize,
}

impl LaguerreBasis {
    /// A basis with pole `p` > 0 (finite) and `n` ≥ 1 terms.
    pub fn new(p: f64, n: usize) -> Result<Self, DesignError> {
        if !(p.is_finite() && p > 0.0) {
            return Err(DesignError::Parameter {
                name: "Laguerre pole p".into(),
                value: p,
                reason: "must be a finite positive number (1/s)".into(),
            });
        }
        if n == 0 {
            return Err(DesignError::Parameter {
                name: "number of Laguerre terms N".into(),
                value: 0.0,
                reason: "must be at least 1".into(),
            });
        }
        Ok(Self { p, n })
    }

    /// Ap (N × N): −p on the diagonal, −2p everywhere below it.
    pub fn ap(&self) -> DMatrix<f64> {
        let p = self.p;
        DMatrix::from_fn(self.n, self.n, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Equal => -p,
            std::cmp::Ordering::Greater => -2.0 * p,
            std::cmp::Ordering::Less => 0.0,
        })
    }

    /// L(0) = √(2p) · [1 … 1]ᵀ.
    pub fn l0(&self) -> DVector<f64> {
        DVector::from_element(self.n, (2.0 * self.p).sqrt())
    }

    /// L(τ) = e^{Ap τ} L(0) for a finite τ [s].
    pub fn l(&self, tau: f64) -> Result<DVector<f64>, DesignError> {
        check_tau(tau)?;
        Ok(expm(&(self.ap() * tau))? * self.l0())
    }

    /// ∫₀^τ L(s) ds = Ap⁻¹ (e^{Ap τ} − I) L(0), evaluated without the cancellation of
    /// e^{Ap τ} − I as the top-right block of exp([[Ap, L(0)], [0, 0]] τ).
    pub fn integral(&self, tau: f64) -> Result<DVector<f64>, DesignError> {
        check_tau(tau)?;
        let n = self.n;
        let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&self.ap());
        m.view_mut((0, n), (n, 1)).copy_from(&self.l0());
        let e = expm(&(m * tau))?;
        Ok(DVector::from_fn(n, |i, _| e[(i, n)]))
    }
}

fn check_tau(tau: f64) -> Result<(), DesignError> {
    if tau.is_finite() {
        Ok(())
    } else {
        Err(DesignError::Parameter {
            name: "time τ".into(),
            value: tau,
            reason: "must be finite".into(),
        })
    }
}
