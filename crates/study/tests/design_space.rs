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
