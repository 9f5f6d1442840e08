//! The exact Lie derivatives (automatic differentiation) against finite differences of
//! the f64 model, on the IEEE 39-bus system away from equilibrium, pre-fault and faulted.

mod fbl_support;

use excite_control::lie_exact::{ExactLie, LieDerivatives};
use excite_sim::{MachineModel, PlantModel};
use fbl_support::{case1_plant, perturbed, rhs};
use num_dual::HyperDual64;

/// 4th-order central difference of φ along v at x with step ε.
fn fd(phi: &dyn Fn(&[f64]) -> f64, x: &[f64], v: &[f64], eps: f64) -> f64 {
    let at = |s: f64| {
        let y: Vec<f64> = x.iter().zip(v).map(|(a, b)| a + s * b).collect();
        phi(&y)
    };
    (-at(2.0 * eps) + 8.0 * at(eps) - 8.0 * at(-eps) + at(-2.0 * eps)) / (12.0 * eps)
}

/// Largest state change of the inner and outer differences.
const H_INNER: f64 = 1e-2;
const H_OUTER: f64 = 1e-2;

/// Step along v so that the largest state change is `h`.
fn step_for(v: &[f64], h: f64) -> f64 {
    h / v.iter().fold(0.0f64, |m, a| m.max(a.abs()))
}

/// L_f² Δω_i by finite differences of the f64 drift: D f_ω[f].
fn lf2_fd(model: &PlantModel, dw: usize, x: &[f64]) -> f64 {
    let zero = vec![0.0; model.n_machines()];
    let f = rhs(model, x, &zero);
    let phi = |y: &[f64]| rhs(model, y, &zero)[dw];
    fd(&phi, x, &f, step_for(&f, H_INNER))
}

/// Relative difference, with an absolute floor `scale` (about 1 % of the quantity's
/// typical size here: L_f² Δω ~ 10–100 rad/s³, L_f³ Δω and L_g L_f² Δω ~ 100–1000) for
/// values that vanish exactly (every derivative of Δω of a machine isolated by a bolted
/// terminal fault), where the differences only see rounding.
fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / b.abs().max(a.abs()).max(scale)
}

fn check_at(model: &PlantModel, x: &[f64], what: &str) {
    let names = ["G3", "G4"];
    let ctl: Vec<usize> = names
        .iter()
        .map(|n| model.machine_index(n).unwrap())
        .collect();
    let mut lie = ExactLie::new(model, &ctl).unwrap();
    lie.prepare(model, x).unwrap();
    let mut out = LieDerivatives::new(2);
    lie.evaluate(model, x, &mut out);
    let zero = vec![0.0; model.n_machines()];
    let f = rhs(model, x, &zero);
    for (i, &k) in ctl.iter().enumerate() {
        let s = model.layout().machines[k];
        // (E1) is the drift itself.
        assert_eq!(out.lf1[i], f[s.dw], "{what}");
        // (E2) against a 4th-order difference of f_ω along f.
        let lf2 = lf2_fd(model, s.dw, x);
        assert!(
            rel(out.lf2[i], lf2, 1.0) < 1e-8,
            "{what} {}: L_f² {} vs FD {lf2}",
            names[i],
            out.lf2[i]
        );
        // (E3): difference of the FD L_f² along f (nested differences).
        let phi = |y: &[f64]| lf2_fd(model, s.dw, y);
        let lf3 = fd(&phi, x, &f, step_for(&f, H_OUTER));
        assert!(
            rel(out.lf3[i], lf3, 10.0) < 1e-6,
            "{what} {}: L_f³ {} vs FD {lf3}",
            names[i],
            out.lf3[i]
        );
        // (E4): difference of the FD L_f² along g_j = (KA/TA) e_Efd_j.
        for (j, &kj) in ctl.iter().enumerate() {
            let e = model.first_order_field(kj).unwrap();
            let mut g = vec![0.0; x.len()];
            g[model.layout().machines[kj].efd.unwrap()] = e.k_a / e.t_a;
            let lg = fd(&phi, x, &g, step_for(&g, 1e-2));
            assert!(
                rel(out.lglf2(i, j), lg, 10.0) < 1e-6,
                "{what} L_g{} L_f² h_{}: {} vs FD {lg}",
                names[j],
                names[i],
                out.lglf2(i, j)
            );
        }
    }
}

