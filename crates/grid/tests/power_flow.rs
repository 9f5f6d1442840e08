//! Newton–Raphson power flow: the 39-bus stored solution, closed-form two-bus cases,
//! an independent check of the power-flow equations, and the numerical failure modes.

mod common;

use common::*;
use excite_grid::{
    Branch, Bus, BusType, Complex64, Generator, GridError, InitialGuess, Network, PowerFlowOptions,
    bus_types, solve_power_flow, solve_power_flow_from,
};

fn opts(slack: Option<u32>) -> PowerFlowOptions {
    PowerFlowOptions {
        slack,
        ..PowerFlowOptions::default()
    }
}

/// For closed-form comparisons at 1e-12: the solution is only as exact as the mismatch
/// tolerance (the slack output of a two-bus case equals the load up to that mismatch).
fn tight() -> PowerFlowOptions {
    PowerFlowOptions {
        tolerance: 1e-14,
        ..PowerFlowOptions::default()
    }
}

fn bus(id: u32, kind: BusType, pd: f64, qd: f64) -> Bus {
    Bus {
        id,
        kind,
        pd,
        qd,
        pi: 0.0,
        qi: 0.0,
        gs: 0.0,
        bs: 0.0,
        vm: 1.0,
        va_deg: 0.0,
        base_kv: 230.0,
    }
}

fn line(from: u32, to: u32, r: f64, x: f64, b: f64) -> Branch {
    Branch {
        from,
        to,
        r,
        x,
        b,
        ratio: 1.0,
        angle_deg: 0.0,
        in_service: true,
    }
}

fn gen_(bus: u32, pg: f64, vg: f64) -> Generator {
    Generator {
        bus,
        pg,
        qg: 0.0,
        vg,
        in_service: true,
        mbase: 0.0,
    }
}

/// The file's Vm/Va are a converged MATPOWER solution (slack 31): reproduce them to
/// 1e-6 pu and 1e-5 degrees with bus 31 and with bus 39 as the slack, from the stored
/// point and from a flat start. Angles are compared relative to the slack bus.
#[test]
fn case39_reproduces_the_stored_solution_with_either_slack() {
    let net = case39();
    for slack in [31u32, 39] {
        let s = net.bus_index(slack).unwrap();
        for start in [InitialGuess::Case, InitialGuess::Flat] {
            let over = if slack == 31 { None } else { Some(39) };
            let pf = solve_power_flow_from(&net, &opts(over), start).unwrap();
            assert!(pf.converged && pf.max_mismatch < 1e-10);
            assert!(pf.iterations <= 6, "{} iterations", pf.iterations);
            let mut worst_vm: f64 = 0.0;
            let mut worst_va: f64 = 0.0;
            for (i, b) in net.buses.iter().enumerate() {
                worst_vm = worst_vm.max((pf.vm[i] - b.vm).abs());
                let va = (pf.va[i] - pf.va[s]).to_degrees();
                worst_va = worst_va.max((va - (b.va_deg - net.buses[s].va_deg)).abs());
            }
            eprintln!(
                "slack {slack} {start:?}: {} iterations, |ΔVm| = {worst_vm:.2e} pu, |ΔVa| = {worst_va:.2e} deg",
                pf.iterations
            );
            assert!(
                worst_vm < 1e-6,
                "slack {slack} {start:?}: |ΔVm| = {worst_vm:e} pu"
            );
            assert!(
                worst_va < 1e-5,
                "slack {slack} {start:?}: |ΔVa| = {worst_va:e} deg"
            );
            // The reference angle is the slack bus's stored angle.
            assert!((pf.va[s].to_degrees() - net.buses[s].va_deg).abs() < 1e-12);
            // Generator outputs against the file's stored Pg/Qg (3-decimal MW/MVAr).
            for (k, g) in net.gens.iter().enumerate() {
                assert!(
                    (pf.pg[k] * 100.0 - g.pg).abs() < 1e-3,
                    "Pg at bus {}",
                    g.bus
                );
                assert!(
                    (pf.qg[k] * 100.0 - g.qg).abs() < 1e-3,
                    "Qg at bus {}",
                    g.bus
                );
            }
            // No shunts in case39: generation = load + series losses.
            let pg: f64 = pf.pg.iter().sum::<f64>() * 100.0;
            assert!((pg - 6254.23 - pf.losses_mw).abs() < 1e-7);
            assert!(
                (pf.losses_mw - 43.64).abs() < 0.01,
                "losses {}",
                pf.losses_mw
            );
        }
    }
}

