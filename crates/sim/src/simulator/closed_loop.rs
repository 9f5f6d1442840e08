//! The closed loop the integrator evaluates: plant and controller as one ODE on
//! `[x; xc]` with its workspace (network solution, measurements, Vc), the limit modes and
//! loss flags it runs under, the controller's view of the plant, and the settling of the
//! limit modes after a restart.

use crate::control::{Controller, PlantView};
use crate::device::LimitState;
use crate::integrate::OdeRhs;
use crate::model::{Measurement, NetworkSolution, PlantModel, VtRates};

use super::guards::GuardLayout;

/// The closed loop as an ODE, with its workspace.
pub(super) struct ClosedLoop<'c> {
    pub(super) model: PlantModel,
    pub(super) controller: &'c mut dyn Controller,
    /// Per machine: the mode of its exciter's field limit ([`PlantModel::field_limit`];
    /// Free without one), what controllers see ([`PlantView::limits`]): a copy of
    /// `dev_modes`, kept by [`Self::sync_field_modes`].
    pub(super) modes: Vec<LimitState>,
    /// Modes of the device limits ([`PlantModel::device_limiter`]).
    pub(super) dev_modes: Vec<LimitState>,
    /// Per machine: [`PlantModel::field_limit`].
    field_limits: Vec<Option<usize>>,
    pub(super) lost: Vec<bool>,
    /// Where each switching function stands in the guard vector.
    pub(super) guard_layout: GuardLayout,
    pub(super) nx: usize,
    pub(super) sol: NetworkSolution<f64>,
    pub(super) meas: Vec<Measurement>,
    pub(super) vc: Vec<f64>,
    /// Stabilizer signals Vs per machine (0 without a stabilizer).
    pub(super) vs: Vec<f64>,
    /// dVt/dt per machine [pu/s], for limits whose bounds move with Vt (current only
    /// after [`Self::update_vt_rates`]).
    pub(super) dv_t: Vec<f64>,
    vt_rates: VtRates,
    dxc_scratch: Vec<f64>,
    pub(super) rhs_evals: usize,
    pub(super) aux_evals: usize,
}

impl<'c> ClosedLoop<'c> {
    /// The closed loop of `model` (all exciters free, every machine in step) and
    /// `controller`.
    pub(super) fn new(model: PlantModel, controller: &'c mut dyn Controller) -> Self {
        let n = model.n_machines();
        let nx = model.n_states();
        let nc = controller.n_states();
        let n_limits = model.n_device_limits();
        let vt_rates = VtRates::new(&model);
        let field_limits = (0..n).map(|k| model.field_limit(k)).collect();
        ClosedLoop {
            field_limits,
            model,
            controller,
            modes: vec![LimitState::Free; n],
            dev_modes: vec![LimitState::Free; n_limits],
            lost: vec![false; n],
            guard_layout: GuardLayout::new(n, n_limits),
            nx,
            sol: NetworkSolution::new(n),
            meas: vec![Measurement::default(); n],
            vc: vec![0.0; n],
            vs: vec![0.0; n],
            dv_t: vec![0.0; n],
            vt_rates,
            dxc_scratch: vec![0.0; nc],
            rhs_evals: 0,
            aux_evals: 0,
        }
    }
}

