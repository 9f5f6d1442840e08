//! The IEEE 39-bus system from the project's data (designs/ieee39): initialisation,
//! flat run, integrator convergence, field limits, a classical cross-check.

use std::path::PathBuf;

use excite_grid::{Complex64, Disturbance, Network};
use excite_sim::{
    AvrOnly, IntegratorSettings, MachineKind, MachineModel, MachineTable, ModelOptions,
    NetworkSolution, PowerSystem, Scenario, SimResult, SimSettings, Simulation, TimedDisturbance,
};

fn data(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../designs/ieee39")
        .join(file)
}

fn system(kind: MachineKind) -> PowerSystem {
    let net = Network::from_matpower_file(&data("case39.m")).unwrap();
    let table = MachineTable::from_csv_file(&data("machines.csv")).unwrap();
    let options = ModelOptions {
        kind,
        ..ModelOptions::default()
    };
    PowerSystem::new(net, table, Some(39), options).unwrap()
}

fn bus_fault(bus: u32, t_on: f64, t_off: f64, t_end: f64) -> Scenario {
    Scenario {
        name: format!("fault{bus}"),
        description: String::new(),
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::BusFault {
                bus,
                z: Complex64::new(0.0, 0.0),
            }
            .into(),
            t_on,
            t_off: Some(t_off),
        }],
        monitored_lines: vec![(15, 16)],
        t_end,
    }
}

fn run(sys: &PowerSystem, sc: &Scenario, integrator: IntegratorSettings) -> SimResult {
    let s = SimSettings {
        integrator,
        ..SimSettings::default()
    };
    Simulation::from_scenario(sys, sc, &s)
        .unwrap()
        .run(&mut AvrOnly)
        .unwrap()
}

#[test]
fn initial_state_reproduces_the_power_flow_and_is_an_equilibrium() {
    let sys = system(MachineKind::TwoAxis);
    let (model, x0, _) = sys.plant(&Scenario::flat("flat", 1.0)).unwrap();
    let mut sol = NetworkSolution::<f64>::new(model.n_machines());
    model.solve_network(&x0, &mut sol);
    let op = sys.terminal_points();
    for (k, op) in op.iter().enumerate() {
        let m = model.machine(k).data();
        // Stator quantities against the power flow (independent of the model's
        // equations: Pe, terminal Q and Vt at the power-flow point).
        assert!((sol.p_e[k] - op.s.re).abs() < 1e-8, "{}: Pe", m.name);
        let q_terminal = sol.q_e[k] - m.x_d_prime * (sol.i_d[k].powi(2) + sol.i_q[k].powi(2));
        assert!((q_terminal - op.s.im).abs() < 1e-8, "{}: Qg", m.name);
        assert!((sol.v_t[k] - op.v.norm()).abs() < 1e-9, "{}: Vt", m.name);
        // E'_d = (x_q − x'_d) I_q at the equilibrium of a two-axis machine.
        if let Some(i) = model.layout().machines[k].e_d_prime {
            assert!((x0[i] - (m.x_q - m.x_d_prime) * sol.i_q[k]).abs() < 1e-9);
        }
    }
    // G10 (T'_qo = 0) is one-axis, G1 has no exciter.
    assert_eq!(model.machine(9).kind(), MachineKind::OneAxis);
    assert!(model.first_order_field(0).is_none() && model.layout().machines[0].efd.is_none());
    assert_eq!(model.n_states(), 9 * 4 + 3 + 9);
    let mut dx = vec![0.0; x0.len()];
    model.rhs_generic(&x0, &[0.0; 10], &mut dx);
    let worst = dx.iter().fold(0.0f64, |a, d| a.max(d.abs()));
    assert!(worst < 1e-9, "max |dx/dt| = {worst:e}");
}

