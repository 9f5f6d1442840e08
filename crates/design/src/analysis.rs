//! Closed-loop analysis: poles of A − B K, their damping and natural frequency, and a
//! stability verdict.

use nalgebra::{DMatrix, Schur};

use crate::error::DesignError;
use crate::expm::check_finite;

/// Iteration cap of the real Schur decomposition.
const SCHUR_MAX_ITER: usize = 10_000;

/// A pole λ = re + j·im [1/s] with ωn = |λ| [rad/s] and ζ = −re / |λ|.
///
/// A real pole has ζ = ±1 (−1 when unstable); the pole at the origin has ζ = 0, ωn = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pole {
    pub re: f64,
    pub im: f64,
    /// Damping ratio ζ = −re / |λ|.
    pub zeta: f64,
    /// Natural frequency ωn = |λ| [rad/s].
    pub omega_n: f64,
}

impl Pole {
    /// The pole re + j·im.
    pub fn new(re: f64, im: f64) -> Self {
        let omega_n = re.hypot(im);
        let zeta = if omega_n > 0.0 { -re / omega_n } else { 0.0 };
        Self {
            re,
            im,
            zeta,
            omega_n,
        }
    }
}

/// Stability of a set of closed-loop poles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stability {
    /// Every pole has Re λ < −tol; `abscissa` = max Re λ [1/s].
    Stable { abscissa: f64 },
    /// The rightmost pole lies within ±tol of the imaginary axis.
    Marginal { abscissa: f64 },
    /// Some pole has Re λ > tol.
    Unstable { abscissa: f64 },
}

impl Stability {
    /// Verdict for `poles`; poles with |Re λ| ≤ `tol` count as on the imaginary axis.
    pub fn of(poles: &[Pole], tol: f64) -> Self {
        let abscissa = poles.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max);
        if abscissa < -tol {
            Stability::Stable { abscissa }
        } else if abscissa <= tol {
            Stability::Marginal { abscissa }
        } else {
            Stability::Unstable { abscissa }
        }
    }

    /// Verdict with the default tolerance 1e-9 · max(1, max ωn).
    pub fn of_poles(poles: &[Pole]) -> Self {
        let scale = poles.iter().map(|p| p.omega_n).fold(1.0, f64::max);
        Self::of(poles, 1e-9 * scale)
    }

    /// Whether the verdict is `Stable`.
    pub fn is_stable(&self) -> bool {
        matches!(self, Stability::Stable { .. })
    }
}

impl std::fmt::Display for Stability {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stability::Stable { abscissa } => {
                write!(f, "stable (slowest pole Re λ = {abscissa:.6} 1/s)")
            }
            Stability::Marginal { abscissa } => {
                write!(f, "marginally stable (Re λ = {abscissa:.3e} 1/s)")
            }
            Stability::Unstable { abscissa } => {
                write!(f, "UNSTABLE (Re λ = {abscissa:.6} 1/s)")
            }
        }
    }
}

/// Eigenvalues of a square finite matrix as poles, sorted by decreasing real part, then
/// decreasing imaginary part (the slowest pole first, +j before −j).
pub fn poles(m: &DMatrix<f64>) -> Result<Vec<Pole>, DesignError> {
    let n = m.nrows();
    if m.ncols() != n {
        return Err(DesignError::Dimension {
            what: "closed-loop matrix".into(),
            expected: "a square matrix".into(),
            found: format!("{}×{}", n, m.ncols()),
        });
    }
    check_finite("closed-loop matrix", m)?;
    if n == 0 {
        return Ok(Vec::new());
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, SCHUR_MAX_ITER).ok_or_else(|| {
        DesignError::Numerical("the Schur decomposition (eigenvalues) did not converge".into())
    })?;
    let mut out: Vec<Pole> = schur
        .complex_eigenvalues()
        .iter()
        .map(|z| Pole::new(z.re, z.im))
        .collect();
    out.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
    Ok(out)
}

/// Poles of A − B K (A n × n, B n × m, K m × n).
pub fn closed_loop_poles(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
) -> Result<Vec<Pole>, DesignError> {
    let n = a.nrows();
    if b.nrows() != n || k.shape() != (b.ncols(), n) {
        return Err(DesignError::Dimension {
            what: "(A, B, K)".into(),
            expected: format!("A n×n, B n×m, K m×n with n = {n}, m = {}", b.ncols()),
            found: format!(
                "A {}×{}, B {}×{}, K {}×{}",
                a.nrows(),
                a.ncols(),
                b.nrows(),
                b.ncols(),
                k.nrows(),
                k.ncols()
            ),
        });
    }
    poles(&(a - b * k))
}

/// Poles of A − B K with their stability verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoop {
    pub poles: Vec<Pole>,
    pub stability: Stability,
}

/// Closed-loop poles and verdict of A − B K.
pub fn analyse(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
) -> Result<ClosedLoop, DesignError> {
    let poles = closed_loop_poles(a, b, k)?;
    let stability = Stability::of_poles(&poles);
    Ok(ClosedLoop { poles, stability })
}
