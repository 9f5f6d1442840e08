//! The benchmark-controls testbed (designs/ieee39-controls.toml) beside the
//! paper-literal one (designs/paper.toml): the AVR-only case 3 decays over 60 s with
//! finite settling times, and the PSS baseline runs every case on both.

use std::path::PathBuf;

use excite_study::batch::{Job, Outcome};
use excite_study::design_file::DesignFile;
use excite_study::variant::ControllerKind;
use excite_study::{ScenarioOverrides, Study};

fn study(name: &str) -> Study {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../designs")
        .join(name);
    Study::load(DesignFile::load(&path).unwrap(), None).unwrap()
}

fn run(
    study: &Study,
    case: &str,
    kind: ControllerKind,
    t_end: Option<f64>,
) -> excite_sim::SimResult {
    let scenario = study
        .scenario(
            Some(case),
            &ScenarioOverrides {
                t_end,
                ..Default::default()
            },
        )
        .unwrap();
    let variant = study.variant(kind, &Default::default()).unwrap();
    let out = study.execute(&Job { scenario, variant }, None).unwrap();
    match out.outcome {
        Outcome::Done(run) => run.result,
        other => panic!("{case}/{kind:?}: {other:?}"),
    }
}

#[test]
fn avr_only_case3_decays_over_60_s_on_the_benchmark_controls_testbed() {
    let s = study("ieee39-controls.toml");
    let r = run(&s, "case3", ControllerKind::Avr, Some(60.0));
    assert!(r.summary.stable, "{}", r.summary.one_line());
    let tr = &r.trajectory;
    let last: f64 = (0..tr.len())
        .filter(|&k| tr.t[k] >= 55.0)
        .flat_map(|k| tr.machines.iter().map(move |m| m.dw[k].abs()))
        .fold(0.0, f64::max);
    let peak: f64 = (0..tr.len())
        .filter(|&k| tr.t[k] >= 10.0 && tr.t[k] <= 15.0)
        .flat_map(|k| tr.machines.iter().map(move |m| m.dw[k].abs()))
        .fold(0.0, f64::max);
    println!("max |Δω|: 10–15 s {peak:.4e}, 55–60 s {last:.3e} rad/s");
    assert!(last < 1e-3 * peak, "{last} vs {peak}");
    for m in &r.summary.machines {
        assert!(m.settling_time_s.is_some_and(f64::is_finite), "{m:?}");
    }
    // The paper-literal testbed over the same 60 s: the AVR-only operating point is
    // unstable (+0.396 ± 6.33j), so the same trip does not decay there.
    let p = run(
        &study("paper.toml"),
        "case3",
        ControllerKind::Avr,
        Some(60.0),
    );
    assert!(!p.summary.stable, "{}", p.summary.one_line());
}

#[test]
fn pss_runs_every_case_on_both_testbeds() {
    for name in ["paper.toml", "ieee39-controls.toml"] {
        let s = study(name);
        for case in s.case_names() {
            let r = run(&s, &case, ControllerKind::Pss, None);
            assert!(
                r.summary.status.failure().is_none(),
                "{name}/{case}: {:?}",
                r.summary.status
            );
            println!("{name}/{case}/pss: {}", r.summary.one_line());
            if name == "ieee39-controls.toml" {
                assert!(r.summary.stable, "{name}/{case}: {}", r.summary.one_line());
            }
        }
        // The PSS devices are on the controlled machines only.
        let pss = s.pss().unwrap();
        assert_eq!(
            pss.tunings
                .iter()
                .map(|t| t.machine.as_str())
                .collect::<Vec<_>>(),
            ["G3", "G4"]
        );
    }
}
