//! The singularity guard and the anti-windup of the MPC state.

mod fbl_support;

use excite_control::fbl::{FblController, FblCore, FblSettings, LieSource, Linearization};
use excite_grid::Disturbance;
use excite_sim::{
    Controller, LimitState, Measurement, PlantModel, PlantView, Scenario, SimSettings, Simulation,
    TimedDisturbance,
};
use fbl_support::{bus_fault, case1_plant, ieee39, measure, paper_laws, perturbed};

/// Line 15–16 opened at 0.5 s (so that Vc ≠ 0 before the fault), then a bolted fault at
/// G3's terminal bus 32 over [1.0, 1.12] s.
fn trip_then_terminal_fault() -> Scenario {
    Scenario {
        name: "trip+fault".into(),
        description: String::new(),
        disturbances: vec![
            TimedDisturbance {
                disturbance: Disturbance::BranchOpen { from: 15, to: 16 }.into(),
                t_on: 0.5,
                t_off: None,
            },
            TimedDisturbance {
                disturbance: bus_fault(32).into(),
                t_on: 1.0,
                t_off: Some(1.12),
            },
        ],
        monitored_lines: Vec::new(),
        t_end: 1.4,
    }
}

#[test]
fn guard_holds_the_inputs_through_a_terminal_fault() {
    // During a bolted fault at bus 32, G3 is cut off from the network: Pe₃ ≡ 0, so its
    // row of the exact decoupling matrix vanishes and det D = 0.
    let sys = ieee39();
    let sim = Simulation::from_scenario(&sys, &trip_then_terminal_fault(), &SimSettings::default())
        .unwrap();
    let (lqr, _) = paper_laws();
    let mut c = FblController::new(
        sim.model(),
        &FblSettings::new(&["G3", "G4"], LieSource::Exact),
        lqr,
    )
    .unwrap();
    let r = sim.run(&mut c).unwrap();
    let d = c.machine_diagnostics();
    for m in d {
        assert_eq!(m.singular_guard_entries, 1, "{m:?}");
        // Held for the whole fault (the accepted steps inside it).
        assert!((m.time_in_guard_s - 0.12).abs() < 1e-9, "{m:?}");
    }
    // Vc of both machines is constant over the fault, at the last value before it (≠ 0).
    let tr = &r.trajectory;
    let rows: Vec<usize> = (0..tr.len())
        .filter(|&k| tr.t[k] >= 1.0 && tr.t[k] <= 1.12)
        .collect();
    let (first, last) = (rows[1], rows[rows.len() - 2]); // right limit at 1.0, left at 1.12
    for k in [2, 3] {
        let vc = &tr.machines[k].vc;
        assert!(vc[rows[0]].abs() > 1e-4, "Vc before the fault is not zero");
        for &row in &rows[1..rows.len() - 1] {
            assert_eq!(vc[row], vc[first], "t = {}", tr.t[row]);
        }
        assert_eq!(vc[last], vc[first]);
        // The held value is the one applied at the end of the step that ended at t = 1.0.
        assert!(
            (vc[first] - vc[rows[0]]).abs() < 1e-12,
            "{} vs {}",
            vc[first],
            vc[rows[0]]
        );
        // After the fault the law acts again.
        let after = (0..tr.len()).find(|&r| tr.t[r] > 1.15).unwrap();
        assert_ne!(vc[after], vc[first]);
    }

    // The paper's L_g L_f² Δω = −γ Iq KA/TA does not vanish there (Iq = −E'd/x'd ≠ 0): its
    // guard stays off and the law keeps driving an input that cannot act on Δω₃.
    let mut c = FblController::new(
        sim.model(),
        &FblSettings::new(&["G3", "G4"], LieSource::Paper),
        lqr,
    )
    .unwrap();
    sim.run(&mut c).unwrap();
    assert_eq!(c.machine_diagnostics()[0].singular_guard_entries, 0);
}

#[test]
fn guard_flags_at_a_singular_state() {
    let (mut model, x0) = case1_plant();
    let limits = vec![LimitState::Free; model.n_machines()];
    let mut core =
        FblCore::new(&model, &FblSettings::new(&["G3", "G4"], LieSource::Exact)).unwrap();
    let meas0 = measure(&model, &x0);
    fn view<'a>(
        model: &'a PlantModel,
        x: &'a [f64],
        meas: &'a [Measurement],
        limits: &'a [LimitState],
    ) -> PlantView<'a> {
        PlantView {
            t: 0.0,
            x,
            meas,
            model,
            limits,
        }
    }
    core.initialize(&view(&model, &x0, &meas0, &limits))
        .unwrap();
    let (_, det0) = core.decoupling_at_x0();
    assert!((core.thresholds()[0] - 0.05 * det0.abs()).abs() < 1e-9 * det0.abs());
    let mut lin = Linearization::new(2);
    let x = perturbed(&model, &x0, 0.3);
    let meas = measure(&model, &x);
    core.linearize(&view(&model, &x, &meas, &limits), &mut lin);
    assert!(!lin.any_guarded());
    // The input solves D Vc = ṽ − a.
    let v = [3.0, -2.0];
    let mut vc = [0.0; 2];
    lin.input(&v, &[0.0; 2], &mut vc);
    for (i, vi) in v.iter().enumerate() {
        let lhs = lin.d(i, 0) * vc[0] + lin.d(i, 1) * vc[1];
        let rhs = vi - lin.a[i];
        assert!(
            (lhs - rhs).abs() < 1e-12 * rhs.abs().max(1.0),
            "{lhs} vs {rhs}"
        );
    }
    // Faulted network: G3's row vanishes, both inputs are held.
    model.set_active_phase(1);
    let meas = measure(&model, &x);
    core.linearize(&view(&model, &x, &meas, &limits), &mut lin);
    assert!(lin.det.abs() < 1e-9 * det0.abs(), "det = {}", lin.det);
    assert_eq!(lin.guarded, vec![true, true]);
    lin.input(&v, &[0.25, -0.5], &mut vc);
    assert_eq!(vc, [0.25, -0.5]);
}

