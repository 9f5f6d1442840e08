//! Laguerre CT-MPC gains against an independent computation, and their properties.
mod common;

use common::{Rng, Rule, laguerre_closed_form, rel_err};
use excite_design::{DesignError, LinearModel, MpcDesign, MpcGains, design_mpc, lqr};
use nalgebra::DMatrix;

/// Ω and Ψ by nested composite Gauss–Legendre quadrature of the definitions, with
/// φ(τ)ᵀ = ∫₀^τ e^{A(τ−s)} B L(s)ᵀ ds from nalgebra's matrix exponential and the
/// closed-form Laguerre polynomials — no code shared with the crate's Van Loan route.
fn omega_psi_by_quadrature(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    design: &MpcDesign,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let na = a.nrows();
    let m = b.ncols();
    let n_eta: usize = design.n.iter().sum();
    let phi_t = |tau: f64| -> DMatrix<f64> {
        let mut s = DMatrix::<f64>::zeros(na, n_eta);
        if tau == 0.0 {
            return s;
        }
        let panels = (tau * 3.0).ceil() as usize;
        let rule = Rule::new(0.0, tau, panels, 16);
        let mut off = 0;
        for k in 0..m {
            let nk = design.n[k];
            let bk = b.column(k).into_owned();
            let block = rule.integrate(|sv| {
                let e = (a * (tau - sv)).exp();
                let l = laguerre_closed_form(design.p[k], nk, sv);
                (&e * &bk) * l.transpose()
            });
            s.view_mut((0, off), (na, nk)).copy_from(&block);
            off += nk;
        }
        s
    };
    let panels = (design.tp * 3.0).ceil() as usize;
    let rule = Rule::new(0.0, design.tp, panels, 16);
    let mut omega = DMatrix::<f64>::zeros(n_eta, n_eta);
    let mut psi = DMatrix::<f64>::zeros(n_eta, na);
    for (&t, &w) in rule.nodes.iter().zip(&rule.weights) {
        let s = phi_t(t);
        let sq = s.transpose() * &design.q;
        omega += &sq * &s * w;
        psi += &sq * (a * t).exp() * w;
    }
    let mut off = 0;
    for k in 0..m {
        for i in off..off + design.n[k] {
            omega[(i, i)] += design.r[k];
        }
        off += design.n[k];
    }
    (omega, psi)
}

fn paper() -> (LinearModel, MpcDesign) {
    let model = LinearModel::triple_integrator();
    let design = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    (model, design)
}

/// A MIMO plant with real dynamics (not a chain of integrators): 3 states, 2 inputs,
/// 2 outputs, with a full PSD state weight.
fn mimo() -> (LinearModel, MpcDesign) {
    #[rustfmt::skip]
    let am = DMatrix::from_row_slice(3, 3, &[
        -0.5,  1.0,  0.0,
        -1.0, -0.2,  0.3,
         0.0,  0.4, -1.0,
    ]);
    let bm = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 0.5, 0.2, 1.0]);
    let cm = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let model = LinearModel::new(am, bm, cm).unwrap();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let g = rng.matrix(5, 5);
    let q = g.transpose() * g;
    let design = MpcDesign {
        p: vec![1.2, 2.0],
        n: vec![3, 5],
        tp: 3.0,
        q,
        r: vec![0.5, 2.0],
    };
    (model, design)
}

#[test]
fn augmented_model_matches_its_definition() {
    let (a, b, c) = LinearModel::triple_integrator().augmented();
    #[rustfmt::skip]
    let a_ref = DMatrix::from_row_slice(4, 4, &[
        0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0,
        1.0, 0.0, 0.0, 0.0,
    ]);
    assert_eq!(a, a_ref);
    assert_eq!(b, DMatrix::from_column_slice(4, 1, &[0.0, 0.0, 1.0, 0.0]));
    assert_eq!(c, DMatrix::from_row_slice(1, 4, &[0.0, 0.0, 0.0, 1.0]));
}

