//! The shared linearizing transform: [`FblCore`] (Lie derivatives from the chosen
//! source, the deviation offsets of the paper law, the singularity guard) and its value
//! at one state, [`Linearization`] (z̃, a, D, det D, the guard flags, the input (L1)).

use std::cell::RefCell;

use super::lu::lu_det_solve;
use super::{FblOutput, FblSettings, LieSource, MAX_CONTROLLED, SpeedReference};
use crate::lie_exact::{ExactLie, LieDerivatives};
use crate::lie_paper::{PaperParams, local_drift, paper_lie};
use excite_sim::PlantView;
use excite_sim::SimError;
use excite_sim::machine::MachineModel;
use excite_sim::model::PlantModel;

/// The linearizing transform at one state: coordinates, a, D and the guard.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// z̃_i = [h_i, L_f h_i, L_f² h_i] per controlled machine (paper: deviation form).
    pub z: Vec<[f64; 3]>,
    /// a_i = L_f³ h_i.
    pub a: Vec<f64>,
    /// D, row-major m × m (diagonal for the paper source).
    pub d: Vec<f64>,
    /// det D.
    pub det: f64,
    /// Whether D is diagonal by construction (decentralized source).
    pub decoupled: bool,
    /// Per machine: whether the guard holds its input.
    pub guarded: Vec<bool>,
}

impl Linearization {
    /// Storage for m machines.
    pub fn new(m: usize) -> Self {
        Linearization {
            z: vec![[0.0; 3]; m],
            a: vec![0.0; m],
            d: vec![0.0; m * m],
            det: 0.0,
            decoupled: false,
            guarded: vec![false; m],
        }
    }

    /// Number of controlled machines m.
    pub fn len(&self) -> usize {
        self.a.len()
    }
    /// Whether m = 0.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
    /// D_ij.
    pub fn d(&self, i: usize, j: usize) -> f64 {
        self.d[i * self.len() + j]
    }
    /// Whether the guard holds any input.
    pub fn any_guarded(&self) -> bool {
        self.guarded.iter().any(|&g| g)
    }

    /// The augmented MPC state Z_i = [z̃_i,2, z̃_i,3, ṽ_i, z̃_i,1] (X = [ẋm; y]).
    pub fn augmented(&self, i: usize, v_tilde: f64) -> [f64; 4] {
        let z = self.z[i];
        [z[1], z[2], v_tilde, z[0]]
    }

    /// det D, by nalgebra's LU with partial pivoting.
    fn set_det(&mut self) {
        self.det = lu_det_solve(&self.d, self.len(), None);
    }

    /// y = D⁻¹ r, by nalgebra's LU with partial pivoting on the stack (allocation-free;
    /// y all NaN if D is singular).
    pub fn solve(&self, r: &[f64], y: &mut [f64]) {
        lu_det_solve(&self.d, self.len(), Some((r, y)));
    }

    /// The linearizing input (L1), Vc = D⁻¹ (ṽ − a), with the guard: guarded machines get
    /// `held[i]` (for a full D any guard holds every input).
    pub fn input(&self, v_tilde: &[f64], held: &[f64], vc: &mut [f64]) {
        let m = self.len();
        if self.decoupled {
            for i in 0..m {
                vc[i] = if self.guarded[i] {
                    held[i]
                } else {
                    (v_tilde[i] - self.a[i]) / self.d[i * m + i]
                };
            }
        } else if self.any_guarded() {
            vc[..m].copy_from_slice(&held[..m]);
        } else {
            let mut r = [0.0; MAX_CONTROLLED];
            for i in 0..m {
                r[i] = v_tilde[i] - self.a[i];
            }
            self.solve(&r[..m], vc);
        }
    }
}

