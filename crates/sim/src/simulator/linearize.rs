//! The closed loop of a prepared simulation and a controller linearized at its initial
//! equilibrium: the Jacobian of [ẋ; ẋc] = F(x, xc) by central differences.
//!
//! Why numerically: the plant is scalar-generic (its exact Jacobian is
//! [`crate::analysis::jacobian`], forward-mode AD), but the controllers' laws
//! ([`Controller::evaluate`]) are written for f64 only — the paper's Lie-derivative
//! expressions among them — so the closed loop cannot be pushed through dual numbers.
//! Column j is (F(y + h_j e_j) − F(y − h_j e_j)) / (2 h_j) with h_j = 1e-6·max(1, |y_j|):
//! truncation error O(h²) ≈ 1e-12 relative, rounding ≈ eps·|F|/h ≈ 1e-10 relative, so
//! entries are good to ~1e-8 of the Jacobian's scale (against the AD plant Jacobian for
//! the AVR alone: tested).
//!
//! The right-hand side is the simulator's own ([`super::closed_loop::ClosedLoop`]: the
//! active (pre-disturbance) network, every exciter free of its field limits), after the
//! controller's [`Controller::initialize`] at t = 0 exactly as a run starts.

use nalgebra::DMatrix;

use crate::SimError;
use crate::control::Controller;
use crate::integrate::OdeRhs;
use crate::model::INIT_DERIVATIVE_TOLERANCE;

use super::Simulation;
use super::closed_loop::ClosedLoop;

/// Relative step of the central differences: h_j = `FD_STEP`·max(1, |y_j|).
pub const FD_STEP: f64 = 1e-6;

/// A closed loop linearized at its initial equilibrium.
#[derive(Debug, Clone)]
pub struct Linearization {
    /// ∂F/∂y at y0, (nx + nc) × (nx + nc), y = [x; xc].
    pub jacobian: DMatrix<f64>,
    /// The operating point [x0; xc0] (xc0 from the controller's `initialize`).
    pub y0: Vec<f64>,
    /// Number of plant states nx (the controller's follow).
    pub n_plant: usize,
    /// Names of the controller's states, `<controller>.xc<k>` (the plant's are its
    /// layout's).
    pub controller_states: Vec<String>,
}

/// The Jacobian of the closed loop of `sim`'s plant (phase 0, limits free) and
/// `controller` at the initial equilibrium, by central differences (see the module
/// documentation).
///
/// The controller is initialised first, as by a run. Errors: a sampled-data controller
/// (it has no continuous-time Jacobian: its held values would be frozen), a controller
/// that refuses the operating point, or a plant that is not at rest with the
/// controller's Vc (|dx/dt| ≥ [`INIT_DERIVATIVE_TOLERANCE`]).
pub fn closed_loop_jacobian(
    sim: &Simulation,
    controller: &mut dyn Controller,
) -> Result<Linearization, SimError> {
    let name = controller.name().to_string();
    if let Some(period) = controller.sample_period() {
        return Err(SimError::Controller {
            controller: name,
            message: format!(
                "sampled-data law (period {period} s): no continuous-time closed-loop \
                 Jacobian; linearize its continuous-time version"
            ),
        });
    }
    let nx = sim.model.n_states();
    let nc = controller.n_states();
    let ny = nx + nc;
    let mut cl = ClosedLoop::new(sim.model.clone(), controller);
    let mut y = sim.x0.clone();
    y.resize(ny, 0.0);
    cl.with_view(0.0, &mut y, |c, v, xc| c.initialize(v, xc))?;
    let mut f0 = vec![0.0; ny];
    cl.eval(0.0, &y, &mut f0);
    if let Some((k, d)) = f0[..nx]
        .iter()
        .map(|d| d.abs())
        .enumerate()
        .find(|(_, d)| d.is_nan() || *d >= INIT_DERIVATIVE_TOLERANCE)
    {
        return Err(SimError::NotAnEquilibrium {
            state: cl.model.layout().name(k).to_string(),
            derivative: d,
            limit: INIT_DERIVATIVE_TOLERANCE,
            cause: String::new(),
        });
    }
    let mut work = FdWork::new(ny);
    let mut jacobian = DMatrix::zeros(ny, ny);
    work.jacobian(&mut cl, 0.0, &y, &mut jacobian);
    Ok(Linearization {
        jacobian,
        y0: y,
        n_plant: nx,
        controller_states: (0..nc).map(|k| format!("{name}.xc{k}")).collect(),
    })
}

/// The workspace of [`FdWork::jacobian`].
pub(super) struct FdWork {
    yk: Vec<f64>,
    fp: Vec<f64>,
    fm: Vec<f64>,
}

impl FdWork {
    pub(super) fn new(ny: usize) -> Self {
        FdWork {
            yk: vec![0.0; ny],
            fp: vec![0.0; ny],
            fm: vec![0.0; ny],
        }
    }

