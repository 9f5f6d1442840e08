//! The switching functions (guards) of a run: their layout in the guard vector
//! ([`GuardLayout`], decoded into a [`Guard`]), their values at a state
//! (loss-of-synchronism guards of every machine, the two guards of every device limit
//! ([`crate::device::Limiter::guards`]) — the first-order exciters' field limits among
//! them), the test for a crossing over a step and the location of the crossing on the
//! dense output.

use crate::device::LimitState;
use crate::machine::MachineModel;

use super::LOSS_OF_SYNCHRONISM_ANGLE;
use super::closed_loop::ClosedLoop;

/// One switching function of the run. Each crosses from < 0 to ≥ 0 when its event
/// happens; −∞ where it cannot (a limit held, for its second guard; a machine already out
/// of step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Guard {
    /// Loss of synchronism of machine k: |δ_k − δ_COI| − π.
    Loss(usize),
    /// Guard `which` (0 or 1) of device limit j ([`crate::device::Limiter::guards`]).
    Device { limit: usize, which: usize },
}

/// Where each guard of n machines and m device limits stands in the guard vector g
/// (length n + 2m): `g[k]` is [`Guard::Loss`] of machine k, `g[n + 2j + w]`
/// [`Guard::Device`] (limit j, guard w). Encoding ([`Self::index`]) and decoding
/// ([`Self::guard`]) happen here only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct GuardLayout {
    machines: usize,
    limits: usize,
}

impl GuardLayout {
    /// The layout for `machines` machines and `limits` device limits.
    pub(super) fn new(machines: usize, limits: usize) -> Self {
        GuardLayout { machines, limits }
    }

    /// Length of the guard vector.
    pub(super) fn len(self) -> usize {
        self.machines + 2 * self.limits
    }

    /// Position of `guard` in the guard vector.
    #[inline]
    pub(super) fn index(self, guard: Guard) -> usize {
        match guard {
            Guard::Loss(k) => k,
            Guard::Device { limit, which } => self.machines + 2 * limit + which,
        }
    }

    /// The guard at position `i` of the guard vector (i < [`Self::len`]).
    #[inline]
    pub(super) fn guard(self, i: usize) -> Guard {
        debug_assert!(i < self.len(), "guard {i} of {}", self.len());
        let n = self.machines;
        if i < n {
            return Guard::Loss(i);
        }
        let j = i - n;
        Guard::Device {
            limit: j / 2,
            which: j % 2,
        }
    }
}

/// Whether a guard went from "inactive" (g < 0) to "active" (g ≥ 0) over a step, or
/// left the switching surface it started on (g = 0 → g > 0). The second case is the
/// exciter just released at its limit: Efd = Efd_max exactly makes its Free-mode guard
/// Efd − Efd_max zero at the start of the next step, and a command that turns back up
/// within that step must capture it again instead of letting Efd run past the limit.
pub(super) fn crossed(g_old: f64, g_new: f64) -> bool {
    (g_old < 0.0 && g_new >= 0.0) || (g_old == 0.0 && g_new > 0.0)
}

/// First time in (a, b] at which a guard is ≥ 0, given g(a) = fa ≤ 0 ≤ g(b) = fb
/// (Illinois; with g(a) = 0 the first step bisects). `guard_at(t)` is the guard's value
/// at t inside the step (dense output).
pub(super) fn locate(
    mut a: f64,
    mut b: f64,
    mut fa: f64,
    mut fb: f64,
    mut guard_at: impl FnMut(f64) -> f64,
) -> f64 {
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= 1e-12 * b.abs().max(1.0) {
            break;
        }
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let fc = guard_at(c);
        if fc >= 0.0 {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    b
}

impl ClosedLoop<'_> {
    /// Guard values at (t, y), laid out by [`GuardLayout`] (−∞ where not applicable).
    pub(super) fn guards(&mut self, t: f64, y: &[f64], g: &mut [f64]) {
        self.observe(t, y);
        self.guards_observed(y, g);
    }

    /// The reference of the loss-of-synchronism guards at the plant state x: the centre of
    /// inertia of the machines still in synchronism (once a machine slips, it no longer
    /// drags the reference of the others) and in service.
    fn loss_reference(&self, x: &[f64]) -> f64 {
        let tripped = &self.model.phase().tripped;
        let n = self.model.n_machines();
        crate::metrics::coi((0..n).filter(|&k| !self.lost[k] && !tripped[k]).map(|k| {
            (
                self.model.machine(k).data().h,
                x[self.model.layout().machines[k].delta],
            )
        }))
    }

    /// Machine k's loss-of-synchronism guard |δ_k − δ_COI| − π at x, δ_COI =
    /// [`Self::loss_reference`] (−∞ once lost or tripped).
    fn loss_guard_from(&self, k: usize, x: &[f64], coi: f64) -> f64 {
        if self.lost[k] || self.model.phase().tripped[k] {
            f64::NEG_INFINITY
        } else {
            (x[self.model.layout().machines[k].delta] - coi).abs() - LOSS_OF_SYNCHRONISM_ANGLE
        }
    }

    /// Guard `i` at the state y: a loss-of-synchronism guard from the angles alone (the
    /// value [`Self::guards`] gives, without observing the plant and the law), any other
    /// from [`Self::guards`] into the scratch `g`.
    pub(super) fn guard(&mut self, i: usize, t: f64, y: &[f64], g: &mut [f64]) -> f64 {
        if let Guard::Loss(k) = self.guard_layout.guard(i) {
            let x = &y[..self.nx];
            return self.loss_guard_from(k, x, self.loss_reference(x));
        }
        self.guards(t, y, g);
        g[i]
    }

    /// [`Self::guards`] from the quantities of the last evaluation, which must have been
    /// at (t, y) — e.g. the integrator's last stage, at the end of an accepted step.
    pub(super) fn guards_observed(&mut self, y: &[f64], g: &mut [f64]) {
        let n = self.model.n_machines();
        let at = self.guard_layout;
        let x = &y[..self.nx];
        let coi = self.loss_reference(x);
        for k in 0..n {
            g[at.index(Guard::Loss(k))] = self.loss_guard_from(k, x, coi);
        }
        // A held limit's release level depends on its bound's rate.
        let held = self.dev_modes.iter().any(|m| *m != LimitState::Free);
        self.update_vt_rates(x, held);
        for j in 0..self.dev_modes.len() {
            let (_, lim) =
                self.model
                    .device_limiter(j, x, &self.sol, &self.dev_modes, &self.dv_t, &self.vc);
            let [a, b] = lim.guards(self.dev_modes[j]);
            g[at.index(Guard::Device { limit: j, which: 0 })] = a;
            g[at.index(Guard::Device { limit: j, which: 1 })] = b;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Guard, GuardLayout};

    /// Every position decodes to a guard that encodes back to it, and every machine's
    /// and every limit's guards are there.
    #[test]
    fn layout_decodes_what_it_encodes() {
        for n in 0..5 {
            for m in 0..4 {
                let at = GuardLayout::new(n, m);
                assert_eq!(at.len(), n + 2 * m);
                for i in 0..at.len() {
                    assert_eq!(at.index(at.guard(i)), i);
                }
                for k in 0..n {
                    assert_eq!(at.guard(at.index(Guard::Loss(k))), Guard::Loss(k));
                }
                for limit in 0..m {
                    for which in 0..2 {
                        let g = Guard::Device { limit, which };
                        assert_eq!(at.guard(at.index(g)), g);
                    }
                }
            }
        }
    }
}
