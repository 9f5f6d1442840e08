//! Several generators on one bus, and the classical machine table made by rule.
//!
//! Two identical classical machines at a bus, each half the rating, are one machine of
//! the full rating: with H and x'_d given on each machine's own base (the rule of
//! `MachineTable::classical_default`), the pair has twice the per-machine inertia and
//! half the per-machine reactance in parallel, and the bus's reactive power is shared by
//! MBASE — so the pair's EMFs equal the single machine's, and each of the two carries half
//! its currents. The angle trajectories then agree to the integrator's tolerance, on both
//! network formulations, and the sparse solve equals the dense reduced solve.

use excite_grid::{Complex64, Disturbance, Network};
use excite_sim::network::NetworkSolution;
use excite_sim::scenario::{Disturbance as PlantDisturbance, TimedDisturbance};
use excite_sim::{
    AvrOnly, ClassicalDefaults, IntegratorSettings, MachineKind, MachineTable, ModelOptions,
    NetworkFormulation, NetworkModel, PowerSystem, Scenario, SimSettings, Simulation,
};

const WSCC9: &str = include_str!("../../../designs/wscc9/wscc9.m");

/// WSCC 9 with generator 2 as is (`split = false`) or as two generators of half its PG,
/// QG and MBASE at bus 2 (`split = true`).
fn network(split: bool) -> Network {
    let mut net = Network::from_matpower_str(WSCC9, "wscc9.m").unwrap();
    if split {
        let mut g = net.gens[1].clone();
        g.pg /= 2.0;
        g.qg /= 2.0;
        g.mbase /= 2.0;
        net.gens[1] = g.clone();
        net.gens.insert(2, g);
        net.validate().unwrap();
    }
    net
}

fn system(split: bool, formulation: NetworkFormulation) -> PowerSystem {
    let net = network(split);
    let table = MachineTable::classical_default(&net, &ClassicalDefaults::default()).unwrap();
    let options = ModelOptions {
        kind: MachineKind::Classical,
        ..ModelOptions::default()
    };
    PowerSystem::new(net, table, None, options)
        .unwrap()
        .with_network_model(NetworkModel {
            formulation,
            ..NetworkModel::default()
        })
        .unwrap()
}

fn fault() -> Scenario {
    Scenario {
        name: "fault7".into(),
        description: String::new(),
        disturbances: vec![TimedDisturbance {
            disturbance: PlantDisturbance::Network(Disturbance::BusFault {
                bus: 7,
                z: Complex64::new(0.0, 0.0),
            }),
            t_on: 0.5,
            t_off: Some(0.6),
        }],
        monitored_lines: vec![(7, 8)],
        t_end: 3.0,
    }
}

fn settings() -> SimSettings {
    SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-10,
            atol: 1e-11,
            h_max: 0.01,
        },
        ..SimSettings::default()
    }
}

#[test]
fn the_rule_names_machines_by_bus_and_row_and_converts_to_the_system_base() {
    let net = network(true);
    let t = MachineTable::classical_default(&net, &ClassicalDefaults::default()).unwrap();
    let names: Vec<&str> = t.machines.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["G1-1", "G2-1", "G2-2", "G3-1"]);
    // G1: MBASE 247.5 MVA ≥ |S| = 76.5 MVA: H = 5·247.5/100 s, x'_d = 0.3·100/247.5 pu.
    let g1 = &t.machines[0];
    assert!((g1.h - 12.375).abs() < 1e-12 && (g1.x_d_prime - 0.3 / 2.475).abs() < 1e-15);
    assert_eq!(
        (g1.x_d, g1.x_q, g1.t_qo_prime, g1.d),
        (g1.x_d_prime, g1.x_d_prime, 0.0, 0.0)
    );
    // A machine rated below its operating point gets the base |S|/max_loading.
    let mut small = network(false);
    small.gens[2].mbase = 10.0;
    let t = MachineTable::classical_default(&small, &ClassicalDefaults::default()).unwrap();
    let s = 85.0f64.hypot(10.9);
    assert!((t.machines[2].h - 5.0 * s / 100.0).abs() < 1e-12);
    // MBASE = 0: the system base.
    small.gens[2].mbase = 0.0;
    let t = MachineTable::classical_default(&small, &ClassicalDefaults::default()).unwrap();
    assert!((t.machines[2].h - 5.0).abs() < 1e-12);
    // An out-of-service generator has no machine but keeps its place in the names.
    let mut out = network(true);
    out.gens[1].in_service = false;
    let t = MachineTable::classical_default(&out, &ClassicalDefaults::default()).unwrap();
    let names: Vec<&str> = t.machines.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["G1-1", "G2-2", "G3-1"]);
    // Bad rule values are refused naming the key.
    let bad = ClassicalDefaults {
        h_s: -1.0,
        ..ClassicalDefaults::default()
    };
    let e = MachineTable::classical_default(&net, &bad)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("system.classical_default.H_s") && e.contains("-1"),
        "{e}"
    );
}

