//! The `speed_angle` output y = Δω + c·Δδ ([`FblOutput::SpeedAngle`]): its relative degree
//! and decoupling on one controlled machine (G4 of the 39-bus system, away from
//! equilibrium, pre-fault and with case 1's fault at bus 32 on) against finite differences and the closed form of
//! L_g L_f² Δω; the closed loop it linearizes follows the designed linear loop; and the
//! settings refuse what the law cannot do, naming the key.

mod fbl_support;

use excite_control::fbl::{FblController, FblLaw, FblOutput, FblSettings, LieSource};
use excite_control::lie_exact::{ExactLie, LieDerivatives};
use excite_design::expm::expm;
use excite_grid::{Complex64, Disturbance};
use excite_sim::{IntegratorSettings, MachineModel, PlantModel, SimError, SimSettings, Simulation};
use fbl_support::{case1_plant, closed_loop, ieee39, paper_laws, perturbed, rhs, scenario};
use nalgebra::DVector;

/// 4th-order central difference of φ along v at x, the largest state change `h`.
fn fd(phi: &dyn Fn(&[f64]) -> f64, x: &[f64], v: &[f64], h: f64) -> f64 {
    let eps = h / v.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    let at = |s: f64| {
        let y: Vec<f64> = x.iter().zip(v).map(|(a, b)| a + s * b).collect();
        phi(&y)
    };
    (-at(2.0 * eps) + 8.0 * at(eps) - 8.0 * at(-eps) + at(-2.0 * eps)) / (12.0 * eps)
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / b.abs().max(a.abs()).max(scale)
}

/// c [1/s] of the tests: large enough that the angle term changes every derivative.
const C: f64 = 2.0;

