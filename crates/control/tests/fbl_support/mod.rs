//! Shared set-up of the FBL tests: the project's IEEE 39-bus data (designs/ieee39) with
//! the paper's slack bus, two-axis machines and ±5 pu field limits.
#![allow(dead_code)]

use std::path::PathBuf;

use excite_grid::{Complex64, Disturbance, Network};
use excite_sim::{
    MachineTable, Measurement, ModelOptions, NetworkSolution, PlantModel, PowerSystem, Scenario,
    TimedDisturbance,
};

/// The project's data folder.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39")
}

/// The 39-bus system at its power-flow operating point (slack bus 39, as the paper).
pub fn ieee39() -> PowerSystem {
    let dir = data_dir();
    let net = Network::from_matpower_file(&dir.join("case39.m")).expect("case39.m");
    let machines = MachineTable::from_csv_file(&dir.join("machines.csv")).expect("machines.csv");
    PowerSystem::new(net, machines, Some(39), ModelOptions::default()).expect("power system")
}

/// A scenario with one disturbance on [t_on, t_off].
pub fn scenario(name: &str, d: Disturbance, t_on: f64, t_off: f64, t_end: f64) -> Scenario {
    Scenario {
        name: name.into(),
        description: String::new(),
        disturbances: vec![TimedDisturbance {
            disturbance: d.into(),
            t_on,
            t_off: Some(t_off),
        }],
        monitored_lines: Vec::new(),
        t_end,
    }
}

/// Bolted fault at a bus.
pub fn bus_fault(bus: u32) -> Disturbance {
    Disturbance::BusFault {
        bus,
        z: Complex64::new(0.0, 0.0),
    }
}

/// The plant of case 1 (terminal fault at bus 32 over [1, 1.12] s) and its x0: phase 0 is
/// the pre-fault network, phase 1 the faulted one.
pub fn case1_plant() -> (PlantModel, Vec<f64>) {
    let sys = ieee39();
    let (model, x0, _) = sys
        .plant(&scenario("case1", bus_fault(32), 1.0, 1.12, 3.0))
        .expect("plant");
    (model, x0)
}

/// A state away from equilibrium: deterministic perturbations of every state of x0.
pub fn perturbed(model: &PlantModel, x0: &[f64], scale: f64) -> Vec<f64> {
    let mut x = x0.to_vec();
    for (k, s) in model.layout().machines.iter().enumerate() {
        let t = k as f64 + 1.0;
        x[s.delta] += scale * 0.2 * (1.3 * t).sin();
        x[s.dw] += scale * 1.5 * (0.7 * t).cos();
        if let Some(i) = s.e_q_prime {
            x[i] += scale * 0.08 * (2.1 * t).sin();
        }
        if let Some(i) = s.e_d_prime {
            x[i] += scale * 0.05 * (1.7 * t).cos();
        }
        if let Some(i) = s.efd {
            x[i] += scale * 0.3 * (0.9 * t).sin();
        }
    }
    x
}

/// Measurements of every machine at x (active phase).
pub fn measure(model: &PlantModel, x: &[f64]) -> Vec<Measurement> {
    let mut sol = NetworkSolution::new(model.n_machines());
    model.solve_network(x, &mut sol);
    let mut meas = vec![Measurement::default(); model.n_machines()];
    model.measure(x, &sol, &mut meas);
    meas
}

/// The plant right-hand side f(x) + g(x)·vc on the f64 path without limits.
pub fn rhs(model: &PlantModel, x: &[f64], vc: &[f64]) -> Vec<f64> {
    let mut dx = vec![0.0; x.len()];
    model.rhs_generic(x, vc, &mut dx);
    dx
}

/// The paper's gains: LQR on the chain with Q = CmᵀCm, R = 1; Laguerre MPC with p = 1.5,
/// N = 4, Tp = 4 s, Q = CᵀC, r = 1 on the augmented chain.
pub fn paper_laws() -> (excite_control::fbl::FblLaw, excite_control::fbl::FblLaw) {
    use excite_control::fbl::FblLaw;
    use excite_design::{LinearModel, MpcDesign, design_mpc, lqr};
    let chain = LinearModel::triple_integrator();
    let q = chain.cm.transpose() * &chain.cm;
    let r = nalgebra::DMatrix::from_element(1, 1, 1.0);
    let k_lqr = lqr(&chain.am, &chain.bm, &q, &r).expect("lqr");
    let design = MpcDesign::output_weighted(&chain, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    let k_mpc = design_mpc(&chain, &design).expect("mpc");
    (FblLaw::lqr(&k_lqr).unwrap(), FblLaw::mpc(&k_mpc).unwrap())
}

/// Closed-loop matrix of the chain (LQR, 3 states) or of the augmented chain (MPC, 4
/// states: Z = [z̃₂, z̃₃, ṽ, z̃₁], Ż = [z̃₃, ṽ, −K Z, z̃₂]) under `law`.
pub fn closed_loop(law: excite_control::fbl::FblLaw) -> nalgebra::DMatrix<f64> {
    use excite_control::fbl::FblLaw;
    use nalgebra::DMatrix;
    match law {
        FblLaw::Lqr { k } => {
            DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -k[0], -k[1], -k[2]])
        }
        FblLaw::Mpc { k } => DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 1.0, 0.0, 0.0, //
                0.0, 0.0, 1.0, 0.0, //
                -k[0], -k[1], -k[2], -k[3], //
                1.0, 0.0, 0.0, 0.0,
            ],
        ),
    }
}