#[test]
fn exact_lie_derivatives_match_finite_differences() {
    let (mut model, x0) = case1_plant();
    for (phase, scale) in [(0, 1.0), (0, 0.3), (1, 1.0)] {
        model.set_active_phase(phase);
        let x = perturbed(&model, &x0, scale);
        check_at(&model, &x, &format!("phase {phase}, perturbation {scale}"));
    }
}

#[test]
fn relative_degree_three_and_constant_input_directions() {
    // L_g Δω = L_g L_f Δω = 0: the swing equations do not depend on any Efd; Df[g_j] does
    // not depend on the state or the network phase; D²f_ω[f, g_j] = 0 (hyper-duals).
    let (mut model, x0) = case1_plant();
    let k3 = model.machine_index("G3").unwrap();
    let mut lie = ExactLie::new(&model, &[k3]).unwrap();
    lie.prepare(&model, &x0).unwrap();
    let dg0 = lie.df_g(0).to_vec();
    let efd = model.layout().machines[k3].efd.unwrap();
    let eq = model.layout().machines[k3].e_q_prime.unwrap();
    let e = *model.first_order_field(k3).unwrap();
    let t_do = model.machine(k3).data().t_do_prime;
    // Df[g] = (KA/TA)·(e_{E'q}/T'do − e_{Efd}/TA), nothing else.
    for (i, v) in dg0.iter().enumerate() {
        let want = if i == eq {
            e.k_a / e.t_a / t_do
        } else if i == efd {
            -e.k_a / e.t_a / e.t_a
        } else {
            0.0
        };
        assert!(
            (v - want).abs() <= 1e-12 * want.abs().max(1.0),
            "Df[g][{i}] = {v}, want {want}"
        );
    }
    let zero = vec![0.0; model.n_machines()];
    for phase in [0, 1] {
        model.set_active_phase(phase);
        let x = perturbed(&model, &x0, 1.0);
        lie.prepare(&model, &x).unwrap();
        assert_eq!(lie.df_g(0), &dg0[..], "phase {phase}");
        // f_ω along g by differences: exactly zero.
        let mut xp = x.clone();
        xp[efd] += 0.5;
        let (a, b) = (rhs(&model, &x, &zero), rhs(&model, &xp, &zero));
        for s in &model.layout().machines {
            assert_eq!(a[s.dw], b[s.dw]);
            assert_eq!(a[s.delta], b[s.delta]);
        }
        // Hyper-dual pass along (f, g): the mixed second derivative of every ω̇ is 0.
        let f = rhs(&model, &x, &zero);
        let xh: Vec<HyperDual64> = (0..x.len())
            .map(|i| HyperDual64::new(x[i], f[i], if i == efd { e.k_a / e.t_a } else { 0.0 }, 0.0))
            .collect();
        let vch = vec![HyperDual64::from_re(0.0); model.n_machines()];
        let mut dxh = vec![HyperDual64::from_re(0.0); x.len()];
        model.rhs_generic(&xh, &vch, &mut dxh);
        for s in &model.layout().machines {
            assert_eq!(dxh[s.dw].eps1eps2, 0.0);
            assert_eq!(dxh[s.dw].eps2, 0.0);
        }
        // and the f-component is the one the FD gives for L_f² Δω of G3.
        let lf2 = lf2_fd(&model, model.layout().machines[k3].dw, &x);
        assert!(rel(dxh[model.layout().machines[k3].dw].eps1, lf2, 1.0) < 1e-8);
    }
}