#[test]
fn speed_angle_has_relative_degree_three_and_the_speed_outputs_decoupling() {
    let (mut model, x0) = case1_plant();
    // G4: G3 is isolated by case 1's terminal fault (every derivative of its Δω is 0 then).
    let k = model.machine_index("G4").unwrap();
    let s = model.layout().machines[k];
    let e = *model.first_order_field(k).unwrap();
    let mut g = vec![0.0; x0.len()];
    g[s.efd.unwrap()] = e.k_a / e.t_a;
    for phase in [0, 1] {
        model.set_active_phase(phase);
        let x = perturbed(&model, &x0, 1.0);
        let zero = vec![0.0; model.n_machines()];
        // y − c·δ(x0) and its Lie derivatives along f by nested differences of f64 f:
        // φ0 = y, φ1 = L_f y = f_ω + c·f_δ, φ2 = Dφ1[f], φ3 = Dφ2[f].
        let phi1 = |y: &[f64]| {
            let f = rhs(&model, y, &zero);
            f[s.dw] + C * f[s.delta]
        };
        let phi2 = |y: &[f64]| fd(&phi1, y, &rhs(&model, y, &zero), 1e-2);
        let f = rhs(&model, &x, &zero);
        let lf2 = phi2(&x);
        let lf3 = fd(&phi2, &x, &f, 1e-2);
        // Relative degree: L_g y = c·g_δ + g_ω = 0 (g is along Efd alone), and
        // L_g L_f y = Dφ1[g] = 0 to rounding, while L_g L_f² y is not 0.
        assert_eq!(g[s.dw] + C * g[s.delta], 0.0);
        let lg_lf1 = fd(&phi1, &x, &g, 1e-2);
        let lg_lf2 = fd(&phi2, &x, &g, 1e-2);
        assert!(
            lg_lf2.abs() > 1.0 && lg_lf1.abs() < 1e-9 * lg_lf2.abs(),
            "phase {phase}: L_g L_f y = {lg_lf1} vs L_g L_f² y = {lg_lf2}"
        );

        let mut lie = ExactLie::with_output(&model, &[k], false, C).unwrap();
        lie.prepare(&model, &x).unwrap();
        let mut out = LieDerivatives::new(1);
        lie.evaluate(&model, &x, &mut out);
        assert!(
            rel(out.lf1[0], phi1(&x), 1.0) < 1e-14,
            "phase {phase} L_f y"
        );
        assert!(
            rel(out.lf2[0], lf2, 1.0) < 1e-8,
            "phase {phase}: L_f² y {} vs FD {lf2}",
            out.lf2[0]
        );
        assert!(
            rel(out.lf3[0], lf3, 10.0) < 1e-6,
            "phase {phase}: L_f³ y {} vs FD {lf3}",
            out.lf3[0]
        );
        assert!(
            rel(out.lglf2[0], lg_lf2, 10.0) < 1e-6,
            "phase {phase}: D {} vs FD {lg_lf2}",
            out.lglf2[0]
        );

        // The derivation: L_f^r y = L_f^r Δω + c·L_f^{r−1} Δω, D unchanged (the speed
        // output's evaluator is the second method).
        let mut speed = ExactLie::new(&model, &[k]).unwrap();
        speed.prepare(&model, &x).unwrap();
        let mut sp = LieDerivatives::new(1);
        speed.evaluate(&model, &x, &mut sp);
        let dw = x[s.dw];
        assert!(rel(out.lf1[0], sp.lf1[0] + C * dw, 1.0) < 1e-13);
        assert!(rel(out.lf2[0], sp.lf2[0] + C * sp.lf1[0], 1.0) < 1e-12);
        assert!(rel(out.lf3[0], sp.lf3[0] + C * sp.lf2[0], 1.0) < 1e-12);
        assert_eq!(out.lglf2[0], sp.lglf2[0]);

        // D against its closed form −α ∂Pe/∂E'q · KA/(TA T'do), with
        // ∂Pe/∂E'q = Iq + E'q ∂Iq/∂E'q + E'd ∂Id/∂E'q and ∂(Id + j Iq)/∂E'q = j Y_kk.
        let meas = fbl_support::measure(&model, &x);
        let mk = &meas[k];
        let d = model.machine(k).data();
        let alpha = model.omega0() / (2.0 * d.h);
        let di = Complex64::i() * model.phase().y(k, k);
        let dpe = mk.i_q + mk.e_q_prime * di.im + mk.e_d_prime * di.re;
        let want = -alpha * dpe * e.k_a / (e.t_a * d.t_do_prime);
        assert!(
            (out.lglf2[0] - want).abs() <= 1e-10 * want.abs(),
            "phase {phase}: D = {}, closed form {want}",
            out.lglf2[0]
        );
    }
}

#[test]
fn speed_angle_coi_output_matches_finite_differences() {
    let (model, x0) = case1_plant();
    let x = perturbed(&model, &x0, 1.0);
    let k = model.machine_index("G3").unwrap();
    let h = model.h_total();
    // y = Σ_j w_j x_j over the speeds and angles of every machine.
    let mut w: Vec<(usize, f64)> = Vec::new();
    for (l, sl) in model.layout().machines.iter().enumerate() {
        let share = model.machine(l).data().h / h;
        let own = if l == k { 1.0 } else { 0.0 };
        w.push((sl.dw, own - share));
        w.push((sl.delta, C * (own - share)));
    }
    let zero = vec![0.0; model.n_machines()];
    let phi1 = |y: &[f64]| {
        let f = rhs(&model, y, &zero);
        w.iter().map(|&(j, c)| c * f[j]).sum::<f64>()
    };
    let phi2 = |y: &[f64]| fd(&phi1, y, &rhs(&model, y, &zero), 1e-2);
    let f = rhs(&model, &x, &zero);
    let mut lie = ExactLie::with_output(&model, &[k], true, C).unwrap();
    lie.prepare(&model, &x).unwrap();
    let mut out = LieDerivatives::new(1);
    lie.evaluate(&model, &x, &mut out);
    assert!(rel(out.lf1[0], phi1(&x), 1.0) < 1e-13);
    let lf2 = phi2(&x);
    assert!(rel(out.lf2[0], lf2, 1.0) < 1e-8, "{} vs {lf2}", out.lf2[0]);
    let lf3 = fd(&phi2, &x, &f, 1e-2);
    assert!(rel(out.lf3[0], lf3, 10.0) < 1e-6, "{} vs {lf3}", out.lf3[0]);
    let e = model.first_order_field(k).unwrap();
    let mut g = vec![0.0; x.len()];
    g[model.layout().machines[k].efd.unwrap()] = e.k_a / e.t_a;
    let lg = fd(&phi2, &x, &g, 1e-2);
    assert!(
        rel(out.lglf2[0], lg, 10.0) < 1e-6,
        "{} vs {lg}",
        out.lglf2[0]
    );
}

