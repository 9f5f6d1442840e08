//! LQR: closed forms, Riccati residual, refusal of ill-posed problems.
mod common;

use common::Rng;
use excite_design::{DesignError, LinearModel, Stability, analyse, closed_loop_poles, lqr};
use nalgebra::DMatrix;

fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, v)
}

/// ‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F, computed here from the definition.
fn residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let r_inv = r.clone().try_inverse().unwrap();
    (a.transpose() * p + p * a - p * b * r_inv * b.transpose() * p + q).norm()
}

#[test]
fn double_integrator_closed_form() {
    // A = [[0,1],[0,0]], B = [0;1], Q = diag(q,0), R = r:
    // P = [[√(qr)·p3/r, √(qr)], [√(qr), p3]], p3 = √(2r√(qr)),
    // K = [√(q/r), √2 (q/r)^{1/4}].
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    for &(qv, rv) in &[(1.0, 1.0), (4.0, 0.25), (0.01, 3.0)] {
        let q = m(2, 2, &[qv, 0.0, 0.0, 0.0]);
        let r = m(1, 1, &[rv]);
        let g = lqr(&a, &b, &q, &r).unwrap();
        let p2 = (qv * rv).sqrt();
        let p3 = (2.0 * rv * p2).sqrt();
        let p1 = p2 * p3 / rv;
        let p_ref = m(2, 2, &[p1, p2, p2, p3]);
        let k_ref = m(
            1,
            2,
            &[(qv / rv).sqrt(), 2f64.sqrt() * (qv / rv).powf(0.25)],
        );
        assert!(
            (&g.p - &p_ref).abs().max() < 1e-12 * p_ref.abs().max(),
            "q = {qv}, r = {rv}"
        );
        assert!((&g.k - &k_ref).abs().max() < 1e-12 * k_ref.abs().max());
        assert!(g.riccati_residual < 1e-12);
        assert!(residual(&a, &b, &q, &r, &g.p) < 1e-12);
    }
    // q = r = 1: poles −1/√2 ± j/√2, ζ = 1/√2, ωn = 1.
    let g = lqr(&a, &b, &m(2, 2, &[1.0, 0.0, 0.0, 0.0]), &m(1, 1, &[1.0])).unwrap();
    let poles = closed_loop_poles(&a, &b, &g.k).unwrap();
    let s = std::f64::consts::FRAC_1_SQRT_2;
    assert!((poles[0].re + s).abs() < 1e-12 && (poles[0].im - s).abs() < 1e-12);
    assert!((poles[1].re + s).abs() < 1e-12 && (poles[1].im + s).abs() < 1e-12);
    for p in &poles {
        assert!((p.zeta - s).abs() < 1e-12 && (p.omega_n - 1.0).abs() < 1e-12);
    }
}

#[test]
fn integrator_chains_give_butterworth_gains() {
    // n integrators, Q = e₁e₁ᵀ on the output, R = 1: the closed-loop characteristic
    // polynomial is the Butterworth polynomial of order n.
    // Triple chain (the paper's FBL-LQR): s³ + 2s² + 2s + 1, K = [1, 2, 2].
    let plant = LinearModel::triple_integrator();
    let q = plant.cm.transpose() * &plant.cm;
    let g = lqr(&plant.am, &plant.bm, &q, &m(1, 1, &[1.0])).unwrap();
    let k_ref = m(1, 3, &[1.0, 2.0, 2.0]);
    assert!((&g.k - &k_ref).abs().max() < 1e-12, "{}", g.k);
    let cl = analyse(&plant.am, &plant.bm, &g.k).unwrap();
    assert!(cl.stability.is_stable());
    for p in &cl.poles {
        assert!((p.omega_n - 1.0).abs() < 1e-9); // Butterworth poles on the unit circle
    }
    // Augmented 4-chain [ẋ1, ẋ2, ẋ3, y]: s⁴ + a₁s³ + a₂s² + a₁s + 1 with
    // a₁ = √(4 + 2√2) = 2.6131259…, a₂ = 2 + √2; K = [a₁, a₂, a₁, 1].
    let (a, b, c) = plant.augmented();
    let g = lqr(&a, &b, &(c.transpose() * &c), &m(1, 1, &[1.0])).unwrap();
    let a1 = (4.0 + 2.0 * 2f64.sqrt()).sqrt();
    let a2 = 2.0 + 2f64.sqrt();
    let k_ref = m(1, 4, &[a1, a2, a1, 1.0]);
    assert!((&g.k - &k_ref).abs().max() < 1e-12, "{}", g.k);
}

