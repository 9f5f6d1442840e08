//! A system of thousands of buses: designs/activsg2000 (ACTIVSg2000, 2000 buses, 432
//! in-service generators, 13 buses with several) with `machines = "classical-default"`
//! on the algebraic network.

use std::path::PathBuf;

use excite_study::design_file::{DesignFile, Setting};
use excite_study::sim::network::NetworkSolution;
use excite_study::{ControllerKind, Job, Outcome, ScenarioOverrides, Study};

fn design() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/activsg2000/activsg2000.toml")
}

fn study(sets: &[&str]) -> Study {
    let settings: Vec<Setting> = sets.iter().map(|s| Setting::parse(s).unwrap()).collect();
    Study::load(DesignFile::load_with(&design(), &settings).unwrap(), None).unwrap()
}

/// Largest |VM − stored VM| [pu] and |VA − stored VA| [rad] over the buses.
fn deviation(net: &excite_study::grid::Network, vm: &[f64], va: &[f64]) -> (f64, f64) {
    let (mut dv, mut da) = (0.0f64, 0.0f64);
    for (k, b) in net.buses.iter().enumerate() {
        dv = dv.max((vm[k] - b.vm).abs());
        da = da.max((va[k] - b.va_deg.to_radians()).abs());
    }
    (dv, da)
}

#[test]
fn the_power_flow_is_the_stored_solution_and_the_machines_start_at_an_equilibrium() {
    let st = study(&[]);
    let sys = &st.system;
    let net = &sys.network;
    assert_eq!((net.buses.len(), net.gens.len()), (2000, 544));
    let m = &sys.machines.machines;
    assert_eq!(m.len(), net.gens.iter().filter(|g| g.in_service).count());
    assert_eq!(m.len(), 432);
    let names: std::collections::HashSet<&str> = m.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names.len(), m.len(), "unique names");
    // Bus 7400 has six in-service generators, G7400-1 … G7400-6.
    let at_7400: Vec<&str> = m
        .iter()
        .filter(|m| m.bus == 7400)
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(
        at_7400,
        [
            "G7400-1", "G7400-2", "G7400-3", "G7400-4", "G7400-5", "G7400-6"
        ]
    );
    // The case stores a solution with reactive limits enforced (176 of its in-service
    // generators sit at QMAX or QMIN, their buses off VG: PowerWorld's PV→PQ switching),
    // which excite's power flow does not do: from the set points VG it lands up to
    // 0.035 pu away. With every generator's VG at its bus's stored VM (the limited
    // generators held where the case found them), the power flow reproduces the stored
    // solution: it is a converged one, and excite's network equations are the case's.
    let pf = &sys.power_flow;
    let (dv, _) = deviation(net, &pf.vm, &pf.va);
    assert!(dv > 0.03, "without the limits: max |ΔVM| = {dv:e} pu");
    let mut held = net.clone();
    for g in held.gens.iter_mut() {
        g.vg = held.buses[net.bus_index(g.bus).unwrap()].vm;
    }
    let pf = excite_study::grid::solve_power_flow(&held, &Default::default()).unwrap();
    assert!(pf.converged);
    let (dv, da) = deviation(net, &pf.vm, &pf.va);
    assert!(dv < 1e-4, "max |ΔVM| = {dv:e} pu");
    // The angles agree to 8e-4 rad, not better: the stored solution itself leaves an
    // active-power mismatch in the case's own network (its injections at the stored
    // voltages, below: −1.57 MW net, at most 0.057 MW at one bus — spread over the
    // system, the rounding of its two-decimal PG/PD and what the export left out), which
    // the slack bus takes up (1237.75 MW solved, 1236.1 stored).
    assert!(da < 1e-3, "max |ΔVA| = {da:e} rad");
    let v: Vec<excite_study::grid::Complex64> = net
        .buses
        .iter()
        .map(|b| excite_study::grid::Complex64::from_polar(b.vm, b.va_deg.to_radians()))
        .collect();
    let mut p = vec![0.0; net.buses.len()];
    for (k, b) in net.buses.iter().enumerate() {
        p[k] -= (b.pd + b.gs * b.vm * b.vm) / net.base_mva;
    }
    for g in net.gens.iter().filter(|g| g.in_service) {
        p[net.bus_index(g.bus).unwrap()] += g.pg / net.base_mva;
    }
    for br in net.branches.iter().filter(|b| b.in_service) {
        let (f, t) = (
            net.bus_index(br.from).unwrap(),
            net.bus_index(br.to).unwrap(),
        );
        let (sf, st) = br.flows(v[f], v[t]);
        p[f] -= sf.re;
        p[t] -= st.re;
    }
    let total: f64 = p.iter().sum::<f64>() * net.base_mva;
    assert!(
        (1.0..3.0).contains(&total.abs()),
        "the stored solution's net active-power mismatch: {total} MW"
    );
    // Every machine at an exact equilibrium, in every phase's pre-fault network.
    let sc = st
        .scenario(Some("fault"), &ScenarioOverrides::default())
        .unwrap();
    let sim = st.simulation(&sc).unwrap();
    let (model, x0) = (sim.model(), sim.initial_state());
    let mut dx = vec![0.0; x0.len()];
    model.rhs_generic(x0, &vec![0.0; model.n_machines()], &mut dx);
    let worst = dx.iter().fold(0.0f64, |a, d| a.max(d.abs()));
    assert!(worst < 1e-8, "max |dx/dt| = {worst:e}");
    assert_eq!(x0.len(), 2 * 432, "classical machines: δ, Δω");
}

