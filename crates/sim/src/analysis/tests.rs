//! Modal analysis against closed forms: two classical machines through a reactance
//! (exact modes, participation factors and mode shape), its infinite-bus limit against
//! the SMIB formula, L·R = I and A·r = λ·r on a general matrix, a defective matrix
//! refused.

use nalgebra::DMatrix;
use num_complex::Complex64;

use super::*;
use crate::machine::MachineKind;
use crate::machine_table::MachineTable;
use crate::model::{ModelOptions, PlantModel, TerminalPoint};
use crate::network::NetworkPhase;

/// Two classical machines, G1 (H1, D1) and G2 (H2, D2), connected by a pure reactance
/// X = x'_d1 + x_L + x'_d2 (no load, no resistance), E1 = 1.2∠30°, E2 = 1∠0.
struct TwoMachine {
    model: PlantModel,
    x0: Vec<f64>,
    /// Synchronizing coefficient Ks = E1·E2·cos δ12 / X.
    ks: f64,
}

fn two_machine(h: [f64; 2], d: [f64; 2]) -> TwoMachine {
    let (xd1, xl, xd2) = (0.3, 0.4, 0.1);
    let x = xd1 + xl + xd2;
    let (e1, d12) = (1.2, 30f64.to_radians());
    let csv = format!(
        "gen,bus,H_s,D,xd,xd_p,xq,xq_p,Tdo_p_s,Tqo_p_s,KA,TA_s,exciter\n\
         G1,1,{},{},1.2,{xd1},1.0,{xd1},6.0,0.8,,,none\n\
         G2,2,{},{},0.4,{xd2},0.35,{xd2},6.0,0.8,,,none\n",
        h[0], d[0], h[1], d[1]
    );
    let table = MachineTable::from_csv_str(&csv, "two-machine test").unwrap();
    let jx = Complex64::new(0.0, x);
    let y = 1.0 / jx;
    let y_red = DMatrix::from_row_slice(2, 2, &[y, -y, -y, y]);
    // Terminal voltages: V_T1 = E1 − j x'_d1 I1, V_T2 = E2 + j x'_d2 I1, I1 = (E1 − E2)/(jX).
    let (a1, a2) = (xd1 / x, xd2 / x);
    let one = Complex64::new(1.0, 0.0);
    let v_term = DMatrix::from_row_slice(
        2,
        2,
        &[one * (1.0 - a1), one * a1, one * a2, one * (1.0 - a2)],
    );
    let e = [Complex64::from_polar(e1, d12), one];
    let i1 = (e[0] - e[1]) / jx;
    let currents = [i1, -i1];
    let op: Vec<TerminalPoint> = (0..2)
        .map(|k| {
            let v = v_term[(k, 0)] * e[0] + v_term[(k, 1)] * e[1];
            TerminalPoint {
                v,
                s: v * currents[k].conj(),
            }
        })
        .collect();
    let options = ModelOptions {
        kind: MachineKind::Classical,
        ..ModelOptions::default()
    };
    let phase = NetworkPhase::from_matrices(&y_red, &v_term).unwrap();
    let (model, x0) = PlantModel::initialize(&table.machines, &options, vec![phase], &op).unwrap();
    TwoMachine {
        model,
        x0,
        ks: e1 * d12.cos() / x,
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

fn participation_of(m: &Mode, state: &str) -> f64 {
    m.participation
        .iter()
        .find(|p| p.state == state)
        .map_or(0.0, |p| p.p)
}

#[test]
fn two_machine_modes_match_the_closed_form() {
    // Uniform damping D_i/(2H_i) = c: the centre-of-inertia motion decouples exactly
    // (eigenvalues 0 and −c) from the relative swing
    // λ² + cλ + ω0·Ks·(1/(2H1) + 1/(2H2)) = 0.
    let (h1, h2, c) = (5.0, 8.0, 0.4);
    let s = two_machine([h1, h2], [2.0 * h1 * c, 2.0 * h2 * c]);
    let w0 = s.model.omega0();
    let a = w0 * s.ks * (0.5 / h1 + 0.5 / h2);
    let wd = (a - c * c / 4.0).sqrt();
    let r = plant_modes(&s.model, &s.x0, &ModalOptions { top: usize::MAX }).unwrap();
    for m in &r.modes {
        println!(
            "λ = {:+.12} {:+.12}j  {:?}  {:?}",
            m.re, m.im, m.kind, m.participation
        );
    }
    assert_eq!(r.modes.len(), 3);
    // Least damped first: the reference 0, the swing −c/2 ± jωd, the drift −c.
    let (reference, swing, drift) = (&r.modes[0], &r.modes[1], &r.modes[2]);
    assert!(reference.re.hypot(reference.im) < 1e-9);
    assert_eq!(reference.kind, ModeKind::Reference);
    assert!(
        close(swing.re, -c / 2.0, 1e-9),
        "σ {} vs {}",
        swing.re,
        -c / 2.0
    );
    assert!(close(swing.im, wd, 1e-9), "ω {} vs {wd}", swing.im);
    assert_eq!(swing.kind, ModeKind::Electromechanical);
    assert!(close(drift.re, -c, 1e-9) && drift.im == 0.0);
    assert_eq!(drift.kind, ModeKind::Real);
    assert!(close(swing.zeta, (c / 2.0) / (a.sqrt()), 1e-9));
    assert!(close(
        swing.freq_hz,
        wd / (2.0 * std::f64::consts::PI),
        1e-9
    ));

    // Participations (closed form): swing: l = (λ+c, 1, −(λ+c), −1),
    // r = (1, λ, −H1/H2, −λ H1/H2), |λ + c| = |λ| ⇒ p_δ1 = p_Δω1 = H2/(2(H1+H2)),
    // p_δ2 = p_Δω2 = H1/(2(H1+H2)). Reference: l ∝ (cH1, H1, cH2, H2), r = (1, 0, 1, 0)
    // ⇒ p_δk = H_k/(H1+H2). Drift: l = (0, 2H1, 0, 2H2), r = (1, −c, 1, −c)
    // ⇒ p_Δωk = H_k/(H1+H2).
    let hs = h1 + h2;
    let expect = [
        (
            swing,
            [
                h2 / (2.0 * hs),
                h2 / (2.0 * hs),
                h1 / (2.0 * hs),
                h1 / (2.0 * hs),
            ],
        ),
        (reference, [h1 / hs, 0.0, h2 / hs, 0.0]),
        (drift, [0.0, h1 / hs, 0.0, h2 / hs]),
    ];
    for (m, p) in expect {
        for (state, want) in ["G1.delta", "G1.dw", "G2.delta", "G2.dw"].iter().zip(p) {
            let got = participation_of(m, state);
            assert!(
                (got - want).abs() < 1e-9,
                "{state}: {got} vs {want} ({m:?})"
            );
        }
    }
    // Swing shape on the speeds: H1 Δω1 + H2 Δω2 = 0 ⇒ G1 largest, G2 at H1/H2, 180°.
    let shape = swing.shape.as_ref().unwrap();
    assert_eq!(shape[0].machine, "G1");
    assert!((shape[0].magnitude - 1.0).abs() < 1e-12 && shape[0].angle_deg.abs() < 1e-9);
    assert!((shape[1].magnitude - h1 / h2).abs() < 1e-9);
    assert!((shape[1].angle_deg.abs() - 180.0).abs() < 1e-7);
    assert!(reference.shape.is_none() && drift.shape.is_none());
    // Every participation vector sums to 1, L·R = I.
    for i in 0..r.eigen.values.len() {
        let total: f64 = r.eigen.participation(i).iter().sum();
        assert!((total - 1.0).abs() < 1e-12);
    }
    assert!(r.eigen.residual < 1e-9);
}

#[test]
fn undamped_two_machines_eliminate_the_defective_reference() {
    // D = 0: the reference and the drift form a Jordan block at 0 (J defective). The
    // swing λ = ±j·sqrt(ω0·Ks·(1/(2H1) + 1/(2H2))) with the closed-form participations
    // of the first test at c = 0 (|λ + c| = |λ|), found in relative angles and lifted.
    let (h1, h2) = (5.0, 8.0);
    let s = two_machine([h1, h2], [0.0, 0.0]);
    let jac = jacobian(&s.model, &s.x0);
    assert!(matches!(
        eigendecomposition(&jac),
        Err(ModalError::Defective { .. })
    ));
    let w = (s.model.omega0() * s.ks * (0.5 / h1 + 0.5 / h2)).sqrt();
    let r = plant_modes(&s.model, &s.x0, &ModalOptions { top: usize::MAX }).unwrap();
    let e = r.reference.as_ref().expect("reference eliminated");
    assert_eq!(e.machine, "G2");
    assert!(matches!(e.defect, ModalError::Defective { .. }));
    assert_eq!(r.modes.len(), 3);
    let swing: Vec<&Mode> = r.modes.iter().filter(|m| m.im > 1e-3).collect();
    assert_eq!(swing.len(), 1);
    let m = swing[0];
    println!("undamped swing λ = {} + {}j, closed form ±{w}j", m.re, m.im);
    assert!(m.re.abs() < 1e-9 && close(m.im, w, 1e-9));
    assert_eq!(m.kind, ModeKind::Electromechanical);
    let hs = h1 + h2;
    for (state, want) in [
        ("G1.delta", h2 / (2.0 * hs)),
        ("G1.dw", h2 / (2.0 * hs)),
        ("G2.delta", h1 / (2.0 * hs)),
        ("G2.dw", h1 / (2.0 * hs)),
    ] {
        let got = participation_of(m, state);
        assert!((got - want).abs() < 1e-9, "{state}: {got} vs {want}");
    }
    let shape = m.shape.as_ref().unwrap();
    assert!((shape[1].magnitude - h1 / h2).abs() < 1e-9);
    assert!((shape[1].angle_deg.abs() - 180.0).abs() < 1e-7);
    // The two zero modes, classified, their participations summing to 1.
    let zero: Vec<&Mode> = r
        .modes
        .iter()
        .filter(|m| m.kind == ModeKind::Reference)
        .collect();
    assert_eq!(zero.len(), 2);
    for m in r.modes.iter() {
        let total: f64 = m.participation.iter().map(|p| p.p).sum();
        assert!((total - 1.0).abs() < 1e-12);
    }
    assert!(r.eigen.residual < 1e-9);
}

#[test]
fn infinite_bus_limit_is_the_smib_formula() {
    // G2 with H = 1e12 s is an infinite bus; damping D2 = D1·H2/H1 keeps the centre of
    // inertia decoupled. SMIB: λ = −D/(4H) ± j·sqrt(ω0·Ks/(2H) − (D/(4H))²).
    let (h, d) = (5.0, 3.0);
    let h2 = 1e12;
    let s = two_machine([h, h2], [d, d * h2 / h]);
    let w0 = s.model.omega0();
    let sigma = -d / (4.0 * h);
    let wd = (w0 * s.ks / (2.0 * h) - sigma * sigma).sqrt();
    let r = plant_modes(&s.model, &s.x0, &ModalOptions::default()).unwrap();
    let swing: Vec<&Mode> = r.modes.iter().filter(|m| m.im > 0.0).collect();
    assert_eq!(swing.len(), 1);
    let (de_re, de_im) = (swing[0].re - sigma, swing[0].im - wd);
    println!(
        "SMIB: λ = {} + {}j, closed form {sigma} + {wd}j, error {de_re:.2e} {de_im:.2e}",
        swing[0].re, swing[0].im
    );
    assert!(de_re.abs() < 1e-9 && de_im.abs() < 1e-9 * wd);
    assert_eq!(swing[0].kind, ModeKind::Electromechanical);
    // The machine swings alone: its states hold all the participation.
    let own: f64 = swing[0]
        .participation
        .iter()
        .filter(|p| p.state.starts_with("G1."))
        .map(|p| p.p)
        .sum();
    assert!((own - 1.0).abs() < 1e-9, "{own}");
}

/// A deterministic, non-symmetric test matrix with complex and real eigenvalues.
fn test_matrix(n: usize) -> DMatrix<f64> {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    DMatrix::from_fn(n, n, |_, _| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    })
}

#[test]
fn left_and_right_eigenvectors_of_a_general_matrix() {
    let a = test_matrix(12);
    let e = eigendecomposition(&a).unwrap();
    let ac = a.map(|v| Complex64::new(v, 0.0));
    let n = a.nrows();
    // L·R = I and A = R Λ L to rounding; every A r_i = λ_i r_i, l_i A = λ_i l_i.
    let lr = &e.left * &e.right;
    for i in 0..n {
        for j in 0..n {
            let target = if i == j { 1.0 } else { 0.0 };
            assert!((lr[(i, j)] - target).norm() < 1e-9);
        }
        let r = e.right.column(i);
        let l = e.left.row(i);
        let res_r = (&ac * r - r * e.values[i]).norm();
        let res_l = (l * &ac - l * e.values[i]).norm();
        assert!(res_r < 1e-12 && res_l < 1e-10, "{i}: {res_r:e} {res_l:e}");
        let total: f64 = e.participation(i).iter().sum();
        assert!((total - 1.0).abs() < 1e-12);
    }
    // The pairs: one of each conjugate pair with Im > 0, the real ones, all counted.
    let complex = e.values.iter().filter(|l| l.im != 0.0).count();
    let real = e.values.iter().filter(|l| l.im == 0.0).count();
    let labels = StateLabels::from_names((0..n).map(|k| format!("x{k}")).collect());
    let m = modal_analysis(&a, &labels, &ModalOptions::default()).unwrap();
    assert_eq!(m.modes.len(), complex / 2 + real);
    assert!(m.modes.windows(2).all(|w| w[0].re >= w[1].re));
    assert!(m.modes.iter().all(|m| m.participation.len() == DEFAULT_TOP));
}

#[test]
fn a_defective_matrix_is_an_error_not_a_panic() {
    let jordan = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
    match eigendecomposition(&jordan) {
        Err(ModalError::Defective { .. }) => {}
        other => panic!("expected Defective, got {other:?}"),
    }
    let nan = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
    assert!(matches!(
        eigendecomposition(&nan),
        Err(ModalError::NotFinite { .. })
    ));
    assert!(matches!(
        eigendecomposition(&DMatrix::zeros(2, 3)),
        Err(ModalError::NotSquare { .. })
    ));
}

#[test]
fn designed_poles_are_matched_once_each() {
    // A double real pole −3 that the numerical Jacobian split into −3 ± 1e-7j, a double
    // pair −1 ± 2j, a mode −0.5 that is not designed, a designed −7 that is absent.
    let mut modes: Vec<Mode> = [
        Complex64::new(-0.5, 0.0),
        Complex64::new(-1.0, 2.0),
        Complex64::new(-1.0 + 1e-7, 2.0),
        Complex64::new(-3.0, 1e-7),
    ]
    .into_iter()
    .map(Mode::from_eigenvalue)
    .collect();
    let designed: Vec<Complex64> = [(-1.0, 2.0), (-1.0, -2.0), (-3.0, 0.0), (-7.0, 0.0)]
        .iter()
        .flat_map(|&(re, im)| [Complex64::new(re, im); 2])
        .collect();
    let m = match_design(&mut modes, &designed, 1e-6);
    assert_eq!(m.designed.len(), 8);
    assert_eq!(m.matched, 6);
    assert!(m.max_distance < 2e-7);
    let origins: Vec<_> = modes.iter().map(|m| m.origin.unwrap()).collect();
    assert_eq!(
        origins,
        [
            Origin::ZeroDynamicsOrOther,
            Origin::Designed,
            Origin::Designed,
            Origin::Designed
        ]
    );
    assert_eq!(modes[1].designed_pole, Some([-1.0, 2.0]));
    assert_eq!(modes[3].designed_pole, Some([-3.0, 0.0]));
    assert_eq!(modes[0].designed_pole, None);
}