#[test]
fn riccati_residual_is_small_on_random_problems() {
    let mut rng = Rng(12345);
    let mut worst: f64 = 0.0;
    for case in 0..200 {
        let n = 2 + case % 7;
        let mm = 1 + case % 3;
        let a = rng.matrix(n, n) * 2.0;
        let b = rng.matrix(n, mm);
        let gq = rng.matrix(n, n);
        let q = gq.transpose() * gq + DMatrix::identity(n, n) * 0.1;
        let gr = rng.matrix(mm, mm);
        let r = gr.transpose() * gr + DMatrix::identity(mm, mm) * 0.5;
        let g = match lqr(&a, &b, &q, &r) {
            Ok(g) => g,
            Err(DesignError::NotStabilizable { .. }) => continue,
            Err(e) => panic!("case {case}: {e}"),
        };
        let res = residual(&a, &b, &q, &r, &g.p);
        let scale = q.norm() + 2.0 * a.norm() * g.p.norm();
        worst = worst.max(res / scale);
        assert!(res < 1e-9 * scale.max(1.0), "case {case}: residual {res:e}");
        assert!(g.riccati_residual < 1e-9 * scale.max(1.0));
        // P symmetric positive semidefinite, A − BK stable.
        assert_eq!(g.p, g.p.transpose());
        assert!(g.p.symmetric_eigenvalues().min() > -1e-10 * g.p.norm());
        let cl = analyse(&a, &b, &g.k).unwrap();
        assert!(
            matches!(cl.stability, Stability::Stable { .. }),
            "case {case}"
        );
    }
    println!("worst relative Riccati residual over 200 random problems: {worst:e}");
}

#[test]
fn non_stabilizable_input_is_refused() {
    // Mode λ = 1 of A = diag(1, −1) is not reached by B = [0; 1].
    let a = m(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = m(1, 1, &[1.0]);
    match lqr(&a, &b, &q, &r) {
        Err(DesignError::NotStabilizable { re, im, .. }) => {
            assert!((re - 1.0).abs() < 1e-12 && im == 0.0);
        }
        other => panic!("{other:?}"),
    }
    // A double eigenvalue at 0 with one uncontrolled direction.
    let a = DMatrix::zeros(2, 2);
    let b = m(2, 1, &[1.0, 0.0]);
    let err = lqr(&a, &b, &q, &r).unwrap_err();
    assert!(matches!(err, DesignError::NotStabilizable { .. }), "{err}");
    assert!(err.to_string().contains("not stabilizable"));
}

#[test]
fn unobservable_imaginary_axis_mode_is_refused() {
    // Undamped oscillator, Q = 0: the Hamiltonian has eigenvalues ±j, no stabilizing
    // solution exists.
    let a = m(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let err = lqr(&a, &b, &DMatrix::zeros(2, 2), &m(1, 1, &[1.0])).unwrap_err();
    match &err {
        DesignError::Riccati(msg) => assert!(msg.contains("imaginary axis"), "{msg}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_weights_are_refused() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = m(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    let r = m(1, 1, &[1.0]);
    // R not positive definite.
    for rv in [0.0, -1.0] {
        match lqr(&a, &b, &q, &m(1, 1, &[rv])) {
            Err(DesignError::NotDefinite { what, kind, .. }) => {
                assert_eq!(what, "R");
                assert_eq!(kind, "definite");
            }
            other => panic!("{other:?}"),
        }
    }
    // Q indefinite, Q not symmetric.
    let err = lqr(&a, &b, &m(2, 2, &[1.0, 2.0, 2.0, 1.0]), &r).unwrap_err();
    assert!(
        matches!(
            err,
            DesignError::NotDefinite {
                kind: "semidefinite",
                ..
            }
        ),
        "{err}"
    );
    let err = lqr(&a, &b, &m(2, 2, &[1.0, 0.5, 0.0, 1.0]), &r).unwrap_err();
    assert!(
        matches!(err, DesignError::NotSymmetric { row: 0, col: 1, .. }),
        "{err}"
    );
    // Dimensions.
    assert!(matches!(
        lqr(&a, &b, &DMatrix::identity(3, 3), &r),
        Err(DesignError::Dimension { .. })
    ));
    assert!(matches!(
        lqr(&a, &b, &q, &DMatrix::identity(2, 2)),
        Err(DesignError::Dimension { .. })
    ));
    assert!(matches!(
        lqr(&a, &m(3, 1, &[0.0, 1.0, 0.0]), &q, &r),
        Err(DesignError::Dimension { .. })
    ));
    // Non-finite data.
    assert!(matches!(
        lqr(&m(2, 2, &[0.0, f64::NAN, 0.0, 0.0]), &b, &q, &r),
        Err(DesignError::NonFinite { .. })
    ));
}