#[test]
fn case39_slack_override_types() {
    let net = case39();
    let kinds = bus_types(&net, Some(39)).unwrap();
    assert_eq!(kinds[net.bus_index(39).unwrap()], BusType::Slack);
    assert_eq!(kinds[net.bus_index(31).unwrap()], BusType::Pv);
    assert_eq!(kinds.iter().filter(|&&k| k == BusType::Slack).count(), 1);
    let pf = solve_power_flow(&net, &opts(Some(39))).unwrap();
    // Bus 31 is held at its set-point and keeps its scheduled 677.871 MW.
    let i31 = net.bus_index(31).unwrap();
    assert!((pf.vm[i31] - 0.982).abs() < 1e-14);
    assert!((pf.pg[1] - 6.77871).abs() < 1e-14);
}

/// Slack 1∠0 feeding a PQ load P + jQ through a lossless reactance x:
/// |V2|⁴ + (2Qx − |V1|²)|V2|² + x²(P² + Q²) = 0 (upper root), sin(θ1 − θ2) = P x/(|V1||V2|).
#[test]
fn two_bus_load_matches_closed_form() {
    let (p, q, x) = (0.8, 0.3, 0.2);
    let net = Network::new(
        "two-bus",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pq, p * 100.0, q * 100.0),
        ],
        vec![line(1, 2, 0.0, x, 0.0)],
        vec![gen_(1, 0.0, 1.0)],
    )
    .unwrap();
    let pf = solve_power_flow(&net, &tight()).unwrap();
    let a = 1.0 - 2.0 * q * x;
    let v2 = ((a + (a * a - 4.0 * x * x * (p * p + q * q)).sqrt()) / 2.0).sqrt();
    let th2 = -(p * x / v2).asin();
    assert!((pf.vm[1] - v2).abs() < 1e-12, "{} vs {v2}", pf.vm[1]);
    assert!((pf.va[1] - th2).abs() < 1e-12);
    assert!((pf.vm[0] - 1.0).abs() < 1e-15 && pf.va[0] == 0.0);
    // Slack output: P (lossless) and Q + |I|²x.
    assert!((pf.pg[0] - p).abs() < 1e-12);
    assert!((pf.qg[0] - (q + (p * p + q * q) / (v2 * v2) * x)).abs() < 1e-12);
    assert!(pf.losses_mw.abs() < 1e-10);
}

/// Slack 1∠0 feeding a ZIP load through a lossless reactance x: constant current
/// a + jb (pu at 1 pu, consumed a|V| + jb|V|) and constant power P + jQ at bus 2.
/// The power received, `V1V2 sin δ / x` and `(V1V2 cos δ − V2²)/x`, balances the load:
/// with P = Q = 0 dividing by V2 gives `sin δ = a x / V1` and `V2 = V1 cos δ − b x`; with
/// constant power too, eliminating δ gives
/// `(V2² + Qx + bxV2)² + (Px + axV2)² = V1²V2²`, solved here by bisection on V2.
#[test]
fn two_bus_constant_current_load_matches_closed_form() {
    let x = 0.2;
    for &(a, b, p, q) in &[
        (0.8, 0.3, 0.0, 0.0),
        (0.5, 0.2, 0.4, 0.1),
        (0.6, -0.2, 0.0, 0.0),
    ] {
        let mut load = bus(2, BusType::Pq, p * 100.0, q * 100.0);
        load.pi = a * 100.0;
        load.qi = b * 100.0;
        let net = Network::new(
            "two-bus ZIP",
            100.0,
            vec![bus(1, BusType::Slack, 0.0, 0.0), load],
            vec![line(1, 2, 0.0, x, 0.0)],
            vec![gen_(1, 0.0, 1.0)],
        )
        .unwrap();
        let pf = solve_power_flow_from(&net, &tight(), InitialGuess::Flat).unwrap();
        // Upper root of the balance, by bisection on [0.5, 1.5] pu.
        let g = |v2: f64| {
            let re = v2 * v2 + q * x + b * x * v2;
            let im = p * x + a * x * v2;
            re * re + im * im - v2 * v2
        };
        let (mut lo, mut hi) = (0.5, 1.5);
        assert!(g(lo) < 0.0 && g(hi) > 0.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if g(mid) < 0.0 { lo = mid } else { hi = mid }
        }
        let v2 = 0.5 * (lo + hi);
        let th2 = -((p * x + a * x * v2) / v2).asin();
        if p == 0.0 && q == 0.0 {
            let d = (a * x).asin();
            assert!((v2 - (d.cos() - b * x)).abs() < 1e-14);
        }
        assert!((pf.vm[1] - v2).abs() < 1e-12, "{} vs {v2}", pf.vm[1]);
        assert!((pf.va[1] - th2).abs() < 1e-12, "{} vs {th2}", pf.va[1]);
        // Lossless: the slack delivers the load's active power at the solved voltage.
        assert!((pf.pg[0] - (p + a * v2)).abs() < 1e-12);
        // Newton with the exact Jacobian: quadratic convergence from a flat start.
        assert!(pf.iterations <= 6, "{} iterations", pf.iterations);
    }
}