#[test]
fn flat_run_stays_at_the_initial_state() {
    let sys = system(MachineKind::TwoAxis);
    for integrator in [
        IntegratorSettings::DEFAULT_DOPRI5,
        IntegratorSettings::Rk4 { dt: 1e-3 },
    ] {
        let r = run(&sys, &Scenario::flat("flat", 20.0), integrator);
        assert!(r.summary.stable);
        let tr = &r.trajectory;
        assert_eq!(*tr.t.last().unwrap(), 20.0);
        assert_eq!(tr.len(), 2001);
        let x0 = tr.plant_state(0).to_vec();
        let mut worst = 0.0f64;
        for k in 0..tr.len() {
            for (a, b) in tr.plant_state(k).iter().zip(&x0) {
                worst = worst.max((a - b).abs());
            }
        }
        eprintln!("{}: max state deviation {worst:e}", integrator.describe());
        assert!(worst < 1e-8, "{worst:e}");
    }
}

#[test]
fn adaptive_and_rk4_converge_to_a_tight_reference_on_case1() {
    let sys = system(MachineKind::TwoAxis);
    let case1 = bus_fault(32, 10.0, 10.12, 20.0);
    let reference = run(
        &sys,
        &case1,
        IntegratorSettings::Dopri5 {
            rtol: 1e-12,
            atol: 1e-12,
            h_max: 0.05,
        },
    );
    let max_angle_error = |r: &SimResult| {
        assert!(
            r.trajectory.t == reference.trajectory.t,
            "output times differ"
        );
        let mut e = 0.0f64;
        for (a, b) in r
            .trajectory
            .machines
            .iter()
            .zip(&reference.trajectory.machines)
        {
            for (x, y) in a.delta.iter().zip(&b.delta) {
                e = e.max((x - y).abs());
            }
        }
        e
    };
    let default = run(&sys, &case1, IntegratorSettings::DEFAULT_DOPRI5);
    let rk4 = run(&sys, &case1, IntegratorSettings::Rk4 { dt: 1e-3 });
    let (e_default, e_rk4) = (max_angle_error(&default), max_angle_error(&rk4));
    eprintln!(
        "case1: default DOPRI5 {e_default:.2e} rad ({} steps), RK4 1 ms {e_rk4:.2e} rad",
        default.summary.steps
    );
    assert!(e_default < 1e-4, "{e_default:e}");
    assert!(e_rk4 < 1e-4, "{e_rk4:e}");
    // The verdicts agree too (the loss instant to well under a millisecond).
    assert_eq!(default.summary.stable, reference.summary.stable);
    if let (Some(a), Some(b)) = (default.summary.t_loss, reference.summary.t_loss) {
        assert!((a - b).abs() < 1e-4, "{a} vs {b}");
    }
}

#[test]
fn field_limit_is_non_windup_on_case1() {
    let sys = system(MachineKind::TwoAxis);
    let r = run(
        &sys,
        &bus_fault(32, 10.0, 10.12, 12.0),
        IntegratorSettings::DEFAULT_DOPRI5,
    );
    let sim = Simulation::from_scenario(
        &sys,
        &bus_fault(32, 10.0, 10.12, 12.0),
        &SimSettings::default(),
    )
    .unwrap();
    let model = sim.model();
    let g3 = model.machine_index("G3").unwrap();
    let e = *model.first_order_field(g3).unwrap();
    let m = &r.trajectory.machines[g3];
    // The bolted terminal fault drives G3's exciter to its ceiling.
    assert!(r.summary.machines[g3].time_at_field_limit_s > 0.05);
    let t = &r.trajectory.t;
    let u: Vec<f64> = (0..t.len())
        .map(|k| e.commanded(m.vt[k], m.vc[k]))
        .collect();
    let mut held = 0;
    for (efd, t) in m.efd.iter().zip(t) {
        assert!((e.efd_min..=e.efd_max).contains(efd), "Efd = {efd} at {t}");
    }
    for k in 0..t.len() - 1 {
        if t[k + 1] == t[k] {
            continue; // an event instant (left and right limits)
        }
        if m.efd[k] == e.efd_max && m.efd[k + 1] == e.efd_max {
            // Held at the ceiling over an interval only while the command is above it …
            held += 1;
            assert!(
                u[k] >= e.efd_max - 1e-6 && u[k + 1] >= e.efd_max - 1e-6,
                "held at t = {}",
                t[k]
            );
        }
        if m.efd[k] == e.efd_max && u[k] < e.efd_max - 1e-3 {
            // … and it leaves the ceiling without delay (no wind-up).
            assert!(
                m.efd[k + 1] < e.efd_max,
                "stuck at the ceiling at t = {}",
                t[k]
            );
        }
    }
    assert!(held > 3, "{held} rows at the ceiling");
}

