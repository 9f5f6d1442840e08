//! Plant steps of a scenario phase — ΔPm on a shaft, ΔVref at an exciter — on a single
//! machine against an infinite bus, against closed forms.

mod common;

use excite_sim::device::Type2Params;
use excite_sim::{
    AvrOnly, Controller, IntegratorSettings, MachineKind, ModelOptions, PhaseSwitch, PlantModel,
    PlantView, SimError, SimSettings, Simulation,
};

use common::{Smib, add, c, machine, operating_point, phase};
use excite_grid::{Complex64, DMatrix};

fn tight(output_dt: f64) -> SimSettings {
    SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-11,
            atol: 1e-11,
            h_max: 0.01,
        },
        output_dt,
        stop_on_loss: false,
        ..SimSettings::default()
    }
}

/// The SMIB of `common::smib` with damping `d` on G1 and phase 1 = the same network with
/// the steps `pm_step`, `vref_step` (G-order) active.
fn smib_with_steps(
    kind: MachineKind,
    d: f64,
    exciter: Option<Type2Params>,
    pm: [f64; 2],
    vref: [f64; 2],
) -> Smib {
    let (xd1, xl, xd2) = (0.3, 0.4, 0.1);
    let (e1, delta0) = (1.2, 30f64.to_radians());
    let j = |x: f64| c(0.0, -1.0 / x);
    let mut y = DMatrix::from_element(4, 4, c(0.0, 0.0));
    add(&mut y, 0, Some(2), j(xd1));
    add(&mut y, 1, Some(3), j(xd2));
    add(&mut y, 2, Some(3), j(xl));
    let terminal = [0, 1];
    let e = [Complex64::from_polar(e1, delta0), c(1.0, 0.0)];
    let op = operating_point(&y, 2, &terminal, &e);
    let mut g1 = machine("G1", 5.0, xd1, exciter);
    g1.d = d;
    let machines = vec![g1, machine("G2", 1e12, xd2, None)];
    let options = ModelOptions {
        kind,
        ..ModelOptions::default()
    };
    let base = phase(&y, 2, &terminal);
    let stepped = base.clone().with_steps(pm.to_vec(), vref.to_vec());
    let (model, x0) =
        PlantModel::initialize(&machines, &options, vec![base, stepped], &op).unwrap();
    Smib {
        model,
        x0,
        e1,
        delta0,
        x_total: xd1 + xl + xd2,
        h: 5.0,
        pm: e1 * delta0.sin() / (xd1 + xl + xd2),
    }
}

fn step_at(t: f64) -> Vec<PhaseSwitch> {
    vec![PhaseSwitch {
        t,
        phase: 1,
        label: "step".into(),
    }]
}