/// With the exact source and the `speed_angle` output, the simulated
/// z̃ = [Δω + c·Δδ, L_f y, L_f² y] of G3 and G4 (computed from the simulated plant states
/// by the evaluator, independently of the controller) follows the designed linear loop on
/// every interval with a fixed network, to round-off; the same run judged with the speed
/// output's coordinates does not (the test tells the outputs apart).
#[test]
fn speed_angle_linearization_follows_the_designed_linear_closed_loop() {
    let sys = ieee39();
    let d = Disturbance::BusFault {
        bus: 16,
        z: Complex64::new(0.0, 0.3),
    };
    let sc = scenario("small", d, 1.0, 1.05, 6.0);
    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-11,
            atol: 1e-12,
            h_max: 0.01,
        },
        ..SimSettings::default()
    };
    let sim = Simulation::from_scenario(&sys, &sc, &settings).unwrap();
    let names = ["G3", "G4"];
    let ctl: Vec<usize> = names
        .iter()
        .map(|n| sim.model().machine_index(n).unwrap())
        .collect();
    let (lqr, mpc) = paper_laws();
    for law in [lqr, mpc] {
        let mut fs = FblSettings::new(&names, LieSource::Exact);
        fs.output = FblOutput::SpeedAngle;
        fs.angle_gain = C;
        let mut c = FblController::new(sim.model(), &fs, law).unwrap();
        let r = sim.run(&mut c).unwrap();
        let s = &r.summary;
        assert!(s.stable);
        assert_eq!(s.limit_switches, 0, "no field limit");
        let dg = serde_json::to_value(&s.controller_diagnostics).unwrap();
        for m in dg["machines"].as_array().unwrap() {
            assert_eq!(m["singular_guard_entries"], 0);
        }
        let tr = &r.trajectory;
        let mut starts = vec![0usize];
        for ev in &tr.events {
            let row = (0..tr.len() - 1)
                .find(|&r| tr.t[r] == ev.t && tr.t[r + 1] == ev.t)
                .expect("two rows at a network event");
            starts.push(row + 1);
        }
        assert_eq!(starts.len(), 3, "two network events");
        let phase_of = [0usize, 1, 0];
        let acl = closed_loop(law);
        let mut model: PlantModel = sim.model().clone();
        let x0 = sim.initial_state();
        let delta0: Vec<f64> = ctl
            .iter()
            .map(|&k| x0[model.layout().machines[k].delta])
            .collect();
        // (gain in the coordinates, gain of the evaluator): the output's own, and the
        // speed output's for contrast.
        for (c_out, exact) in [(C, true), (0.0, false)] {
            let mut lie = ExactLie::with_output(&model, &ctl, false, c_out).unwrap();
            lie.prepare(&model, x0).unwrap();
            let mut out = LieDerivatives::new(2);
            let mut worst = [0.0f64; 2];
            let mut size = [0.0f64; 2];
            for (seg, &r0) in starts.iter().enumerate() {
                model.set_active_phase(phase_of[seg]);
                let r1 = starts.get(seg + 1).map_or(tr.len(), |&r| r - 1);
                let mut state = |row: usize| -> Vec<DVector<f64>> {
                    let x = tr.plant_state(row);
                    lie.evaluate(&model, x, &mut out);
                    (0..2)
                        .map(|i| {
                            let sk = model.layout().machines[ctl[i]];
                            let y = x[sk.dw] + c_out * (x[sk.delta] - delta0[i]);
                            let z = [y, out.lf1[i], out.lf2[i]];
                            match law {
                                FblLaw::Lqr { .. } => DVector::from_row_slice(&z),
                                FblLaw::Mpc { .. } => {
                                    let v = tr.controller_state(row)[i];
                                    DVector::from_row_slice(&[z[1], z[2], v, z[0]])
                                }
                            }
                        })
                        .collect()
                };
                let start = state(r0);
                for row in r0..r1 {
                    let now = state(row);
                    let e = expm(&(&acl * (tr.t[row] - tr.t[r0]))).unwrap();
                    for i in 0..2 {
                        let pred = &e * &start[i];
                        worst[i] = worst[i].max((&now[i] - pred).amax());
                        size[i] = size[i].max(now[i].amax());
                    }
                }
            }
            for i in 0..2 {
                eprintln!(
                    "{} c = {c_out}, {}: max |z̃ − z̃_linear| = {:.3e} (max |z̃| = {:.3e})",
                    law.name(),
                    names[i],
                    worst[i],
                    size[i]
                );
                assert!(size[i] > 1e-2, "the disturbance must excite the loop");
                if exact {
                    assert!(
                        worst[i] <= 1e-6 * size[i],
                        "{}: {} vs {}",
                        names[i],
                        worst[i],
                        size[i]
                    );
                } else {
                    assert!(
                        worst[i] > 1e-2 * size[i],
                        "{}: {} vs {}",
                        names[i],
                        worst[i],
                        size[i]
                    );
                }
            }
        }
    }
}

