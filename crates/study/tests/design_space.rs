//! Design-space sweeps: a grid point is the design file with its keys replaced (gains
//! recomputed), and at the design's own values it reproduces the plain CCT.

use std::path::PathBuf;

use excite_study::design_file::DesignFile;
use excite_study::margins::CctSpec;
use excite_study::margins::design_space::{design_at, design_sweep, parse_grid};
use excite_study::{ControllerKind, FaultArg, Study};

fn study() -> Study {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/paper.toml");
    Study::load(DesignFile::load(&path).unwrap(), None).unwrap()
}

#[test]
fn a_grid_point_is_the_design_with_its_keys_replaced() {
    let s = study();
    let f = design_at(
        &s.file,
        &[("mpc.p".into(), 3.0), ("cmpc.n_points".into(), 7.0)],
    )
    .unwrap();
    assert_eq!(f.spec.mpc.p, vec![3.0]);
    assert_eq!(f.spec.cmpc.as_ref().unwrap().n_points, 7);
    // The gains are those of a design with p = 3 (Laguerre pole in L(0) = √(2p)).
    let g = Study::load(f, None).unwrap();
    let l0 = g.gains().unwrap().mpc.bases[0].l0()[0];
    assert!((l0 - (2.0f64 * 3.0).sqrt()).abs() < 1e-12, "{l0}");
    let k_here = g.gains().unwrap().mpc.k_mpc.clone();
    let k_orig = s.gains().unwrap().mpc.k_mpc.clone();
    assert!((k_here - k_orig).amax() > 1e-3, "p changes K_mpc");
    // Bad keys and values are refused, naming the key.
    for (k, v, want) in [
        ("nosuch.p", 1.0, "no [nosuch] section"),
        ("mpc.p", -1.0, "mpc.p"),
        ("mpc.bogus", 1.0, "bogus"),
    ] {
        let e = design_at(&s.file, &[(k.into(), v)]).unwrap_err();
        assert!(e.is_input() && e.to_string().contains(want), "{k}: {e}");
    }
}

#[test]
fn the_design_own_values_reproduce_the_plain_cct() {
    let s = study();
    let axes = parse_grid("mpc.p=1.5").unwrap();
    let mut base = CctSpec::new(FaultArg::Bus(0));
    base.horizon_s = 3.0;
    base.search.tol = 2e-3;
    let faults = [FaultArg::Bus(16)];
    let r = design_sweep(&s, &axes, &[ControllerKind::Mpc], &faults, &base).unwrap();
    assert_eq!(r.rows.len(), 1);
    let plain = s
        .cct(
            &CctSpec {
                fault: FaultArg::Bus(16),
                ..base.clone()
            },
            &s.variant(ControllerKind::Mpc, &Default::default()).unwrap(),
            false,
        )
        .unwrap();
    assert_eq!(r.rows[0].cct_s, vec![plain.cct_s]);
    assert!(r.rows[0].effort > 0.0 && r.rows[0].pareto);
}

/// The FBL output as a design choice: `[control] output` / `angle_gain` through `--set`
/// and as a grid axis, resolved into the variant (c = 0 is the speed output itself, one
/// name), refused with the paper's closed forms, and covered by the grid's identity.
#[test]
fn the_fbl_output_is_a_design_key_of_variants_grids_and_identities() {
    use excite_study::design_file::Setting;
    use excite_study::margins::identity::Identity;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/paper.toml");
    let load = |sets: &[&str]| -> Result<Study, excite_study::Error> {
        let sets: Vec<Setting> = sets.iter().map(|s| Setting::parse(s).unwrap()).collect();
        Study::load(DesignFile::load_with(&path, &sets)?, None)
    };
    // The paper's source takes only the speed output: refused at load, naming the key.
    let e = load(&["control.output=speed_angle", "control.angle_gain=2"]).unwrap_err();
    assert!(
        e.is_input() && e.to_string().contains("control.output"),
        "{e}"
    );
    let e = load(&["control.angle_gain=2"]).unwrap_err();
    assert!(
        e.is_input() && e.to_string().contains("control.angle_gain"),
        "{e}"
    );
    let angle = load(&[
        "control.lie=exact",
        "control.output=speed_angle",
        "control.angle_gain=2",
    ])
    .unwrap();
    let v = angle
        .variant(ControllerKind::Mpc, &Default::default())
        .unwrap();
    assert_eq!(v.label(), "mpc-exact-angle2");
    assert_eq!(angle.fbl_settings(&v).unwrap().angle_gain, 2.0);
    // A grid over the gain: c = 0 resolves to the speed output (the same variant as the
    // design with lie = exact and no output key).
    let f = design_at(&angle.file, &[("control.angle_gain".into(), 0.0)]).unwrap();
    let zero = Study::load(f, None).unwrap();
    let v0 = zero
        .variant(ControllerKind::Mpc, &Default::default())
        .unwrap();
    let speed = load(&["control.lie=exact"]).unwrap();
    let vs = speed
        .variant(ControllerKind::Mpc, &Default::default())
        .unwrap();
    assert_eq!(v0, vs);
    assert_eq!(v0.label(), "mpc-exact");
    // An override of the output on a variant of the speed design.
    let ov = excite_study::ControlOverrides {
        output: Some((excite_study::control::fbl::FblOutput::SpeedAngle, 0.5)),
        ..Default::default()
    };
    assert_eq!(
        speed.variant(ControllerKind::Lqr, &ov).unwrap().label(),
        "lqr-exact-angle0p5"
    );
    let ov_paper = excite_study::ControlOverrides {
        lie: Some(excite_study::control::fbl::LieSource::Paper),
        ..ov
    };
    let e = speed.variant(ControllerKind::Lqr, &ov_paper).unwrap_err();
    assert!(
        e.is_input() && e.to_string().contains("control.output"),
        "{e}"
    );
    // The identity of a sweep or grid tells the outputs apart (design and variants).
    let a = Identity::of(&angle, std::slice::from_ref(&v)).unwrap();
    let b = Identity::of(&speed, std::slice::from_ref(&vs)).unwrap();
    assert_ne!(a.design, b.design);
    assert_ne!(a.controllers, b.controllers);
    let g = Study::load(
        design_at(&angle.file, &[("control.angle_gain".into(), 4.0)]).unwrap(),
        None,
    )
    .unwrap();
    let vg = g.variant(ControllerKind::Mpc, &Default::default()).unwrap();
    assert_ne!(Identity::of(&g, &[vg]).unwrap().controllers, a.controllers);
}