#[test]
fn a_pm_step_settles_at_the_closed_form_angle_and_swings_at_the_small_signal_frequency() {
    let dp = 0.01;
    let omega0 = 2.0 * std::f64::consts::PI * 60.0;
    // Settled angle: Pmax sin δ1 = Pm0 + ΔPm (D > 0, so the swing dies out).
    let s = smib_with_steps(MachineKind::Classical, 20.0, None, [dp, 0.0], [0.0; 2]);
    let p_max = s.e1 / s.x_total;
    let delta1 = ((s.pm + dp) / p_max).asin();
    let sim = Simulation::new(
        s.model.clone(),
        s.x0.clone(),
        step_at(1.0),
        &tight(0.01),
        60.0,
        "pm",
    )
    .unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let g1 = r.trajectory.machine("G1").unwrap();
    let g2 = r.trajectory.machine("G2").unwrap();
    let last = r.trajectory.len() - 1;
    let settled = g1.delta[last] - g2.delta[last];
    println!("settled δ1 = {settled:.12} rad, closed form {delta1:.12} rad");
    assert!((settled - delta1).abs() < 1e-7, "δ1 {settled} vs {delta1}");

    // Small-signal frequency (D = 0): 2H/ω0·Δδ'' = ΔPm − Ks·Δδ, Ks = Pmax cos δ1,
    // ωn = √(ω0 Ks/(2H)); the period from the Δω zero crossings over 10 swings.
    let s = smib_with_steps(MachineKind::Classical, 0.0, None, [dp, 0.0], [0.0; 2]);
    let sim = Simulation::new(
        s.model.clone(),
        s.x0.clone(),
        step_at(1.0),
        &tight(1e-3),
        12.0,
        "pm",
    )
    .unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let g1 = r.trajectory.machine("G1").unwrap();
    let t = &r.trajectory.t;
    let mut ups = Vec::new();
    for i in 1..t.len() {
        if t[i] > 1.0 + 1e-9 && g1.dw[i - 1] < 0.0 && g1.dw[i] >= 0.0 {
            let f = g1.dw[i - 1] / (g1.dw[i - 1] - g1.dw[i]);
            ups.push(t[i - 1] + f * (t[i] - t[i - 1]));
        }
    }
    let ks = p_max * delta1.cos();
    let wn = (omega0 * ks / (2.0 * s.h)).sqrt();
    let period = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
    let rel = (2.0 * std::f64::consts::PI / period - wn).abs() / wn;
    println!(
        "ωn = {wn:.6} rad/s, measured {:.6} rad/s ({rel:.2e})",
        2.0 * std::f64::consts::PI / period
    );
    assert!(ups.len() >= 8, "{} swings", ups.len());
    // Amplitude ΔPm/Ks ≈ 4e-3 rad: the pendulum's amplitude correction is ~1e-6.
    assert!(rel < 1e-4, "{rel:e}");
}

/// A constant supplementary signal from t_on on: what a Vref step of the same size is.
struct ConstantVc {
    t_on: f64,
    dv: f64,
}

impl Controller for ConstantVc {
    fn name(&self) -> &str {
        "const"
    }
    fn n_states(&self) -> usize {
        0
    }
    fn initialize(&mut self, _: &PlantView, _: &mut [f64]) -> Result<(), SimError> {
        Ok(())
    }
    fn evaluate(&self, plant: &PlantView, _: &[f64], vc: &mut [f64], _: &mut [f64]) {
        if plant.t >= self.t_on {
            vc[0] = self.dv;
        }
    }
}

#[test]
fn a_vref_step_enters_the_exciter_like_the_control_input() {
    let dv = 0.02;
    let exciter = Some(Type2Params {
        k_a: 50.0,
        t_a: 0.05,
    });
    let s = smib_with_steps(MachineKind::TwoAxis, 0.0, exciter, [0.0; 2], [dv, 0.0]);
    let t_on = 1.0;
    let sim = Simulation::new(
        s.model.clone(),
        s.x0.clone(),
        step_at(t_on),
        &tight(1e-4),
        3.0,
        "vref",
    )
    .unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let g1 = r.trajectory.machine("G1").unwrap();
    // Right after the step the field rises as the lag's step response,
    // Efd − Efd0 = KA·ΔVref·(1 − e^{−τ/TA}), while Vt has not yet moved (E'q lags by T'do).
    let t = &r.trajectory.t;
    let i0 = t.partition_point(|&x| x < t_on - 1e-12);
    let tau = 1e-3;
    let i = t.partition_point(|&x| x < t_on + tau - 1e-12);
    let rise = g1.efd[i] - g1.efd[i0];
    let want = 50.0 * dv * (1.0 - (-(t[i] - t_on) / 0.05).exp());
    println!("Efd rise 1 ms after the step: {rise:.9} pu, closed form {want:.9} pu");
    assert!((rise - want).abs() / want < 1e-4, "{rise} vs {want}");
    // The same as a constant Vc = ΔVref from t_on on (the one summing junction).
    let base = smib_with_steps(MachineKind::TwoAxis, 0.0, exciter, [0.0; 2], [0.0; 2]);
    let no_step = vec![PhaseSwitch {
        t: t_on,
        phase: 0,
        label: "restart".into(),
    }];
    let sim2 = Simulation::new(
        base.model.clone(),
        base.x0.clone(),
        no_step,
        &tight(1e-4),
        3.0,
        "vc",
    )
    .unwrap();
    let r2 = sim2.run(&mut ConstantVc { t_on, dv }).unwrap();
    let h1 = r2.trajectory.machine("G1").unwrap();
    assert_eq!(r.trajectory.t.len(), r2.trajectory.t.len());
    let e = g1
        .delta
        .iter()
        .zip(&h1.delta)
        .chain(g1.efd.iter().zip(&h1.efd))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("Vref step against constant Vc: {e:e}");
    assert!(e < 1e-8, "{e:e}");
}

