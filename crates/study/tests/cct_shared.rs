//! The shortcuts of the CCT searches: a run starts at the fault onset (no flat
//! pre-fault interval), and the searches of several horizons share their runs. Both
//! must leave every verdict as it was.

use std::path::PathBuf;
use std::sync::Arc;

use excite_study::design_file::DesignFile;
use excite_study::margins::CctSpec;
use excite_study::{ControllerKind, FaultArg, Job, Outcome, Study};

fn paper() -> Study {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/paper.toml");
    Study::load(DesignFile::load(&path).unwrap(), None).unwrap()
}

/// The run of `variant` through the fault `spec` of duration `d` at the spec's onset,
/// kept whole.
fn run(s: &Study, spec: &CctSpec, kind: ControllerKind, d: f64) -> excite_sim::SimResult {
    let variant = s.variant(kind, &Default::default()).unwrap();
    let scenario = s.fault_scenario(spec, d).unwrap();
    let sim = s.simulation_for(&variant, &scenario).unwrap();
    let job = Job { scenario, variant };
    match s.execute_on(&job, Arc::clone(&sim), None).unwrap().outcome {
        Outcome::Done(run) => run.result,
        Outcome::NotRun(m) => panic!("not run: {m}"),
    }
}

/// A run that starts at the fault is the run with one second at rest before it, shifted
/// by that second: the same rows after the onset to the integrator's tolerance (rtol
/// 1e-6), for a continuous law and for the sampled CMPC, whose first sample must see
/// the faulted network in both (measured: 3.1e-7 for FBL-LQR, 5.9e-7 for CMPC in δ, Δω,
/// Vt and Efd; a first sample taken before the fault is applied holds a wrong input for
/// 10 ms and makes it 4.0e-3).
#[test]
fn a_run_from_the_onset_is_the_run_after_a_flat_interval_shifted() {
    let s = paper();
    let fault = FaultArg::Line(3, 4, 0.5);
    for kind in [ControllerKind::Lqr, ControllerKind::Cmpc] {
        let mut late = CctSpec::new(fault.clone());
        late.t_fault = 1.0;
        late.horizon_s = 3.0;
        let early = CctSpec {
            t_fault: 0.0,
            ..late.clone()
        };
        let (a, b) = (run(&s, &late, kind, 0.12), run(&s, &early, kind, 0.12));
        let row = |r: &excite_sim::SimResult, t: f64| {
            r.trajectory
                .t
                .iter()
                .position(|&x| (x - t).abs() < 1e-9)
                .unwrap_or_else(|| panic!("no row at {t}"))
        };
        let mut worst = 0.0f64;
        for t_after in [0.05, 0.5, 1.0, 2.0, 3.0] {
            let (ia, ib) = (row(&a, 1.0 + t_after), row(&b, t_after));
            for (ma, mb) in a.trajectory.machines.iter().zip(&b.trajectory.machines) {
                // Angles relative to machine 1 (the flat second moves nothing, but the
                // absolute angle is defined up to the common drift).
                let rel = |m: &excite_sim::MachineSeries, m0: &excite_sim::MachineSeries, i| {
                    m.delta[i] - m0.delta[i]
                };
                let m0a = &a.trajectory.machines[0];
                let m0b = &b.trajectory.machines[0];
                worst = worst
                    .max((rel(ma, m0a, ia) - rel(mb, m0b, ib)).abs())
                    .max((ma.dw[ia] - mb.dw[ib]).abs())
                    .max((ma.vt[ia] - mb.vt[ib]).abs())
                    .max((ma.efd[ia] - mb.efd[ib]).abs());
            }
        }
        println!("{kind:?}: largest difference after the onset {worst:.2e}");
        assert!(worst < 1e-4, "{kind:?}: {worst}");
        assert_eq!(a.summary.stable, b.summary.stable);
    }
}

/// The 5-s and 10-s searches made together give each horizon's CCT exactly as its own
/// search does — on the literal testbed, whose operating point is small-signal unstable,
/// so that the two horizons' CCTs differ (294.8 and 224.6 ms for the AVR in the report)
/// and the shorter search reuses verdicts that differ from the longer one's.
#[test]
fn searches_sharing_their_runs_give_each_horizons_own_cct() {
    let s = paper();
    let spec = CctSpec::new(FaultArg::Line(1, 2, 0.5));
    for kind in [ControllerKind::Avr, ControllerKind::Cmpc] {
        let v = s.variant(kind, &Default::default()).unwrap();
        let shared = s.cct_horizons(&spec, &[5.0, 10.0], &v);
        let mut ccts = Vec::new();
        for (h, r) in [5.0, 10.0].iter().zip(shared) {
            let alone = s
                .cct(
                    &CctSpec {
                        horizon_s: *h,
                        ..spec.clone()
                    },
                    &v,
                    false,
                )
                .unwrap();
            let r = r.unwrap();
            assert_eq!(r, alone, "{kind:?} at {h} s");
            ccts.push(r.cct_s.unwrap());
        }
        println!(
            "{kind:?}: CCT {:.4} s at 5 s, {:.4} s at 10 s",
            ccts[0], ccts[1]
        );
        assert!(ccts[0] - ccts[1] > 0.02, "{kind:?}: {ccts:?}");
    }
}
