//! Laguerre basis: structure, closed form, orthonormality, integral.
mod common;

use common::{Rule, laguerre_closed_form, rel_err};
use excite_design::{DesignError, LaguerreBasis};
use nalgebra::DMatrix;

#[test]
fn ap_and_l0_have_the_published_structure() {
    let b = LaguerreBasis::new(1.5, 4).unwrap();
    let ap = b.ap();
    #[rustfmt::skip]
    let expected = DMatrix::from_row_slice(4, 4, &[
        -1.5,  0.0,  0.0,  0.0,
        -3.0, -1.5,  0.0,  0.0,
        -3.0, -3.0, -1.5,  0.0,
        -3.0, -3.0, -3.0, -1.5,
    ]);
    assert_eq!(ap, expected);
    let l0 = b.l0();
    assert_eq!(l0.len(), 4);
    for &v in l0.iter() {
        assert_eq!(v, 3.0f64.sqrt());
    }
}

#[test]
fn l_matches_the_laguerre_polynomial_closed_form() {
    for &(p, n) in &[(0.5, 3), (1.5, 4), (1.5, 8), (4.0, 12)] {
        let b = LaguerreBasis::new(p, n).unwrap();
        for &tau in &[0.0, 0.01, 0.3, 1.0, 2.7, 6.0, 15.0] {
            let mine = b.l(tau).unwrap();
            let exact = laguerre_closed_form(p, n, tau);
            let scale = (2.0 * p).sqrt();
            let err = (&mine - &exact).abs().max() / scale;
            assert!(err < 1e-12, "p = {p}, N = {n}, τ = {tau}: error {err:e}");
        }
    }
}

#[test]
fn gram_matrix_is_identity() {
    // ∫₀^∞ L Lᵀ dτ = I: composite Gauss–Legendre on [0, 80/p] (the tail is < 1e-15)
    // with L(τ) from the code under test.
    for &(p, n) in &[(0.7, 3), (1.5, 4), (1.5, 8), (3.0, 10)] {
        let b = LaguerreBasis::new(p, n).unwrap();
        let rule = Rule::new(0.0, 80.0 / p, 160, 16);
        let gram = rule.integrate(|t| {
            let l = b.l(t).unwrap();
            &l * l.transpose()
        });
        let err = (&gram - DMatrix::<f64>::identity(n, n)).abs().max();
        assert!(err < 1e-9, "p = {p}, N = {n}: max |G − I| = {err:e}");
        println!("p = {p}, N = {n}: max |G − I| = {err:e}");
    }
}

#[test]
fn integral_matches_quadrature_and_the_ap_inverse_formula() {
    for &(p, n) in &[(1.5, 4), (0.8, 7)] {
        let b = LaguerreBasis::new(p, n).unwrap();
        let ap = b.ap();
        for &tau in &[1e-3, 0.25, 1.0, 4.0, 10.0] {
            let mine = b.integral(tau).unwrap();
            // Quadrature of the closed-form functions.
            let rule = Rule::new(0.0, tau, 20, 16);
            let quad = rule.integrate(|t| {
                let l = laguerre_closed_form(p, n, t);
                DMatrix::from_column_slice(n, 1, l.as_slice())
            });
            let mine_m = DMatrix::from_column_slice(n, 1, mine.as_slice());
            assert!(rel_err(&mine_m, &quad) < 1e-12, "τ = {tau}");
            // Ap⁻¹ (e^{Ap τ} − I) L(0) with nalgebra's own exponential.
            let e = (&ap * tau).exp() - DMatrix::<f64>::identity(n, n);
            let formula = ap.clone().lu().solve(&(e * b.l0())).unwrap();
            let formula = DMatrix::from_column_slice(n, 1, formula.as_slice());
            let tol = if tau < 0.01 { 1e-10 } else { 1e-12 };
            assert!(rel_err(&mine_m, &formula) < tol, "τ = {tau}");
        }
    }
}

#[test]
fn rejects_bad_parameters() {
    for p in [0.0, -1.5, f64::NAN, f64::INFINITY] {
        match LaguerreBasis::new(p, 4) {
            Err(DesignError::Parameter { name, reason, .. }) => {
                assert!(name.contains("pole"), "{name}");
                assert!(reason.contains("positive"), "{reason}");
            }
            other => panic!("p = {p}: {other:?}"),
        }
    }
    match LaguerreBasis::new(1.5, 0) {
        Err(DesignError::Parameter { name, reason, .. }) => {
            assert!(name.contains("terms"));
            assert!(reason.contains("at least 1"));
        }
        other => panic!("{other:?}"),
    }
    let b = LaguerreBasis::new(1.5, 4).unwrap();
    assert!(matches!(b.l(f64::NAN), Err(DesignError::Parameter { .. })));
    assert!(matches!(
        b.integral(f64::INFINITY),
        Err(DesignError::Parameter { .. })
    ));
}