/// A bus of the small test networks (no shunt, 230 kV).
fn bus(id: u32, kind: excite_grid::BusType, pd: f64, qd: f64, vm: f64) -> excite_grid::Bus {
    excite_grid::Bus {
        id,
        kind,
        pd,
        qd,
        pi: 0.0,
        qi: 0.0,
        gs: 0.0,
        bs: 0.0,
        vm,
        va_deg: 0.0,
        base_kv: 230.0,
    }
}

/// A lossless line of reactance `x` [pu].
fn line(from: u32, to: u32, x: f64) -> excite_grid::Branch {
    excite_grid::Branch {
        from,
        to,
        r: 0.0,
        x,
        b: 0.0,
        ratio: 1.0,
        angle_deg: 0.0,
        in_service: true,
    }
}

/// A generator at `bus` with output `pg` [MW] and set-point `vg` [pu].
fn generator(bus: u32, pg: f64, vg: f64) -> excite_grid::Generator {
    excite_grid::Generator {
        bus,
        pg,
        qg: 0.0,
        vg,
        in_service: true,
        mbase: 0.0,
    }
}

/// A 3-bus system built as network data (so the step goes through the power flow, the
/// network reduction and the plant): G1 (classical, D > 0) at bus 1 — j0.2 — load bus 2 —
/// j0.25 — bus 3 with G2, an infinite bus (H = 10¹² s, the power-flow slack).
fn three_bus() -> excite_sim::PowerSystem {
    three_bus_loaded(false)
}

/// The three-bus system; with `constant_current`, bus 2's 60 + j20 MW load is given as a
/// PSS/E constant-current part (IP, IQ: drawn at |V| = 1 pu) instead of PL, QL.
fn three_bus_loaded(constant_current: bool) -> excite_sim::PowerSystem {
    use excite_grid::{BusType, Network};
    let net = Network::new(
        "three-bus",
        100.0,
        vec![
            bus(1, BusType::Pv, 0.0, 0.0, 1.02),
            bus(2, BusType::Pq, 60.0, 20.0, 1.0),
            bus(3, BusType::Slack, 0.0, 0.0, 1.0),
        ]
        .into_iter()
        .map(|mut b| {
            if constant_current {
                (b.pi, b.qi, b.pd, b.qd) = (b.pd, b.qd, 0.0, 0.0);
            }
            b
        })
        .collect(),
        vec![line(1, 2, 0.2), line(2, 3, 0.25)],
        vec![generator(1, 90.0, 1.02), generator(3, 0.0, 1.0)],
    )
    .unwrap();
    let mut g1 = machine("G1", 4.0, 0.3, None);
    g1.bus = 1;
    g1.d = 20.0;
    let mut g2 = machine("G2", 1e12, 0.05, None);
    g2.bus = 3;
    let table = excite_sim::MachineTable {
        source: "three-bus machines".into(),
        machines: vec![g1, g2],
    };
    let options = ModelOptions {
        kind: MachineKind::Classical,
        ..ModelOptions::default()
    };
    excite_sim::PowerSystem::new(net, table, None, options).unwrap()
}

