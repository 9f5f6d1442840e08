//! The proof that the exact linearization is exact: with `lie = "exact"` and a small
//! disturbance that hits no limit (and never trips the singularity guard), the simulated
//! z̃ of G3 and G4 — computed from the simulated plant states — follows the linear closed
//! loop designed in `excite-design`: z̃(t) = e^{(Am − Bm K_lqr)(t − t1)} z̃(t1) for FBL-LQR and
//! Z(t) = e^{(A − B K_mpc)(t − t1)} Z(t1) on the augmented chain for FBL-MPC, on every
//! interval with a fixed network (t1 = the start of the interval; z̃ jumps at the network
//! switchings because L_f Δω and L_f² Δω depend on the network).

mod fbl_support;

use excite_control::fbl::{FblController, FblLaw, FblSettings, LieSource};
use excite_control::lie_exact::{ExactLie, LieDerivatives};
use excite_design::expm::expm;
use excite_grid::{Complex64, Disturbance};
use excite_sim::{IntegratorSettings, SimSettings, Simulation};
use fbl_support::{closed_loop, ieee39, paper_laws, scenario};
use nalgebra::DVector;

#[test]
fn exact_linearization_follows_the_designed_linear_closed_loop() {
    let sys = ieee39();
    // A fault through j0.3 pu at bus 16 for 50 ms: small enough for no field limit.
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
    // The exact source with both laws, and the paper source as a control: its z̃ must not
    // follow the linear loop (the test can tell an inexact linearization).
    for (source, law) in [
        (LieSource::Exact, lqr),
        (LieSource::Exact, mpc),
        (LieSource::Paper, lqr),
    ] {
        let mut c =
            FblController::new(sim.model(), &FblSettings::new(&names, source), law).unwrap();
        let r = sim.run(&mut c).unwrap();
        let s = &r.summary;
        assert!(s.stable);
        assert_eq!(
            s.limit_switches, 0,
            "the disturbance must not hit a field limit"
        );
        let d = serde_json::to_value(&s.controller_diagnostics).unwrap();
        for m in d["machines"].as_array().unwrap() {
            assert_eq!(m["singular_guard_entries"], 0);
        }
        let tr = &r.trajectory;
        // Intervals with a fixed network: [0, 1.0], [1.0+, 1.05], [1.05+, 6].
        // Each network event has two rows (left and right limits) at its time.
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
        let mut model = sim.model().clone();
        let mut lie = ExactLie::new(&model, &ctl).unwrap();
        lie.prepare(&model, sim.initial_state()).unwrap();
        let mut out = LieDerivatives::new(2);
        let mut worst = [0.0f64; 2];
        let mut size = [0.0f64; 2];
        for (seg, &r0) in starts.iter().enumerate() {
            model.set_active_phase(phase_of[seg]);
            let r1 = starts.get(seg + 1).map_or(tr.len(), |&r| r - 1);
            // The state of the linear loop per machine, from the row's plant/controller state.
            let mut state = |row: usize| -> Vec<DVector<f64>> {
                lie.evaluate(&model, tr.plant_state(row), &mut out);
                (0..2)
                    .map(|i| {
                        let z = [tr.machines[ctl[i]].dw[row], out.lf1[i], out.lf2[i]];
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
                "{} {} {}: max |z̃ − z̃_linear| = {:.3e} (max |z̃| = {:.3e}), max |Vc| = {}",
                source.as_str(),
                law.name(),
                names[i],
                worst[i],
                size[i],
                serde_json::to_value(&s.controller_diagnostics).unwrap()["machines"][i]["max_abs_vc"]
            );
            assert!(size[i] > 1e-2, "the disturbance must excite the loop");
            match source {
                LieSource::Exact => {
                    assert!(
                        worst[i] <= 1e-6 * size[i],
                        "{}: {} vs {}",
                        names[i],
                        worst[i],
                        size[i]
                    )
                }
                LieSource::Paper => {
                    assert!(
                        worst[i] > 1e-2 * size[i],
                        "{}: {} vs {}",
                        names[i],
                        worst[i],
                        size[i]
                    )
                }
            }
        }
    }
}
