//! Sampled-data FBL-MPC and the constrained FBL-CMPC on the IEEE 39-bus system.
//!
//! - Equivalence: with field limits far away the QP (Clarabel forced on every instant)
//!   returns η = −Ω⁻¹ΨZ, and the CMPC trajectory is the sampled analytic one.
//! - Sampled-data exactness: with the exact linearization and no limit, Z at consecutive
//!   instants follows the discretized closed loop Z⁺ = (e^{AΔt} − Γ(Δt) K) Z.
//! - Field constraint: on the paper's three cases the commanded field voltage
//!   KA (Vref + Vc − Vt), recomputed from the recorded trajectory at every instant, stays
//!   in ±5 pu under CMPC — and not under the sampled analytic MPC.
//! - With `qp_only` (no clipping) the reported violation equals the one recomputed here.

mod fbl_support;

use excite_control::cmpc::{
    CmpcSettings, Constraint, LimitHandling, SampledMpc, validate_sample_dt,
};
use excite_control::diagnostics::InstantMethod;
use excite_control::fbl::{FblSettings, LieSource};
use excite_design::expm::expm;
use excite_design::{LinearModel, MpcDesign, MpcGains, design_mpc};
use excite_grid::{Complex64, Disturbance};
use excite_sim::{IntegratorSettings, SimResult, SimSettings, Simulation};
use fbl_support::{bus_fault, ieee39, scenario};
use nalgebra::{DMatrix, DVector};

const DT: f64 = 0.01;
const NAMES: [&str; 2] = ["G3", "G4"];