#[test]
fn exact_derivatives_vanish_at_the_equilibrium() {
    let (model, x0) = case1_plant();
    let ctl = [
        model.machine_index("G3").unwrap(),
        model.machine_index("G4").unwrap(),
    ];
    let mut lie = ExactLie::new(&model, &ctl).unwrap();
    lie.prepare(&model, &x0).unwrap();
    let mut out = LieDerivatives::new(2);
    lie.evaluate(&model, &x0, &mut out);
    for i in 0..2 {
        assert!(out.lf1[i].abs() < 1e-9, "{}", out.lf1[i]);
        assert!(out.lf2[i].abs() < 1e-7, "{}", out.lf2[i]);
        assert!(out.lf3[i].abs() < 1e-5, "{}", out.lf3[i]);
        // The diagonal decoupling term is large and of the sign of −γ·Iq·KA/TA.
        assert!(out.lglf2(i, i) < -10.0, "{}", out.lglf2(i, i));
    }
}

#[test]
fn decoupling_matrix_has_its_closed_form() {
    // D_ij = −α_i ∂Pe_i/∂E'q_j · KA_j/(TA_j T'do_j) with Pe_i = E'q_i Iq_i + E'd_i Id_i and,
    // from I = Y_red E' and the machine frames e^{j(δ−π/2)}:
    // ∂(Id + j Iq)_i/∂E'q_j = j Y_ij e^{j(δ_j − δ_i)}, and
    // ∂Pe_i/∂E'q_j = δ_ij Iq_i + E'q_i ∂Iq_i/∂E'q_j + E'd_i ∂Id_i/∂E'q_j.
    let (mut model, x0) = case1_plant();
    let ctl: Vec<usize> = ["G3", "G4"]
        .iter()
        .map(|n| model.machine_index(n).unwrap())
        .collect();
    for phase in [0, 1] {
        model.set_active_phase(phase);
        let x = perturbed(&model, &x0, 1.0);
        let meas = fbl_support::measure(&model, &x);
        let mut lie = ExactLie::new(&model, &ctl).unwrap();
        lie.prepare(&model, &x).unwrap();
        let mut out = LieDerivatives::new(2);
        lie.evaluate(&model, &x, &mut out);
        for (i, &ki) in ctl.iter().enumerate() {
            let mi = &meas[ki];
            let di = model.machine(ki).data();
            let alpha = model.omega0() / (2.0 * di.h);
            for (j, &kj) in ctl.iter().enumerate() {
                let e = model.first_order_field(kj).unwrap();
                let t_do = model.machine(kj).data().t_do_prime;
                let rot = num_complex::Complex64::from_polar(1.0, meas[kj].delta - mi.delta);
                let di_dq = num_complex::Complex64::i() * model.phase().y(ki, kj) * rot;
                let own = if i == j { mi.i_q } else { 0.0 };
                let dpe = own + mi.e_q_prime * di_dq.im + mi.e_d_prime * di_dq.re;
                let want = -alpha * dpe * e.k_a / (e.t_a * t_do);
                let got = out.lglf2(i, j);
                assert!(
                    (got - want).abs() <= 1e-10 * want.abs().max(1.0),
                    "phase {phase} D[{i}][{j}] = {got}, closed form {want}"
                );
            }
        }
    }
}

