//! The linear model of a controlled subsystem and its integrator-augmented form.

use nalgebra::DMatrix;

use crate::error::DesignError;
use crate::expm::check_finite;

/// ẋm = Am xm + Bm u, y = Cm xm, with n states, m inputs and q outputs.
///
/// For the feedback-linearized excitation loop xm = z̃ = [Δω, L_f Δω, L_f² Δω]
/// (rad/s, rad/s², rad/s³), u = ṽ (the new input, rad/s³) and y = Δω (rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    /// Am, n × n.
    pub am: DMatrix<f64>,
    /// Bm, n × m.
    pub bm: DMatrix<f64>,
    /// Cm, q × n.
    pub cm: DMatrix<f64>,
}

impl LinearModel {
    /// A model with consistent dimensions (n, m, q ≥ 1) and finite entries.
    pub fn new(am: DMatrix<f64>, bm: DMatrix<f64>, cm: DMatrix<f64>) -> Result<Self, DesignError> {
        let n = am.nrows();
        if n == 0 || am.ncols() != n {
            return Err(DesignError::Dimension {
                what: "Am".into(),
                expected: "a non-empty square matrix".into(),
                found: format!("{}×{}", am.nrows(), am.ncols()),
            });
        }
        if bm.nrows() != n || bm.ncols() == 0 {
            return Err(DesignError::Dimension {
                what: "Bm".into(),
                expected: format!("{n}×m with m ≥ 1 (n = rows of Am)"),
                found: format!("{}×{}", bm.nrows(), bm.ncols()),
            });
        }
        if cm.ncols() != n || cm.nrows() == 0 {
            return Err(DesignError::Dimension {
                what: "Cm".into(),
                expected: format!("q×{n} with q ≥ 1 (n = rows of Am)"),
                found: format!("{}×{}", cm.nrows(), cm.ncols()),
            });
        }
        check_finite("Am", &am)?;
        check_finite("Bm", &bm)?;
        check_finite("Cm", &cm)?;
        Ok(Self { am, bm, cm })
    }

    /// The paper's linearized subsystem: a chain of three integrators with output Δω,
    /// Am = [[0,1,0],[0,0,1],[0,0,0]], Bm = [0,0,1]ᵀ, Cm = [1,0,0].
    pub fn triple_integrator() -> Self {
        let am = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let bm = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, 1.0]);
        let cm = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
        Self { am, bm, cm }
    }

    /// Number of states n.
    pub fn n_states(&self) -> usize {
        self.am.nrows()
    }
    /// Number of inputs m.
    pub fn n_inputs(&self) -> usize {
        self.bm.ncols()
    }
    /// Number of outputs q.
    pub fn n_outputs(&self) -> usize {
        self.cm.nrows()
    }
    /// Dimension n + q of the augmented state X = [ẋm; y].
    pub fn n_augmented(&self) -> usize {
        self.n_states() + self.n_outputs()
    }

    /// The integrator-augmented model (Wang 2009, §6.3) with state X = [ẋm; y] and
    /// input u̇: A = [[Am, 0], [Cm, 0]], B = [Bm; 0], C = [0, I]. Returns (A, B, C).
    pub fn augmented(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (n, m, q) = (self.n_states(), self.n_inputs(), self.n_outputs());
        let na = n + q;
        let mut a = DMatrix::<f64>::zeros(na, na);
        a.view_mut((0, 0), (n, n)).copy_from(&self.am);
        a.view_mut((n, 0), (q, n)).copy_from(&self.cm);
        let mut b = DMatrix::<f64>::zeros(na, m);
        b.view_mut((0, 0), (n, m)).copy_from(&self.bm);
        let mut c = DMatrix::<f64>::zeros(q, na);
        c.view_mut((0, n), (q, q)).fill_with_identity();
        (a, b, c)
    }
}
