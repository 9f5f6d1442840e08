//! Exact Lie derivatives of h_i = Δω_i (or of any output linear in the speeds and rotor
//! angles, e.g. h_i = Δω_i − Δω_COI: [`ExactLie::with_outputs`], or
//! h_i = Δω_i + c·Δδ_i: [`ExactLie::with_output`]) for the full multimachine model (every machine,
//! the reduced network of the active phase, the exciters without their limits), by
//! forward-mode automatic differentiation of [`PlantModel::rhs_generic_with`].
//!
//! The plant is ẋ = f(x) + Σ_j g_j Vc_j with f the drift (Vc = 0) and
//! g_j = (KA_j/TA_j)·e_{Efd_j} (the exciter equation TA Ėfd = −Efd + KA (Vref + Vc − Vt)).
//! Δω_i is a state, so, writing Df[v] for the directional derivative of f along v,
//!
//! ```text
//! L_f h_i         = f_{ω_i}                                                  (E1)
//! L_f² h_i        = Df_{ω_i}[f]                                              (E2)
//! L_f³ h_i        = D²f_{ω_i}[f, f] + Df_{ω_i}[Df[f]]                        (E3)
//! L_{g_j} L_f² h_i = D²f_{ω_i}[f, g_j] + Df_{ω_i}[Df[g_j]] = Df_{ω_i}[Df[g_j]]   (E4)
//! ```
//!
//! L_{g_j} h_i = L_{g_j} L_f h_i = 0 because Δω̇ does not depend on any Efd (relative degree
//! 3). For an output h = Σ c_k x_k over speeds and angles (δ̇ = Δω is free of Efd too) the
//! same holds, and (E1)–(E4) are the same combinations of the components of f, Df[f], …. The same fact makes D²f_{ω_i}[f, g_j] vanish in (E4): Df_{ω_i}[g_j] ≡ 0 for every x,
//! so its derivative along f is 0. And Df[g_j] is a constant vector because the model is
//! affine in Efd with constant coefficients (Efd enters only T'_do Ė'_q and TA Ėfd).
//! Both facts are checked at [`ExactLie::prepare`] (ω-components of Df[g_j] exactly 0)
//! and verified against finite differences and hyper-dual numbers in the tests.
//!
//! **Cost per evaluation** (m controlled machines): one f64 right-hand side (f), one
//! `Dual2` pass along f (Df[f] and D²f[f, f]), one `Dual` pass along Df[f] and m `Dual`
//! passes along the constant Df[g_j]. An evaluation at the state of the previous one (same model, network phase and x, bit for bit: the integrator's
//! last stage and the accepted step's bookkeeping) returns the stored result. All
//! workspaces are preallocated (no allocation).

// Dense small-matrix kernels read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use num_dual::{Dual2_64, Dual64};

use excite_sim::SimError;
use excite_sim::machine::MachineModel;
use excite_sim::model::{NetworkSolution, PlantModel};

/// Lie derivatives of h_i = Δω_i for m controlled machines (outputs and inputs alike).
#[derive(Debug, Clone, PartialEq)]
pub struct LieDerivatives {
    /// L_f h_i [rad/s²].
    pub lf1: Vec<f64>,
    /// L_f² h_i [rad/s³].
    pub lf2: Vec<f64>,
    /// L_f³ h_i [rad/s⁴].
    pub lf3: Vec<f64>,
    /// Decoupling matrix, row-major m × m: `lglf2[i*m + j]` = L_{g_j} L_f² h_i
    /// [rad/s³ per pu of Vc_j].
    pub lglf2: Vec<f64>,
}

impl LieDerivatives {
    /// Zeroed storage for m machines.
    pub fn new(m: usize) -> Self {
        LieDerivatives {
            lf1: vec![0.0; m],
            lf2: vec![0.0; m],
            lf3: vec![0.0; m],
            lglf2: vec![0.0; m * m],
        }
    }
    /// Number of machines m.
    pub fn len(&self) -> usize {
        self.lf1.len()
    }
    /// Whether m = 0.
    pub fn is_empty(&self) -> bool {
        self.lf1.is_empty()
    }
    /// L_{g_j} L_f² h_i.
    pub fn lglf2(&self, i: usize, j: usize) -> f64 {
        self.lglf2[i * self.len() + j]
    }
}

