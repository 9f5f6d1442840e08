//! The local stability along a run ([`crate::SimSettings::local_stability_dt`]): at the
//! first output row at or after each multiple of Δt_ls, the closed loop [ẋ; ẋc] =
//! F(x, xc) is linearized at the row's state by central differences
//! ([`super::linearize::FdWork`], the same Jacobian as [`super::closed_loop_jacobian`]'s
//! at the operating point) and decomposed ([`crate::analysis::modal_analysis`]).
//!
//! What F is at a row: the simulator's own right-hand side in the network phase active
//! at the row (the faulted network during a fault; at an event's two rows the left
//! limit's phase is the old one, the right limit's the new one) and with the limit modes
//! in force there — an exciter held at its ceiling has dEfd/dt ≡ 0, so its Efd row is
//! zero and the state is left out of the decomposition (a constant of the linearized
//! flow, it adds only λ = 0), and a limit not yet reached is free. A sampled-data law's held
//! values (its last sample's) are frozen: its Jacobian between samples. The sample is
//! the eigenvalue of the largest real part among the modes that are not the angle
//! reference or the frequency drift (|λ| ≥ [`crate::analysis::REFERENCE_TOLERANCE`]) and
//! its three largest participation factors. The right-hand side evaluations it takes
//! (2·(nx + nc) per sample) are not counted in the run's `rhs_evals`.

use nalgebra::DMatrix;

use crate::analysis::{ModalOptions, ModeKind, StateLabels, modal_analysis};
use crate::trajectory::LocalStability;

use super::closed_loop::ClosedLoop;
use super::linearize::FdWork;

/// Participation factors kept per sample.
pub const LOCAL_STABILITY_TOP: usize = 3;

/// The sampler of one run.
pub(super) struct LocalSampler {
    dt: f64,
    /// Index of the next multiple of Δt_ls to sample at.
    next_k: u64,
    labels: StateLabels,
    work: FdWork,
    jac: DMatrix<f64>,
}

impl LocalSampler {
    /// A sampler every `dt` [s] of the closed loop `cl`, from the first multiple of dt
    /// at or after `from` [s].
    pub(super) fn new(dt: f64, from: f64, cl: &ClosedLoop) -> Self {
        let mut labels = StateLabels::of_plant(&cl.model);
        let name = cl.controller.name().to_string();
        for k in 0..cl.controller.n_states() {
            labels.push_state(format!("{name}.xc{k}"));
        }
        let ny = labels.len();
        LocalSampler {
            dt,
            next_k: (from / dt - 1e-9).ceil().max(0.0) as u64,
            labels,
            work: FdWork::new(ny),
            jac: DMatrix::zeros(ny, ny),
        }
    }

    /// Whether the row at `t` [s] is due a sample.
    pub(super) fn due(&self, t: f64) -> bool {
        let next = self.next_k as f64 * self.dt;
        t >= next - 1e-9 * next.max(1.0)
    }

    /// The sample at the row (t, y), run row index `row`; the next one is due at the
    /// first multiple of Δt_ls after t. `cl`'s workspace is left at (t, y).
    pub(super) fn sample(
        &mut self,
        cl: &mut ClosedLoop,
        t: f64,
        y: &[f64],
        row: usize,
    ) -> LocalStability {
        let evals = cl.rhs_evals;
        self.work.jacobian(cl, t, y, &mut self.jac);
        cl.observe(t, y);
        cl.rhs_evals = evals;
        self.next_k = (t / self.dt + 1e-9).floor() as u64 + 1;
        let options = ModalOptions {
            top: LOCAL_STABILITY_TOP,
        };
        // A state whose derivative is identically 0 at this row (an exciter's Efd held
        // at its limit, a held lag) is a constant of the linearized flow: its row is
        // exactly zero and it adds only λ = 0. It is left out, so that the spectrum of
        // the moving states is decomposed (the repeated zeros would make it defective).
        let n = self.jac.nrows();
        let held: Vec<usize> = (0..n)
            .filter(|&i| (0..n).all(|j| self.jac[(i, j)] == 0.0))
            .collect();
        let (jac, labels) = if held.is_empty() {
            (
                std::borrow::Cow::Borrowed(&self.jac),
                std::borrow::Cow::Borrowed(&self.labels),
            )
        } else {
            let keep: Vec<usize> = (0..n).filter(|k| held.binary_search(k).is_err()).collect();
            let m = keep.len();
            let sub = DMatrix::from_fn(m, m, |i, j| self.jac[(keep[i], keep[j])]);
            (
                std::borrow::Cow::Owned(sub),
                std::borrow::Cow::Owned(self.labels.without(&held)),
            )
        };
        let (max_re, im, participation) = match modal_analysis(&jac, &labels, &options) {
            Ok(a) => a
                .modes
                .iter()
                .find(|m| m.kind != ModeKind::Reference)
                .map(|m| {
                    let p = m
                        .participation
                        .iter()
                        .map(|p| (p.state.clone(), p.p))
                        .collect();
                    (m.re, m.im, p)
                })
                .unwrap_or((f64::NAN, 0.0, Vec::new())),
            // No eigendecomposition (a defective Jacobian that is not the angle
            // reference's): the eigenvalues alone.
            Err(_) => crate::analysis::modes(&jac)
                .iter()
                .find(|m| m.kind != ModeKind::Reference)
                .map(|m| (m.re, m.im, Vec::new()))
                .unwrap_or((f64::NAN, 0.0, Vec::new())),
        };
        LocalStability {
            t,
            row,
            max_re,
            im,
            participation,
        }
    }
}
