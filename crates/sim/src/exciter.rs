//! First-order IEEE Type-II exciter with a non-windup field-voltage limit.
//!
//! TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt), Vt the terminal-bus voltage magnitude [pu],
//! Vc the supplementary control input [pu], Efd the field voltage [pu].
//!
//! Limit (non-windup, IEEE Std 421.5 "non-windup" lag): the state itself is held in
//! [Efd_min, Efd_max]. At the upper limit the derivative is 0 while the commanded field
//! voltage u = KA·(Vref + Vc − Vt) is ≥ Efd_max, and the state leaves the limit as soon
//! as u drops below it (no integrator wind-up, no delay). The simulator treats the
//! limit as a hybrid mode ([`LimitState`]) with exact switching instants located on
//! the integrator's dense output, so the right-hand side is smooth between switchings.
//! The generic (dual-number) plant equations omit the limit.

use crate::SimError;
use crate::machine::Scalar;

pub use crate::device::LimitState;
use crate::device::limiter::release_margin;

/// An initialised Type-II exciter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exciter {
    /// Regulator gain KA [pu/pu].
    pub k_a: f64,
    /// Time constant TA [s].
    pub t_a: f64,
    /// Voltage reference Vref [pu], from the initial equilibrium.
    pub v_ref: f64,
    /// Lower field-voltage limit [pu].
    pub efd_min: f64,
    /// Upper field-voltage limit [pu].
    pub efd_max: f64,
}

impl Exciter {
    /// Initialise at the equilibrium (Efd0, Vt0) with Vc = 0: Vref = Vt0 + Efd0/KA, so that
    /// dEfd/dt = 0. An Efd0 outside [efd_min, efd_max] is an error.
    pub fn initialize(
        machine: &str,
        k_a: f64,
        t_a: f64,
        efd0: f64,
        v_t0: f64,
        (efd_min, efd_max): (f64, f64),
    ) -> Result<Self, SimError> {
        if !(efd_min..=efd_max).contains(&efd0) {
            return Err(SimError::InitialFieldOutOfLimits {
                machine: machine.to_string(),
                efd: efd0,
                efd_min,
                efd_max,
            });
        }
        Ok(Exciter {
            k_a,
            t_a,
            v_ref: v_t0 + efd0 / k_a,
            efd_min,
            efd_max,
        })
    }

    /// Commanded field voltage u = KA·(Vref + Vc − Vt) [pu] (before the lag and the limit).
    #[inline]
    pub fn commanded<T: Scalar>(&self, v_t: T, v_c: T) -> T {
        (v_c - v_t + self.v_ref) * self.k_a
    }

    /// Unlimited derivative dEfd/dt = (u − Efd)/TA.
    #[inline]
    pub fn derivative<T: Scalar>(&self, efd: T, v_t: T, v_c: T) -> T {
        (self.commanded(v_t, v_c) - efd) * (1.0 / self.t_a)
    }

    /// Derivative with the non-windup limit in mode `mode`: 0 while held at a limit.
    #[inline]
    pub fn limited_derivative(&self, mode: LimitState, efd: f64, v_t: f64, v_c: f64) -> f64 {
        match mode {
            LimitState::Free => self.derivative(efd, v_t, v_c),
            LimitState::AtUpper | LimitState::AtLower => 0.0,
        }
    }

    /// The switching function of mode `mode`: the mode changes when it crosses from < 0
    /// to ≥ 0. Free: max(Efd − Efd_max, Efd_min − Efd) — the state reaches a limit;
    /// AtUpper: (Efd_max − ε) − u — the command falls below the limit; AtLower:
    /// u − (Efd_min + ε), with ε = [`release_margin`].
    /// Returns the guard values (upper, lower) for Free and (release, −∞) otherwise.
    #[inline]
    pub fn guards(&self, mode: LimitState, efd: f64, u: f64) -> [f64; 2] {
        match mode {
            LimitState::Free => [efd - self.efd_max, self.efd_min - efd],
            LimitState::AtUpper => [
                self.efd_max - release_margin(self.efd_max) - u,
                f64::NEG_INFINITY,
            ],
            LimitState::AtLower => [
                u - self.efd_min - release_margin(self.efd_min),
                f64::NEG_INFINITY,
            ],
        }
    }

    /// Whether an exciter held at a limit is released by the command u [pu]: u below
    /// Efd_max − ε (AtUpper) or above Efd_min + ε (AtLower); never for Free.
    #[inline]
    pub fn releases(&self, mode: LimitState, u: f64) -> bool {
        match mode {
            LimitState::Free => false,
            LimitState::AtUpper => u < self.efd_max - release_margin(self.efd_max),
            LimitState::AtLower => u > self.efd_min + release_margin(self.efd_min),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_reference_gives_zero_derivative() {
        let e = Exciter::initialize("G2", 6.2, 0.05, 2.3, 1.03, (-5.0, 5.0)).unwrap();
        assert!((e.v_ref - (1.03 + 2.3 / 6.2)).abs() < 1e-15);
        assert!(e.derivative(2.3f64, 1.03, 0.0).abs() < 1e-14);
        // A 0.01 pu drop of Vt raises the command by KA·0.01.
        assert!((e.derivative(2.3f64, 1.02, 0.0) - 6.2 * 0.01 / 0.05).abs() < 1e-12);
    }

    #[test]
    fn initial_field_outside_limits_is_an_error() {
        let e = Exciter::initialize("G7", 40.0, 0.02, 5.2, 1.0, (-5.0, 5.0)).unwrap_err();
        assert!(e.to_string().contains("G7"), "{e}");
        assert!(e.to_string().contains("5.2"), "{e}");
    }

    #[test]
    fn held_state_has_zero_derivative_and_guards_release() {
        let e = Exciter::initialize("G2", 10.0, 0.05, 2.0, 1.0, (-5.0, 5.0)).unwrap();
        assert_eq!(
            e.limited_derivative(LimitState::AtUpper, 5.0, 0.0, 0.0),
            0.0
        );
        // Command 10·(1.2 − 0) = 12 > 5: stays held (release guard < 0).
        let u = e.commanded(0.0, 0.0);
        assert!(e.guards(LimitState::AtUpper, 5.0, u)[0] < 0.0);
        // Command 10·(1.2 − 1.0) = 2 < 5: release guard ≥ 0.
        let u = e.commanded(1.0, 0.0);
        assert!(e.guards(LimitState::AtUpper, 5.0, u)[0] > 0.0);
        assert!(e.releases(LimitState::AtUpper, u));
        // A command on the limit to within an ulp holds the exciter (guard < 0, no
        // release); 10⁻¹¹ pu below it releases.
        for u in [5.0, 5.0 - f64::EPSILON * 5.0, 5.0 + f64::EPSILON * 5.0] {
            assert!(!e.releases(LimitState::AtUpper, u), "{u}");
            assert!(e.guards(LimitState::AtUpper, 5.0, u)[0] < 0.0, "{u}");
        }
        assert!(e.releases(LimitState::AtUpper, 5.0 - 1e-11));
        assert!(e.releases(LimitState::AtLower, -5.0 + 1e-11));
        assert!(!e.releases(LimitState::AtLower, -5.0));
        assert!(!e.releases(LimitState::Free, 0.0));
    }
}
