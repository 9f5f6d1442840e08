//! Time integrators with dense output: adaptive Dormand–Prince 5(4) and fixed-step RK4.
//!
//! Both advance an ODE y' = f(t, y) one *accepted* step at a time from (t, y) up to, and
//! never beyond, a stop time (the next event, sample instant or the end of the run), and
//! then offer a continuous extension on the step just taken (for output points and for
//! locating switching instants). After a discontinuity the caller calls
//! [`Stepper::restart`]: the first-same-as-last stage is recomputed at the new state.

mod dopri5;
mod rk4;

pub use dopri5::Dopri5;
pub use rk4::Rk4;

/// The right-hand side of an ODE.
pub trait OdeRhs {
    /// dy/dt at (t, y) into `dy`.
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]);
}

/// Why a step could not be taken (a numerical outcome, not a data error).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepFailure {
    /// The adaptive step size fell below the floor 1e-12·max(1, |t|) s.
    StepSizeTooSmall { t: f64, h: f64 },
    /// The right-hand side or the new state was not finite.
    NonFinite { t: f64 },
}

/// Counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepStats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected (repeated) steps.
    pub rejected: usize,
}

/// One of the integrators (static dispatch).
#[derive(Debug, Clone)]
pub enum Stepper {
    Dopri5(Dopri5),
    Rk4(Rk4),
}

impl Stepper {
    /// Forget the stage carried over from the last step (after a discontinuity).
    pub fn restart(&mut self) {
        match self {
            Stepper::Dopri5(s) => s.restart(),
            Stepper::Rk4(s) => s.restart(),
        }
    }

    /// Take one accepted step from (t, y), ending at or before `t_stop`; returns the new
    /// time (exactly `t_stop` when the step reaches it).
    pub fn step(
        &mut self,
        f: &mut dyn OdeRhs,
        t: f64,
        y: &[f64],
        t_stop: f64,
    ) -> Result<f64, StepFailure> {
        match self {
            Stepper::Dopri5(s) => s.step(f, t, y, t_stop),
            Stepper::Rk4(s) => s.step(f, t, y, t_stop),
        }
    }

    /// State at the end of the last accepted step.
    pub fn y_new(&self) -> &[f64] {
        match self {
            Stepper::Dopri5(s) => s.y_new(),
            Stepper::Rk4(s) => s.y_new(),
        }
    }

    /// Continuous extension on the last accepted step, at t in [t_old, t_new].
    pub fn dense(&self, t: f64, out: &mut [f64]) {
        match self {
            Stepper::Dopri5(s) => s.dense(t, out),
            Stepper::Rk4(s) => s.dense(t, out),
        }
    }

    /// Counters.
    pub fn stats(&self) -> StepStats {
        match self {
            Stepper::Dopri5(s) => s.stats,
            Stepper::Rk4(s) => s.stats,
        }
    }
}

/// The smallest step accepted at time t.
#[inline]
pub(crate) fn h_floor(t: f64) -> f64 {
    1e-12 * t.abs().max(1.0)
}

/// Whether t is within rounding of t_stop (so the step should land on t_stop).
#[inline]
pub(crate) fn reaches(t: f64, t_stop: f64) -> bool {
    t >= t_stop - 1e-12 * t_stop.abs().max(1.0)
}