#[test]
fn machine_rows_match_the_generators_of_a_bus_in_order() {
    let net = network(true);
    let mut t = MachineTable::classical_default(&net, &ClassicalDefaults::default()).unwrap();
    let options = ModelOptions {
        kind: MachineKind::Classical,
        ..ModelOptions::default()
    };
    // One row too few at bus 2: the generator left over is named.
    let mut short = t.clone();
    short.machines.remove(2);
    let e = PowerSystem::new(net.clone(), short, None, options)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bus 2") && e.contains("generator 2 of 2"), "{e}");
    // One row too many.
    let extra = t.machines[1].clone();
    t.machines.push(excite_sim::MachineData {
        name: "G2-3".into(),
        ..extra
    });
    let e = PowerSystem::new(net, t, None, options)
        .unwrap_err()
        .to_string();
    assert!(e.contains("G2-3") && e.contains("only 2 in-service"), "{e}");
}

#[test]
fn two_half_machines_at_a_bus_swing_as_one_machine_of_double_rating() {
    for formulation in [NetworkFormulation::Reduced, NetworkFormulation::Algebraic] {
        let one = Simulation::from_scenario(&system(false, formulation), &fault(), &settings())
            .unwrap()
            .run(&mut AvrOnly)
            .unwrap();
        let two = Simulation::from_scenario(&system(true, formulation), &fault(), &settings())
            .unwrap()
            .run(&mut AvrOnly)
            .unwrap();
        let (a, b) = (&one.trajectory, &two.trajectory);
        assert_eq!(a.t.len(), b.t.len());
        let mut worst = 0.0f64;
        for r in 0..a.t.len() {
            assert!((a.t[r] - b.t[r]).abs() < 1e-12);
            // Machines: one [G1, G2, G3], two [G1, G2-1, G2-2, G3].
            for (i, j) in [(0, 0), (1, 1), (1, 2), (2, 3)] {
                worst = worst.max((a.machines[i].delta[r] - b.machines[j].delta[r]).abs());
            }
            // Each half carries half the electrical power.
            let pe = b.machines[1].pe[r] + b.machines[2].pe[r];
            assert!(
                (a.machines[1].pe[r] - pe).abs() < 1e-6,
                "t = {}: Pe",
                a.t[r]
            );
            assert!((b.machines[1].pe[r] - b.machines[2].pe[r]).abs() < 1e-9);
            assert!(
                (a.lines[0].p_mw[r] - b.lines[0].p_mw[r]).abs() < 1e-4,
                "line 7-8 [MW]"
            );
        }
        let d2 = &a.machines[1].delta;
        let swing = d2.iter().fold(0.0f64, |m, d| m.max((d - d2[0]).abs()));
        assert!(swing > 0.2, "the fault swings G2 (by {swing} rad)");
        assert!(worst < 1e-7, "{formulation:?}: max |Δδ| = {worst:e} rad");
    }
}

#[test]
fn the_sparse_solve_equals_the_dense_reduced_solve() {
    // At the initial state and at a perturbed one, in every phase of the fault.
    let sys = system(true, NetworkFormulation::Algebraic);
    let mut sc = fault();
    sc.monitored_lines.clear();
    let (model, x0, _) = sys.plant(&sc).unwrap();
    let n = model.n_machines();
    let mut x = x0.clone();
    for (k, s) in model.layout().machines.iter().enumerate() {
        x[s.delta] += 0.1 * (k as f64 + 1.0);
    }
    for phase in model.phases() {
        let mut phase = phase.clone();
        for state in [&x0, &x] {
            let mut out = Vec::new();
            for dense in [false, true] {
                assert!(phase.set_dense(dense));
                let mut sol = NetworkSolution::<f64>::new(n);
                model.solve_network(state, &mut sol);
                phase.solve(&mut sol);
                out.push((sol.i_re, sol.i_im, sol.v_re, sol.v_im));
            }
            let (s, d) = (&out[0], &out[1]);
            for k in 0..n {
                for (p, q) in [(&s.0, &d.0), (&s.1, &d.1), (&s.2, &d.2), (&s.3, &d.3)] {
                    assert!(
                        (p[k] - q[k]).abs() < 1e-12,
                        "machine {k}: {} vs {}",
                        p[k],
                        q[k]
                    );
                }
            }
        }
    }
}