/// The feedback-linearizing transform of the controlled machines (shared by every FBL
/// controller, the constrained MPC included): Lie derivatives from the chosen source,
/// coordinates z̃, a, D, and the singularity guard.
#[derive(Debug)]
pub struct FblCore {
    machines: Vec<usize>,
    names: Vec<String>,
    lie: LieSource,
    reference: SpeedReference,
    /// ω_ref [rad/s] of a nominal or fixed reference (ω0 for the COI reference).
    omega_ref: f64,
    /// The COI reference: (machine, H_l/ΣH) of every machine (empty otherwise).
    coi: Vec<(usize, f64)>,
    omega0: f64,
    /// The regulated output and c [1/s] of `speed_angle` (0 for `speed`).
    output: FblOutput,
    angle_gain: f64,
    /// The angle term's value at x0 per controlled machine: δ_i(x0), or
    /// (δ_i − δ_COI)(x0) with the COI reference [rad].
    angle0: Vec<f64>,
    singular_ratio: f64,
    paper: Vec<PaperParams>,
    /// Subtracted from z̃ (paper: [0, z̃₂(x0), z̃₃(x0)]; exact: 0).
    z_offset: Vec<[f64; 3]>,
    /// Guard thresholds: per machine on |D_ii| (paper) or one on |det D| (exact).
    threshold: Vec<f64>,
    /// D(x0) (row-major) and det D(x0).
    d0: Vec<f64>,
    det0: f64,
    exact: RefCell<ExactLie>,
    exact_out: RefCell<LieDerivatives>,
    initialized: bool,
}

/// The FBL laws are derived for a first-order field exciter and constant Pm (relative
/// degree 3 from Vc to Δω through TA dEfd/dt = −Efd + KA (Vref + Vc − Vt)): refuse a
/// controlled machine whose exciter does not answer
/// [`excite_sim::device::Device::first_order_field`], a governor or a stabilizer, naming
/// the machine and the device.
fn refuse_devices(model: &PlantModel, k: usize) -> Result<(), SimError> {
    let md = model.machine_devices(k);
    let name = &model.machine_names()[k];
    let refuse = |i: usize, why: &str| {
        let d = &model.devices()[i];
        Err(SimError::InvalidSetting {
            key: "control.machines".into(),
            value: name.clone(),
            reason: format!(
                "machine {name} has a {} {}: {why}",
                d.model.name(),
                d.model.role().as_str()
            ),
        })
    };
    if let Some(i) = md.exciter
        && model.first_order_field(k).is_none()
    {
        return refuse(
            i,
            "the FBL laws need the first-order Type-II exciter (TA dEfd/dt = −Efd + KA (Vref + Vc − Vt)) on a controlled machine",
        );
    }
    if let Some(i) = md.governor {
        return refuse(
            i,
            "the FBL laws need constant mechanical power on a controlled machine",
        );
    }
    if let Some(i) = md.stabilizer {
        return refuse(
            i,
            "a stabilizer and an FBL law would both drive the exciter input; use one or the other",
        );
    }
    Ok(())
}

impl FblCore {
    /// Resolve the settings against the plant (machine names, exciters).
    pub fn new(model: &PlantModel, settings: &FblSettings) -> Result<Self, SimError> {
        settings.validate()?;
        let names = model.machine_names();
        let mut machines = Vec::with_capacity(settings.machines.len());
        let mut paper = Vec::with_capacity(settings.machines.len());
        for name in &settings.machines {
            let k = model
                .machine_index(name)
                .ok_or_else(|| SimError::UnknownMachine {
                    name: name.clone(),
                    known: names.join(", "),
                })?;
            refuse_devices(model, k)?;
            let p = PaperParams::of_machine(model, k).ok_or_else(|| SimError::InvalidSetting {
                key: "control.machines".into(),
                value: name.clone(),
                reason: "this machine has no exciter (or no field winding): Vc cannot act on it"
                    .into(),
            })?;
            machines.push(k);
            paper.push(p);
        }
        let m = machines.len();
        if settings.lie == LieSource::Exact {
            model.require_differentiable("the exact Lie derivatives (lie = \"exact\")")?;
        }
        Ok(FblCore {
            exact: RefCell::new(ExactLie::with_output(
                model,
                &machines,
                settings.omega_ref == SpeedReference::Coi,
                settings.angle_gain,
            )?),
            output: settings.output,
            angle_gain: settings.angle_gain,
            angle0: vec![0.0; m],
            exact_out: RefCell::new(LieDerivatives::new(m)),
            names: settings.machines.clone(),
            machines,
            lie: settings.lie,
            reference: settings.omega_ref,
            omega_ref: match settings.omega_ref {
                SpeedReference::Fixed(w) => w,
                SpeedReference::Nominal | SpeedReference::Coi => model.omega0(),
            },
            coi: match settings.omega_ref {
                SpeedReference::Coi => (0..model.n_machines())
                    .map(|l| (l, model.machine(l).data().h / model.h_total()))
                    .collect(),
                _ => Vec::new(),
            },
            omega0: model.omega0(),
            singular_ratio: settings.singular_ratio,
            paper,
            z_offset: vec![[0.0; 3]; m],
            threshold: vec![0.0; m],
            d0: vec![0.0; m * m],
            det0: 0.0,
            initialized: false,
        })
    }