/// G1's electrical power with its EMF at angle δ1 and G2's EMF fixed, by nodal analysis
/// of the 5-node network written here (independent of `excite-grid`): internal nodes
/// behind j·x'_d, lines, and at bus 2 the constant admittance of the base load plus the
/// step's, each (P − jQ)/|V2,0|² at the pre-step power-flow voltage.
fn p_e1(
    delta1: f64,
    e1: f64,
    e2: Complex64,
    y_bus2: Complex64,
    (xd1, x12, x23, xd2): (f64, f64, f64, f64),
) -> f64 {
    let jy = |x: f64| c(0.0, -1.0 / x);
    let e1c = Complex64::from_polar(e1, delta1);
    // Unknowns V1, V2, V3: Y_bb V = Y_bg E.
    let mut ybb = DMatrix::from_element(3, 3, c(0.0, 0.0));
    add(&mut ybb, 0, None, jy(xd1));
    add(&mut ybb, 0, Some(1), jy(x12));
    add(&mut ybb, 1, Some(2), jy(x23));
    add(&mut ybb, 1, None, y_bus2);
    add(&mut ybb, 2, None, jy(xd2));
    let rhs = nalgebra::DVector::from_column_slice(&[e1c * jy(xd1), c(0.0, 0.0), e2 * jy(xd2)]);
    let v = ybb.lu().solve(&rhs).unwrap();
    let i1 = (e1c - v[0]) * jy(xd1);
    (e1c * i1.conj()).re
}

#[test]
fn a_load_step_settles_at_the_closed_form_angle() {
    use excite_sim::scenario::{Disturbance, TimedDisturbance};
    let sys = three_bus();
    let (dp, dq) = (0.3, 0.1);
    let scenario = excite_sim::Scenario {
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::LoadStep {
                bus: 2,
                p: dp,
                q: dq,
            },
            t_on: 1.0,
            t_off: None,
        }],
        ..excite_sim::Scenario::flat("load step", 40.0)
    };
    let (model, x0, switches) = sys.plant(&scenario).unwrap();
    // The closed form from the power-flow point alone: E' = V + j x'_d I at each machine.
    let pf = &sys.power_flow;
    let v = pf.v();
    let s1 = Complex64::new(pf.pg[0], pf.qg[0]);
    let s2 = Complex64::new(pf.pg[1], pf.qg[1]);
    let e1c = v[0] + c(0.0, 0.3) * (s1 / v[0]).conj();
    let e2 = v[2] + c(0.0, 0.05) * (s2 / v[2]).conj();
    let v2sq = pf.vm[1] * pf.vm[1];
    let y_base = c(0.6, -0.2) / v2sq;
    let y_step = c(dp, -dq) / v2sq;
    let x = (0.3, 0.2, 0.25, 0.05);
    let pm = p_e1(e1c.arg(), e1c.norm(), e2, y_base, x);
    assert!(
        (pm - pf.pg[0]).abs() < 1e-9,
        "base point: Pe1 {pm} vs Pg {}",
        pf.pg[0]
    );
    // Settled angle after the step: Pe1(δ1) = Pm by bisection on the stable branch
    // (between the pre-step angle minus 90° and the angle of maximum power).
    let f = |d: f64| p_e1(d, e1c.norm(), e2, y_base + y_step, x) - pm;
    let (mut lo, mut hi) = (e1c.arg() - 1.0, e1c.arg() + 0.5);
    assert!(f(lo) < 0.0 && f(hi) > 0.0, "bracket");
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let delta1 = 0.5 * (lo + hi);
    let sim = Simulation::new(model, x0, switches, &tight(0.01), 40.0, "load").unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let g1 = r.trajectory.machine("G1").unwrap();
    let g2 = r.trajectory.machine("G2").unwrap();
    let last = r.trajectory.len() - 1;
    // Against G2's own angle: even at H = 10¹² s the infinite bus drifts by
    // ΔP·ω0/(4H)·t² ≈ 5e-8 rad in 40 s.
    let settled = g1.delta[last] - (g2.delta[last] - g2.delta[0]);
    let moved = e1c.arg() - delta1;
    println!(
        "settled δ1 = {settled:.12} rad, closed form {delta1:.12} rad (the step moves it by {moved:.4} rad)"
    );
    assert!(
        moved > 0.05,
        "the step must move the angle measurably ({moved})"
    );
    assert!((settled - delta1).abs() < 1e-9, "δ1 {settled} vs {delta1}");
}