fn key_of(e: &SimError) -> String {
    match e {
        SimError::InvalidSetting { key, .. } => key.clone(),
        other => panic!("not an invalid setting: {other}"),
    }
}

#[test]
fn outputs_are_refused_where_the_law_cannot_take_them() {
    let mut s = FblSettings::new(&["G3"], LieSource::Paper);
    s.output = FblOutput::SpeedAngle;
    s.angle_gain = 1.0;
    // The paper's closed forms are those of Δω.
    let e = s.validate().unwrap_err();
    assert_eq!(key_of(&e), "control.output");
    assert!(e.to_string().contains("lie = \"exact\""), "{e}");
    s.lie = LieSource::Exact;
    assert!(s.validate().is_ok());
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        s.angle_gain = bad;
        assert_eq!(key_of(&s.validate().unwrap_err()), "control.angle_gain");
    }
    // A gain without the output that uses it.
    s.output = FblOutput::Speed;
    s.angle_gain = 0.5;
    let e = s.validate().unwrap_err();
    assert_eq!(key_of(&e), "control.angle_gain");
    assert!(e.to_string().contains("speed_angle"), "{e}");
    // The section's spelling (serde, as the design file reads it).
    let t: FblSettings = serde_json::from_str(
        r#"{"machines": ["G3"], "lie": "exact", "output": "speed_angle", "angle_gain": 2.0}"#,
    )
    .unwrap();
    assert_eq!((t.output, t.angle_gain), (FblOutput::SpeedAngle, 2.0));
    let t: FblSettings = serde_json::from_str(r#"{"machines": ["G3"], "lie": "paper"}"#).unwrap();
    assert_eq!((t.output, t.angle_gain), (FblOutput::Speed, 0.0));
    assert!(
        serde_json::from_str::<FblSettings>(
            r#"{"machines": ["G3"], "lie": "exact", "output": "angle"}"#
        )
        .is_err()
    );
}