#[test]
fn classical_model_cross_check_fault_at_bus_16() {
    // NOTES (independent tool, classical model, D = 0, constant-impedance loads): a 0.1 s
    // bolted fault at bus 16 is stable with a maximum swing of about 59° relative to G1.
    let sys = system(MachineKind::Classical);
    let r = run(
        &sys,
        &bus_fault(16, 1.0, 1.1, 6.0),
        IntegratorSettings::DEFAULT_DOPRI5,
    );
    assert!(r.summary.stable);
    let tr = &r.trajectory;
    let g1 = &tr.machines[0];
    let mut swing = 0.0f64;
    for m in &tr.machines[1..] {
        let rel0 = m.delta[0] - g1.delta[0];
        for k in 0..tr.len() {
            swing = swing.max((m.delta[k] - g1.delta[k] - rel0).abs());
        }
    }
    eprintln!(
        "classical, 0.1 s fault at bus 16: max swing {:.2}°",
        swing.to_degrees()
    );
    assert!(
        (swing.to_degrees() - 59.0).abs() < 2.0,
        "{}",
        swing.to_degrees()
    );
    // A much longer fault loses synchronism.
    let r = run(
        &sys,
        &bus_fault(16, 1.0, 1.5, 6.0),
        IntegratorSettings::DEFAULT_DOPRI5,
    );
    assert!(!r.summary.stable && r.summary.t_loss.is_some());
}

#[test]
fn every_machine_model_starts_at_an_equilibrium() {
    for kind in [
        MachineKind::Classical,
        MachineKind::OneAxis,
        MachineKind::TwoAxis,
    ] {
        let sys = system(kind);
        let (model, x0, _) = sys.plant(&Scenario::flat("flat", 1.0)).unwrap();
        let mut dx = vec![0.0; x0.len()];
        model.rhs_generic(&x0, &[0.0; 10], &mut dx);
        let worst = dx.iter().fold(0.0f64, |a, d| a.max(d.abs()));
        assert!(worst < 1e-9, "{kind:?}: max |dx/dt| = {worst:e}");
        // States per machine: classical 2; one-axis 3 (+ Efd); two-axis 4 (+ Efd) except
        // the one-axis G10; G1 has no exciter.
        let expected = match kind {
            MachineKind::Classical => 10 * 2,
            MachineKind::OneAxis => 10 * 3 + 9,
            MachineKind::TwoAxis => 9 * 4 + 3 + 9,
        };
        assert_eq!(model.n_states(), expected, "{kind:?}");
        assert_eq!(
            model.layout().name(2),
            if kind == MachineKind::Classical {
                "G2.delta"
            } else {
                "G1.e_q_prime"
            }
        );
    }
}