/// A phase-shifting transformer (ratio τ, shift φ at bus 1) feeding a PV bus that draws
/// P: P = (|V1|/τ)|V2| sin(θ1 − φ − θ2)/x, so θ2 = −φ − asin(P x τ/(|V1||V2|)); the PV
/// generator supplies Q = −[(|V1|/τ)|V2| cos(θ1 − φ − θ2) − |V2|²]/x.
#[test]
fn phase_shifter_and_tap_match_closed_form() {
    let (tau, phi_deg, x, p, v1, v2) = (1.05, 5.0, 0.1, 0.5, 1.02, 0.99);
    let mut br = line(1, 2, 0.0, x, 0.0);
    br.ratio = tau;
    br.angle_deg = phi_deg;
    let net = Network::new(
        "shifter",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pv, p * 100.0, 0.0),
        ],
        vec![br.clone()],
        vec![gen_(1, 0.0, v1), gen_(2, 0.0, v2)],
    )
    .unwrap();
    let pf = solve_power_flow_from(&net, &tight(), InitialGuess::Flat).unwrap();
    let phi = phi_deg.to_radians();
    let delta = (p * x * tau / (v1 * v2)).asin(); // θ1 − φ − θ2
    let th2 = -phi - delta;
    assert!((pf.va[1] - th2).abs() < 1e-12, "{} vs {th2}", pf.va[1]);
    assert!((pf.vm[1] - v2).abs() < 1e-15);
    let q_recv = ((v1 / tau) * v2 * delta.cos() - v2 * v2) / x;
    assert!((pf.qg[1] - (-q_recv)).abs() < 1e-12);
    // Branch flows: power into the branch at the to end is −(P + jQ_recv).
    let v = pf.v();
    let (sf, st) = br.flows(v[0], v[1]);
    assert!((st - Complex64::new(-p, -q_recv)).norm() < 1e-12);
    assert!((sf + st).re.abs() < 1e-12); // lossless
    assert!((sf.re - pf.pg[0]).abs() < 1e-12);
    // Out of service: no flow.
    br.in_service = false;
    assert_eq!(
        br.flows(v[0], v[1]),
        (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0))
    );
}