fn paper_gains() -> MpcGains {
    let chain = LinearModel::triple_integrator();
    let design = MpcDesign::output_weighted(&chain, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    design_mpc(&chain, &design).expect("mpc design")
}

/// The three paper cases, shifted to a disturbance on [1, 1.12] s and 4 s long.
fn paper_cases() -> Vec<(&'static str, Disturbance)> {
    vec![
        ("case1", bus_fault(32)),
        (
            "case2",
            Disturbance::LineFault {
                from: 16,
                to: 19,
                fraction: 0.5,
                z: Complex64::new(0.0, 0.0),
            },
        ),
        ("case3", Disturbance::BranchOpen { from: 15, to: 16 }),
    ]
}

fn sim_for(name: &str, d: Disturbance, t_end: f64, settings: &SimSettings) -> Simulation {
    let sc = scenario(name, d, 1.0, 1.12, t_end);
    Simulation::from_scenario(&ieee39(), &sc, settings).expect("simulation")
}

/// Largest violation of [lo, hi] by KA (Vref + Vc − Vt) of the controlled machines at the
/// control instants, recomputed from the recorded trajectory (last row at each instant:
/// the state after the network switch and the sample), and the number of instants seen.
fn field_violation_from_trajectory(
    sim: &Simulation,
    r: &SimResult,
    lo: f64,
    hi: f64,
) -> (f64, usize, f64) {
    let tr = &r.trajectory;
    let mut worst = 0.0f64;
    let mut peak = 0.0f64;
    let mut seen = 0;
    for row in 0..tr.len() {
        let t = tr.t[row];
        if row + 1 < tr.len() && tr.t[row + 1] == t {
            continue;
        }
        let k = (t / DT).round();
        if (t - k * DT).abs() > 1e-9 || row + 1 == tr.len() {
            continue; // not a control instant (or the end of the run: no sample there)
        }
        seen += 1;
        for name in NAMES {
            let g = sim.model().machine_index(name).unwrap();
            let ex = sim.model().first_order_field(g).unwrap();
            let m = &tr.machines[g];
            let u = ex.k_a * (ex.v_ref + m.vc[row] - m.vt[row]);
            worst = worst.max((u - hi).max(lo - u));
            peak = peak.max(u.abs());
        }
    }
    (worst.max(0.0), seen, peak)
}

#[test]
fn wide_limits_cmpc_equals_sampled_analytic_and_every_qp_is_the_analytic_optimum() {
    let gains = paper_gains();
    let settings = SimSettings::default();
    let sim = sim_for("case1", bus_fault(32), 3.0, &settings);
    let fbl = FblSettings::new(&NAMES, LieSource::Paper);
    let mut analytic = SampledMpc::analytic(sim.model(), &fbl, &gains, DT).unwrap();
    let ra = sim.run(&mut analytic).unwrap();
    let cm = CmpcSettings {
        field_limits: Some([-1e6, 1e6]),
        skip_unconstrained: false,
        warm_start: false,
        ..CmpcSettings::default()
    };
    let mut cmpc = SampledMpc::constrained(sim.model(), &fbl, &gains, &cm).unwrap();
    let rc = sim.run(&mut cmpc).unwrap();

    // Every QP went through Clarabel and returned −Ω⁻¹ΨZ.
    let q = cmpc.qp_summary();
    assert_eq!(q.fallbacks, 0);
    assert_eq!(q.slack_activations, 0);
    assert!(q.iterations_mean >= 1.0, "Clarabel must have run");
    let mut n_checked = 0;
    let mut worst = 0.0f64;
    let mut size = 0.0f64;
    for log in cmpc.qp_log() {
        for i in 0..log.t.len() {
            if log.method[i] == InstantMethod::Guard {
                continue;
            }
            assert!(
                matches!(
                    log.method[i],
                    InstantMethod::Polished | InstantMethod::InteriorPoint
                ),
                "{} at {}: {:?}",
                log.name,
                log.t[i],
                log.method[i]
            );
            let z = DVector::from_row_slice(&log.z[i]);
            let eta_star = gains.eta_unconstrained(&z).unwrap();
            let eta = log.eta_at(i);
            for (a, b) in eta.iter().zip(eta_star.iter()) {
                worst = worst.max((a - b).abs());
            }
            size = size.max(eta_star.amax());
            n_checked += 1;
        }
    }
    eprintln!("{n_checked} QP solutions: max |η − η*| = {worst:.3e} (max |η*| = {size:.3e})");
    assert_eq!(n_checked, q.solves);
    assert!(
        n_checked > 500 && size > 1e-3,
        "the fault must excite the loop"
    );
    assert!(worst <= 1e-8, "max |η − η*| = {worst}");

    // The trajectories coincide.
    let (ta, tc) = (&ra.trajectory, &rc.trajectory);
    assert_eq!(ta.t, tc.t);
    let mut dmax = 0.0f64;
    for (a, b) in ta.plant_states.iter().zip(&tc.plant_states) {
        dmax = dmax.max((a - b).abs());
    }
    for (a, b) in ta.controller_states.iter().zip(&tc.controller_states) {
        dmax = dmax.max((a - b).abs());
    }
    for (ma, mc) in ta.machines.iter().zip(&tc.machines) {
        for (a, b) in ma.vc.iter().zip(&mc.vc) {
            dmax = dmax.max((a - b).abs());
        }
    }
    eprintln!("max trajectory difference CMPC vs sampled MPC: {dmax:.3e}");
    assert!(dmax <= 1e-8, "{dmax}");
}

#[test]
fn sampled_analytic_mpc_follows_the_discretized_closed_loop_with_exact_lie() {
    // Augmented chain Ż = A Z + B v̇, Z = [z̃₂, z̃₃, ṽ, z̃₁], v̇ held at −K Z(tᵢ):
    // Z(tᵢ + Δt) = (Φ − Γ K) Z(tᵢ), [Φ Γ; 0 I] = exp([A B; 0 0] Δt).
    let gains = paper_gains();
    let k = &gains.k_mpc;
    let mut blk = DMatrix::<f64>::zeros(5, 5);
    blk[(0, 1)] = 1.0;
    blk[(1, 2)] = 1.0;
    blk[(3, 0)] = 1.0;
    blk[(2, 4)] = 1.0;
    let e = expm(&(blk * DT)).unwrap();
    let phi = e.view((0, 0), (4, 4)).into_owned();
    let gamma = e.view((0, 4), (4, 1)).into_owned();
    let step = phi - gamma * k;

    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-11,
            atol: 1e-12,
            h_max: 0.01,
        },
        ..SimSettings::default()
    };
    let d = Disturbance::BusFault {
        bus: 16,
        z: Complex64::new(0.0, 0.3),
    };
    let sc = scenario("small", d, 1.0, 1.05, 4.0);
    let sim = Simulation::from_scenario(&ieee39(), &sc, &settings).unwrap();
    let fbl = FblSettings::new(&NAMES, LieSource::Exact);
    let mut c = SampledMpc::analytic(sim.model(), &fbl, &gains, DT).unwrap();
    let r = sim.run(&mut c).unwrap();
    assert_eq!(r.summary.limit_switches, 0);
    let switches = [1.0, 1.05];
    let mut worst = 0.0f64;
    let mut size = 0.0f64;
    let mut pairs = 0;
    for log in c.qp_log() {
        assert!(log.method.iter().all(|m| *m == InstantMethod::Analytic));
        for i in 0..log.t.len() - 1 {
            let (t0, t1) = (log.t[i], log.t[i + 1]);
            assert!((t1 - t0 - DT).abs() < 1e-9);
            if switches.iter().any(|&s| s > t0 + 1e-9 && s <= t1 + 1e-9) {
                continue; // z̃ jumps at a network switching
            }
            let pred = &step * DVector::from_row_slice(&log.z[i]);
            let now = DVector::from_row_slice(&log.z[i + 1]);
            worst = worst.max((now - pred).amax());
            size = size.max(DVector::from_row_slice(&log.z[i]).amax());
            pairs += 1;
        }
    }
    eprintln!(
        "{pairs} sample intervals: max |Z⁺ − (Φ − ΓK) Z| = {worst:.3e}, max |Z| = {size:.3e}"
    );
    assert!(size > 1e-2, "the disturbance must excite the loop");
    assert!(worst <= 1e-7 * size, "{worst} vs {size}");
    // A control: the continuous law would not satisfy the sampled recursion. Its one-step
    // map e^{(A − BK)Δt} differs from Φ − ΓK by far more than the tolerance.
    let mut a = DMatrix::<f64>::zeros(4, 4);
    a[(0, 1)] = 1.0;
    a[(1, 2)] = 1.0;
    a[(3, 0)] = 1.0;
    let mut b = DMatrix::<f64>::zeros(4, 1);
    b[(2, 0)] = 1.0;
    let cont = expm(&((a - b * k) * DT)).unwrap();
    assert!((cont - &step).amax() > 1e-5);
}