/// The exact Lie-derivative evaluator with its workspaces.
#[derive(Debug, Clone)]
pub struct ExactLie {
    /// Controlled machines (G-order indices).
    machines: Vec<usize>,
    /// Output i as Σ c·x[j] over (j, c): Δω_i alone, or Δω_i − Σ_l (H_l/H) Δω_l.
    outputs: Vec<Vec<(usize, f64)>>,
    /// Df[g_j] per controlled machine (dense, constant; empty before `prepare`).
    dg: Vec<Vec<f64>>,
    f: Vec<f64>,
    w: Vec<f64>,
    d2: Vec<f64>,
    vc0: Vec<f64>,
    sol: NetworkSolution<f64>,
    x2: Vec<Dual2_64>,
    dx2: Vec<Dual2_64>,
    vc2: Vec<Dual2_64>,
    sol2: NetworkSolution<Dual2_64>,
    x1: Vec<Dual64>,
    dx1: Vec<Dual64>,
    vc1: Vec<Dual64>,
    sol1: NetworkSolution<Dual64>,
    /// The previous evaluation: its key (model address, network phase, x) and result.
    last: Option<(usize, usize)>,
    last_x: Vec<f64>,
    last_out: LieDerivatives,
}

impl ExactLie {
    /// An evaluator for the controlled machines `machines` (G-order indices, each with an
    /// exciter). Call [`Self::prepare`] before [`Self::evaluate`].
    pub fn new(model: &PlantModel, machines: &[usize]) -> Result<Self, SimError> {
        Self::with_outputs(model, machines, false)
    }

    /// [`Self::new`] with the outputs h_i = Δω_i − Δω_COI when `coi` (Δω_COI =
    /// Σ_l H_l Δω_l / Σ_l H_l over every machine). The output is linear in the speeds,
    /// so its Lie derivatives are the same combinations of (E1)–(E4) and the relative
    /// degree stays 3.
    pub fn with_outputs(
        model: &PlantModel,
        machines: &[usize],
        coi: bool,
    ) -> Result<Self, SimError> {
        Self::with_output(model, machines, coi, 0.0)
    }

    /// [`Self::with_outputs`] with the angle term of the `speed_angle` output
    /// ([`crate::fbl::FblOutput`]): h_i = Δω_i + c·δ_i, or with `coi`
    /// h_i = (Δω_i − Δω_COI) + c·(δ_i − δ_COI), c = `angle_gain` [1/s] (the constant
    /// δ_i(x0) of Δδ_i does not enter any Lie derivative). Relative degree 3: δ̇_l = Δω_l.
    pub fn with_output(
        model: &PlantModel,
        machines: &[usize],
        coi: bool,
        angle_gain: f64,
    ) -> Result<Self, SimError> {
        let n = model.n_states();
        let n_m = model.n_machines();
        let mut outputs = Vec::with_capacity(machines.len());
        for &k in machines {
            if k >= n_m {
                return Err(SimError::Dimension {
                    what: "controlled machine index".into(),
                    expected: n_m,
                    got: k,
                });
            }
            let s = model.layout().machines[k];
            model.require_first_order_field(k, "fbl")?;
            let mut out = vec![(s.dw, 1.0)];
            if angle_gain != 0.0 {
                out.push((s.delta, angle_gain));
            }
            if coi {
                let h_total = model.h_total();
                for (l, sl) in model.layout().machines.iter().enumerate() {
                    let w = model.machine(l).data().h / h_total;
                    let mut add = |j: usize, w: f64| match out.iter_mut().find(|(q, _)| *q == j) {
                        Some((_, c)) => *c -= w,
                        None => out.push((j, -w)),
                    };
                    add(sl.dw, w);
                    if angle_gain != 0.0 {
                        add(sl.delta, angle_gain * w);
                    }
                }
            }
            outputs.push(out);
        }
        Ok(ExactLie {
            machines: machines.to_vec(),
            outputs,
            dg: Vec::new(),
            f: vec![0.0; n],
            w: vec![0.0; n],
            d2: vec![0.0; machines.len()],
            vc0: vec![0.0; n_m],
            sol: NetworkSolution::new(n_m),
            x2: vec![Dual2_64::from(0.0); n],
            dx2: vec![Dual2_64::from(0.0); n],
            vc2: vec![Dual2_64::from(0.0); n_m],
            sol2: NetworkSolution::new(n_m),
            x1: vec![Dual64::from(0.0); n],
            dx1: vec![Dual64::from(0.0); n],
            vc1: vec![Dual64::from(0.0); n_m],
            sol1: NetworkSolution::new(n_m),
            last: None,
            last_x: vec![0.0; n],
            last_out: LieDerivatives::new(machines.len()),
        })
    }

    /// The controlled machines (G-order indices).
    pub fn machines(&self) -> &[usize] {
        &self.machines
    }

