//! Non-windup limits of device blocks as hybrid modes (one copy of the logic for every
//! device, the Type-II field limit of [`super::type2`] included).
//!
//! Two kinds of limit (IEEE Std 421.5-2016, annex E):
//! - **non-windup lag** T·dx/dt = u − x with lo ≤ x ≤ hi: while held at hi the state
//!   stays at the bound (dx/dt = 0 for a constant bound) and is released as soon as the
//!   input u falls below it (no wind-up, no delay);
//! - **clamp** of an algebraic signal: y = min(max(u, lo), hi).
//!
//! Bounds may depend on the state of the network (DC1A: VRMAX·Vt). A lag held at such a
//! bound takes the bound as its value ([`Limited::value`]); its stored state is frozen
//! and reset to the bound when the mode changes ([`Limiter::switched`]), so the value is
//! continuous at every switching. Between switchings the right-hand side is smooth; the
//! simulator locates the switchings as roots of [`Limiter::guards`].
//!
//! A lag held at a moving bound b(t) stays held while its free dynamics would carry it
//! beyond the bound: at the upper bound while (u − b)/T ≥ db/dt, i.e. u ≥ b + T·db/dt
//! (the sliding mode along a falling ceiling), and symmetrically at the lower bound.
//! [`Limiter::release_hi`] and [`Limiter::release_lo`] are these input levels (the
//! bounds themselves for a constant bound or a clamp).

use crate::state::Scalar;

/// Where a limited signal is relative to its limits (the hybrid mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitState {
    /// Inside the limits.
    #[default]
    Free,
    /// Held at the upper limit while the input is at or beyond it.
    AtUpper,
    /// Held at the lower limit while the input is at or beyond it.
    AtLower,
}

/// Margin ε = 10⁻¹² max(1, |limit|) by which an input must leave a limit to release a
/// held signal (an input on the limit to within an ulp would otherwise release and
/// capture it again at every step).
#[inline]
pub fn release_margin(limit: f64) -> f64 {
    1e-12 * limit.abs().max(1.0)
}

/// Kind of a limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitKind {
    /// Non-windup lag on the device state with this index (in the device's block).
    Lag { state: usize },
    /// Clamp of an algebraic signal.
    Clamp,
}

/// The signals of one limit at an instant (f64): its input u, bounds and, for a lag, its
/// state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limiter {
    /// Lag or clamp.
    pub kind: LimitKind,
    /// The lag's state x (lag) or the unlimited signal u (clamp).
    pub x: f64,
    /// The input u: what the lag tracks, or the signal clamped.
    pub u: f64,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Input level below which a lag held at `lo` is released: lo + T·dlo/dt.
    pub release_lo: f64,
    /// Input level below which a lag held at `hi` is released: hi + T·dhi/dt.
    pub release_hi: f64,
}

impl Limiter {
    /// Switching functions (g₀, g₁) of mode `mode`; the mode changes when one crosses
    /// from < 0 to ≥ 0. Free: (x − hi, lo − x) — x the lag's state or the clamped signal;
    /// AtUpper: (r_hi − ε − u, −∞) — the input falls below the release level r_hi;
    /// AtLower: (u − r_lo − ε, −∞).
    #[inline]
    pub fn guards(&self, mode: LimitState) -> [f64; 2] {
        match mode {
            LimitState::Free => [self.x - self.hi, self.lo - self.x],
            LimitState::AtUpper => [
                self.release_hi - release_margin(self.hi) - self.u,
                f64::NEG_INFINITY,
            ],
            LimitState::AtLower => [
                self.u - self.release_lo - release_margin(self.lo),
                f64::NEG_INFINITY,
            ],
        }
    }

    /// The mode after guard `guard` (0 or 1) of mode `mode` crossed zero: Free → AtUpper
    /// (guard 0) or AtLower (guard 1); held → Free.
    #[inline]
    pub fn after_crossing(mode: LimitState, guard: usize) -> LimitState {
        match (mode, guard) {
            (LimitState::Free, 0) => LimitState::AtUpper,
            (LimitState::Free, _) => LimitState::AtLower,
            _ => LimitState::Free,
        }
    }

    /// The mode consistent with the signals (after a restart, e.g. a network switching):
    /// a held limit whose input has left its release level is released; a free one at or
    /// beyond a bound with the input beyond the release level is captured. Otherwise
    /// `mode`.
    #[inline]
    pub fn settled(&self, mode: LimitState) -> LimitState {
        match mode {
            LimitState::AtUpper if self.u < self.release_hi - release_margin(self.hi) => {
                LimitState::Free
            }
            LimitState::AtLower if self.u > self.release_lo + release_margin(self.lo) => {
                LimitState::Free
            }
            LimitState::Free if self.x >= self.hi && self.u > self.release_hi => {
                LimitState::AtUpper
            }
            LimitState::Free if self.x <= self.lo && self.u < self.release_lo => {
                LimitState::AtLower
            }
            m => m,
        }
    }