fn check_against_quadrature(model: &LinearModel, design: &MpcDesign) -> MpcGains {
    let g = design_mpc(model, design).unwrap();
    let (omega_q, psi_q) = omega_psi_by_quadrature(&g.a, &g.b, design);
    let e_omega = rel_err(&g.omega, &omega_q);
    let e_psi = rel_err(&g.psi, &psi_q);
    println!("Ω rel. error {e_omega:e}, Ψ rel. error {e_psi:e}");
    assert!(e_omega < 1e-9, "Ω: {e_omega:e}");
    assert!(e_psi < 1e-9, "Ψ: {e_psi:e}");
    // Entry by entry too, for every entry not far below the largest.
    for (x, y) in g.omega.iter().zip(omega_q.iter()) {
        assert!((x - y).abs() <= 1e-9 * y.abs().max(1e-3 * omega_q.abs().max()));
    }
    g
}

#[test]
fn paper_integrals_agree_with_quadrature() {
    let (model, design) = paper();
    check_against_quadrature(&model, &design);
}

#[test]
fn mimo_integrals_agree_with_quadrature() {
    let (model, design) = mimo();
    let g = check_against_quadrature(&model, &design);
    assert_eq!(g.l0.shape(), (2, 8));
    assert_eq!(g.k_mpc.shape(), (2, 5));
    // L₀ = blockdiag(L_k(0)ᵀ).
    for j in 0..8 {
        let (v0, v1) = if j < 3 {
            (2.4f64.sqrt(), 0.0)
        } else {
            (0.0, 4.0f64.sqrt())
        };
        assert_eq!(g.l0[(0, j)], v0);
        assert_eq!(g.l0[(1, j)], v1);
    }
}

#[test]
fn omega_is_symmetric_positive_definite() {
    for (model, design) in [paper(), mimo()] {
        let g = design_mpc(&model, &design).unwrap();
        assert_eq!(g.omega, g.omega.transpose());
        // Ω = ∫ φQφᵀ + R_L with the integral PSD: every eigenvalue ≥ min r.
        let r_min = design.r.iter().copied().fold(f64::INFINITY, f64::min);
        let lam_min = g.omega.symmetric_eigenvalues().min();
        assert!(lam_min >= r_min * (1.0 - 1e-12), "λmin(Ω) = {lam_min}");
    }
}

#[test]
fn k_mpc_is_l0_omega_inverse_psi() {
    for (model, design) in [paper(), mimo()] {
        let g = design_mpc(&model, &design).unwrap();
        let k = &g.l0 * g.omega.clone().lu().solve(&g.psi).unwrap();
        assert!(rel_err(&g.k_mpc, &k) < 1e-12);
        // and the unconstrained optimum η* = −Ω⁻¹ΨX gives u̇(0) = −K X.
        let x = nalgebra::DVector::from_fn(g.psi.ncols(), |i, _| 0.3 - 0.2 * i as f64);
        let eta = g.eta_unconstrained(&x).unwrap();
        let u_dot = &g.l0 * eta;
        let law = -(&g.k_mpc * &x);
        assert!((u_dot - law).abs().max() < 1e-12 * g.k_mpc.abs().max());
    }
}

#[test]
fn paper_gain_reference_values() {
    // K_mpc of the paper's design (p = 1.5, N = 4, Tp = 4, Q = CᵀC, R = 1), state
    // X = [ẋ1, ẋ2, ẋ3, y]: values of the exact method (confirmed by the quadrature test
    // above), pinned so that a regression in any route is caught.
    let (model, design) = paper();
    let g = design_mpc(&model, &design).unwrap();
    let expected = [1.952218, 2.469117, 2.202329, 0.836797];
    for (k, e) in g.k_mpc.iter().zip(expected) {
        assert!((k - e).abs() < 5e-7, "{k} vs {e}");
    }
}

