//! The continuous feedback-linearizing controller ([`FblController`]: FBL-LQR or the
//! analytic FBL-MPC, with the guard and the anti-windup); what it reports is in
//! [`crate::diagnostics`].

use std::cell::RefCell;

use super::{FblCore, FblLaw, FblSettings, LieSource, Linearization, MAX_CONTROLLED};
use crate::diagnostics::{FblDiagnostics, FblMonitor, MachineFblDiagnostics, PaperVsExact};
use crate::lie_exact::LieDerivatives;
use excite_sim::ControllerDiagnostics;
use excite_sim::LimitState;
use excite_sim::SimError;
use excite_sim::model::PlantModel;
use excite_sim::{Controller, PlantView};

/// A feedback-linearizing controller: FBL-LQR or the analytic FBL-MPC.
#[derive(Debug)]
pub struct FblController {
    core: FblCore,
    law: FblLaw,
    anti_windup: bool,
    lin: RefCell<Linearization>,
    /// Step bookkeeping (the guard's memory, per-machine diagnostics).
    monitor: FblMonitor,
    paper_diag: Vec<PaperVsExact>,
    exact_scratch: LieDerivatives,
    /// A verdict-only run: the paper-vs-exact comparison (diagnostics alone) is skipped.
    verdict_only: bool,
}

/// Output of the law at one state (stack storage, m ≤ [`MAX_CONTROLLED`]).
struct LawOutput {
    vc: [f64; MAX_CONTROLLED],
    dv: [f64; MAX_CONTROLLED],
    frozen: [bool; MAX_CONTROLLED],
}

impl FblController {
    /// A controller with the given law on the plant's controlled machines.
    pub fn new(model: &PlantModel, settings: &FblSettings, law: FblLaw) -> Result<Self, SimError> {
        let core = FblCore::new(model, settings)?;
        let m = core.len();
        Ok(FblController {
            lin: RefCell::new(Linearization::new(m)),
            monitor: FblMonitor::new(core.names()),
            paper_diag: Vec::new(),
            exact_scratch: LieDerivatives::new(m),
            verdict_only: false,
            anti_windup: settings.anti_windup,
            core,
            law,
        })
    }

    /// The shared transform.
    pub fn core(&self) -> &FblCore {
        &self.core
    }
    /// The linear law.
    pub fn law(&self) -> FblLaw {
        self.law
    }
    /// Per-machine diagnostics so far.
    pub fn machine_diagnostics(&self) -> &[MachineFblDiagnostics] {
        &self.monitor.machines
    }
    /// Paper-versus-exact statistics so far (empty for the exact source).
    pub fn paper_vs_exact(&self) -> &[PaperVsExact] {
        &self.paper_diag
    }

    /// ṽ, Vc and dṽ/dt at the plant state, with the guard and the anti-windup.
    fn law_at(&self, plant: &PlantView, xc: &[f64], lin: &mut Linearization) -> LawOutput {
        self.core.linearize(plant, lin);
        let m = self.core.len();
        let mut v = [0.0; MAX_CONTROLLED];
        let mut out = LawOutput {
            vc: [0.0; MAX_CONTROLLED],
            dv: [0.0; MAX_CONTROLLED],
            frozen: [false; MAX_CONTROLLED],
        };
        match self.law {
            FblLaw::Lqr { k } => {
                for i in 0..m {
                    let z = lin.z[i];
                    v[i] = -(k[0] * z[0] + k[1] * z[1] + k[2] * z[2]);
                }
            }
            FblLaw::Mpc { k } => {
                for i in 0..m {
                    v[i] = xc[i];
                    let zz = lin.augmented(i, v[i]);
                    out.dv[i] = -(k[0] * zz[0] + k[1] * zz[1] + k[2] * zz[2] + k[3] * zz[3]);
                }
            }
        }
        lin.input(&v[..m], self.monitor.held_all(), &mut out.vc[..m]);
        if self.anti_windup && matches!(self.law, FblLaw::Mpc { .. }) {
            let mut dvc = [0.0; MAX_CONTROLLED];
            if lin.decoupled {
                for i in 0..m {
                    dvc[i] = out.dv[i] / lin.d(i, i);
                }
            } else if !lin.any_guarded() {
                lin.solve(&out.dv[..m], &mut dvc[..m]);
            }
            for i in 0..m {
                let pushes = match plant.limits[self.core.machines()[i]] {
                    LimitState::Free => false,
                    LimitState::AtUpper => dvc[i] > 0.0,
                    LimitState::AtLower => dvc[i] < 0.0,
                };
                if lin.guarded[i] || pushes {
                    out.dv[i] = 0.0;
                    out.frozen[i] = true;
                }
            }
        }
        out
    }

