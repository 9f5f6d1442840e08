//! Poles, damping, natural frequency and the stability verdict.
use excite_design::{Pole, Stability, analyse, closed_loop_poles, poles};
use nalgebra::DMatrix;

#[test]
fn second_order_poles_have_textbook_damping() {
    // s² + 2ζωn s + ωn² with ζ = 0.3, ωn = 2 as the companion matrix.
    let (zeta, wn) = (0.3, 2.0);
    let m = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -wn * wn, -2.0 * zeta * wn]);
    let p = poles(&m).unwrap();
    let wd = wn * (1.0f64 - zeta * zeta).sqrt();
    assert_eq!(p.len(), 2);
    assert!((p[0].re + zeta * wn).abs() < 1e-12 && (p[0].im - wd).abs() < 1e-12);
    assert!((p[1].im + wd).abs() < 1e-12);
    for q in &p {
        assert!((q.zeta - zeta).abs() < 1e-12);
        assert!((q.omega_n - wn).abs() < 1e-12);
    }
}

#[test]
fn real_and_zero_poles() {
    let p = Pole::new(-3.0, 0.0);
    assert_eq!((p.zeta, p.omega_n), (1.0, 3.0));
    let p = Pole::new(0.5, 0.0);
    assert_eq!((p.zeta, p.omega_n), (-1.0, 0.5));
    let p = Pole::new(0.0, 0.0);
    assert_eq!((p.zeta, p.omega_n), (0.0, 0.0));
}

#[test]
fn verdicts() {
    // Triple integrator with K = [1, 2, 2]: Butterworth, stable; K = 0: marginal;
    // negative feedback sign: unstable.
    let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let b = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, 1.0]);
    let k = DMatrix::from_row_slice(1, 3, &[1.0, 2.0, 2.0]);
    let cl = analyse(&a, &b, &k).unwrap();
    match cl.stability {
        Stability::Stable { abscissa } => assert!((abscissa + 0.5).abs() < 1e-9),
        other => panic!("{other:?}"),
    }
    // Sorted slowest first: −1/2 ± j√3/2 before −1.
    assert!((cl.poles[0].im - 0.75f64.sqrt()).abs() < 1e-9);
    assert!((cl.poles[2].re + 1.0).abs() < 1e-9);
    let cl = analyse(&a, &b, &DMatrix::zeros(1, 3)).unwrap();
    assert!(
        matches!(cl.stability, Stability::Marginal { .. }),
        "{:?}",
        cl.stability
    );
    let cl = analyse(&a, &b, &(-k)).unwrap();
    assert!(matches!(cl.stability, Stability::Unstable { .. }));
}

#[test]
fn mismatched_dimensions_are_errors() {
    let a = DMatrix::<f64>::zeros(3, 3);
    let b = DMatrix::<f64>::zeros(3, 1);
    assert!(closed_loop_poles(&a, &b, &DMatrix::zeros(1, 2)).is_err());
    assert!(closed_loop_poles(&a, &DMatrix::zeros(2, 1), &DMatrix::zeros(1, 3)).is_err());
    assert!(poles(&DMatrix::zeros(2, 3)).is_err());
}