#[test]
fn the_sparse_solve_equals_the_dense_reduced_solve_on_every_phase() {
    let st = study(&[]);
    let sc = st
        .scenario(Some("fault"), &ScenarioOverrides::default())
        .unwrap();
    let sim = st.simulation(&sc).unwrap();
    let model = sim.model();
    let n = model.n_machines();
    let mut x = sim.initial_state().to_vec();
    for (k, s) in model.layout().machines.iter().enumerate() {
        x[s.delta] += 0.01 * (k % 7) as f64;
    }
    // Pre-fault (= cleared, the same network) and the fault.
    assert_eq!(model.phases().len(), 2);
    for phase in model.phases() {
        assert!(!phase.is_dense_algebraic(), "432 machines: the sparse path");
        let mut phase = phase.clone();
        let mut out = Vec::new();
        for dense in [false, true] {
            assert!(phase.set_dense(dense));
            let mut sol = NetworkSolution::<f64>::new(n);
            model.solve_network(&x, &mut sol);
            phase.solve(&mut sol);
            out.push([sol.i_re, sol.i_im, sol.v_re, sol.v_im]);
        }
        let mut worst = 0.0f64;
        for (a, b) in out[0].iter().zip(&out[1]) {
            for (p, q) in a.iter().zip(b) {
                worst = worst.max((p - q).abs());
            }
        }
        assert!(worst < 1e-12, "max |sparse − dense| = {worst:e} pu");
    }
}

#[test]
fn the_fault_case_runs_to_its_end_and_the_rule_needs_classical_machines() {
    let st = study(&[]);
    let job = Job {
        scenario: st
            .scenario(Some("fault"), &ScenarioOverrides::default())
            .unwrap(),
        variant: st
            .variant(ControllerKind::Avr, &Default::default())
            .unwrap(),
    };
    let run = match st.execute(&job, None).unwrap().outcome {
        Outcome::Done(r) => *r,
        Outcome::NotRun(m) => panic!("{m}"),
    };
    let s = &run.result.summary;
    assert!(s.status.failure().is_none(), "{:?}", s.status);
    assert!((s.t_final - 10.0).abs() < 1e-9);
    // The rule makes classical machines only.
    let settings = [Setting::parse("system.machine_model=\"two-axis\"").unwrap()];
    let e = Study::load(DesignFile::load_with(&design(), &settings).unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("classical-default") && e.contains("machine_model = \"classical\""),
        "{e}"
    );
    // A bad rule value names its key.
    let settings = [Setting::parse("system.classical_default.xd_p=0").unwrap()];
    let e = Study::load(DesignFile::load_with(&design(), &settings).unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("system.classical_default.xd_p"), "{e}");
}