/// `time_near_field_limit_s` (Efd within 1e-3 pu of a limit, held or not, located on the
/// dense output) against a second count: the rows of the same run sampled every 0.2 ms,
/// linearly interpolated. Each entry into or exit from the band costs the row count at
/// most one row interval, so the two agree within (crossings + 2) · 0.2 ms; the held
/// time is part of it.
#[test]
fn time_near_the_field_limit_agrees_with_a_finely_sampled_count() {
    let sys = system(MachineKind::TwoAxis);
    let dt = 2e-4;
    let s = SimSettings {
        output_dt: dt,
        ..SimSettings::default()
    };
    let sc = bus_fault(32, 10.0, 10.12, 14.0);
    let sim = Simulation::from_scenario(&sys, &sc, &s).unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let band = excite_sim::metrics::FIELD_LIMIT_BAND;
    let t = &r.trajectory.t;
    let mut examined = 0;
    for (k, m) in r.trajectory.machines.iter().enumerate() {
        let Some(e) = sim.model().first_order_field(k) else {
            continue;
        };
        let (lo, hi) = (e.efd_min + band, e.efd_max - band);
        // Length of the part of a segment (values a → b over dt) where the value is ≥ c.
        let above = |a: f64, b: f64, dt: f64, c: f64| match (a >= c, b >= c) {
            (true, true) => dt,
            (false, false) => 0.0,
            (true, false) => dt * (a - c) / (a - b),
            (false, true) => dt * (b - c) / (b - a),
        };
        let (mut count, mut crossings) = (0.0, 0usize);
        for j in 1..t.len() {
            let (a, b, h) = (m.efd[j - 1], m.efd[j], t[j] - t[j - 1]);
            count += above(a, b, h, hi) + above(-a, -b, h, -lo);
            let inside = |v: f64| v >= hi || v <= lo;
            crossings += usize::from(inside(a) != inside(b));
        }
        let mm = &r.summary.machines[k];
        let near = mm.time_near_field_limit_s;
        let tol = (crossings + 2) as f64 * dt;
        assert!(
            (near - count).abs() <= tol,
            "{}: {near} s located, {count} s counted ({crossings} crossings)",
            m.name
        );
        assert!(near >= mm.time_at_field_limit_s - 1e-12, "{}", m.name);
        if near > 0.0 {
            examined += 1;
        }
    }
    // The terminal fault of G3 drives several exciters to their ceiling.
    assert!(examined >= 3, "{examined} machines at a limit");
    let g3 = sim.model().machine_index("G3").unwrap();
    assert!(r.summary.machines[g3].time_near_field_limit_s > 0.05);
}

/// The machine model per machine (the table's `model` column): every machine classical
/// by its row under a two-axis design is the classical design, bit for bit; a mixed
/// system gives each machine its own states.
#[test]
fn the_machine_model_is_chosen_per_machine() {
    let net = Network::from_matpower_file(&data("case39.m")).unwrap();
    let mut table = MachineTable::from_csv_file(&data("machines.csv")).unwrap();
    for m in &mut table.machines {
        m.model = Some(MachineKind::Classical);
    }
    let by_row = PowerSystem::new(net, table.clone(), Some(39), ModelOptions::default()).unwrap();
    let sc = bus_fault(16, 0.5, 0.6, 3.0);
    let run = |sys: &PowerSystem| {
        Simulation::from_scenario(sys, &sc, &SimSettings::default())
            .unwrap()
            .run(&mut AvrOnly)
            .unwrap()
    };
    let (a, b) = (run(&by_row), run(&system(MachineKind::Classical)));
    assert_eq!(a.trajectory.plant_states, b.trajectory.plant_states);
    // G1 classical, the others two-axis.
    for m in &mut table.machines[1..] {
        m.model = None;
    }
    let net = Network::from_matpower_file(&data("case39.m")).unwrap();
    let mixed = PowerSystem::new(net, table, Some(39), ModelOptions::default()).unwrap();
    let (model, x0, _) = mixed.plant(&sc).unwrap();
    let l = model.layout();
    let names: Vec<&str> = (0..l.len()).map(|k| l.name(k)).collect();
    assert!(names.contains(&"G2.e_q_prime"), "{names:?}");
    assert!(!names.iter().any(|n| n.starts_with("G1.e_")), "{names:?}");
    assert_eq!(model.machine(0).kind(), MachineKind::Classical);
    assert_eq!(model.machine(1).kind(), MachineKind::TwoAxis);
    // Initialised at rest like any other system.
    let mut dx = vec![0.0; x0.len()];
    model.rhs_generic(&x0, &vec![0.0; model.n_machines()], &mut dx);
    assert!(dx.iter().all(|d| d.abs() < 1e-8), "{dx:?}");
    let r = run(&mixed);
    assert!(r.summary.stable);
}