/// G1's electrical power at angle δ1 (G2's EMF fixed) with a constant-power load `s_p` at
/// bus 2 besides the admittance `y_bus2`: the node equations solved here by a dense
/// Newton iteration with a finite-difference Jacobian (independent of `excite-sim`).
fn p_e1_constant_power(
    delta1: f64,
    e1: f64,
    e2: Complex64,
    y_bus2: Complex64,
    s_p: Complex64,
    (xd1, x12, x23, xd2): (f64, f64, f64, f64),
) -> f64 {
    let jy = |x: f64| c(0.0, -1.0 / x);
    let e1c = Complex64::from_polar(e1, delta1);
    let mut ybb = DMatrix::from_element(3, 3, c(0.0, 0.0));
    add(&mut ybb, 0, None, jy(xd1));
    add(&mut ybb, 0, Some(1), jy(x12));
    add(&mut ybb, 1, Some(2), jy(x23));
    add(&mut ybb, 1, None, y_bus2);
    add(&mut ybb, 2, None, jy(xd2));
    let src = [e1c * jy(xd1), c(0.0, 0.0), e2 * jy(xd2)];
    let f = |v: &[Complex64; 3]| -> [f64; 6] {
        let mut r = [0.0; 6];
        for i in 0..3 {
            let mut z = -src[i];
            for j in 0..3 {
                z += ybb[(i, j)] * v[j];
            }
            if i == 1 {
                z += (s_p / v[1]).conj();
            }
            r[2 * i] = z.re;
            r[2 * i + 1] = z.im;
        }
        r
    };
    let mut v = [c(1.0, 0.0); 3];
    for _ in 0..30 {
        let r = f(&v);
        let mut jac = DMatrix::<f64>::zeros(6, 6);
        for k in 0..6 {
            let mut vp = v;
            let h = 1e-7;
            if k % 2 == 0 {
                vp[k / 2].re += h;
            } else {
                vp[k / 2].im += h;
            }
            let rp = f(&vp);
            for i in 0..6 {
                jac[(i, k)] = (rp[i] - r[i]) / h;
            }
        }
        let dx = jac
            .lu()
            .solve(&nalgebra::DVector::from_column_slice(&r))
            .unwrap();
        for i in 0..3 {
            v[i] -= c(dx[2 * i], dx[2 * i + 1]);
        }
    }
    let r = f(&v);
    assert!(
        r.iter().all(|x| x.abs() < 1e-12),
        "test Newton did not converge: {r:?}"
    );
    let i1 = (e1c - v[0]) * jy(xd1);
    (e1c * i1.conj()).re
}

/// The three-bus system with every load as `loads` on the algebraic network.
fn three_bus_algebraic(loads: excite_sim::LoadModel) -> excite_sim::PowerSystem {
    three_bus()
        .with_network_model(excite_sim::NetworkModel {
            formulation: excite_sim::NetworkFormulation::Algebraic,
            loads,
            buses: Default::default(),
        })
        .unwrap()
}

