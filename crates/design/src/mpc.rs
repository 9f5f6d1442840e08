//! Continuous-time Laguerre MPC gains (L. Wang 2009, ch. 6), MIMO: one Laguerre basis
//! (p_k, N_k) per input.
//!
//! On the augmented model X = [ẋm; y], Ẋ = A X + B u̇ (see [`LinearModel::augmented`]),
//! the input derivative over the horizon is u̇_k(τ) = L_k(τ)ᵀ η_k, so
//!
//! ```text
//! X(τ) = e^{Aτ} X(0) + φ(τ)ᵀ η,   φ(τ)ᵀ = ∫₀^τ e^{A(τ−s)} B L(s)ᵀ ds   (one block per input)
//! J = ∫₀^Tp Xᵀ Q X dτ + ηᵀ R_L η = ηᵀ Ω η + 2 ηᵀ Ψ X(0) + const,
//! Ω = ∫₀^Tp φ Q φᵀ dτ + R_L,   Ψ = ∫₀^Tp φ Q e^{Aτ} dτ,   R_L = blockdiag(r_k I_{N_k}),
//! η* = −Ω⁻¹ Ψ X(0),   u̇(0) = −K_mpc X,   K_mpc = blockdiag(L_k(0)ᵀ) Ω⁻¹ Ψ.
//! ```
//!
//! **Method (exact).** With L₀ = blockdiag(L_k(0)ᵀ) (m × ΣN) and A_p = blockdiag(A_{p,k}),
//!
//! ```text
//! F = [[A, B L₀], [0, A_pᵀ]],   e^{Fτ} = [[e^{Aτ}, φ(τ)ᵀ], [0, e^{A_pᵀ τ}]],
//! ```
//!
//! so [e^{Aτ}, φ(τ)ᵀ] = [I 0] e^{Fτ} and, with Q̂ = blockdiag(Q, 0),
//! W = ∫₀^Tp e^{Fᵀτ} Q̂ e^{Fτ} dτ holds Ψ (lower-left block) and Ω − R_L (lower-right).
//! W is the Van Loan integral computed by [`crate::integrals::exp_and_gramian`]
//! (Taylor step plus doubling, accurate to a few units of round-off).
//!
//! **Prediction at a point.** The same F gives the predicted state itself
//! ([`MpcGains::state_prediction`], used by the state constraints of [`crate::qp`]): the
//! top-right block of exp([[A, C], [0, D]] τ) is ∫₀^τ e^{A(τ−s)} C e^{Ds} ds (Van Loan,
//! IEEE TAC 23(3), 1978, Theorem 1), and with C = B L₀, D = A_pᵀ,
//! L₀ e^{A_pᵀ s} = blockdiag(L_k(0)ᵀ e^{A_{p,k}ᵀ s}) = blockdiag(L_k(s)ᵀ) = L(s)ᵀ because
//! L_k(s) = e^{A_{p,k} s} L_k(0), so
//!
//! ```text
//! X(τ) = e^{Aτ} X(0) + Φ(τ) η,   Φ(τ) = φ(τ)ᵀ = ∫₀^τ e^{A(τ−s)} B L(s)ᵀ ds,
//! e^{Fτ} = [[e^{Aτ}, Φ(τ)], [0, e^{A_pᵀτ}]]                                   (P)
//! ```
//!
//! where column block k of Φ (input k's N_k coefficients) is ∫₀^τ e^{A(τ−s)} b_k L_k(s)ᵀ ds
//! with b_k the k-th column of B.

use nalgebra::{DMatrix, DVector};

use crate::error::DesignError;
use crate::expm::expm;
use crate::integrals::exp_and_gramian;
use crate::laguerre::LaguerreBasis;
use crate::model::LinearModel;
use crate::weights::check_psd;

/// Laguerre CT-MPC design parameters (per input k = 1 … m).
#[derive(Debug, Clone, PartialEq)]
pub struct MpcDesign {
    /// Laguerre poles p_k > 0 [1/s], one per input.
    pub p: Vec<f64>,
    /// Numbers of Laguerre terms N_k ≥ 1, one per input.
    pub n: Vec<usize>,
    /// Prediction horizon Tp > 0 [s].
    pub tp: f64,
    /// State weight Q on the augmented state X = [ẋm; y], (n + q) × (n + q), symmetric
    /// positive semidefinite.
    pub q: DMatrix<f64>,
    /// Input-rate weights r_k > 0, one per input (R_L = blockdiag(r_k I_{N_k})).
    pub r: Vec<f64>,
}