#[test]
fn anti_windup_stops_the_mpc_state_only_into_the_limit() {
    let (model, x0) = case1_plant();
    let (_, mpc) = paper_laws();
    let x = perturbed(&model, &x0, 0.3);
    let meas = measure(&model, &x);
    let k3 = model.machine_index("G3").unwrap();
    for lie in [LieSource::Paper, LieSource::Exact] {
        let mut settings = FblSettings::new(&["G3", "G4"], lie);
        settings.anti_windup = true;
        let mut c = FblController::new(&model, &settings, mpc).unwrap();
        let free = vec![LimitState::Free; model.n_machines()];
        let meas0 = measure(&model, &x0);
        let mut xc = vec![0.0; 2];
        let v0 = PlantView {
            t: 0.0,
            x: &x0,
            meas: &meas0,
            model: &model,
            limits: &free,
        };
        c.initialize(&v0, &mut xc).unwrap();
        let xc = [0.7, -0.4];
        let run = |limits: &[LimitState]| {
            let view = PlantView {
                t: 0.0,
                x: &x,
                meas: &meas,
                model: &model,
                limits,
            };
            let (mut vc, mut dxc) = (vec![0.0; model.n_machines()], vec![0.0; 2]);
            c.evaluate(&view, &xc, &mut vc, &mut dxc);
            (vc, dxc)
        };
        let (vc_free, dv_free) = run(&free);
        assert!(dv_free[0] != 0.0 && dv_free[1] != 0.0);
        // The direction in which dṽ₃/dt moves Vc₃: with D (nearly) diagonal and D₃₃ < 0,
        // Vc₃ moves like −dṽ₃/dt. Hold G3 at the limit in that direction: frozen; at the
        // other limit: not frozen. G4 (free) is never frozen.
        let into = if dv_free[0] < 0.0 {
            LimitState::AtUpper
        } else {
            LimitState::AtLower
        };
        let away = if into == LimitState::AtUpper {
            LimitState::AtLower
        } else {
            LimitState::AtUpper
        };
        for (mode, frozen) in [(into, true), (away, false)] {
            let mut limits = free.clone();
            limits[k3] = mode;
            let (vc, dv) = run(&limits);
            assert_eq!(dv[0] == 0.0, frozen, "{lie:?} {mode:?}: {dv:?}");
            assert_eq!(dv[1], dv_free[1]);
            assert_eq!(
                vc, vc_free,
                "the input itself does not depend on the limit mode"
            );
        }
        // Without the option nothing is frozen.
        settings.anti_windup = false;
        let mut c2 = FblController::new(&model, &settings, mpc).unwrap();
        let mut xc0 = vec![0.0; 2];
        c2.initialize(&v0, &mut xc0).unwrap();
        let mut limits = free.clone();
        limits[k3] = into;
        let view = PlantView {
            t: 0.0,
            x: &x,
            meas: &meas,
            model: &model,
            limits: &limits,
        };
        let (mut vc, mut dv) = (vec![0.0; model.n_machines()], vec![0.0; 2]);
        c2.evaluate(&view, &xc, &mut vc, &mut dv);
        assert_eq!(dv, dv_free);
    }
}

/// A verdict-only run (`SimSettings::verdict_only`, the CCT searches') skips the law at
/// the output rows and the paper-vs-exact diagnostics, and nothing else: the same steps,
/// states, criteria and verdict as the full run, bit for bit, with Vc recorded as 0.
#[test]
fn a_verdict_only_run_has_the_full_runs_dynamics_and_verdict() {
    let sys = ieee39();
    let sc = fbl_support::scenario("fault", bus_fault(16), 1.0, 1.2, 4.0);
    for lie in [LieSource::Exact, LieSource::Paper] {
        let run = |verdict_only: bool| {
            let settings = SimSettings {
                verdict_only,
                ..SimSettings::default()
            };
            let sim = Simulation::from_scenario(&sys, &sc, &settings).unwrap();
            let (lqr, _) = paper_laws();
            let mut c = FblController::new(sim.model(), &FblSettings::new(&["G3", "G4"], lie), lqr)
                .unwrap();
            sim.run(&mut c).unwrap()
        };
        let (full, judged) = (run(false), run(true));
        let (a, b) = (&full.trajectory, &judged.trajectory);
        assert_eq!(a.t, b.t, "{lie:?}");
        assert_eq!(a.plant_states, b.plant_states, "{lie:?}");
        assert_eq!(full.summary.criteria, judged.summary.criteria, "{lie:?}");
        assert_eq!(full.summary.stable, judged.summary.stable, "{lie:?}");
        assert_eq!(full.summary.steps, judged.summary.steps, "{lie:?}");
        let g3 = a.machines.iter().position(|m| m.name == "G3").unwrap();
        assert!(a.machines[g3].vc.iter().any(|v| v.abs() > 1e-3), "{lie:?}");
        assert!(b.machines[g3].vc.iter().all(|v| *v == 0.0), "{lie:?}");
    }
}
