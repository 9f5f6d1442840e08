//! Checks of weighting matrices: symmetric positive (semi)definite.

use nalgebra::DMatrix;

use crate::error::DesignError;
use crate::expm::check_finite;

/// Relative tolerance of the symmetry test, |wᵢⱼ − wⱼᵢ| ≤ tol · max|w|.
const SYMMETRY_TOL: f64 = 1e-12;

/// Definiteness margin: eigenvalues within 10 n ε ‖W‖ of zero count as zero.
fn margin(w: &DMatrix<f64>) -> f64 {
    10.0 * w.nrows() as f64 * f64::EPSILON * w.abs().max()
}

fn check_square_symmetric(what: &str, w: &DMatrix<f64>, n: usize) -> Result<(), DesignError> {
    if w.shape() != (n, n) {
        return Err(DesignError::Dimension {
            what: what.into(),
            expected: format!("{n}×{n}"),
            found: format!("{}×{}", w.nrows(), w.ncols()),
        });
    }
    check_finite(what, w)?;
    let scale = w.abs().max();
    for i in 0..n {
        for j in (i + 1)..n {
            if (w[(i, j)] - w[(j, i)]).abs() > SYMMETRY_TOL * scale {
                return Err(DesignError::NotSymmetric {
                    what: what.into(),
                    row: i,
                    col: j,
                    a: w[(i, j)],
                    b: w[(j, i)],
                });
            }
        }
    }
    Ok(())
}

fn min_eigenvalue(w: &DMatrix<f64>) -> f64 {
    let sym = (w + w.transpose()) * 0.5;
    sym.symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// `w` is n × n, finite, symmetric and positive semidefinite.
pub fn check_psd(what: &str, w: &DMatrix<f64>, n: usize) -> Result<(), DesignError> {
    check_square_symmetric(what, w, n)?;
    let lam = min_eigenvalue(w);
    if lam < -margin(w) {
        return Err(DesignError::NotDefinite {
            what: what.into(),
            kind: "semidefinite",
            min_eigenvalue: lam,
        });
    }
    Ok(())
}

/// `w` is n × n, finite, symmetric and positive definite.
pub fn check_pd(what: &str, w: &DMatrix<f64>, n: usize) -> Result<(), DesignError> {
    check_square_symmetric(what, w, n)?;
    let lam = min_eigenvalue(w);
    if lam <= margin(w) {
        return Err(DesignError::NotDefinite {
            what: what.into(),
            kind: "definite",
            min_eigenvalue: lam,
        });
    }
    Ok(())
}