    /// The value the lag's state must take in mode `mode` at a switching (the bound when
    /// held or just released from a moving bound; None: keep the state). Clamps: None.
    #[inline]
    pub fn switched(&self, from: LimitState, to: LimitState) -> Option<f64> {
        if !matches!(self.kind, LimitKind::Lag { .. }) {
            return None;
        }
        let bound = |m| match m {
            LimitState::AtUpper => Some(self.hi),
            LimitState::AtLower => Some(self.lo),
            LimitState::Free => None,
        };
        bound(to).or(bound(from))
    }
}

/// Limited values for the scalar-generic equations.
pub struct Limited;

impl Limited {
    /// Value of a lag's output in `mode`: its state when free, the bound when held.
    #[inline]
    pub fn value<T: Scalar>(mode: LimitState, x: T, lo: T, hi: T) -> T {
        match mode {
            LimitState::Free => x,
            LimitState::AtUpper => hi,
            LimitState::AtLower => lo,
        }
    }

    /// Derivative of a lag T·dx/dt = u − x in `mode`: 0 while held.
    #[inline]
    pub fn lag<T: Scalar>(mode: LimitState, x: T, u: T, t: f64) -> T {
        match mode {
            LimitState::Free => (u - x) * (1.0 / t),
            _ => T::from(0.0),
        }
    }

    /// Value of a clamped signal in `mode`: u when free, the bound when held.
    #[inline]
    pub fn clamp<T: Scalar>(mode: LimitState, u: T, lo: f64, hi: f64) -> T {
        match mode {
            LimitState::Free => u,
            LimitState::AtUpper => T::from(hi),
            LimitState::AtLower => T::from(lo),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guards_switch_and_settle_like_a_non_windup_lag() {
        let at = |x: f64, u: f64| Limiter {
            kind: LimitKind::Lag { state: 0 },
            x,
            u,
            lo: -1.0,
            hi: 2.0,
            release_lo: -1.0,
            release_hi: 2.0,
        };
        // Free inside: both guards negative; beyond hi: the first is ≥ 0.
        assert!(
            at(0.5, 3.0)
                .guards(LimitState::Free)
                .iter()
                .all(|g| *g < 0.0)
        );
        assert!(at(2.0, 3.0).guards(LimitState::Free)[0] >= 0.0);
        assert_eq!(
            Limiter::after_crossing(LimitState::Free, 0),
            LimitState::AtUpper
        );
        assert_eq!(
            Limiter::after_crossing(LimitState::Free, 1),
            LimitState::AtLower
        );
        assert_eq!(
            Limiter::after_crossing(LimitState::AtUpper, 0),
            LimitState::Free
        );
        // Held: released once u < hi − ε, not on the bound itself.
        assert!(at(2.0, 2.0).guards(LimitState::AtUpper)[0] < 0.0);
        assert!(at(2.0, 1.9).guards(LimitState::AtUpper)[0] > 0.0);
        assert_eq!(
            at(2.0, 2.0).settled(LimitState::AtUpper),
            LimitState::AtUpper
        );
        assert_eq!(at(2.0, 1.9).settled(LimitState::AtUpper), LimitState::Free);
        assert_eq!(at(2.0, 2.5).settled(LimitState::Free), LimitState::AtUpper);
        assert_eq!(
            at(-1.0, -1.5).settled(LimitState::Free),
            LimitState::AtLower
        );
        assert_eq!(at(1.0, 5.0).settled(LimitState::Free), LimitState::Free);
        // The state is set to the bound when captured and when released.
        assert_eq!(
            at(2.1, 3.0).switched(LimitState::Free, LimitState::AtUpper),
            Some(2.0)
        );
        assert_eq!(
            at(7.0, 1.0).switched(LimitState::AtUpper, LimitState::Free),
            Some(2.0)
        );
        let clamp = Limiter {
            kind: LimitKind::Clamp,
            ..at(2.5, 2.5)
        };
        assert_eq!(clamp.switched(LimitState::Free, LimitState::AtUpper), None);
        assert_eq!(Limited::clamp(LimitState::AtUpper, 9.0f64, -1.0, 2.0), 2.0);
        assert_eq!(Limited::lag(LimitState::AtLower, 1.0f64, 5.0, 0.1), 0.0);
        // A ceiling falling at 3/s held by a lag with T = 0.1: the lag follows the
        // ceiling while (u − hi)/T ≥ −3, i.e. u ≥ hi − 0.3.
        let falling = Limiter {
            release_hi: 2.0 - 0.1 * 3.0,
            ..at(2.0, 1.9)
        };
        assert_eq!(falling.settled(LimitState::AtUpper), LimitState::AtUpper);
        assert!(falling.guards(LimitState::AtUpper)[0] < 0.0);
        let below = Limiter { u: 1.6, ..falling };
        assert_eq!(below.settled(LimitState::AtUpper), LimitState::Free);
        assert!(below.guards(LimitState::AtUpper)[0] > 0.0);
        // Free at the falling ceiling with u = hi − 0.2: the free lag falls at 2/s, slower
        // than the ceiling: captured.
        assert_eq!(
            Limiter { u: 1.8, ..falling }.settled(LimitState::Free),
            LimitState::AtUpper
        );
        assert!((Limited::lag(LimitState::Free, 1.0f64, 5.0, 0.1) - 40.0).abs() < 1e-12);
    }
}