    /// ∂F/∂y of the closed loop `cl` at (t, y) into `jac` (ny × ny), by central
    /// differences, column j = (F(y + h_j e_j) − F(y − h_j e_j)) / (2 h_j),
    /// h_j = [`FD_STEP`]·max(1, |y_j|): the right-hand side in `cl`'s active network
    /// phase and limit modes, a sampled law's held values frozen.
    pub(super) fn jacobian(
        &mut self,
        cl: &mut ClosedLoop,
        t: f64,
        y: &[f64],
        jac: &mut DMatrix<f64>,
    ) {
        let ny = y.len();
        self.yk.copy_from_slice(y);
        for j in 0..ny {
            let h = FD_STEP * y[j].abs().max(1.0);
            self.yk[j] = y[j] + h;
            cl.eval(t, &self.yk, &mut self.fp);
            self.yk[j] = y[j] - h;
            cl.eval(t, &self.yk, &mut self.fm);
            self.yk[j] = y[j];
            for i in 0..ny {
                jac[(i, j)] = (self.fp[i] - self.fm[i]) / (2.0 * h);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AvrOnly;
    use crate::analysis::jacobian;
    use crate::control::PlantView;

    /// A small two-axis system with exciters: G1 against a large machine G2.
    fn simulation() -> Simulation {
        use crate::machine::MachineKind;
        use crate::machine_table::MachineTable;
        use crate::model::{ModelOptions, PlantModel, TerminalPoint};
        use crate::network::NetworkPhase;
        use crate::settings::SimSettings;
        use nalgebra::DMatrix;
        use num_complex::Complex64;
        let (xd1, xl, xd2) = (0.25, 0.3, 0.1);
        let x = xd1 + xl + xd2;
        let csv = format!(
            "gen,bus,H_s,D,xd,xd_p,xq,xq_p,Tdo_p_s,Tqo_p_s,KA,TA_s,exciter\n\
             G1,1,4.0,1.0,1.0,{xd1},0.9,0.4,6.0,0.8,50.0,0.05,type2\n\
             G2,2,40.0,0.0,0.4,{xd2},0.35,0.15,8.0,0.5,20.0,0.02,type2\n"
        );
        let table = MachineTable::from_csv_str(&csv, "linearize test").unwrap();
        let jx = Complex64::new(0.0, x);
        let y = 1.0 / jx;
        let one = Complex64::new(1.0, 0.0);
        let y_red = DMatrix::from_row_slice(2, 2, &[y, -y, -y, y]);
        let (a1, a2) = (xd1 / x, xd2 / x);
        let v_term = DMatrix::from_row_slice(
            2,
            2,
            &[one * (1.0 - a1), one * a1, one * a2, one * (1.0 - a2)],
        );
        let e = [
            Complex64::from_polar(1.15, 0.5),
            Complex64::from_polar(1.05, 0.0),
        ];
        let i1 = (e[0] - e[1]) / jx;
        let op: Vec<TerminalPoint> = [i1, -i1]
            .iter()
            .enumerate()
            .map(|(k, i)| {
                let v = v_term[(k, 0)] * e[0] + v_term[(k, 1)] * e[1];
                TerminalPoint { v, s: v * i.conj() }
            })
            .collect();
        let options = ModelOptions {
            kind: MachineKind::TwoAxis,
            ..ModelOptions::default()
        };
        let phase = NetworkPhase::from_matrices(&y_red, &v_term).unwrap();
        let (model, x0) =
            PlantModel::initialize(&table.machines, &options, vec![phase], &op).unwrap();
        Simulation::new(model, x0, Vec::new(), &SimSettings::default(), 1.0, "test").unwrap()
    }

    #[test]
    fn avr_only_closed_loop_is_the_ad_plant_jacobian() {
        let sim = simulation();
        let lin = closed_loop_jacobian(&sim, &mut AvrOnly).unwrap();
        let ad = jacobian(sim.model(), sim.initial_state());
        assert_eq!(lin.jacobian.shape(), ad.shape());
        assert!(lin.controller_states.is_empty());
        let scale = ad.amax();
        let mut worst = 0.0f64;
        for j in 0..ad.ncols() {
            for i in 0..ad.nrows() {
                let err = (lin.jacobian[(i, j)] - ad[(i, j)]).abs();
                worst = worst.max(err / ad[(i, j)].abs().max(1.0));
                assert!(
                    err <= 1e-6 * ad[(i, j)].abs().max(1.0),
                    "J[{i},{j}]: {} vs AD {}",
                    lin.jacobian[(i, j)],
                    ad[(i, j)]
                );
            }
        }
        println!("max |J_fd − J_ad| / max(1, |J_ad|) = {worst:.2e} (max |J| = {scale:.1})");
    }

    /// A controller with one state: Vc_1 = −k·Δω_1 − xc, dxc/dt = −xc/T + Δω_1.
    struct Washout;
    impl Controller for Washout {
        fn name(&self) -> &str {
            "washout"
        }
        fn n_states(&self) -> usize {
            1
        }
        fn initialize(&mut self, _: &PlantView, xc: &mut [f64]) -> Result<(), SimError> {
            xc[0] = 0.0;
            Ok(())
        }
        fn evaluate(&self, plant: &PlantView, xc: &[f64], vc: &mut [f64], dxc: &mut [f64]) {
            vc[0] = -0.02 * plant.meas[0].dw - xc[0];
            dxc[0] = -xc[0] / 2.0 + plant.meas[0].dw;
        }
    }

    #[test]
    fn controller_states_and_couplings_are_differentiated() {
        let sim = simulation();
        let lin = closed_loop_jacobian(&sim, &mut Washout).unwrap();
        let nx = lin.n_plant;
        assert_eq!(lin.jacobian.nrows(), nx + 1);
        assert_eq!(lin.controller_states, ["washout.xc0"]);
        let slots = sim.model().layout().machines[0];
        // dxc/dt = −xc/2 + Δω_1.
        assert!((lin.jacobian[(nx, nx)] + 0.5).abs() < 1e-8);
        assert!((lin.jacobian[(nx, slots.dw)] - 1.0).abs() < 1e-8);
        // Vc enters the exciter: TA dEfd/dt = ... + KA·Vc ⇒ ∂(dEfd/dt)/∂xc = −KA/TA.
        let efd = slots.efd.unwrap();
        assert!((lin.jacobian[(efd, nx)] + 50.0 / 0.05).abs() < 1e-5);
    }
}