#[test]
fn a_constant_power_load_holds_its_power_through_a_load_step_closed_form() {
    use excite_sim::scenario::{Disturbance, TimedDisturbance};
    use excite_sim::{LoadCharacteristic, LoadModel};
    let sys = three_bus_algebraic(LoadModel {
        p: LoadCharacteristic::Exponential(0.0),
        q: LoadCharacteristic::Exponential(0.0),
        power_to_impedance_below: 0.0,
        current_to_impedance_below: 0.0,
    });
    let (dp, dq) = (0.3, 0.1);
    let scenario = excite_sim::Scenario {
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::LoadStep {
                bus: 2,
                p: dp,
                q: dq,
            },
            t_on: 1.0,
            t_off: None,
        }],
        ..excite_sim::Scenario::flat("load step", 40.0)
    };
    let (model, x0, switches) = sys.plant(&scenario).unwrap();
    let pf = &sys.power_flow;
    let v = pf.v();
    let s1 = Complex64::new(pf.pg[0], pf.qg[0]);
    let s2 = Complex64::new(pf.pg[1], pf.qg[1]);
    let e1c = v[0] + c(0.0, 0.3) * (s1 / v[0]).conj();
    let e2 = v[2] + c(0.0, 0.05) * (s2 / v[2]).conj();
    let y_step = c(dp, -dq) / (pf.vm[1] * pf.vm[1]);
    let x = (0.3, 0.2, 0.25, 0.05);
    let s_load = c(0.6, 0.2);
    let pm = p_e1_constant_power(e1c.arg(), e1c.norm(), e2, c(0.0, 0.0), s_load, x);
    assert!(
        (pm - pf.pg[0]).abs() < 1e-9,
        "base point: Pe1 {pm} vs Pg {}",
        pf.pg[0]
    );
    let f = |d: f64| p_e1_constant_power(d, e1c.norm(), e2, y_step, s_load, x) - pm;
    let (mut lo, mut hi) = (e1c.arg() - 1.0, e1c.arg() + 0.5);
    assert!(f(lo) < 0.0 && f(hi) > 0.0, "bracket");
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let delta1 = 0.5 * (lo + hi);
    let sim = Simulation::new(model, x0, switches, &tight(0.01), 40.0, "load").unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let g1 = r.trajectory.machine("G1").unwrap();
    let g2 = r.trajectory.machine("G2").unwrap();
    let last = r.trajectory.len() - 1;
    let settled = g1.delta[last] - (g2.delta[last] - g2.delta[0]);
    // The same step on constant-impedance loads settles elsewhere (the base load's power
    // falls with the voltage there): the load model is what is measured.
    let y_base = c(0.6, -0.2) / (pf.vm[1] * pf.vm[1]);
    let g = |d: f64| p_e1(d, e1c.norm(), e2, y_base + y_step, x) - pm;
    let (mut lo, mut hi) = (e1c.arg() - 1.0, e1c.arg() + 0.5);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let delta_z = 0.5 * (lo + hi);
    println!(
        "constant power: settled δ1 = {settled:.12} rad, closed form {delta1:.12} rad \
         (constant impedance would settle at {delta_z:.6} rad)"
    );
    assert!(
        (delta1 - delta_z).abs() > 1e-3,
        "the models must differ measurably"
    );
    assert!((settled - delta1).abs() < 1e-9, "δ1 {settled} vs {delta1}");
}

#[test]
fn a_fault_that_collapses_a_constant_power_load_ends_with_the_named_outcome() {
    use excite_sim::scenario::{Disturbance, TimedDisturbance};
    use excite_sim::{LoadCharacteristic, LoadModel, SimStatus};
    let constant_power = |below: f64| LoadModel {
        p: LoadCharacteristic::Exponential(0.0),
        q: LoadCharacteristic::Exponential(0.0),
        power_to_impedance_below: below,
        current_to_impedance_below: 0.0,
    };
    // A fault through j0.05 pu at the load bus: the bus's Thévenin source drops to about
    // 0.2 pu behind about j0.04 pu, which can deliver at most V²/(2X) ≈ 0.5 pu to a load
    // — less than the 0.6 + j0.2 pu constant-power load asks: no solution exists.
    let scenario = excite_sim::Scenario {
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::Network(excite_grid::Disturbance::BusFault {
                bus: 2,
                z: c(0.0, 0.05),
            }),
            t_on: 1.0,
            t_off: Some(1.1),
        }],
        ..excite_sim::Scenario::flat("fault", 3.0)
    };
    let sys = three_bus_algebraic(constant_power(0.0));
    let (model, x0, switches) = sys.plant(&scenario).unwrap();
    let sim = Simulation::new(model, x0, switches, &tight(0.01), 3.0, "fault").unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    match r.summary.status {
        SimStatus::VoltageCollapse { t, bus, v } => {
            println!("{}", r.summary.status.failure().unwrap().1);
            assert!((t - 1.0).abs() < 1e-9, "at the fault, t = {t}");
            assert_eq!(bus, 2);
            assert!(v < 0.7, "|V| = {v}");
        }
        other => panic!("expected a voltage collapse, got {other:?}"),
    }
    // With the standard conversion below 0.7 pu the same fault is solvable and the run
    // completes.
    let sys = three_bus_algebraic(constant_power(0.7));
    let (model, x0, switches) = sys.plant(&scenario).unwrap();
    let sim = Simulation::new(model, x0, switches, &tight(0.01), 3.0, "fault").unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    assert_eq!(
        r.summary.status,
        SimStatus::Completed,
        "{:?}",
        r.summary.status.failure()
    );
}