    /// Compute the constant vectors Df[g_j] at the state `x` (one `Dual` pass along g_j
    /// each) and check the structure (E4) relies on: Df_{ω_i}[g_j] = 0 for every machine i.
    pub fn prepare(&mut self, model: &PlantModel, x: &[f64]) -> Result<(), SimError> {
        self.check_len(model, x)?;
        let n = x.len();
        self.dg.clear();
        self.last = None;
        for &k in &self.machines {
            let s = model.layout().machines[k];
            let e = model.first_order_field(k).expect("checked in new");
            let idx = s.efd.expect("checked in new");
            let scale = e.k_a / e.t_a;
            for i in 0..n {
                self.x1[i] = Dual64::new(x[i], if i == idx { scale } else { 0.0 });
            }
            model.rhs_generic_with(&self.x1, &self.vc1, &mut self.dx1, &mut self.sol1);
            let dg: Vec<f64> = self.dx1.iter().map(|d| d.eps).collect();
            for (j, sj) in model.layout().machines.iter().enumerate() {
                if dg[sj.dw] != 0.0 || dg[sj.delta] != 0.0 {
                    return Err(SimError::Controller {
                        controller: "fbl".into(),
                        message: format!(
                            "the plant's swing equation of {} depends on the field voltage \
                             of {}: the relative degree of Δω is not 3",
                            model.machine_names()[j],
                            model.machine_names()[k]
                        ),
                    });
                }
            }
            self.dg.push(dg);
        }
        Ok(())
    }

    fn check_len(&self, model: &PlantModel, x: &[f64]) -> Result<(), SimError> {
        if x.len() != model.n_states() || self.f.len() != x.len() {
            return Err(SimError::Dimension {
                what: "plant state for the Lie derivatives".into(),
                expected: self.f.len(),
                got: x.len(),
            });
        }
        Ok(())
    }

    /// Df[g_j] (after [`Self::prepare`]).
    pub fn df_g(&self, j: usize) -> &[f64] {
        &self.dg[j]
    }

    /// The drift f(x) of the last [`Self::evaluate`].
    pub fn drift(&self) -> &[f64] {
        &self.f
    }

    /// Evaluate (E1)–(E4) at the plant state `x` in the model's active network phase.
    /// Allocation-free. Panics if [`Self::prepare`] was not called.
    pub fn evaluate(&mut self, model: &PlantModel, x: &[f64], out: &mut LieDerivatives) {
        assert_eq!(
            self.dg.len(),
            self.machines.len(),
            "ExactLie::prepare not called"
        );
        let n = x.len();
        let m = self.machines.len();
        let key = (model as *const PlantModel as usize, model.active_phase());
        if self.last == Some(key)
            && self
                .last_x
                .iter()
                .zip(x)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        {
            copy_lie(&self.last_out, out);
            return;
        }
        // f(x).
        model.rhs_generic_with(x, &self.vc0, &mut self.f, &mut self.sol);
        // Dual2 along f: v1 = Df[f], v2 = D²f[f, f].
        for i in 0..n {
            self.x2[i] = Dual2_64::new(x[i], self.f[i], 0.0);
        }
        model.rhs_generic_with(&self.x2, &self.vc2, &mut self.dx2, &mut self.sol2);
        for i in 0..n {
            self.w[i] = self.dx2[i].v1;
        }
        let dot = |c: &[(usize, f64)], v: &dyn Fn(usize) -> f64| -> f64 {
            c.iter().map(|&(j, w)| w * v(j)).sum()
        };
        for (r, c) in self.outputs.iter().enumerate() {
            out.lf1[r] = dot(c, &|j| self.f[j]);
            out.lf2[r] = dot(c, &|j| self.w[j]);
            self.d2[r] = dot(c, &|j| self.dx2[j].v2);
        }
        // Dual along Df[f]: Df_ω[Df[f]].
        for i in 0..n {
            self.x1[i] = Dual64::new(x[i], self.w[i]);
        }
        model.rhs_generic_with(&self.x1, &self.vc1, &mut self.dx1, &mut self.sol1);
        for (r, c) in self.outputs.iter().enumerate() {
            out.lf3[r] = self.d2[r] + dot(c, &|j| self.dx1[j].eps);
        }
        // Dual along each Df[g_j]: Df_ω[Df[g_j]].
        for j in 0..m {
            for i in 0..n {
                self.x1[i] = Dual64::new(x[i], self.dg[j][i]);
            }
            model.rhs_generic_with(&self.x1, &self.vc1, &mut self.dx1, &mut self.sol1);
            for (r, c) in self.outputs.iter().enumerate() {
                out.lglf2[r * m + j] = dot(c, &|q| self.dx1[q].eps);
            }
        }
        self.last = Some(key);
        self.last_x.copy_from_slice(x);
        copy_lie(out, &mut self.last_out);
    }
}

/// Copy the Lie derivatives `from` into `to` (same number of machines).
fn copy_lie(from: &LieDerivatives, to: &mut LieDerivatives) {
    to.lf1.copy_from_slice(&from.lf1);
    to.lf2.copy_from_slice(&from.lf2);
    to.lf3.copy_from_slice(&from.lf3);
    to.lglf2.copy_from_slice(&from.lglf2);
}
