//! The algebraic network formulation (`[network] formulation = "algebraic"`) against the
//! reduced one, and voltage-dependent loads (`[loads]`).

use std::path::PathBuf;

use excite_study::design_file::{DesignFile, Setting};
use excite_study::{ControllerKind, Job, Outcome, ScenarioOverrides, Study};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn study(design: &str, sets: &[&str]) -> Study {
    let settings: Vec<Setting> = sets.iter().map(|s| Setting::parse(s).unwrap()).collect();
    let file = DesignFile::load_with(&root().join(design), &settings).unwrap();
    Study::load(file, None).unwrap()
}

fn run(study: &Study, case: &str, kind: ControllerKind) -> excite_study::Run {
    let job = Job {
        scenario: study
            .scenario(Some(case), &ScenarioOverrides::default())
            .unwrap(),
        variant: study.variant(kind, &Default::default()).unwrap(),
    };
    match study.execute(&job, None).unwrap().outcome {
        Outcome::Done(r) => *r,
        Outcome::NotRun(m) => panic!("{m}"),
    }
}

/// Largest |Δδ| [rad] and |ΔVt| [pu] between two runs on the same output grid.
fn difference(a: &excite_study::Run, b: &excite_study::Run) -> (f64, f64) {
    let (ta, tb) = (&a.result.trajectory, &b.result.trajectory);
    assert_eq!(ta.t, tb.t, "the same output grid");
    let (mut dd, mut dv) = (0.0f64, 0.0f64);
    for (ma, mb) in ta.machines.iter().zip(&tb.machines) {
        for (x, y) in ma.delta.iter().zip(&mb.delta) {
            dd = dd.max((x - y).abs());
        }
        for (x, y) in ma.vt.iter().zip(&mb.vt) {
            dv = dv.max((x - y).abs());
        }
    }
    (dd, dv)
}

#[test]
fn constant_impedance_loads_reproduce_the_reduced_network_on_the_39_bus_cases() {
    let tight = [
        "simulation.rtol=1e-11",
        "simulation.atol=1e-11",
        "simulation.t_end=13",
    ];
    let reduced = study("designs/paper.toml", &tight);
    let mut sets = tight.to_vec();
    sets.push("network.formulation=\"algebraic\"");
    let algebraic = study("designs/paper.toml", &sets);
    for case in ["case1", "case2", "case3"] {
        for kind in [ControllerKind::Avr, ControllerKind::Lqr] {
            let a = run(&reduced, case, kind);
            let b = run(&algebraic, case, kind);
            let (dd, dv) = difference(&a, &b);
            println!("{case} {kind:?}: max |Δδ| = {dd:.2e} rad, max |ΔVt| = {dv:.2e} pu");
            assert!(dd < 1e-8, "{case} {kind:?}: δ differs by {dd:e} rad");
            assert!(dv < 1e-8, "{case} {kind:?}: Vt differs by {dv:e} pu");
        }
    }
}

#[test]
fn the_reduced_network_refuses_voltage_dependent_loads_naming_the_key() {
    let settings = vec![Setting::parse("loads.kp=1").unwrap()];
    let file = DesignFile::load_with(&root().join("designs/paper.toml"), &settings).unwrap();
    let e = Study::load(file, None).expect_err("refused").to_string();
    assert!(
        e.contains("network.formulation") && e.contains("algebraic"),
        "{e}"
    );
    let settings = vec![
        Setting::parse("network.formulation=\"algebraic\"").unwrap(),
        Setting::parse("loads.kp=1").unwrap(),
        Setting::parse("loads.zip_p=[0.2, 0.3, 0.5]").unwrap(),
    ];
    let file = DesignFile::load_with(&root().join("designs/paper.toml"), &settings).unwrap();
    let e = Study::load(file, None).expect_err("refused").to_string();
    assert!(e.contains("kp") && e.contains("zip_p"), "{e}");
}