    fn typed_diagnostics(&self) -> ControllerDiagnostics {
        ControllerDiagnostics::typed(FblDiagnostics {
            law: self.law.name(),
            lie: self.core.lie(),
            omega_ref: self.core.omega_ref(),
            singular_ratio: self.core.singular_ratio(),
            anti_windup: self.anti_windup,
            machines: self.monitor.machines.clone(),
            paper_vs_exact: self.paper_diag.clone(),
            sampled: None,
        })
    }
}

impl Controller for FblController {
    fn name(&self) -> &str {
        self.law.name()
    }

    fn n_states(&self) -> usize {
        match self.law {
            FblLaw::Lqr { .. } => 0,
            FblLaw::Mpc { .. } => self.core.len(),
        }
    }

    fn initialize(&mut self, plant: &PlantView, xc: &mut [f64]) -> Result<(), SimError> {
        self.core.initialize(plant)?;
        xc.iter_mut().for_each(|v| *v = 0.0);
        self.monitor.reset(self.core.thresholds());
        self.paper_diag = if self.core.lie() == LieSource::Paper {
            self.core
                .names()
                .iter()
                .enumerate()
                .map(|(i, n)| PaperVsExact {
                    name: n.clone(),
                    lf2_raw_at_x0: self.core.paper_lf2_at_x0(i),
                    ..Default::default()
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(())
    }

    fn evaluate(&self, plant: &PlantView, xc: &[f64], vc: &mut [f64], dxc: &mut [f64]) {
        if !self.core.is_initialized() {
            // The simulator may observe the plant before `initialize`: no control yet.
            dxc.iter_mut().for_each(|d| *d = 0.0);
            return;
        }
        let mut lin = self.lin.borrow_mut();
        let out = self.law_at(plant, xc, &mut lin);
        for (i, &k) in self.core.machines().iter().enumerate() {
            vc[k] = out.vc[i];
        }
        if let FblLaw::Mpc { .. } = self.law {
            dxc[..self.core.len()].copy_from_slice(&out.dv[..self.core.len()]);
        }
    }

    fn on_step_accepted(&mut self, plant: &PlantView, xc: &[f64], dt: f64) {
        let m = self.core.len();
        let mut lin = std::mem::replace(self.lin.get_mut(), Linearization::new(0));
        let out = self.law_at(plant, xc, &mut lin);
        for i in 0..m {
            let k = self.core.machines()[i];
            self.monitor.step(
                i,
                lin.guarded[i],
                out.vc[i],
                plant.limits[k],
                out.frozen[i],
                dt,
            );
        }
        if self.core.lie() == LieSource::Paper && plant.model.differentiable() && !self.verdict_only
        {
            self.core.exact_lie(plant, &mut self.exact_scratch);
            let ex = &self.exact_scratch;
            for i in 0..m {
                let p = &mut self.paper_diag[i];
                p.lf2.add(lin.z[i][2], ex.lf2[i], dt);
                p.lf3.add(lin.a[i], ex.lf3[i], dt);
                p.lglf2.add(lin.d(i, i), ex.lglf2(i, i), dt);
            }
        }
        *self.lin.get_mut() = lin;
    }

    fn diagnostics(&self) -> ControllerDiagnostics {
        self.typed_diagnostics()
    }

    fn set_verdict_only(&mut self, on: bool) {
        self.verdict_only = on;
    }
}