    /// Controlled machines (G-order indices).
    pub fn machines(&self) -> &[usize] {
        &self.machines
    }
    /// Whether [`Self::initialize`] has run.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }
    /// Controlled machines by name.
    pub fn names(&self) -> &[String] {
        &self.names
    }
    /// Number of controlled machines m.
    pub fn len(&self) -> usize {
        self.machines.len()
    }
    /// Whether m = 0 (never, after a successful `new`).
    pub fn is_empty(&self) -> bool {
        self.machines.is_empty()
    }
    /// The Lie-derivative source.
    pub fn lie(&self) -> LieSource {
        self.lie
    }
    /// Speed reference ω_ref [rad/s] (ω0 for the COI reference: see
    /// [`Self::reference`]).
    pub fn omega_ref(&self) -> f64 {
        self.omega_ref
    }
    /// The speed reference as set.
    pub fn reference(&self) -> SpeedReference {
        self.reference
    }

    /// The regulated output ([`FblOutput`]) and its angle gain c [1/s].
    pub fn output_kind(&self) -> (FblOutput, f64) {
        (self.output, self.angle_gain)
    }

    /// z̃₁ = h_i of controlled machine i (G-order index k): ω_k − ω_ref, or
    /// Δω_k − Δω_COI; plus c·(θ_k − θ_k(x0)) for `speed_angle`, θ_k = δ_k or δ_k − δ_COI.
    #[inline]
    fn output(&self, plant: &PlantView, i: usize, k: usize) -> f64 {
        let speed = if self.coi.is_empty() {
            plant.meas[k].omega - self.omega_ref
        } else {
            plant.meas[k].dw
                - self
                    .coi
                    .iter()
                    .map(|&(l, w)| w * plant.meas[l].dw)
                    .sum::<f64>()
        };
        if self.angle_gain == 0.0 {
            speed
        } else {
            speed + self.angle_gain * (self.angle(plant, k) - self.angle0[i])
        }
    }

    /// θ_k = δ_k [rad], or δ_k − δ_COI with the COI reference.
    fn angle(&self, plant: &PlantView, k: usize) -> f64 {
        let ms = &plant.model.layout().machines;
        let delta = plant.x[ms[k].delta];
        if self.coi.is_empty() {
            delta
        } else {
            delta
                - self
                    .coi
                    .iter()
                    .map(|&(l, w)| w * plant.x[ms[l].delta])
                    .sum::<f64>()
        }
    }
    /// Guard ratio ρ.
    pub fn singular_ratio(&self) -> f64 {
        self.singular_ratio
    }
    /// The guard thresholds (per machine on |D_ii| for the paper source; the same value,
    /// on |det D|, for every machine with the exact source).
    pub fn thresholds(&self) -> &[f64] {
        &self.threshold
    }
    /// The deviation offsets subtracted from z̃ (paper source; zeros for exact).
    pub fn z_offsets(&self) -> &[[f64; 3]] {
        &self.z_offset
    }
    /// D(x0), row-major, and det D(x0).
    pub fn decoupling_at_x0(&self) -> (&[f64], f64) {
        (&self.d0, self.det0)
    }

