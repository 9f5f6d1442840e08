//! The controller interface: controller states integrate with the plant, sampled-data
//! controllers are sampled exactly at t0 + k·T with a restart, Vc reaches the exciter and
//! the trajectory, and the equilibrium check catches a controller that disturbs it.

mod common;

use excite_sim::device::Type2Params;
use excite_sim::{
    Controller, IntegratorSettings, MachineKind, ModelOptions, PlantModel, PlantView, SimError,
    SimSettings, Simulation,
};

/// Holds Vc = c on machine 0 from its first sample at or after `t_step`, and integrates
/// two states: xc0' = held Vc (so xc0(t) = c (t − t_s)), xc1' = 1 (time).
struct StepController {
    period: f64,
    t_step: f64,
    c: f64,
    held: f64,
    samples: Vec<f64>,
    accepted: usize,
}

impl Controller for StepController {
    fn name(&self) -> &str {
        "step"
    }
    fn n_states(&self) -> usize {
        2
    }
    fn initialize(&mut self, _p: &PlantView, xc: &mut [f64]) -> Result<(), SimError> {
        xc.fill(0.0);
        Ok(())
    }
    fn sample_period(&self) -> Option<f64> {
        Some(self.period)
    }
    fn sample(&mut self, p: &PlantView, _xc: &mut [f64]) -> Result<(), SimError> {
        self.samples.push(p.t);
        if p.t >= self.t_step - 1e-12 {
            self.held = self.c;
        }
        Ok(())
    }
    fn evaluate(&self, _p: &PlantView, _xc: &[f64], vc: &mut [f64], dxc: &mut [f64]) {
        vc[0] = self.held;
        dxc[0] = self.held;
        dxc[1] = 1.0;
    }
    fn on_step_accepted(&mut self, _p: &PlantView, _xc: &[f64], _dt: f64) {
        self.accepted += 1;
    }
    fn diagnostics(&self) -> excite_sim::ControllerDiagnostics {
        excite_sim::ControllerDiagnostics::Custom(
            serde_json::json!({ "samples": self.samples.len() }),
        )
    }
}

fn two_axis_pair() -> (PlantModel, Vec<f64>) {
    // Two two-axis machines with exciters on a hand-built network (Kron-reduced in the
    // test helper): E1 = 1.1∠20°, E2 = 1∠0 behind x'_d, line 0.3, load admittance at bus 2.
    let c = common::c;
    let j = |x: f64| c(0.0, -1.0 / x);
    let mut y = nalgebra::DMatrix::from_element(4, 4, c(0.0, 0.0));
    common::add(&mut y, 0, Some(2), j(0.06));
    common::add(&mut y, 1, Some(3), j(0.05));
    common::add(&mut y, 2, Some(3), j(0.3));
    common::add(&mut y, 3, None, c(0.8, -0.3));
    let e = [
        excite_grid::Complex64::from_polar(1.1, 20f64.to_radians()),
        c(1.0, 0.0),
    ];
    let op = common::operating_point(&y, 2, &[0, 1], &e);
    let ex = Some(Type2Params {
        k_a: 20.0,
        t_a: 0.05,
    });
    let machines = vec![
        common::machine("G1", 4.0, 0.06, ex),
        common::machine("G2", 6.0, 0.05, ex),
    ];
    let options = ModelOptions {
        kind: MachineKind::TwoAxis,
        efd_limits: (-10.0, 10.0),
        ..ModelOptions::default()
    };
    PlantModel::initialize(
        &machines,
        &options,
        vec![common::phase(&y, 2, &[0, 1])],
        &op,
    )
    .unwrap()
}

#[test]
fn sampled_controller_states_and_inputs() {
    let (model, x0) = two_axis_pair();
    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-10,
            atol: 1e-12,
            h_max: 0.05,
        },
        ..SimSettings::default()
    };
    let sim = Simulation::new(model, x0, vec![], &settings, 3.0, "step").unwrap();
    let mut ctl = StepController {
        period: 0.25,
        t_step: 1.0,
        c: 0.05,
        held: 0.0,
        samples: Vec::new(),
        accepted: 0,
    };
    let r = sim.run(&mut ctl).unwrap();
    // Samples at 0, 0.25, …, 2.75 (t_end itself is not a sample instant).
    assert_eq!(ctl.samples.len(), 12);
    for (k, t) in ctl.samples.iter().enumerate() {
        assert!((t - 0.25 * k as f64).abs() < 1e-12, "sample {k} at {t}");
    }
    assert_eq!(ctl.accepted, r.summary.steps);
    let d = serde_json::to_value(&r.summary.controller_diagnostics).unwrap();
    assert_eq!(d["samples"], 12);
    let tr = &r.trajectory;
    assert_eq!(tr.n_controller_states, 2);
    for k in 0..tr.len() {
        let t = tr.t[k];
        let xc = tr.controller_state(k);
        assert!((xc[1] - t).abs() < 1e-9, "time state {} at {t}", xc[1]);
        let expected = 0.05 * (t - 1.0).max(0.0);
        assert!(
            (xc[0] - expected).abs() < 1e-9,
            "∫Vc {} vs {expected} at {t}",
            xc[0]
        );
        // The trajectory's Vc column is the controller's output (0 before the step).
        let vc = tr.machines[0].vc[k];
        assert_eq!(vc, if t >= 1.0 { 0.05 } else { 0.0 }, "Vc at {t}");
        assert_eq!(tr.machines[1].vc[k], 0.0);
    }
    // Before the step the plant stays at its equilibrium; after it the Vc step raises
    // G1's field voltage (KA > 0) and its terminal voltage.
    let at = |t: f64| tr.t.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
    let g1 = &tr.machines[0];
    assert!((g1.efd[at(0.99)] - g1.efd[0]).abs() < 1e-10);
    assert!(g1.efd[at(1.2)] > g1.efd[0] + 0.1);
    assert!(g1.vt[at(3.0)] > g1.vt[0]);
    // ∫Vc² dt over the run: 0.05² · 2 s.
    assert!((r.summary.machines[0].vc_sq_integral - 0.0025 * 2.0).abs() < 1e-4);
}

/// A controller that puts the plant off its equilibrium at t = 0.
struct Offset;
impl Controller for Offset {
    fn name(&self) -> &str {
        "offset"
    }
    fn n_states(&self) -> usize {
        0
    }
    fn initialize(&mut self, _p: &PlantView, _xc: &mut [f64]) -> Result<(), SimError> {
        Ok(())
    }
    fn evaluate(&self, _p: &PlantView, _xc: &[f64], vc: &mut [f64], _dxc: &mut [f64]) {
        vc[1] = 0.01;
    }
}

#[test]
fn a_controller_that_breaks_the_equilibrium_is_refused() {
    let (model, x0) = two_axis_pair();
    let sim = Simulation::new(model, x0, vec![], &SimSettings::default(), 1.0, "x").unwrap();
    let e = sim.run(&mut Offset).unwrap_err();
    assert!(
        matches!(e, SimError::NotAnEquilibrium { ref state, .. } if state == "G2.efd"),
        "{e}"
    );
}
