//! The AD Jacobian against finite differences and a closed-form mode; loss of
//! synchronism detection with and without stopping; no NaN in any output.

mod common;

use excite_sim::analysis::{jacobian, modes};
use excite_sim::{AvrOnly, MachineKind, SimSettings, SimStatus, Simulation};

#[test]
fn smib_swing_mode_matches_closed_form() {
    // Linearized classical SMIB: λ = ±j sqrt(ω0 Pmax cos δ0 / (2H)), the infinite bus's
    // 1e12 s inertia changes it by ~1e-11 relative.
    let s = common::smib(MachineKind::Classical);
    let jac = jacobian(&s.model, &s.x0);
    let p_max = s.e1 / s.x_total;
    let w = (s.model.omega0() * p_max * s.delta0.cos() / (2.0 * s.h)).sqrt();
    let m = modes(&jac);
    let osc: Vec<_> = m.iter().filter(|m| m.im > 1e-6).collect();
    assert_eq!(osc.len(), 1);
    assert!((osc[0].im - w).abs() < 1e-8 * w, "{} vs {w}", osc[0].im);
    assert!(osc[0].re.abs() < 1e-8);
}

#[test]
fn jacobian_matches_central_differences() {
    let s = common::smib(MachineKind::TwoAxis);
    // Perturb the state away from the equilibrium so every entry is exercised.
    let mut x = s.x0.clone();
    for (k, v) in x.iter_mut().enumerate() {
        *v += 0.01 * (k as f64 + 1.0);
    }
    let jac = jacobian(&s.model, &x);
    let n = x.len();
    let vc = vec![0.0; s.model.n_machines()];
    let f = |x: &[f64]| {
        let mut dx = vec![0.0; n];
        s.model.rhs_generic(x, &vc, &mut dx);
        dx
    };
    for j in 0..n {
        let h = 1e-6;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (f(&xp), f(&xm));
        for i in 0..n {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let scale = jac[(i, j)].abs().max(1.0);
            assert!(
                (fd - jac[(i, j)]).abs() < 1e-6 * scale,
                "J[{i},{j}] {} vs {fd}",
                jac[(i, j)]
            );
        }
    }
}

#[test]
fn loss_of_synchronism_is_located_and_outputs_stay_finite() {
    let s = common::smib(MachineKind::Classical);
    // A 0.5 s terminal fault (critical clearing time ≈ 0.247 s): the machine slips.
    for stop in [false, true] {
        let settings = SimSettings {
            stop_on_loss: stop,
            ..SimSettings::default()
        };
        let sim = Simulation::new(
            s.model.clone(),
            s.x0.clone(),
            common::fault_schedule(0.2, 0.7),
            &settings,
            5.0,
            "slip",
        )
        .unwrap();
        let r = sim.run(&mut AvrOnly).unwrap();
        assert!(!r.summary.stable);
        let t_loss = r.summary.t_loss.unwrap();
        assert_eq!(r.summary.lost[0].machine, "G1");
        // Located to the integrator's accuracy: |δ1 − δ_COI| = π at t_loss. Check on the
        // trajectory by interpolating the relative angle around t_loss.
        let tr = &r.trajectory;
        let rel = |k: usize| {
            let h = [5.0, 1e12];
            let coi =
                (h[0] * tr.machines[0].delta[k] + h[1] * tr.machines[1].delta[k]) / (h[0] + h[1]);
            tr.machines[0].delta[k] - coi
        };
        let k = tr.t.iter().position(|&t| t >= t_loss).unwrap();
        assert!(rel(k - 1) < std::f64::consts::PI && rel(k) >= std::f64::consts::PI - 1e-9);
        if stop {
            assert_eq!(r.summary.status, SimStatus::StoppedAtLoss { t: t_loss });
            assert_eq!(*tr.t.last().unwrap(), t_loss);
        } else {
            assert_eq!(r.summary.status, SimStatus::Completed);
            assert_eq!(*tr.t.last().unwrap(), 5.0);
            assert!(
                r.summary.max_rel_angle_rad > 10.0,
                "the machine keeps slipping"
            );
        }
        for m in &tr.machines {
            for v in m.delta.iter().chain(&m.dw).chain(&m.pe).chain(&m.vt) {
                assert!(v.is_finite());
            }
        }
    }
}