impl MpcDesign {
    /// A design with output weighting Q = q_scale · CᵀC on the augmented model
    /// (C = [0, I] picks y out of X).
    pub fn output_weighted(
        model: &LinearModel,
        p: Vec<f64>,
        n: Vec<usize>,
        tp: f64,
        q_scale: f64,
        r: Vec<f64>,
    ) -> Self {
        let (_, _, c) = model.augmented();
        let q = c.transpose() * c * q_scale;
        Self { p, n, tp, q, r }
    }

    /// Check the design against the model: one (p, N, r) per input, p > 0, N ≥ 1,
    /// Tp > 0, r > 0 (all finite), Q of the augmented size, symmetric PSD.
    pub fn validate(&self, model: &LinearModel) -> Result<Vec<LaguerreBasis>, DesignError> {
        let m = model.n_inputs();
        for (what, len) in [
            ("Laguerre poles p", self.p.len()),
            ("Laguerre term counts N", self.n.len()),
            ("input-rate weights r", self.r.len()),
        ] {
            if len != m {
                return Err(DesignError::Dimension {
                    what: what.into(),
                    expected: format!("{m} (one per input)"),
                    found: len.to_string(),
                });
            }
        }
        if !(self.tp.is_finite() && self.tp > 0.0) {
            return Err(DesignError::Parameter {
                name: "prediction horizon Tp".into(),
                value: self.tp,
                reason: "must be a finite positive number of seconds".into(),
            });
        }
        for &r in &self.r {
            if !(r.is_finite() && r > 0.0) {
                return Err(DesignError::Parameter {
                    name: "input-rate weight r".into(),
                    value: r,
                    reason: "must be finite and positive (R positive definite)".into(),
                });
            }
        }
        check_psd("Q (augmented state weight)", &self.q, model.n_augmented())?;
        self.p
            .iter()
            .zip(&self.n)
            .map(|(&p, &n)| LaguerreBasis::new(p, n))
            .collect()
    }
}

/// The gains of a Laguerre CT-MPC design and the data of its prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcGains {
    /// Augmented A = [[Am, 0], [Cm, 0]], (n+q) × (n+q).
    pub a: DMatrix<f64>,
    /// Augmented B = [Bm; 0], (n+q) × m.
    pub b: DMatrix<f64>,
    /// Augmented C = [0, I], q × (n+q).
    pub c: DMatrix<f64>,
    /// L₀ = blockdiag(L_k(0)ᵀ), m × ΣN: u̇(0) = L₀ η.
    pub l0: DMatrix<f64>,
    /// Ω = ∫₀^Tp φ Q φᵀ dτ + R_L, ΣN × ΣN symmetric positive definite.
    pub omega: DMatrix<f64>,
    /// Ψ = ∫₀^Tp φ Q e^{Aτ} dτ, ΣN × (n+q).
    pub psi: DMatrix<f64>,
    /// K_mpc = L₀ Ω⁻¹ Ψ, m × (n+q): the receding-horizon law u̇ = −K_mpc X.
    pub k_mpc: DMatrix<f64>,
    /// The Laguerre basis of each input.
    pub bases: Vec<LaguerreBasis>,
    /// Prediction horizon Tp [s] of the design.
    pub tp: f64,
}

impl MpcGains {
    /// ΣN, the number of Laguerre coefficients η.
    pub fn n_eta(&self) -> usize {
        self.omega.nrows()
    }