/// The 4-bus fixture (shunts, phase shifter, out-of-service branch and generator): the
/// solution satisfies the power-flow equations evaluated with the independent dense Y-bus.
#[test]
fn four_bus_solution_satisfies_independent_power_flow_equations() {
    let net = Network::from_matpower_file(&fixture("four_bus.m")).unwrap();
    let pf = solve_power_flow_from(&net, &opts(None), InitialGuess::Flat).unwrap();
    let y = dense_ybus(&net);
    let v = pf.v();
    let s = injections(&y, &v);
    let base = net.base_mva;
    // Bus 1 slack (1.02∠0), bus 3 PV (1.01, 120 MW), buses 2 and 4 PQ.
    assert!((pf.vm[0] - 1.02).abs() < 1e-15 && pf.va[0] == 0.0);
    assert!((pf.vm[2] - 1.01).abs() < 1e-15);
    assert!((s[1] - Complex64::new(-150.0, -30.0) / base).norm() < 1e-10);
    assert!((s[3] - Complex64::new(-80.0, 20.0) / base).norm() < 1e-10);
    assert!((s[2].re - (120.0 - 50.0) / base).abs() < 1e-10);
    // Generator outputs close the balance at buses 1 and 3; the off generator is 0.
    assert!((pf.pg[0] - s[0].re).abs() < 1e-10 && (pf.qg[0] - s[0].im).abs() < 1e-10);
    assert!((pf.qg[1] - (s[2].im + 10.0 / base)).abs() < 1e-10);
    assert_eq!((pf.pg[2], pf.qg[2]), (0.0, 0.0));
    // Losses: series losses = generation − load − shunt consumption Gs|V|².
    let gen_p: f64 = pf.pg.iter().sum::<f64>() * base;
    let load_p: f64 = net.buses.iter().map(|b| b.pd).sum();
    let shunt_p: f64 = net
        .buses
        .iter()
        .enumerate()
        .map(|(i, b)| b.gs * pf.vm[i] * pf.vm[i])
        .sum();
    assert!((gen_p - load_p - shunt_p - pf.losses_mw).abs() < 1e-8);
    assert!(pf.losses_mw > 0.1, "losses {}", pf.losses_mw);
}

/// Two generators on the slack bus and two on a PV bus: each keeps its PG (the first on
/// the slack bus takes the balance) and the bus's reactive generation is shared equally.
#[test]
fn several_generators_on_one_bus_share_q_equally() {
    let net = Network::new(
        "shared",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pv, 0.0, 0.0),
            bus(3, BusType::Pq, 150.0, 60.0),
        ],
        vec![line(1, 3, 0.01, 0.1, 0.02), line(2, 3, 0.01, 0.08, 0.02)],
        vec![
            gen_(1, 10.0, 1.03),
            gen_(2, 30.0, 1.01),
            gen_(2, 20.0, 1.01),
            gen_(1, 15.0, 1.03),
        ],
    )
    .unwrap();
    let pf = solve_power_flow(&net, &opts(None)).unwrap();
    let s = injections(&dense_ybus(&net), &pf.v());
    assert!((pf.pg[1] - 0.30).abs() < 1e-15 && (pf.pg[2] - 0.20).abs() < 1e-15);
    assert!((pf.pg[3] - 0.15).abs() < 1e-15);
    assert!((pf.pg[0] + pf.pg[3] - s[0].re).abs() < 1e-10);
    assert!((pf.qg[0] - pf.qg[3]).abs() < 1e-15 && (pf.qg[1] - pf.qg[2]).abs() < 1e-15);
    assert!((pf.qg[0] + pf.qg[3] - s[0].im).abs() < 1e-10);
    assert!((pf.qg[1] + pf.qg[2] - s[1].im).abs() < 1e-10);
}

/// The same generators with machine bases (MBASE) on every one: the bus's reactive
/// generation is shared in proportion to them; one generator of a bus without MBASE
/// brings that bus back to equal shares.
#[test]
fn several_generators_on_one_bus_share_q_by_machine_base() {
    let mut gens = vec![
        gen_(1, 10.0, 1.03),
        gen_(2, 30.0, 1.01),
        gen_(2, 20.0, 1.01),
        gen_(1, 15.0, 1.03),
    ];
    for (g, mbase) in gens.iter_mut().zip([50.0, 300.0, 100.0, 0.0]) {
        g.mbase = mbase;
    }
    let net = Network::new(
        "shared-mbase",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pv, 0.0, 0.0),
            bus(3, BusType::Pq, 150.0, 60.0),
        ],
        vec![line(1, 3, 0.01, 0.1, 0.02), line(2, 3, 0.01, 0.08, 0.02)],
        gens,
    )
    .unwrap();
    let pf = solve_power_flow(&net, &opts(None)).unwrap();
    let s = injections(&dense_ybus(&net), &pf.v());
    assert!(
        (pf.qg[1] - 0.75 * s[1].im).abs() < 1e-12,
        "{} {}",
        pf.qg[1],
        s[1].im
    );
    assert!((pf.qg[2] - 0.25 * s[1].im).abs() < 1e-12);
    assert!((pf.qg[0] - pf.qg[3]).abs() < 1e-15);
    assert!((pf.qg[0] + pf.qg[3] - s[0].im).abs() < 1e-10);
}