/// `Study::with_network_model` (the report's load-model section): on constant-impedance
/// loads the algebraic network gives the reduced network's CCT (a second formulation of
/// the same network); the `pss` variant keeps the stabilizers tuned on the study's own
/// loads (the tuning refuses voltage-dependent loads) and acts (its CCT differs from the
/// AVR's); on constant-power loads the CCT moves.
#[test]
fn a_study_on_other_loads_keeps_its_pss_and_the_cct_of_the_same_network() {
    use excite_sim::{LoadCharacteristic, LoadModel, NetworkFormulation, NetworkModel};
    use excite_study::FaultArg;
    use excite_study::margins::CctSpec;
    let base = study("designs/paper.toml", &[]);
    let on = |k: f64| {
        base.with_network_model(NetworkModel {
            formulation: NetworkFormulation::Algebraic,
            loads: LoadModel {
                p: LoadCharacteristic::Exponential(k),
                q: LoadCharacteristic::Exponential(k),
                ..LoadModel::default()
            },
        })
        .unwrap()
    };
    let (z, p) = (on(2.0), on(0.0));
    let spec = CctSpec::new(FaultArg::Bus(32));
    let cct = |s: &Study, kind: ControllerKind| {
        s.cct(&spec, &s.variant(kind, &Default::default()).unwrap(), false)
            .unwrap()
            .cct_s
            .unwrap()
    };
    let (avr_reduced, avr_z, avr_p) = (
        cct(&base, ControllerKind::Avr),
        cct(&z, ControllerKind::Avr),
        cct(&p, ControllerKind::Avr),
    );
    let (pss_reduced, pss_p) = (
        cct(&base, ControllerKind::Pss),
        cct(&p, ControllerKind::Pss),
    );
    println!(
        "bus:32 CCT: avr reduced {avr_reduced:.5} s, algebraic Z {avr_z:.5} s, P {avr_p:.5} s; \
         pss reduced {pss_reduced:.5} s, P {pss_p:.5} s"
    );
    assert_eq!(avr_z, avr_reduced, "the same network, the same bracket");
    assert!(
        (avr_p - avr_z).abs() > 2.0 * spec.search.tol,
        "the load model matters"
    );
    assert!(
        (pss_reduced - avr_reduced).abs() > 2.0 * spec.search.tol,
        "the PSS acts"
    );
    assert_eq!(
        p.pss().unwrap().tunings,
        base.pss().unwrap().tunings,
        "tuned once, on the study's loads"
    );
    assert!(
        p.tune_pss(&Default::default()).is_err(),
        "the tuning itself refuses P loads"
    );
}

/// The rotor angles δ_i − δ_1 of ANDES 2.0.0's run of the same case, from
/// `tests/reference/andes/<file>` (t, then G2…G10).
fn andes_angles(file: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(root().join("tests/reference/andes").join(file)).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect()
}

/// Voltage-dependent loads on the classical 39-bus system against an independent
/// simulator (ANDES 2.0.0, `tests/reference/andes/ieee39_loads.py`, its settings and the
/// convention mapping in `ieee39_loads.md`): a fault at bus 16 through j0.05 pu from 1.00
/// to 1.05 s, every load constant power, then constant current (no low-voltage
/// conversion in either tool: ANDES converts none during a simulation). Over 5 s the
/// angles δ_i − δ_1 agree to 2.3e-5 and 2.6e-5 rad (swings of 0.76 rad); the rest is
/// ANDES's event timing (its trapezoid step across a switching uses the pre-switching
/// derivative, so its fault acts about 5e-5 s late: moving excite's fault by that
/// brings the difference to 1.8e-6 / 1.3e-6 rad), hence the 5e-5 rad bound.
#[test]
fn constant_power_and_constant_current_loads_agree_with_andes_on_the_classical_39_bus() {
    for (k, file, measured) in [
        ("0", "ieee39_classical_constant_power.csv", 2.27e-5),
        ("1", "ieee39_classical_constant_current.csv", 2.59e-5),
    ] {
        let sets = [
            format!("loads.kp={k}"),
            format!("loads.kq={k}"),
            "loads.power_to_impedance_below=0".to_string(),
            "loads.current_to_impedance_below=0".to_string(),
        ];
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let s = study("tests/reference/andes/ieee39_loads.toml", &sets);
        let r = run(&s, "x005_16", ControllerKind::Avr);
        assert!(
            r.result.summary.stable,
            "{file}: {:?}",
            r.result.summary.status
        );
        let traj = &r.result.trajectory;
        let andes = andes_angles(file);
        // The output grid without the second row of each event (its right limit: the
        // angles are continuous there).
        let rows: Vec<usize> = (0..traj.len())
            .filter(|&k| k == 0 || traj.t[k] != traj.t[k - 1])
            .collect();
        assert_eq!(rows.len(), andes.len(), "{file}: the same 0.01-s grid");
        let g1 = traj.machine("G1").unwrap();
        let (mut worst, mut at) = (0.0f64, (0.0, String::new()));
        for (&row, a) in rows.iter().zip(&andes) {
            assert!(
                (traj.t[row] - a[0]).abs() < 1e-9,
                "{file}: t {} vs {}",
                traj.t[row],
                a[0]
            );
            for g in 2..=10 {
                let name = format!("G{g}");
                let m = traj.machine(&name).unwrap();
                let d = (m.delta[row] - g1.delta[row] - a[g - 1]).abs();
                if d > worst {
                    (worst, at) = (d, (a[0], name));
                }
            }
        }
        println!(
            "{file}: max |Δ(δ_i − δ_1)| = {worst:.3e} rad ({} at {:.2} s; ANDES check: {measured:.2e})",
            at.1, at.0
        );
        assert!(
            worst < 5e-5,
            "{file}: {worst:.3e} rad ({} at {} s)",
            at.1,
            at.0
        );
    }
}