#[test]
fn cmpc_keeps_the_commanded_field_within_5_pu_on_the_paper_cases() {
    let gains = paper_gains();
    let settings = SimSettings::default();
    let fbl = FblSettings::new(&NAMES, LieSource::Paper);
    for (name, d) in paper_cases() {
        let sim = sim_for(name, d, 4.0, &settings);
        // The command set: the exciter's command KA (Vref + Vc − Vt) within ±5 pu.
        let command = CmpcSettings {
            constraints: vec![Constraint::Command],
            ..CmpcSettings::default()
        };
        let mut cmpc = SampledMpc::constrained(sim.model(), &fbl, &gains, &command).unwrap();
        let r = sim.run(&mut cmpc).unwrap();
        let (viol, seen, peak) = field_violation_from_trajectory(&sim, &r, -5.0, 5.0);
        let q = cmpc.qp_summary();
        let constrained = cmpc
            .qp_log()
            .iter()
            .flat_map(|l| l.method.iter())
            .filter(|m| m.is_qp() && **m != InstantMethod::Unconstrained)
            .count();
        eprintln!(
            "{name}: {seen} instants, peak |u| = {peak:.4} pu, violation {viol:.3e}, QP {q:?}, \
             {constrained} constrained solves, {} clipped_instants, stable {}",
            cmpc.clipped_instants(),
            r.summary.stable
        );
        assert!(seen >= 399, "{seen} instants");
        assert!(
            viol <= 1e-9,
            "{name}: commanded field exceeds ±5 pu by {viol}"
        );
        assert_eq!(cmpc.max_field_violation(), 0.0);
        // The serde form (summary.json) carries the same numbers.
        let diag = serde_json::to_value(&r.summary.controller_diagnostics).unwrap();
        assert_eq!(diag["max_field_violation_pu"], 0.0);
        assert_eq!(diag["qp"]["solves"], q.solves);
        // The sampled analytic MPC violates the limit on the same case: the constraint
        // does work here.
        let mut analytic = SampledMpc::analytic(sim.model(), &fbl, &gains, DT).unwrap();
        let ra = sim.run(&mut analytic).unwrap();
        let (va, _, pa) = field_violation_from_trajectory(&sim, &ra, -5.0, 5.0);
        eprintln!("{name}: sampled analytic MPC peak |u| = {pa:.3} pu, violation {va:.3}");
        if name == "case3" {
            // The line switching leaves the field far from its limits: no constraint is
            // active, and CMPC is the sampled analytic MPC.
            assert_eq!(va, 0.0);
            assert_eq!(constrained, 0);
            let dmax = ra
                .trajectory
                .plant_states
                .iter()
                .zip(&r.trajectory.plant_states)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(dmax <= 1e-12, "{dmax}");
        } else {
            assert!(constrained > 0 && cmpc.clipped_instants() > 0);
            assert!(
                va > 1.0,
                "{name}: the analytic law stays within the limits ({va})"
            );
        }
        assert!((analytic.max_field_violation() - va).abs() <= 1e-9 * (1.0 + va));
    }
}

