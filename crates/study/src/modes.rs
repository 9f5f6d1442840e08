//! Small-signal modes of a design's operating point with a controller (`excite modes`).
//!
//! The linearization point is the pre-disturbance equilibrium of the design's first case
//! (network phase 0: every case starts there; a design without cases uses the intact
//! system), field limits inactive.
//!
//! - The AVR alone: the exact plant Jacobian (forward-mode AD,
//!   [`excite_sim::analysis::jacobian`]).
//! - A continuous FBL law (`lqr`, `mpc` with `--sample-dt 0`): the closed loop [x; xc]
//!   by central differences ([`excite_sim::simulator::closed_loop_jacobian`]: the
//!   controllers are f64 only). The closed-loop modes that are the designed linear
//!   loop's poles (A − B K of the output chain, once per controlled machine: the
//!   [`crate::gains::GainDesign`]'s `lqr_cl` or `mpc_cl`) are marked `designed`; every
//!   other mode is `zero_dynamics_or_other` ([`excite_sim::analysis::match_design`],
//!   relative tolerance [`FBL_MATCH_TOLERANCE`]). With the exact Lie derivatives the
//!   transform linearizes the outputs exactly and the designed poles are found; with
//!   the paper's decentralized expressions the match can be partial: that is a finding,
//!   not an error.
//! - Any other continuous controller: the closed loop by central differences, without a
//!   design to match.
//! - A sampled-data law (`cmpc`, `mpc --sample-dt Δt`) has no continuous-time Jacobian:
//!   refused as bad input.

use excite_grid::Complex64;
use serde::Serialize;

use excite_sim::MachineModel as _;
use excite_sim::analysis::{
    self, DesignMatch, ModalAnalysis, ModalOptions, Mode, StateLabels, match_design,
};
use excite_sim::simulator::closed_loop_jacobian;

use crate::variant::{ControllerKind, Variant};
use crate::{Error, ScenarioOverrides, Study, sim_error};

/// Relative tolerance of the match of closed-loop modes to designed poles:
/// |λ − p| ≤ tolerance·max(1, |p|).
pub const FBL_MATCH_TOLERANCE: f64 = 1e-3;

/// How the Jacobian was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JacobianMethod {
    /// Forward-mode automatic differentiation of the plant (the AVR alone).
    Exact,
    /// Central differences of the closed loop (plant and controller).
    CentralDifferences,
}

impl JacobianMethod {
    /// In words, for a table's heading.
    pub fn describe(self) -> &'static str {
        match self {
            JacobianMethod::Exact => "exact plant Jacobian (automatic differentiation)",
            JacobianMethod::CentralDifferences => {
                "closed-loop Jacobian by central differences (the controller is f64 only)"
            }
        }
    }
}

/// The modes of a design's operating point with one controller.
#[derive(Debug, Clone, Serialize)]
pub struct ModeReport {
    /// The design's name.
    pub design: String,
    /// The case whose pre-disturbance equilibrium was linearized.
    pub case: String,
    /// The variant's label (`avr`, `lqr-paper`, `mpc-exact`, …).
    pub controller: String,
    /// How the Jacobian was obtained.
    pub jacobian: JacobianMethod,
    /// Number of states (plant and controller).
    pub n_states: usize,
    /// max |L·R − I| of the eigendecomposition.
    pub normalisation_residual: f64,
    /// κ₁(R) of the right eigenvectors.
    pub condition: f64,
    /// Set when the zero eigenvalue was defective and the modes were found in angles
    /// relative to this machine's, then lifted to the full state
    /// ([`excite_sim::analysis::ReferenceElimination`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceNote>,
    /// One per complex pair (Im λ > 0) and per real eigenvalue, least damped first.
    pub modes: Vec<Mode>,
    /// The match of the closed-loop modes to the designed poles (FBL laws only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fbl: Option<DesignMatch>,
}

/// How the defective zero eigenvalue was handled.
#[derive(Debug, Clone, Serialize)]
pub struct ReferenceNote {
    /// The reference machine of the relative angles.
    pub machine: String,
    /// Why the Jacobian itself had no full eigendecomposition.
    pub defect: String,
}

impl Study {
    /// The modes with `variant` at the first case's pre-disturbance equilibrium, the top
    /// [`analysis::DEFAULT_TOP`] participation factors per mode.
    pub fn modes(&self, variant: &Variant) -> Result<ModeReport, Error> {
        self.modes_with(variant, &ModalOptions::default())
    }

