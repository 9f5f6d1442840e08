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
    let e = Study::load(file, None).err().expect("refused").to_string();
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
    let e = Study::load(file, None).err().expect("refused").to_string();
    assert!(e.contains("kp") && e.contains("zip_p"), "{e}");
}