#[test]
fn qp_only_reports_the_recomputed_violation_and_uses_the_slack() {
    let gains = paper_gains();
    let settings = SimSettings::default();
    let fbl = FblSettings::new(&NAMES, LieSource::Paper);
    let sim = sim_for("case1", bus_fault(32), 3.0, &settings);
    let cm = CmpcSettings {
        limit_handling: LimitHandling::QpOnly,
        constraints: vec![Constraint::Command],
        ..CmpcSettings::default()
    };
    let mut cmpc = SampledMpc::constrained(sim.model(), &fbl, &gains, &cm).unwrap();
    let r = sim.run(&mut cmpc).unwrap();
    let (viol, _, _) = field_violation_from_trajectory(&sim, &r, -5.0, 5.0);
    let q = cmpc.qp_summary();
    eprintln!(
        "case1 qp_only: violation {viol:.4} pu (reported {:.4}), QP {q:?}",
        cmpc.max_field_violation()
    );
    assert!((cmpc.max_field_violation() - viol).abs() <= 1e-9 * (1.0 + viol));
    assert_eq!(cmpc.clipped_instants(), 0);
    assert!(
        viol > 0.0,
        "the terminal fault must push the field beyond its limit"
    );
    assert!(q.slack_activations > 0, "a violated start needs the slack");
}