impl ClosedLoop<'_> {
    /// Network solution, measurements and the controller's Vc at (t, y); the controller
    /// state derivatives go to `dxc`.
    #[inline]
    fn observe_into(&mut self, t: f64, y: &[f64], dxc: &mut [f64]) {
        let (x, xc) = y.split_at(self.nx);
        self.model.solve_network(x, &mut self.sol);
        self.model.measure(x, &self.sol, &mut self.meas);
        for k in 0..self.vs.len() {
            self.vs[k] = self
                .model
                .stabilizer_signal(k, x, &self.sol, &self.dev_modes);
        }
        self.vc.fill(0.0);
        let view = PlantView {
            t,
            x,
            meas: &self.meas,
            model: &self.model,
            limits: &self.modes,
        };
        self.controller.evaluate(&view, xc, &mut self.vc, dxc);
    }

    /// The network solution and the measurements at y without the control law (the
    /// output rows of a verdict-only run: [`crate::SimSettings::verdict_only`]); Vc reads
    /// 0. Nothing of the loop reads `vc` or `vs` before observing again.
    pub(super) fn observe_plant(&mut self, y: &[f64]) {
        self.aux_evals += 1;
        let x = &y[..self.nx];
        self.model.solve_network(x, &mut self.sol);
        self.model.measure(x, &self.sol, &mut self.meas);
        self.vc.fill(0.0);
    }

    pub(super) fn observe(&mut self, t: f64, y: &[f64]) {
        self.aux_evals += 1;
        let mut scratch = std::mem::take(&mut self.dxc_scratch);
        self.observe_into(t, y, &mut scratch);
        self.dxc_scratch = scratch;
    }

    /// Copy the field-limit modes out of the device limit modes (after they changed).
    pub(super) fn sync_field_modes(&mut self) {
        for (m, j) in self.modes.iter_mut().zip(&self.field_limits) {
            if let Some(j) = j {
                *m = self.dev_modes[*j];
            }
        }
    }

    /// dVt/dt at the plant state x into `self.dv_t`, if a device limit has a bound that
    /// moves with Vt and `needed`.
    pub(super) fn update_vt_rates(&mut self, x: &[f64], needed: bool) {
        if needed && self.model.has_moving_bounds() {
            self.model
                .terminal_voltage_rates(x, &mut self.vt_rates, &mut self.dv_t);
        }
    }

    /// Make the limit modes consistent with the state at (t, y) (after a restart):
    /// release a held limit whose input has left it, capture a free one that sits on a
    /// limit with the input beyond it ([`crate::device::Limiter::settled`]). Returns the
    /// number of switchings.
    pub(super) fn settle_modes(&mut self, t: f64, y: &mut [f64]) -> usize {
        let mut switched = 0;
        for _ in 0..4 {
            self.observe(t, y);
            let mut changed = false;
            if !self.dev_modes.is_empty() {
                let x = &y[..self.nx];
                self.update_vt_rates(x, true);
            }
            for j in 0..self.dev_modes.len() {
                let x = &y[..self.nx];
                let (i, lim) = self.model.device_limiter(
                    j,
                    x,
                    &self.sol,
                    &self.dev_modes,
                    &self.dv_t,
                    &self.vc,
                );
                let new = lim.settled(self.dev_modes[j]);
                if new != self.dev_modes[j] {
                    if let (Some(v), crate::device::LimitKind::Lag { state }) =
                        (lim.switched(self.dev_modes[j], new), lim.kind)
                    {
                        y[self.model.devices()[i].offset + state] = v;
                    }
                    self.dev_modes[j] = new;
                    changed = true;
                    switched += 1;
                }
            }
            self.sync_field_modes();
            if !changed {
                break;
            }
        }
        switched
    }

    /// View of the plant at (t, y) for controller calls.
    pub(super) fn with_view<R>(
        &mut self,
        t: f64,
        y: &mut [f64],
        f: impl FnOnce(&mut dyn Controller, &PlantView, &mut [f64]) -> R,
    ) -> R {
        self.observe(t, y);
        self.with_observed_view(t, y, f)
    }

    /// [`Self::with_view`] when `self.meas` already holds the measurements at (t, y).
    pub(super) fn with_observed_view<R>(
        &mut self,
        t: f64,
        y: &mut [f64],
        f: impl FnOnce(&mut dyn Controller, &PlantView, &mut [f64]) -> R,
    ) -> R {
        let (x, xc) = y.split_at_mut(self.nx);
        let view = PlantView {
            t,
            x,
            meas: &self.meas,
            model: &self.model,
            limits: &self.modes,
        };
        f(&mut *self.controller, &view, xc)
    }
}

impl OdeRhs for ClosedLoop<'_> {
    #[inline]
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.rhs_evals += 1;
        let nx = self.nx;
        let (dx, dxc) = dy.split_at_mut(nx);
        self.observe_into(t, y, dxc);
        self.model
            .derivatives_in(&y[..nx], &self.sol, &self.vc, &self.dev_modes, dx);
    }
}