    /// (e^{Aτ}, Φ(τ)) of the prediction X(τ) = e^{Aτ} X(0) + Φ(τ) η at τ ≥ 0: the blocks
    /// of e^{Fτ}, F = [[A, B L₀], [0, A_pᵀ]] (equation P of the module documentation),
    /// by the scaling-and-squaring Padé exponential [`crate::expm::expm`]. Φ(τ) is
    /// (n+q) × ΣN, its column block k belongs to input k.
    pub fn state_prediction(&self, tau: f64) -> Result<(DMatrix<f64>, DMatrix<f64>), DesignError> {
        if !(tau.is_finite() && tau >= 0.0) {
            return Err(DesignError::Parameter {
                name: "prediction time τ".into(),
                value: tau,
                reason: "must be finite and ≥ 0".into(),
            });
        }
        let na = self.a.nrows();
        let f = generator(&self.a, &self.b, &self.l0, &self.bases);
        let e = expm(&(f * tau))?;
        Ok((
            e.view((0, 0), (na, na)).into_owned(),
            e.view((0, na), (na, self.n_eta())).into_owned(),
        ))
    }

    /// The unconstrained optimum η* = −Ω⁻¹ Ψ X for an augmented state X.
    pub fn eta_unconstrained(&self, x: &DVector<f64>) -> Result<DVector<f64>, DesignError> {
        if x.len() != self.psi.ncols() {
            return Err(DesignError::Dimension {
                what: "augmented state X".into(),
                expected: self.psi.ncols().to_string(),
                found: x.len().to_string(),
            });
        }
        let chol = self.omega.clone().cholesky().ok_or_else(not_pd)?;
        Ok(-chol.solve(&(&self.psi * x)))
    }
}

/// F = [[A, B L₀], [0, A_pᵀ]] with A_p = blockdiag(A_{p,k}) (module documentation).
fn generator(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    l0: &DMatrix<f64>,
    bases: &[LaguerreBasis],
) -> DMatrix<f64> {
    let na = a.nrows();
    let n_eta = l0.ncols();
    let mut ap = DMatrix::<f64>::zeros(n_eta, n_eta);
    let mut off = 0;
    for basis in bases {
        let nk = basis.n;
        ap.view_mut((off, off), (nk, nk)).copy_from(&basis.ap());
        off += nk;
    }
    let d = na + n_eta;
    let mut f = DMatrix::<f64>::zeros(d, d);
    f.view_mut((0, 0), (na, na)).copy_from(a);
    f.view_mut((0, na), (na, n_eta)).copy_from(&(b * l0));
    f.view_mut((na, na), (n_eta, n_eta))
        .copy_from(&ap.transpose());
    f
}

fn not_pd() -> DesignError {
    DesignError::Numerical("Ω is not numerically positive definite".into())
}

/// Laguerre CT-MPC gains of `model` for `design` (see the module documentation).
pub fn design_mpc(model: &LinearModel, design: &MpcDesign) -> Result<MpcGains, DesignError> {
    let bases = design.validate(model)?;
    let (a, b, c) = model.augmented();
    let na = model.n_augmented();
    let m = model.n_inputs();
    let n_eta: usize = design.n.iter().sum();

    // L₀ = blockdiag(L_k(0)ᵀ).
    let mut l0 = DMatrix::<f64>::zeros(m, n_eta);
    let mut off = 0;
    for (k, basis) in bases.iter().enumerate() {
        let nk = basis.n;
        l0.view_mut((k, off), (1, nk))
            .copy_from(&basis.l0().transpose());
        off += nk;
    }

    // F = [[A, B L₀], [0, A_pᵀ]], Q̂ = blockdiag(Q, 0).
    let d = na + n_eta;
    let f = generator(&a, &b, &l0, &bases);
    let mut q_hat = DMatrix::<f64>::zeros(d, d);
    q_hat.view_mut((0, 0), (na, na)).copy_from(&design.q);

    let (_, w) = exp_and_gramian(&f, &q_hat, design.tp)?;
    let psi = w.view((na, 0), (n_eta, na)).into_owned();
    let mut omega = w.view((na, na), (n_eta, n_eta)).into_owned();
    let mut off = 0;
    for (basis, &r) in bases.iter().zip(&design.r) {
        for i in off..off + basis.n {
            omega[(i, i)] += r;
        }
        off += basis.n;
    }

    let chol = omega.clone().cholesky().ok_or_else(not_pd)?;
    let k_mpc = &l0 * chol.solve(&psi);
    Ok(MpcGains {
        a,
        b,
        c,
        l0,
        omega,
        psi,
        k_mpc,
        bases,
        tp: design.tp,
    })
}