#[test]
fn pv_bus_without_generator_is_a_load_bus_and_gens_on_pq_buses_are_injections() {
    let mut g2 = gen_(2, 40.0, 1.05);
    g2.in_service = false;
    let mut g3 = gen_(3, 20.0, 1.0);
    g3.qg = 5.0;
    let net = Network::new(
        "pv-without-gen",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pv, 50.0, 10.0),
            bus(3, BusType::Pq, 60.0, 0.0),
        ],
        vec![line(1, 2, 0.0, 0.1, 0.0), line(2, 3, 0.0, 0.1, 0.0)],
        vec![gen_(1, 0.0, 1.0), g2, g3],
    )
    .unwrap();
    assert_eq!(
        bus_types(&net, None).unwrap(),
        vec![BusType::Slack, BusType::Pq, BusType::Pq]
    );
    let pf = solve_power_flow(&net, &opts(None)).unwrap();
    let s = injections(&dense_ybus(&net), &pf.v());
    assert!((s[1] - Complex64::new(-0.5, -0.1)).norm() < 1e-10);
    assert!((s[2] - Complex64::new(-0.4, 0.05)).norm() < 1e-10);
    assert_eq!((pf.pg[2], pf.qg[2]), (0.2, 0.05));
}

#[test]
fn divergence_is_an_error_not_an_answer() {
    let net = Network::from_matpower_file(&fixture("diverging.m")).unwrap();
    let e = solve_power_flow(&net, &opts(None)).unwrap_err();
    assert!(
        matches!(
            e,
            GridError::Diverged { .. } | GridError::SingularJacobian { .. }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("diverged") || e.to_string().contains("singular"),
        "{e}"
    );
    // An iteration cap too small for a flat start of case39.
    let e = solve_power_flow_from(
        &case39(),
        &PowerFlowOptions {
            max_iterations: 2,
            ..PowerFlowOptions::default()
        },
        InitialGuess::Flat,
    )
    .unwrap_err();
    match e {
        GridError::Diverged {
            iterations,
            mismatch,
        } => {
            assert_eq!(iterations, 2);
            assert!(mismatch > 1e-10);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn singular_jacobian_is_reported() {
    let net = Network::from_matpower_file(&fixture("singular_start.m")).unwrap();
    let e = solve_power_flow(&net, &opts(None)).unwrap_err();
    match &e {
        GridError::SingularJacobian { iteration, .. } => assert_eq!(*iteration, 1),
        other => panic!("{other:?}"),
    }
    assert!(
        e.to_string().contains("singular Jacobian at iteration 1"),
        "{e}"
    );
    // From a flat start the same case has a solution.
    let pf = solve_power_flow_from(&net, &opts(None), InitialGuess::Flat).unwrap();
    assert!(pf.vm[1] > 0.8);
}

#[test]
fn islanded_bus_is_reported_by_the_power_flow() {
    let mut net = Network::from_matpower_file(&fixture("four_bus_plain.m")).unwrap();
    for k in [2, 3] {
        net.branches[k].in_service = false; // 1-4 and 3-4: bus 4 (2-4 is already off)
    }
    let e = solve_power_flow(&net, &opts(None)).unwrap_err();
    match &e {
        GridError::Islanded {
            buses, gen_buses, ..
        } => {
            assert_eq!(buses, &vec![4]);
            assert!(gen_buses.is_empty());
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("bus(es) 4 are disconnected"), "{e}");
}

#[test]
fn options_are_validated() {
    let net = case39();
    for tol in [0.0, -1e-8, f64::NAN] {
        let o = PowerFlowOptions {
            tolerance: tol,
            ..PowerFlowOptions::default()
        };
        let e = solve_power_flow(&net, &o).unwrap_err();
        assert!(e.to_string().contains("tolerance"), "{e}");
    }
    let o = PowerFlowOptions {
        max_iterations: 0,
        ..PowerFlowOptions::default()
    };
    assert!(
        solve_power_flow(&net, &o)
            .unwrap_err()
            .to_string()
            .contains("max_iterations")
    );
}
