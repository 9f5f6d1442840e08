//! The field-voltage constraint of the constrained FBL-MPC: β = ∂L_f²Δω/∂Efd of both
//! Lie-derivative sources against independent references.

mod fbl_support;

use excite_control::cmpc::field_map;
use excite_control::fbl::{FblCore, FblSettings, LieSource, Linearization};
use excite_control::lie_exact::{ExactLie, LieDerivatives};
use excite_control::lie_paper::PaperParams;
use excite_sim::{LimitState, PlantView};
use fbl_support::{case1_plant, measure, perturbed};

fn linearized(lie: LieSource, x: &[f64]) -> (Linearization, Vec<usize>) {
    let (model, x0) = case1_plant();
    let settings = FblSettings::new(&["G3", "G4"], lie);
    let mut core = FblCore::new(&model, &settings).unwrap();
    let free = vec![LimitState::Free; model.n_machines()];
    let meas0 = measure(&model, &x0);
    core.initialize(&PlantView {
        t: 0.0,
        x: &x0,
        meas: &meas0,
        model: &model,
        limits: &free,
    })
    .unwrap();
    let meas = measure(&model, x);
    let mut lin = Linearization::new(2);
    core.linearize(
        &PlantView {
            t: 0.0,
            x,
            meas: &meas,
            model: &model,
            limits: &free,
        },
        &mut lin,
    );
    (lin, core.machines().to_vec())
}

/// Exact source: β against a central difference of the exact L_f²Δω (automatic
/// differentiation of the full model) in the machine's Efd state, at a state away from
/// the equilibrium.
#[test]
fn exact_beta_matches_a_central_difference_of_lf2() {
    let (model, x0) = case1_plant();
    let x = perturbed(&model, &x0, 0.05);
    let (lin, machines) = linearized(LieSource::Exact, &x);
    let mut out = LieDerivatives::new(machines.len());
    for (i, &k) in machines.iter().enumerate() {
        let idx = model.layout().machines[k].efd.unwrap();
        let ex = model.first_order_field(k).unwrap();
        let (alpha, beta) = field_map(&lin, i, ex, x[idx]);
        let mut lf2_at = |efd: f64| {
            let mut y = x.clone();
            y[idx] = efd;
            let mut l = ExactLie::new(&model, &machines).unwrap();
            l.prepare(&model, &y).unwrap();
            l.evaluate(&model, &y, &mut out);
            out.lf2[i]
        };
        let h = 1e-4 * x[idx].abs().max(1.0);
        let fd = (lf2_at(x[idx] + h) - lf2_at(x[idx] - h)) / (2.0 * h);
        assert!(
            (beta - fd).abs() <= 1e-7 * fd.abs(),
            "machine {i}: β = {beta}, central difference {fd}"
        );
        // α + β Efd is z̃₃ at the current Efd (the tangent's anchor).
        assert!((alpha + beta * x[idx] - lin.z[i][2]).abs() <= 1e-12 * lin.z[i][2].abs().max(1.0));
        assert!(beta.abs() > 1e-3, "a usable sensitivity: {beta}");
    }
}

/// Paper source: β equals ∂(P2)/∂Efd = −γ I_q of the published expression, exactly.
#[test]
fn paper_beta_is_the_published_derivative() {
    let (model, x0) = case1_plant();
    let x = perturbed(&model, &x0, 0.05);
    let (lin, machines) = linearized(LieSource::Paper, &x);
    let meas = measure(&model, &x);
    for (i, &k) in machines.iter().enumerate() {
        let p = PaperParams::of_machine(&model, k).unwrap();
        let ex = model.first_order_field(k).unwrap();
        let (_, beta) = field_map(&lin, i, ex, meas[k].efd);
        let published = -p.gamma * meas[k].i_q;
        assert!(
            (beta - published).abs() <= 1e-12 * published.abs(),
            "machine {i}: β = {beta}, −γ I_q = {published}"
        );
    }
}

/// The `command` set's interval on ṽ maps back onto the exciter's command limits.
#[test]
fn command_limits_map_to_bounds_on_the_new_input() {
    use excite_control::cmpc::command_bounds;
    let (ka, v_ref, v_t, efd_min, efd_max) = (200.0, 1.05, 1.02, -5.0, 5.0);
    let efd = |a: f64, b: f64, v: f64| ka * (v_ref + (v - a) / b - v_t);
    for &(a, b) in &[(0.3, 2.5), (-1.2, -0.7)] {
        let (lo, hi) = command_bounds(a, b, ka, v_ref, v_t, efd_min, efd_max).unwrap();
        assert!(lo < hi);
        let (e_lo, e_hi) = (efd(a, b, lo), efd(a, b, hi));
        let (e_min, e_max) = if b > 0.0 { (e_lo, e_hi) } else { (e_hi, e_lo) };
        assert!((e_min - efd_min).abs() < 1e-9 && (e_max - efd_max).abs() < 1e-9);
        let e_mid = efd(a, b, 0.5 * (lo + hi));
        assert!(e_mid > efd_min && e_mid < efd_max);
    }
    let e = command_bounds(0.3, 0.0, ka, v_ref, v_t, efd_min, efd_max).unwrap_err();
    assert!(e.starts_with("b ") && e.contains("singular"), "{e}");
    assert!(command_bounds(0.3, 1.0, 0.0, v_ref, v_t, efd_min, efd_max).is_err());
    assert!(command_bounds(0.3, 1.0, ka, v_ref, v_t, 5.0, -5.0).is_err());
    assert!(command_bounds(f64::NAN, 1.0, ka, v_ref, v_t, efd_min, efd_max).is_err());
}
