//! Single machine against an infinite bus, classical model, bolted terminal fault: the
//! critical clearing time found by bisection on the simulator equals the equal-area
//! criterion's closed form.

mod common;

use excite_sim::{AvrOnly, IntegratorSettings, MachineKind, SimSettings, Simulation};

/// Closed form (D = 0, Pe = 0 during the fault, post-fault network = pre-fault network):
/// δ_max = π − δ0, cos δ_c = [Pm (δ_max − δ0) + Pmax cos δ_max] / Pmax, and with
/// δ(t) = δ0 + ω0 Pm t² / (4H) during the fault, t_c = sqrt(4H (δ_c − δ0) / (ω0 Pm)).
fn critical_clearing_time(s: &common::Smib, omega0: f64) -> f64 {
    let p_max = s.e1 / s.x_total;
    let d0 = s.delta0;
    let d_max = std::f64::consts::PI - d0;
    let cos_dc = (s.pm * (d_max - d0) + p_max * d_max.cos()) / p_max;
    let dc = cos_dc.acos();
    (4.0 * s.h * (dc - d0) / (omega0 * s.pm)).sqrt()
}

#[test]
fn critical_clearing_time_matches_equal_area_criterion() {
    let s = common::smib(MachineKind::Classical);
    let omega0 = s.model.omega0();
    let t_c = critical_clearing_time(&s, omega0);
    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-10,
            atol: 1e-10,
            h_max: 0.05,
        },
        output_dt: 0.05,
        stop_on_loss: true,
        ..SimSettings::default()
    };
    let t_fault = 0.5;
    let stable = |duration: f64| {
        let sim = Simulation::new(
            s.model.clone(),
            s.x0.clone(),
            common::fault_schedule(t_fault, t_fault + duration),
            &settings,
            8.0,
            "smib",
        )
        .unwrap();
        let r = sim.run(&mut AvrOnly).unwrap();
        assert!(!r.summary.status.failed(), "{:?}", r.summary.status);
        r.summary.stable
    };
    let (mut lo, mut hi) = (0.05, 0.5);
    assert!(stable(lo) && !stable(hi));
    while hi - lo > 1e-6 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let found = 0.5 * (lo + hi);
    eprintln!("critical clearing time: closed form {t_c:.7} s, simulator {found:.7} s");
    assert!((found - t_c).abs() < 1e-3, "{found} vs {t_c}");
    // Much tighter than the acceptance bound: the model and the integrator are exact up
    // to the tolerance (and the 1e-12-relative inertia of the infinite bus).
    assert!((found - t_c).abs() < 2e-5, "{found} vs {t_c}");
}

#[test]
fn stable_swing_reaches_the_equal_area_angle() {
    // Cleared after t_cl: the maximum angle δ_m solves the equal-area condition
    // Pm (δ_m − δ0) = Pmax (cos δ_cl − cos δ_m), δ_cl = δ0 + ω0 Pm t_cl² / (4H).
    let s = common::smib(MachineKind::Classical);
    let omega0 = s.model.omega0();
    let t_cl = 0.15;
    let p_max = s.e1 / s.x_total;
    let d_cl = s.delta0 + omega0 * s.pm * t_cl * t_cl / (4.0 * s.h);
    // Solve for δ_m in (δ_cl, π − δ0) by bisection.
    let f = |d: f64| s.pm * (d - s.delta0) - p_max * (d_cl.cos() - d.cos());
    let (mut a, mut b) = (d_cl, std::f64::consts::PI - s.delta0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(m) > 0.0 { a = m } else { b = m }
    }
    let d_m = 0.5 * (a + b);
    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-10,
            atol: 1e-10,
            h_max: 0.05,
        },
        output_dt: 1e-4,
        ..SimSettings::default()
    };
    let sim = Simulation::new(
        s.model.clone(),
        s.x0.clone(),
        common::fault_schedule(0.1, 0.1 + t_cl),
        &settings,
        2.0,
        "smib",
    )
    .unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let tr = &r.trajectory;
    // Relative angle to the infinite bus; the peak sampled at 0.1 ms.
    let peak = (0..tr.len())
        .map(|k| tr.machines[0].delta[k] - tr.machines[1].delta[k])
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!("max angle: equal area {d_m:.9} rad, simulated {peak:.9} rad");
    assert!((peak - d_m).abs() < 1e-7, "{peak} vs {d_m}");
    // Angle at clearing, from the closed-form parabola.
    let k = tr.t.iter().position(|&t| t >= 0.1 + t_cl).unwrap();
    let at_clear = tr.machines[0].delta[k] - tr.machines[1].delta[k];
    assert!((at_clear - d_cl).abs() < 1e-8, "{at_clear} vs {d_cl}");
    // Output rows at the events: duplicated instants (left and right limits).
    let rows_at = |t: f64| tr.t.iter().filter(|&&x| x == t).count();
    assert_eq!(rows_at(0.1), 2);
    assert_eq!(rows_at(0.1 + t_cl), 2);
}