/// The COI output h_i = Δω_i − Σ_l (H_l/H) Δω_l: its exact Lie derivatives against the
/// same finite differences, applied to the combination of every machine's speed.
#[test]
fn coi_output_lie_derivatives_match_finite_differences() {
    let (model, x0) = case1_plant();
    let x = perturbed(&model, &x0, 1.0);
    let names = ["G3", "G4"];
    let ctl: Vec<usize> = names
        .iter()
        .map(|n| model.machine_index(n).unwrap())
        .collect();
    let mut lie = ExactLie::with_outputs(&model, &ctl, true).unwrap();
    lie.prepare(&model, &x).unwrap();
    let mut out = LieDerivatives::new(2);
    lie.evaluate(&model, &x, &mut out);
    let h: f64 = model.h_total();
    let zero = vec![0.0; model.n_machines()];
    let f = rhs(&model, &x, &zero);
    for (i, &k) in ctl.iter().enumerate() {
        // h = Σ_j c_j x_j over the speed states.
        let mut c: Vec<(usize, f64)> = model
            .layout()
            .machines
            .iter()
            .enumerate()
            .map(|(l, s)| (s.dw, -model.machine(l).data().h / h))
            .collect();
        c[k].1 += 1.0;
        let lf1: f64 = c.iter().map(|&(j, w)| w * f[j]).sum();
        assert!(rel(out.lf1[i], lf1, 1.0) < 1e-14, "{} {lf1}", out.lf1[i]);
        let phi = |y: &[f64]| {
            c.iter()
                .map(|&(j, w)| w * lf2_fd(&model, j, y))
                .sum::<f64>()
        };
        let lf2 = phi(&x);
        assert!(
            rel(out.lf2[i], lf2, 1.0) < 1e-8,
            "{}: L_f² {} vs FD {lf2}",
            names[i],
            out.lf2[i]
        );
        let lf3 = fd(&phi, &x, &f, step_for(&f, H_OUTER));
        assert!(
            rel(out.lf3[i], lf3, 10.0) < 1e-6,
            "{}: L_f³ {} vs FD {lf3}",
            names[i],
            out.lf3[i]
        );
        for (j, &kj) in ctl.iter().enumerate() {
            let e = model.first_order_field(kj).unwrap();
            let mut g = vec![0.0; x.len()];
            g[model.layout().machines[kj].efd.unwrap()] = e.k_a / e.t_a;
            let lg = fd(&phi, &x, &g, step_for(&g, 1e-2));
            assert!(
                rel(out.lglf2(i, j), lg, 10.0) < 1e-6,
                "L_g{} L_f² h_{}: {} vs FD {lg}",
                names[j],
                names[i],
                out.lglf2(i, j)
            );
        }
        // The COI output differs from Δω_i itself (the test sees the combination).
        assert!((lf1 - f[model.layout().machines[k].dw]).abs() > 1e-6);
    }
}

/// The stored result of the previous evaluation is returned only at the same state in the
/// same network phase: a repeated evaluation is bit-identical to the first, another phase
/// at the same state is evaluated afresh (equal to a new evaluator's), and so is the first
/// state after another one.
#[test]
fn a_repeated_evaluation_is_the_stored_one_and_a_new_phase_is_evaluated() {
    let (mut model, x0) = case1_plant();
    let x = perturbed(&model, &x0, 0.05);
    let y = perturbed(&model, &x0, 0.02);
    let ctl: Vec<usize> = ["G3", "G4"]
        .iter()
        .map(|n| model.machine_index(n).unwrap())
        .collect();
    let fresh = |model: &PlantModel, at: &[f64]| {
        let mut lie = ExactLie::new(model, &ctl).unwrap();
        lie.prepare(model, &x0).unwrap();
        let mut out = LieDerivatives::new(2);
        lie.evaluate(model, at, &mut out);
        out
    };
    let mut lie = ExactLie::new(&model, &ctl).unwrap();
    lie.prepare(&model, &x0).unwrap();
    let mut a = LieDerivatives::new(2);
    lie.evaluate(&model, &x, &mut a);
    assert_eq!(a, fresh(&model, &x));
    let mut b = LieDerivatives::new(2);
    lie.evaluate(&model, &x, &mut b);
    assert_eq!(a, b);
    lie.evaluate(&model, &y, &mut b);
    assert_eq!(b, fresh(&model, &y));
    assert_ne!(a.lf3, b.lf3);
    lie.evaluate(&model, &x, &mut b);
    assert_eq!(a, b);
    // The faulted network (phase 1) at the same state.
    model.set_active_phase(1);
    lie.evaluate(&model, &x, &mut b);
    let faulted = fresh(&model, &x);
    assert_eq!(b, faulted);
    assert!(
        (a.lf2[0] - faulted.lf2[0]).abs() > 1.0,
        "the fault changes L_f² Δω of G3: {} vs {}",
        a.lf2[0],
        faulted.lf2[0]
    );
}