#[test]
fn settings_are_validated_with_the_key_named() {
    let err = |s: CmpcSettings| s.validate().unwrap_err().to_string();
    let e = err(CmpcSettings {
        sample_dt: 0.0,
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.sample_dt") && e.contains('0'), "{e}");
    let e = err(CmpcSettings {
        field_limits: Some([5.0, -5.0]),
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.field_limits"), "{e}");
    let e = err(CmpcSettings {
        spacing: excite_control::cmpc::PointSpacing::Geometric,
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.geometric_ratio"), "{e}");
    let e = err(CmpcSettings {
        n_points: 0,
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.n_points"), "{e}");
    let e = err(CmpcSettings {
        slack_weight: -1.0,
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.slack_weight"), "{e}");
    let e = err(CmpcSettings {
        constraints: vec![],
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.constraints"), "{e}");
    let e = err(CmpcSettings {
        constraints: vec![Constraint::Field, Constraint::Field],
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.constraints") && e.contains("twice"), "{e}");
    let e = err(CmpcSettings {
        constraints: vec![Constraint::Vc],
        ..CmpcSettings::default()
    });
    assert!(e.contains("cmpc.vc_max"), "{e}");
    let e = err(CmpcSettings {
        vc_max: Some(0.5),
        ..CmpcSettings::default()
    });
    assert!(
        e.contains("cmpc.vc_max") && e.contains("only meaningful"),
        "{e}"
    );
    assert!(validate_sample_dt("sample_dt", f64::NAN).is_err());
    assert!(CmpcSettings::default().validate().is_ok());
    // Unknown keys of the section are refused.
    let bad: Result<CmpcSettings, _> = serde_json::from_str(r#"{"sample_dtt": 0.01}"#);
    assert!(bad.unwrap_err().to_string().contains("sample_dtt"));
    let ok: CmpcSettings = serde_json::from_str(r#"{"sample_dt": 0.02}"#).unwrap();
    assert_eq!(ok.sample_dt, 0.02);
    assert!(ok.limit_handling == LimitHandling::Saturate && ok.n_points == 10);
}

#[test]
fn sampled_analytic_mpc_converges_to_the_continuous_law_at_first_order() {
    use excite_control::fbl::{FblController, FblLaw};
    let gains = paper_gains();
    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-10,
            atol: 1e-11,
            h_max: 0.01,
        },
        ..SimSettings::default()
    };
    let d = Disturbance::BusFault {
        bus: 16,
        z: Complex64::new(0.0, 0.3),
    };
    let sc = scenario("small", d, 1.0, 1.05, 3.0);
    let sim = Simulation::from_scenario(&ieee39(), &sc, &settings).unwrap();
    let fbl = FblSettings::new(&NAMES, LieSource::Paper);
    let mut cont = FblController::new(sim.model(), &fbl, FblLaw::mpc(&gains).unwrap()).unwrap();
    let rc = sim.run(&mut cont).unwrap();
    let g3 = sim.model().machine_index("G3").unwrap();
    let err = |dt: f64| {
        let mut c = SampledMpc::analytic(sim.model(), &fbl, &gains, dt).unwrap();
        let r = sim.run(&mut c).unwrap();
        assert_eq!(r.trajectory.t, rc.trajectory.t);
        r.trajectory.machines[g3]
            .dw
            .iter()
            .zip(&rc.trajectory.machines[g3].dw)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
    };
    let (e1, e2, e3) = (err(0.01), err(0.005), err(0.0025));
    eprintln!("max |Δω_sampled − Δω_continuous| of G3: {e1:.3e}, {e2:.3e}, {e3:.3e}");
    assert!(e1 > 1e-6, "sampling must make a difference");
    for (a, b) in [(e1, e2), (e2, e3)] {
        let ratio = a / b;
        assert!((1.6..2.5).contains(&ratio), "halving Δt: ratio {ratio}");
    }
}

/// The exciter's non-windup limiter holds Efd within [Efd_min, Efd_max] at every output
/// row of every machine, under each `limit_handling`. `project` resets ṽ at the control
/// instants, so a released exciter (Efd exactly at its limit) can see its command turn
/// back up within the next step: the simulator must capture it again there. Before the
/// guard test admitted g = 0 → g > 0, case 1 drove G3's Efd to 5.158 pu at 1.68 s.
#[test]
fn field_limiter_holds_efd_within_limits_under_every_limit_handling() {
    let gains = paper_gains();
    let settings = SimSettings::default();
    let fbl = FblSettings::new(&NAMES, LieSource::Paper);
    let sim = sim_for("case1", bus_fault(32), 4.0, &settings);
    for handling in [
        LimitHandling::Saturate,
        LimitHandling::Project,
        LimitHandling::QpOnly,
    ] {
        let cm = CmpcSettings {
            limit_handling: handling,
            ..CmpcSettings::default()
        };
        let mut cmpc = SampledMpc::constrained(sim.model(), &fbl, &gains, &cm).unwrap();
        let r = sim.run(&mut cmpc).unwrap();
        let tr = &r.trajectory;
        let mut worst = 0.0f64;
        let mut at_limit = 0usize;
        for (g, m) in tr.machines.iter().enumerate() {
            let Some(ex) = sim.model().first_order_field(g) else {
                continue;
            };
            for &e in &m.efd {
                assert!(e.is_finite());
                worst = worst.max(e - ex.efd_max).max(ex.efd_min - e);
                if e == ex.efd_max || e == ex.efd_min {
                    at_limit += 1;
                }
            }
        }
        eprintln!(
            "{handling:?}: worst Efd excess {worst:.3e} pu, {at_limit} rows at a limit, \
             {} limit switchings",
            r.summary.limit_switches
        );
        // The limiter is exercised (rows held at a limit, capture and release) ...
        assert!(at_limit > 0 && r.summary.limit_switches >= 2);
        if handling == LimitHandling::Project {
            // (the case of the regression: many capture/release cycles)
            assert!(r.summary.limit_switches >= 10);
        }
        // ... and never exceeded.
        assert!(
            worst <= 0.0,
            "{handling:?}: Efd beyond its limit by {worst} pu"
        );
    }
}