#[test]
fn a_generator_trip_settles_the_other_machine_at_the_closed_form_angle() {
    use excite_grid::{BusType, Network};
    use excite_sim::scenario::{Disturbance, TimedDisturbance};
    // G1 at bus 1 and G1b at bus 4, both feeding bus 2 (a 60 + j20 MW load), which is
    // tied to the infinite bus 3 (G2). G1b trips at 1 s.
    let net = Network::new(
        "four-bus",
        100.0,
        vec![
            bus(1, BusType::Pv, 0.0, 0.0, 1.02),
            bus(2, BusType::Pq, 60.0, 20.0, 1.0),
            bus(3, BusType::Slack, 0.0, 0.0, 1.0),
            bus(4, BusType::Pv, 0.0, 0.0, 1.01),
        ],
        vec![line(1, 2, 0.2), line(2, 3, 0.25), line(4, 2, 0.15)],
        vec![
            generator(1, 90.0, 1.02),
            generator(3, 0.0, 1.0),
            generator(4, 40.0, 1.01),
        ],
    )
    .unwrap();
    let mut g1 = machine("G1", 4.0, 0.3, None);
    g1.bus = 1;
    g1.d = 20.0;
    let mut g2 = machine("G2", 1e12, 0.05, None);
    g2.bus = 3;
    let mut g1b = machine("G1b", 3.0, 0.4, None);
    g1b.bus = 4;
    g1b.d = 5.0;
    let table = excite_sim::MachineTable {
        source: "four-bus machines".into(),
        machines: vec![g1, g2, g1b],
    };
    let options = ModelOptions {
        kind: MachineKind::Classical,
        ..ModelOptions::default()
    };
    let sys = excite_sim::PowerSystem::new(net, table, None, options).unwrap();
    let scenario = excite_sim::Scenario {
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::GeneratorTrip {
                machine: "G1b".into(),
            },
            t_on: 1.0,
            t_off: None,
        }],
        ..excite_sim::Scenario::flat("trip", 40.0)
    };
    let (model, x0, switches) = sys.plant(&scenario).unwrap();
    let pf = &sys.power_flow;
    let v = pf.v();
    let emf = |g: usize, b: usize, x: f64| {
        v[b] + c(0.0, x) * (Complex64::new(pf.pg[g], pf.qg[g]) / v[b]).conj()
    };
    let (e1c, e2) = (emf(0, 0, 0.3), emf(1, 2, 0.05));
    // After the trip bus 4 hangs on its line without current: the network G1 sees is the
    // three-bus one of `p_e1`.
    let y_base = c(0.6, -0.2) / (pf.vm[1] * pf.vm[1]);
    let x = (0.3, 0.2, 0.25, 0.05);
    let pm = pf.pg[0];
    let f = |d: f64| p_e1(d, e1c.norm(), e2, y_base, x) - pm;
    let (mut lo, mut hi) = (e1c.arg() - 1.0, e1c.arg() + 0.5);
    assert!(f(lo) < 0.0 && f(hi) > 0.0, "bracket");
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let delta1 = 0.5 * (lo + hi);
    let sim = Simulation::new(model, x0, switches, &tight(0.01), 40.0, "trip").unwrap();
    let r = sim.run(&mut AvrOnly).unwrap();
    let g1 = r.trajectory.machine("G1").unwrap();
    let g2 = r.trajectory.machine("G2").unwrap();
    let g1b = r.trajectory.machine("G1b").unwrap();
    let last = r.trajectory.len() - 1;
    let settled = g1.delta[last] - (g2.delta[last] - g2.delta[0]);
    println!(
        "after the trip: settled δ1 = {settled:.12} rad, closed form {delta1:.12} rad \
         (moved {:.4} rad); G1b frozen at δ = {:.6}, Pe = {:.1e}; verdict stable = {}",
        delta1 - e1c.arg(),
        g1b.delta[last],
        g1b.pe[last],
        r.summary.stable
    );
    assert!((delta1 - e1c.arg()).abs() > 0.01, "the trip must move G1");
    assert!((settled - delta1).abs() < 1e-9, "δ1 {settled} vs {delta1}");
    // The tripped machine delivers nothing, is frozen, and is not judged: the run is
    // stable by every criterion and no loss of synchronism is recorded.
    assert_eq!(g1b.pe[last], 0.0);
    let k = r.trajectory.t.partition_point(|&t| t <= 1.0);
    assert_eq!(g1b.delta[k + 5], g1b.delta[last]);
    assert!(r.summary.stable, "{:?}", r.summary.criteria);
    assert!(r.summary.t_loss.is_none());
}

