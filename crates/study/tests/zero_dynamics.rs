//! The zero dynamics of the FBL speed outputs on the benchmark-controls testbed, checked
//! against the transfer function: at every zero z, G(z) = C (zI − A)⁻¹ B is singular.

use std::path::PathBuf;

use excite_study::design_file::DesignFile;
use excite_study::sim::MachineModel as _;
use excite_study::sim::analysis::{input_matrix, jacobian};
use excite_study::{ControllerKind, ScenarioOverrides, Study};
use nalgebra::DMatrix;
use num_complex::Complex64;

#[test]
fn every_zero_makes_the_transfer_function_singular() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39-controls.toml");
    let study = Study::load(DesignFile::load(&path).unwrap(), None).unwrap();
    let lqr = study
        .variant(ControllerKind::Lqr, &Default::default())
        .unwrap();
    let report = study.zero_dynamics(&lqr, 3).unwrap();
    assert_eq!(report.machines, ["G3", "G4"]);

    // The plant's linearization, independently of the zero-dynamics construction.
    let scenario = study
        .scenario(Some("case1"), &ScenarioOverrides::default())
        .unwrap();
    let sim = study.simulation(&scenario).unwrap();
    let model = sim.model();
    let x0 = sim.initial_state();
    let n = x0.len();
    let machines: Vec<usize> = ["G3", "G4"]
        .iter()
        .map(|g| {
            (0..model.n_machines())
                .find(|&k| model.machine(k).data().name == *g)
                .unwrap()
        })
        .collect();
    let a = jacobian(model, x0).map(|v| Complex64::new(v, 0.0));
    let b = input_matrix(model, x0, &machines).map(|v| Complex64::new(v, 0.0));
    let mut c = DMatrix::<Complex64>::zeros(2, n);
    for (i, &k) in machines.iter().enumerate() {
        c[(i, model.layout().machines[k].dw)] = Complex64::new(1.0, 0.0);
    }
    // n − 3m zeros, a complex pair listed once.
    let count: usize = report
        .zero_dynamics
        .iter()
        .map(|m| if m.im > 0.0 { 2 } else { 1 })
        .sum();
    assert_eq!(count, n - 6, "{n} states, 2 outputs of relative degree 3");
    let ratio = |s: Complex64| {
        let g = &c * (DMatrix::identity(n, n) * s - &a).try_inverse().unwrap() * &b;
        let sv = g.svd(false, false).singular_values;
        sv.min() / sv.max()
    };
    let mut checked = 0;
    for m in &report.zero_dynamics {
        let z = Complex64::new(m.re, m.im);
        // Zeros at the eigenvalues of A (the angle reference) cancel a pole: skip them.
        if z.norm() < 1e-4 {
            continue;
        }
        let at = ratio(z);
        let off = ratio(z + Complex64::new(0.05 * z.norm().max(0.1), 0.0));
        assert!(at < 1e-6, "σmin/σmax of G at the zero {z}: {at:e}");
        assert!(off > 100.0 * at, "G is singular near {z} too: {off:e}");
        checked += 1;
    }
    assert!(checked >= 40, "{checked} zeros checked");
    // The least stable non-reference zero: slow, and G3's angle and fluxes take part.
    println!("{:?}", &report.zero_dynamics[..4]);
}

#[test]
fn zero_dynamics_refuse_a_law_without_an_fbl_output() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39-controls.toml");
    let study = Study::load(DesignFile::load(&path).unwrap(), None).unwrap();
    let avr = study
        .variant(ControllerKind::Avr, &Default::default())
        .unwrap();
    let e = study.zero_dynamics(&avr, 3).unwrap_err().to_string();
    assert!(e.contains("--zero-dynamics") && e.contains("`avr`"), "{e}");
}

/// The `speed_angle` output y = Δω + c·Δδ: on y ≡ 0 the angle obeys Δδ̇ = −c·Δδ, so its
/// zero dynamics are the speed output's with the two zeros at 0 (the free angle
/// direction, one per controlled machine) moved to −c, every other zero unchanged —
/// the closed form of the derivation in `FblOutput`'s documentation.
#[test]
fn the_angle_output_moves_the_free_angle_zeros_to_minus_c() {
    use excite_study::design_file::Setting;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39-controls.toml");
    let load = |sets: &[&str]| {
        let sets: Vec<Setting> = sets.iter().map(|s| Setting::parse(s).unwrap()).collect();
        Study::load(DesignFile::load_with(&path, &sets).unwrap(), None).unwrap()
    };
    let zeros = |study: &Study| -> Vec<Complex64> {
        let v = study
            .variant(ControllerKind::Mpc, &Default::default())
            .unwrap();
        let r = study.zero_dynamics(&v, 3).unwrap();
        let mut out = Vec::new();
        for m in r.zero_dynamics {
            out.push(Complex64::new(m.re, m.im));
            if m.im > 0.0 {
                out.push(Complex64::new(m.re, -m.im));
            }
        }
        out
    };
    let c = 32.0;
    let speed = zeros(&load(&["control.lie=exact"]));
    let angle = zeros(&load(&[
        "control.lie=exact",
        "control.output=speed_angle",
        "control.angle_gain=32",
    ]));
    assert_eq!(speed.len(), angle.len());
    // The speed output has exactly two zeros at 0 (to rounding); the angle output none.
    let near = |zs: &[Complex64], z: Complex64, tol: f64| {
        zs.iter().filter(|w| (**w - z).norm() < tol).count()
    };
    assert_eq!(near(&speed, Complex64::new(0.0, 0.0), 1e-6), 2);
    assert_eq!(near(&angle, Complex64::new(0.0, 0.0), 1e-3), 0);
    assert_eq!(near(&angle, Complex64::new(-c, 0.0), 1e-6 * c), 2);
    // Every other zero of the speed output is one of the angle output's.
    for z in speed.iter().filter(|z| z.norm() > 1e-6) {
        assert_eq!(
            near(&angle, *z, 1e-6 * z.norm().max(1.0)),
            near(&speed, *z, 1e-6 * z.norm().max(1.0)),
            "zero {z} of the speed output"
        );
    }
}