    /// [`Study::modes`] with the options of the modal analysis.
    pub fn modes_with(
        &self,
        variant: &Variant,
        options: &ModalOptions,
    ) -> Result<ModeReport, Error> {
        // The PSS is part of the plant: the modes of the system with the stabilizers.
        if variant.kind == ControllerKind::Pss {
            let mut r = self.pss()?.study.modes_with(&Variant::avr(), options)?;
            r.controller = variant.label();
            return Ok(r);
        }
        if let Some(dt) = variant.sampling.period() {
            return Err(Error::Input(format!(
                "--controller {}: a sampled-data law (Δt = {dt} s) has no continuous-time \
                 Jacobian; the modes need a continuous controller (avr, lqr, or mpc with \
                 --sample-dt 0)",
                variant.label()
            )));
        }
        let case = self.case_names().into_iter().next();
        let scenario = self.scenario(case.as_deref(), &ScenarioOverrides::default())?;
        let sim = self.simulation(&scenario)?;
        let context = format!(
            "{} / {} / {}",
            self.file.path.display(),
            scenario.name,
            variant.label()
        );
        let modal = |e: analysis::ModalError| Error::Runtime(format!("{context}: modes: {e}"));
        let (method, analysis, fbl, n_states): (_, ModalAnalysis, _, _) = match variant.kind {
            ControllerKind::Avr => {
                let a = analysis::plant_modes(sim.model(), sim.initial_state(), options)
                    .map_err(modal)?;
                (JacobianMethod::Exact, a, None, sim.model().n_states())
            }
            kind => {
                let mut controller = self.controller(variant, &sim)?;
                let lin = closed_loop_jacobian(&sim, controller.as_mut())
                    .map_err(|e| sim_error(&context, e))?;
                // The FBL laws: their controlled machines and designed loop poles.
                let design = match kind {
                    ControllerKind::Lqr => Some((&self.gains()?.lqr_cl.poles, false)),
                    ControllerKind::Mpc => Some((&self.gains()?.mpc_cl.poles, true)),
                    _ => None,
                };
                let machines: &[String] = match design {
                    Some(_) => &self.control()?.machines,
                    None => &[],
                };
                let mut labels = StateLabels::of_plant(sim.model());
                for (k, name) in lin.controller_states.iter().enumerate() {
                    labels.push_state(match design {
                        // The MPC's state is each controlled machine's ṽ.
                        Some((_, true)) if lin.controller_states.len() == machines.len() => {
                            format!("{}.v_tilde", machines[k])
                        }
                        _ => name.clone(),
                    });
                }
                let mut a =
                    analysis::modal_analysis(&lin.jacobian, &labels, options).map_err(modal)?;
                let fbl = design.map(|(poles, _)| {
                    let designed: Vec<Complex64> = machines
                        .iter()
                        .flat_map(|_| poles.iter())
                        .map(|p| Complex64::new(p.re, p.im))
                        .collect();
                    match_design(&mut a.modes, &designed, FBL_MATCH_TOLERANCE)
                });
                let n = lin.jacobian.nrows();
                (JacobianMethod::CentralDifferences, a, fbl, n)
            }
        };
        Ok(ModeReport {
            design: self.file.spec.name.clone(),
            case: scenario.name.clone(),
            controller: variant.label(),
            jacobian: method,
            n_states,
            normalisation_residual: analysis.eigen.residual,
            condition: analysis.eigen.condition,
            reference: analysis.reference.map(|r| ReferenceNote {
                machine: r.machine,
                defect: r.defect.to_string(),
            }),
            modes: analysis.modes,
            fbl,
        })
    }
}

/// One mode of an FBL design's zero dynamics ([`Study::zero_dynamics`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ZeroDynamicsMode {
    pub re: f64,
    pub im: f64,
    /// The states with the largest participation factors (`excite_sim::analysis::zero_dynamics`).
    pub participation: Vec<ZeroShare>,
}

/// A state's share of a zero-dynamics mode shape.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ZeroShare {
    pub state: String,
    pub share: f64,
}

/// The zero dynamics of a design's FBL output at the operating point.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ZeroDynamicsReport {
    pub design: String,
    pub case: String,
    pub controller: String,
    /// The controlled machines whose Δω are the outputs.
    pub machines: Vec<String>,
    /// The output of each machine: `Δω`, or `Δω + c·Δδ` (`speed_angle`, c in 1/s).
    pub output: String,
    /// n − 3m modes (a complex pair once, Im λ > 0), least stable first.
    pub zero_dynamics: Vec<ZeroDynamicsMode>,
}

impl Study {
    /// The zero dynamics of `variant`'s FBL output (the Δω of the controlled machines,
    /// relative degree 3) at the pre-disturbance equilibrium of the first case: the
    /// dynamics the law leaves free. Each mode keeps its `top` largest state shares.
    pub fn zero_dynamics(
        &self,
        variant: &Variant,
        top: usize,
    ) -> Result<ZeroDynamicsReport, Error> {
        if !variant.kind.is_fbl() {
            return Err(Error::Input(format!(
                "--zero-dynamics: `{}` is not a feedback-linearizing law (lqr, mpc, cmpc)",
                variant.label()
            )));
        }
        let case = self.case_names().into_iter().next();
        let scenario = self.scenario(case.as_deref(), &ScenarioOverrides::default())?;
        let sim = self.simulation(&scenario)?;
        let model = sim.model();
        let names = &self.control()?.machines;
        let machines: Vec<usize> = names
            .iter()
            .map(|n| {
                (0..model.n_machines())
                    .find(|&k| model.machine(k).data().name == *n)
                    .ok_or_else(|| Error::Input(format!("[control] machines: no machine `{n}`")))
            })
            .collect::<Result<_, _>>()?;
        let labels = StateLabels::of_plant(model);
        let modes = analysis::zero_dynamics_of(
            model,
            sim.initial_state(),
            &machines,
            variant.angle_gain,
            top,
        )
        .map_err(|e| {
            Error::Runtime(format!(
                "{} / {}: zero dynamics: {e}",
                self.file.path.display(),
                variant.label()
            ))
        })?;
        Ok(ZeroDynamicsReport {
            design: self.file.spec.name.clone(),
            case: scenario.name.clone(),
            controller: variant.label(),
            machines: names.clone(),
            output: match variant.output {
                excite_control::fbl::FblOutput::Speed => "Δω".into(),
                excite_control::fbl::FblOutput::SpeedAngle => {
                    format!("Δω + {}·Δδ", variant.angle_gain)
                }
            },
            zero_dynamics: modes
                .into_iter()
                .map(|m| ZeroDynamicsMode {
                    re: m.re,
                    im: m.im,
                    participation: m
                        .shape
                        .into_iter()
                        .map(|(k, share)| ZeroShare {
                            state: labels.name(k).to_string(),
                            share,
                        })
                        .collect(),
                })
                .collect(),
        })
    }
}
