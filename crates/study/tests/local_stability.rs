//! The local stability along a run (`SimSettings::local_stability_dt`, `excite run
//! --local-stability`) against two independent references: the modes of `excite modes`
//! at the operating point, and the exact (AD) plant Jacobian at a state after a
//! disturbance.

use std::path::PathBuf;

use excite_sim::analysis::{ModalOptions, ModeKind, StateLabels, jacobian, modal_analysis};
use excite_study::design_file::DesignFile;
use excite_study::{ControllerKind, FaultArg, Job, Outcome, ScenarioOverrides, Study};

fn controls(local_stability_dt: Option<f64>) -> Study {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39-controls.toml");
    let mut s = Study::load(DesignFile::load(&path).unwrap(), None).unwrap();
    s.settings.local_stability_dt = local_stability_dt;
    s
}

fn run(s: &Study, case: &str, kind: ControllerKind, t_end: f64) -> excite_sim::SimResult {
    // A short run: the case's fault (bus 32 in case 1) from 0.3 to 0.35 s.
    let overrides = if t_end < 10.0 {
        ScenarioOverrides {
            faults: vec![FaultArg::Bus(32)],
            t_fault: Some(0.3),
            t_clear: Some(0.35),
            t_end: Some(t_end),
            ..Default::default()
        }
    } else {
        ScenarioOverrides {
            t_end: Some(t_end),
            ..Default::default()
        }
    };
    let scenario = s.scenario(Some(case), &overrides).unwrap();
    let variant = s.variant(kind, &Default::default()).unwrap();
    match s.execute(&Job { scenario, variant }, None).unwrap().outcome {
        Outcome::Done(r) => r.result,
        Outcome::NotRun(m) => panic!("not run: {m}"),
    }
}

/// The first sample is the operating point's: its largest real part and participations
/// are those of `excite modes` (the same closed-loop Jacobian; for FBL-LQR on the
/// benchmark testbed the near-neutral real mode +0.0017 1/s in G3.δ and the E'q of G4
/// and G3). Samples fall every 50 ms on the output rows, the CSV carries them in
/// `max_re_lambda` (empty between), and a run without the option has neither (and the
/// same right-hand side evaluations: the samples' are not the run's).
#[test]
fn the_first_sample_is_the_operating_points_mode() {
    let s = controls(Some(0.05));
    let r = run(&s, "case1", ControllerKind::Lqr, 0.5);
    let ls = r.trajectory.local_stability.as_ref().expect("recorded");
    assert_eq!(ls.len(), 11, "0, 0.05, …, 0.5 s");
    for (k, sample) in ls.iter().enumerate() {
        assert!((sample.t - 0.05 * k as f64).abs() < 1e-9, "{sample:?}");
        assert_eq!(r.trajectory.t[sample.row], sample.t);
    }
    let modes = s
        .modes(&s.variant(ControllerKind::Lqr, &Default::default()).unwrap())
        .unwrap();
    let first = modes
        .modes
        .iter()
        .find(|m| m.kind != ModeKind::Reference)
        .unwrap();
    let s0 = &ls[0];
    println!("first sample {:?}; modes: {} {}", s0, first.re, first.im);
    assert!(
        (s0.max_re - first.re).abs() <= 1e-9,
        "{} vs {}",
        s0.max_re,
        first.re
    );
    assert!((s0.max_re - 0.0017).abs() < 5e-5);
    assert_eq!(s0.im, first.im);
    let names: Vec<&str> = s0.participation.iter().map(|(n, _)| n.as_str()).collect();
    let reference: Vec<&str> = first.participation[..3]
        .iter()
        .map(|p| p.state.as_str())
        .collect();
    assert_eq!(names, reference);
    assert_eq!(names, ["G3.delta", "G4.e_q_prime", "G3.e_q_prime"]);

    let mut csv = Vec::new();
    r.trajectory.write_csv(&mut csv).unwrap();
    let csv = String::from_utf8(csv).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().ends_with(",max_re_lambda"));
    let filled: Vec<(f64, f64)> = lines
        .filter_map(|l| {
            let (t, last) = (l.split(',').next().unwrap(), l.rsplit(',').next().unwrap());
            (!last.is_empty()).then(|| (t.parse().unwrap(), last.parse().unwrap()))
        })
        .collect();
    assert_eq!(filled.len(), ls.len());
    for ((t, v), sample) in filled.iter().zip(ls) {
        assert_eq!((*t, *v), (sample.t, sample.max_re));
    }

    let off = run(&controls(None), "case1", ControllerKind::Lqr, 0.5);
    assert!(off.trajectory.local_stability.is_none());
    let mut csv = Vec::new();
    off.trajectory.write_csv(&mut csv).unwrap();
    assert!(!String::from_utf8(csv).unwrap().contains("max_re_lambda"));
    assert_eq!(off.summary.rhs_evals, r.summary.rhs_evals);
}

/// With the AVR alone, a sample after a disturbance (case 3: line 15–16 opened at 10 s
/// and reclosed at 10.12 s; at 11 s the swing is on, the network is the reclosed one
/// and no limit is active) is the eigenvalue of the exact plant Jacobian by forward-mode
/// AD at the row's state — an independent derivative of the same right-hand side.
#[test]
fn after_a_disturbance_the_avr_sample_is_the_ad_jacobians() {
    let s = controls(Some(0.5));
    let r = run(&s, "case3", ControllerKind::Avr, 11.0);
    let ls = r.trajectory.local_stability.as_ref().unwrap();
    let sample = ls.iter().find(|x| (x.t - 11.0).abs() < 1e-9).unwrap();
    let scenario = s.scenario(Some("case3"), &Default::default()).unwrap();
    let sim = s.simulation(&scenario).unwrap();
    let mut model = sim.model().clone();
    model.set_active_phase(sim.switches().last().unwrap().phase);
    let x = r.trajectory.plant_state(sample.row);
    // The state is away from the operating point (the swing after the reclosing).
    let x0 = sim.initial_state();
    let moved = x
        .iter()
        .zip(x0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved > 1e-2, "{moved}");
    let jac = jacobian(&model, x);
    let labels = StateLabels::of_plant(&model);
    let a = modal_analysis(&jac, &labels, &ModalOptions { top: 3 }).unwrap();
    let m = a
        .modes
        .iter()
        .find(|m| m.kind != ModeKind::Reference)
        .unwrap();
    println!(
        "sample {sample:?}; AD: {} {} {:?}",
        m.re, m.im, m.participation
    );
    assert!(
        (sample.max_re - m.re).abs() <= 1e-6 * m.re.abs().max(1.0),
        "{} vs AD {}",
        sample.max_re,
        m.re
    );
    assert!((sample.im - m.im).abs() <= 1e-6 * m.im.abs().max(1.0));
    for ((name, share), p) in sample.participation.iter().zip(&m.participation) {
        assert_eq!(name, &p.state);
        assert!((share - p.p).abs() < 1e-5, "{name}: {share} vs {}", p.p);
    }
}