#[test]
fn long_horizon_approaches_the_lqr_gain() {
    // Augmented 4-integrator chain with Q = CᵀC, R = 1: the LQR closed loop is the 4th
    // order Butterworth pattern, K = [2.6131, 3.4142, 2.6131, 1].
    let model = LinearModel::triple_integrator();
    let (a, b, c) = model.augmented();
    let q = c.transpose() * &c;
    let k_lqr = lqr(&a, &b, &q, &DMatrix::from_element(1, 1, 1.0))
        .unwrap()
        .k;
    let relative = |p: f64, n: usize, tp: f64| {
        let d = MpcDesign::output_weighted(&model, vec![p], vec![n], tp, 1.0, vec![1.0]);
        let k = design_mpc(&model, &d).unwrap().k_mpc;
        k.iter()
            .zip(k_lqr.iter())
            .map(|(x, y)| ((x - y) / y).abs())
            .fold(0.0, f64::max)
    };
    // p = 1.5, N = 8, Tp = 10: measured max entry-wise deviation 2.8 % (the y gain).
    let e8 = relative(1.5, 8, 10.0);
    println!("p = 1.5, N = 8, Tp = 10: max |ΔK/K| = {e8:.4}");
    assert!(e8 < 0.03, "{e8}");
    // A slower pole, more terms and a longer horizon converge much further:
    // measured 2.4e-5 for p = 0.8, N = 30, Tp = 80.
    let e30 = relative(0.8, 30, 80.0);
    println!("p = 0.8, N = 30, Tp = 80: max |ΔK/K| = {e30:e}");
    assert!(e30 < 1e-4, "{e30}");
}

#[test]
fn bad_designs_are_rejected() {
    let (model, good) = paper();
    let mut d = good.clone();
    d.p = vec![-1.5];
    assert!(matches!(
        design_mpc(&model, &d),
        Err(DesignError::Parameter { value, .. }) if value == -1.5
    ));
    let mut d = good.clone();
    d.n = vec![0];
    assert!(matches!(
        design_mpc(&model, &d),
        Err(DesignError::Parameter { .. })
    ));
    for tp in [0.0, -4.0, f64::NAN] {
        let mut d = good.clone();
        d.tp = tp;
        match design_mpc(&model, &d) {
            Err(DesignError::Parameter { name, .. }) => assert!(name.contains("horizon")),
            other => panic!("tp = {tp}: {other:?}"),
        }
    }
    let mut d = good.clone();
    d.r = vec![0.0];
    assert!(matches!(
        design_mpc(&model, &d),
        Err(DesignError::Parameter { .. })
    ));
    let mut d = good.clone();
    d.p = vec![1.5, 2.0];
    match design_mpc(&model, &d) {
        Err(DesignError::Dimension {
            what,
            expected,
            found,
        }) => {
            assert!(what.contains("poles"));
            assert_eq!(expected, "1 (one per input)");
            assert_eq!(found, "2");
        }
        other => panic!("{other:?}"),
    }
    let mut d = good.clone();
    d.q = DMatrix::identity(3, 3);
    assert!(matches!(
        design_mpc(&model, &d),
        Err(DesignError::Dimension { .. })
    ));
    let mut d = good.clone();
    d.q[(0, 3)] = 0.5;
    assert!(matches!(
        design_mpc(&model, &d),
        Err(DesignError::NotSymmetric { row: 0, col: 3, .. })
    ));
    let mut d = good.clone();
    d.q[(0, 0)] = -1.0;
    match design_mpc(&model, &d) {
        Err(DesignError::NotDefinite {
            kind,
            min_eigenvalue,
            ..
        }) => {
            assert_eq!(kind, "semidefinite");
            assert_eq!(min_eigenvalue, -1.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_models_are_rejected() {
    let i3 = DMatrix::<f64>::identity(3, 3);
    let b = DMatrix::<f64>::zeros(3, 1);
    let c = DMatrix::<f64>::zeros(1, 3);
    assert!(matches!(
        LinearModel::new(DMatrix::zeros(3, 2), b.clone(), c.clone()),
        Err(DesignError::Dimension { .. })
    ));
    assert!(matches!(
        LinearModel::new(i3.clone(), DMatrix::zeros(2, 1), c.clone()),
        Err(DesignError::Dimension { .. })
    ));
    assert!(matches!(
        LinearModel::new(i3.clone(), b.clone(), DMatrix::zeros(1, 2)),
        Err(DesignError::Dimension { .. })
    ));
    let mut bad = i3.clone();
    bad[(2, 1)] = f64::INFINITY;
    assert!(matches!(
        LinearModel::new(bad, b, c),
        Err(DesignError::NonFinite { row: 2, col: 1, .. })
    ));
}
