//! Errors of the design computations.
//!
//! Bad data (wrong dimensions, a non-positive pole, a weight that is not definite) is a
//! [`DesignError`]; it is returned before any computation starts. A numerical failure of
//! a valid problem (a Riccati equation without a stabilizing solution, …) is also a
//! [`DesignError`], with a variant that says which.

/// An error of a gain design or analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A matrix or vector does not have the dimensions the problem needs.
    #[error("{what} has dimensions {found}, expected {expected}")]
    Dimension {
        what: String,
        expected: String,
        found: String,
    },
    /// A scalar parameter is out of its admissible range (or not finite).
    #[error("{name} = {value:?}: {reason}")]
    Parameter {
        name: String,
        value: f64,
        reason: String,
    },
    /// A setting of the constrained MPC's QP is out of range: which one, typed, so a
    /// caller can name its own key for it.
    #[error("{} = {value:?}: {reason}", field.name())]
    QpSetting {
        field: QpField,
        value: f64,
        reason: String,
    },
    /// A matrix entry is NaN or infinite.
    #[error("{what}[{row}][{col}] = {value} is not finite")]
    NonFinite {
        what: String,
        row: usize,
        col: usize,
        value: f64,
    },
    /// A weight is not symmetric.
    #[error("{what} is not symmetric: entry [{row}][{col}] = {a} but [{col}][{row}] = {b}")]
    NotSymmetric {
        what: String,
        row: usize,
        col: usize,
        a: f64,
        b: f64,
    },
    /// A weight is not positive (semi)definite; `min_eigenvalue` is its smallest eigenvalue.
    #[error("{what} is not positive {kind}: smallest eigenvalue {}", fmt_num(*min_eigenvalue))]
    NotDefinite {
        what: String,
        kind: &'static str,
        min_eigenvalue: f64,
    },
    /// (A, B) is not stabilizable: a mode with Re λ ≥ 0 cannot be moved by the input.
    #[error(
        "(A, B) is not stabilizable: the mode λ = {} is not controllable \
         (smallest singular value of [A − λI, B] = {sigma:.1e})",
        fmt_mode(*re, *im)
    )]
    NotStabilizable { re: f64, im: f64, sigma: f64 },
    /// The Riccati equation has no stabilizing solution or its solution failed a check.
    #[error("Riccati equation: {0}")]
    Riccati(String),
    /// An eigenvalue, factorisation or exponential computation did not succeed.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// A number for a message: plain when readable, scientific when very small or large.
pub fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-3..1e6).contains(&a) || !x.is_finite() {
        format!("{x}")
    } else {
        format!("{x:.3e}")
    }
}

/// A mode λ for a message: `re` for a real mode, `re ± |im|i` for a complex pair.
pub fn fmt_mode(re: f64, im: f64) -> String {
    if im == 0.0 {
        fmt_num(re)
    } else {
        format!("{} ± {}i", fmt_num(re), fmt_num(im.abs()))
    }
}

/// The settings of [`crate::QpSettings`], for [`DesignError::QpSetting`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpField {
    NPoints,
    Horizon,
    GeometricRatio,
    RateBoundLow,
    RateBoundHigh,
    SlackWeight,
    SlackTol,
    TolGapAbs,
    TolGapRel,
    TolFeas,
    MaxIter,
    TimeLimit,
    StateRows,
}

impl QpField {
    /// The setting in words (as the QP's own messages name it).
    pub fn name(self) -> &'static str {
        match self {
            QpField::NPoints => "QP sample points n_points",
            QpField::Horizon => "QP constraint window horizon",
            QpField::GeometricRatio => "geometric spacing ratio",
            QpField::RateBoundLow => "rate bound r_lo",
            QpField::RateBoundHigh => "rate bound r_hi",
            QpField::SlackWeight => "slack weight ρ",
            QpField::SlackTol => "slack tolerance",
            QpField::TolGapAbs => "Clarabel tol_gap_abs",
            QpField::TolGapRel => "Clarabel tol_gap_rel",
            QpField::TolFeas => "Clarabel tol_feas",
            QpField::MaxIter => "Clarabel max_iter",
            QpField::TimeLimit => "Clarabel time_limit",
            QpField::StateRows => "QP state_rows",
        }
    }
}