    /// Prepare at the initial equilibrium: the exact evaluator's constant directions, the
    /// paper law's deviation offsets, D(x0) and the guard thresholds. Fails if D(x0) is
    /// singular (the operating point cannot be linearized).
    pub fn initialize(&mut self, plant: &PlantView) -> Result<(), SimError> {
        // The exact evaluator serves the exact source and the paper source's diagnostics;
        // a plant that dual numbers cannot differentiate has only the latter, skipped.
        if plant.model.differentiable() {
            self.exact.get_mut().prepare(plant.model, plant.x)?;
        }
        self.initialized = true;
        let m = self.len();
        for i in 0..m {
            self.angle0[i] = self.angle(plant, self.machines[i]);
        }
        // Offsets: none for the raw evaluation below.
        self.z_offset.iter_mut().for_each(|z| *z = [0.0; 3]);
        let mut lin = Linearization::new(m);
        self.raw(plant, &mut lin);
        if self.lie == LieSource::Paper {
            for i in 0..m {
                self.z_offset[i] = [0.0, lin.z[i][1], lin.z[i][2]];
            }
        }
        self.d0.copy_from_slice(&lin.d);
        self.det0 = lin.det;
        let fail = |what: String| SimError::Controller {
            controller: "fbl".into(),
            message: format!(
                "the decoupling matrix ({} Lie derivatives) is singular at the operating \
                 point: {what}",
                self.lie.as_str()
            ),
        };
        match self.lie {
            LieSource::Paper => {
                for i in 0..m {
                    let d = lin.d(i, i).abs();
                    if !(d.is_finite() && d > 0.0) {
                        return Err(fail(format!("L_g L_f² Δω of {} = {d}", self.names[i])));
                    }
                    self.threshold[i] = self.singular_ratio * d;
                }
            }
            LieSource::Exact => {
                let d = lin.det.abs();
                if !(d.is_finite() && d > 0.0) {
                    return Err(fail(format!("det D = {d}")));
                }
                self.threshold
                    .iter_mut()
                    .for_each(|t| *t = self.singular_ratio * d);
            }
        }
        Ok(())
    }

    /// z̃, a, D and det D at the plant state, before the guard (no offsets if called
    /// before the offsets are set).
    fn raw(&self, plant: &PlantView, lin: &mut Linearization) {
        assert!(self.initialized, "FblCore::initialize not called");
        let m = self.len();
        match self.lie {
            LieSource::Exact => {
                let mut out = self.exact_out.borrow_mut();
                self.exact
                    .borrow_mut()
                    .evaluate(plant.model, plant.x, &mut out);
                for i in 0..m {
                    let k = self.machines[i];
                    lin.z[i] = [self.output(plant, i, k), out.lf1[i], out.lf2[i]];
                    lin.a[i] = out.lf3[i];
                }
                lin.d.copy_from_slice(&out.lglf2);
                lin.decoupled = m == 1;
            }
            LieSource::Paper => {
                lin.d.iter_mut().for_each(|d| *d = 0.0);
                for i in 0..m {
                    let k = self.machines[i];
                    let meas = &plant.meas[k];
                    let f = local_drift(plant.model, k, plant.x, meas);
                    let p = paper_lie(&self.paper[i], meas, &f);
                    let off = self.z_offset[i];
                    lin.z[i] = [self.output(plant, i, k), p.lf1 - off[1], p.lf2 - off[2]];
                    lin.a[i] = p.lf3;
                    lin.d[i * m + i] = p.lglf2;
                }
                lin.decoupled = true;
            }
        }
        lin.set_det();
    }

    /// The linearizing transform at the plant state with the guard flags set.
    /// Allocation-free.
    pub fn linearize(&self, plant: &PlantView, lin: &mut Linearization) {
        self.raw(plant, lin);
        let m = self.len();
        match self.lie {
            LieSource::Paper => {
                for i in 0..m {
                    let d = lin.d[i * m + i];
                    lin.guarded[i] = d.is_nan() || d.abs() < self.threshold[i];
                }
            }
            LieSource::Exact => {
                let g = lin.det.is_nan() || lin.det.abs() < self.threshold[0];
                lin.guarded.iter_mut().for_each(|x| *x = g);
            }
        }
    }

    /// The exact Lie derivatives at the plant state (for diagnostics of the paper source;
    /// allocates nothing). Requires [`Self::initialize`].
    pub fn exact_lie(&self, plant: &PlantView, out: &mut LieDerivatives) {
        self.exact.borrow_mut().evaluate(plant.model, plant.x, out);
    }

    /// The paper's raw (unshifted) z̃₃ = L_f² Δω of machine i at the operating point.
    pub fn paper_lf2_at_x0(&self, i: usize) -> f64 {
        self.z_offset[i][2]
    }

    /// Speed deviation of the regulated output from ω0: ω0 − ω_ref [rad/s].
    pub fn reference_offset(&self) -> f64 {
        if self.coi.is_empty() {
            self.omega0 - self.omega_ref
        } else {
            0.0
        }
    }
}
