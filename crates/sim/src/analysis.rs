//! Small-signal analysis of the plant: the exact Jacobian ∂f/∂x (forward-mode AD through
//! the scalar-generic right-hand side, Vc = 0, field limits not active) and its modes.

use nalgebra::DMatrix;
use num_dual::Dual64;
use serde::Serialize;

use crate::model::{NetworkSolution, PlantModel};

/// The Jacobian ∂f/∂x of the plant (active network phase) at x with Vc = 0: one Dual64
/// pass per column.
pub fn jacobian(model: &PlantModel, x: &[f64]) -> DMatrix<f64> {
    let n = x.len();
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

/// A mode (eigenvalue λ = σ + jω of the Jacobian).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mode {
    /// σ [1/s].
    pub re: f64,
    /// ω [rad/s].
    pub im: f64,
    /// Damping ratio ζ = −σ/|λ| (1 for λ = 0).
    pub zeta: f64,
    /// Frequency ω/2π [Hz].
    pub freq_hz: f64,
}

/// The modes of a Jacobian with ω ≥ 0 (one of each complex pair), least damped first
/// (largest σ first).
pub fn modes(jac: &DMatrix<f64>) -> Vec<Mode> {
    let mut out: Vec<Mode> = jac
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im >= 0.0)
        .map(|l| {
            let mag = l.norm();
            Mode {
                re: l.re,
                im: l.im,
                zeta: if mag > 0.0 { -l.re / mag } else { 1.0 },
                freq_hz: l.im / (2.0 * std::f64::consts::PI),
            }
        })
        .collect();
    out.sort_by(|a, b| b.re.total_cmp(&a.re));
    out
}