/// A RAW's constant-current load part (Bus pi, qi) is the same load on both network
/// formulations: drawn as pi·|V0| at the power flow, an admittance (pi − j·qi)/|V0| in
/// the reduced network, and in the algebraic one the bus's load at |V0| characterised by
/// [loads] (constant impedance by default). Through a load step both settle at the
/// closed-form angle of `p_e1` with that admittance.
#[test]
fn a_constant_current_load_part_is_the_same_load_on_both_formulations() {
    use excite_sim::scenario::{Disturbance, TimedDisturbance};
    let (dp, dq) = (0.3, 0.1);
    let scenario = excite_sim::Scenario {
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::LoadStep {
                bus: 2,
                p: dp,
                q: dq,
            },
            t_on: 1.0,
            t_off: None,
        }],
        ..excite_sim::Scenario::flat("load step", 40.0)
    };
    let reduced = three_bus_loaded(true);
    let algebraic = three_bus_loaded(true)
        .with_network_model(excite_sim::NetworkModel {
            formulation: excite_sim::NetworkFormulation::Algebraic,
            loads: excite_sim::LoadModel::default(),
            buses: Default::default(),
        })
        .unwrap();
    let pf = &reduced.power_flow;
    // The power flow draws the constant current at the solved voltage.
    let flat = &three_bus().power_flow;
    assert!(
        (pf.vm[1] - flat.vm[1]).abs() > 1e-4,
        "the I load must change the power flow: {} vs {}",
        pf.vm[1],
        flat.vm[1]
    );
    let v = pf.v();
    let e1c = v[0] + c(0.0, 0.3) * (Complex64::new(pf.pg[0], pf.qg[0]) / v[0]).conj();
    let e2 = v[2] + c(0.0, 0.05) * (Complex64::new(pf.pg[1], pf.qg[1]) / v[2]).conj();
    let y_base = c(0.6, -0.2) / pf.vm[1];
    let y_step = c(dp, -dq) / (pf.vm[1] * pf.vm[1]);
    let x = (0.3, 0.2, 0.25, 0.05);
    let pm = pf.pg[0];
    assert!(
        (p_e1(e1c.arg(), e1c.norm(), e2, y_base, x) - pm).abs() < 1e-9,
        "base point"
    );
    let f = |d: f64| p_e1(d, e1c.norm(), e2, y_base + y_step, x) - pm;
    let (mut lo, mut hi) = (e1c.arg() - 1.0, e1c.arg() + 0.5);
    assert!(f(lo) < 0.0 && f(hi) > 0.0, "bracket");
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let delta1 = 0.5 * (lo + hi);
    for (name, sys) in [("reduced", &reduced), ("algebraic", &algebraic)] {
        let (model, x0, switches) = sys.plant(&scenario).unwrap();
        let sim = Simulation::new(model, x0, switches, &tight(0.01), 40.0, name).unwrap();
        let r = sim.run(&mut AvrOnly).unwrap();
        let g1 = r.trajectory.machine("G1").unwrap();
        let g2 = r.trajectory.machine("G2").unwrap();
        let last = r.trajectory.len() - 1;
        let settled = g1.delta[last] - (g2.delta[last] - g2.delta[0]);
        println!("{name}: settled δ1 = {settled:.12} rad, closed form {delta1:.12} rad");
        assert!(
            (settled - delta1).abs() < 1e-9,
            "{name}: δ1 {settled} vs {delta1}"
        );
    }
}
