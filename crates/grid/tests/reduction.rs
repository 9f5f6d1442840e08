//! Kron reduction and network events.
//!
//! Two independent checks: (1) on the 39-bus system, the full augmented network solved
//! densely in the test for the bus voltages with the internal EMFs as sources gives the
//! same generator currents as `Y_red·E` and the same voltages as `v_map·E`, for every event
//! type; (2) small networks whose reduced admittance is derived by hand (series/parallel
//! and star–mesh formulas).

mod common;

use common::*;
use excite_grid::{
    Branch, Bus, BusType, Complex64, DMatrix, Disturbance, Generator, GridError, Network,
    NetworkReduction, PowerFlowOptions, ReducedNetwork, solve_power_flow,
};

const BOLTED: Complex64 = Complex64::new(0.0, 0.0);

// ---------------------------------------------------------------------------------------
// Independent route: the full network with the EMFs as sources, dense, in the test.
// ---------------------------------------------------------------------------------------

/// Node voltages of the augmented network (buses + fault points) with the internal EMFs
/// `e` as sources behind `j·x`, loads `y_load`, extra elements, fault admittances and
/// grounded (bolted) nodes; returns (bus voltages, generator currents).
#[allow(clippy::too_many_arguments)]
fn full_network_solution(
    net: &Network,
    branch_on: &[bool],
    extra_nodes: usize,
    extra: &[Element],
    y_load: &[Complex64],
    x: &[f64],
    shunts: &[(usize, Complex64)],
    grounded: &[usize],
    e: &[Complex64],
) -> (Vec<Complex64>, Vec<Complex64>) {
    let n = net.buses.len() + extra_nodes;
    let mut elements = branch_elements(net, branch_on);
    elements.extend_from_slice(extra);
    let mut y = dense_nodal(n, &elements);
    let gen_bus: Vec<usize> = net
        .gens
        .iter()
        .filter(|g| g.in_service)
        .map(|g| net.bus_index(g.bus).unwrap())
        .collect();
    let mut rhs = vec![c(0.0, 0.0); n];
    for (i, b) in net.buses.iter().enumerate() {
        y[(i, i)] += c(b.gs, b.bs) / net.base_mva + y_load[i];
    }
    for (k, &b) in gen_bus.iter().enumerate() {
        let yg = c(0.0, -1.0 / x[k]);
        y[(b, b)] += yg;
        rhs[b] += yg * e[k];
    }
    for &(node, ys) in shunts {
        y[(node, node)] += ys;
    }
    // Grounded nodes: V = 0, drop their rows and columns.
    let keep: Vec<usize> = (0..n).filter(|i| !grounded.contains(i)).collect();
    let yk = DMatrix::from_fn(keep.len(), keep.len(), |r, q| y[(keep[r], keep[q])]);
    let bk = nalgebra::DVector::from_fn(keep.len(), |r, _| rhs[keep[r]]);
    let vk = yk.lu().solve(&bk).expect("the full network is regular");
    let mut v = vec![c(0.0, 0.0); n];
    for (r, &i) in keep.iter().enumerate() {
        v[i] = vk[r];
    }
    let currents = gen_bus
        .iter()
        .enumerate()
        .map(|(k, &b)| c(0.0, -1.0 / x[k]) * (e[k] - v[b]))
        .collect();
    v.truncate(net.buses.len());
    (v, currents)
}

struct Case39 {
    net: Network,
    x: Vec<f64>,
    red: NetworkReduction,
    y_load: Vec<Complex64>,
}

fn case39_setup() -> Case39 {
    let net = case39();
    let pf = solve_power_flow(
        &net,
        &PowerFlowOptions {
            slack: Some(39),
            ..PowerFlowOptions::default()
        },
    )
    .unwrap();
    let x = case39_x_d_prime(&net);
    let red = NetworkReduction::new(&net, &pf, &x).unwrap();
    // Loads written out from their definition y_L = (Pd − jQd)/(base·|V|²).
    let y_load = net
        .buses
        .iter()
        .enumerate()
        .map(|(i, b)| c(b.pd, -b.qd) / (net.base_mva * pf.vm[i] * pf.vm[i]))
        .collect();
    Case39 {
        net,
        x,
        red,
        y_load,
    }
}

/// Two EMF sets: the power-flow E' and an arbitrary one (the map must be linear in E).
fn emf_sets(cs: &Case39) -> Vec<Vec<Complex64>> {
    let arbitrary = (0..cs.x.len())
        .map(|k| Complex64::from_polar(1.0 + 0.03 * k as f64, 0.4 - 0.17 * k as f64))
        .collect();
    vec![cs.red.e_prime_at_power_flow().to_vec(), arbitrary]
}

fn compare_with_full(
    cs: &Case39,
    rn: &ReducedNetwork,
    extra_nodes: usize,
    extra: &[Element],
    shunts: &[(usize, Complex64)],
    grounded: &[usize],
) -> (f64, f64) {
    let (mut worst_i, mut worst_v): (f64, f64) = (0.0, 0.0);
    for e in emf_sets(cs) {
        let (v, i) = full_network_solution(
            &cs.net,
            &rn.branch_in_service,
            extra_nodes,
            extra,
            &cs.y_load,
            &cs.x,
            shunts,
            grounded,
            &e,
        );
        worst_i = worst_i.max(max_abs_diff(&mat_vec(&rn.y_red, &e), &i));
        worst_v = worst_v.max(max_abs_diff(&mat_vec(&rn.v_map, &e), &v));
        // The allocation-free helpers agree with the matrices.
        let mut out = vec![c(0.0, 0.0); e.len()];
        rn.gen_currents(&e, &mut out);
        assert_eq!(out, mat_vec(&rn.y_red, &e));
    }
    (worst_i, worst_v)
}

#[test]
fn kron_reduction_matches_the_full_network_prefault() {
    let cs = case39_setup();
    let rn = cs.red.reduce(&[]).unwrap();
    assert_eq!(rn.y_red.shape(), (10, 10));
    assert_eq!(rn.v_map.shape(), (39, 10));
    let (di, dv) = compare_with_full(&cs, &rn, 0, &[], &[], &[]);
    eprintln!("Kron vs full network: |ΔI| = {di:.2e} pu, |ΔV| = {dv:.2e} pu");
    assert!(di < 1e-10, "generator currents differ by {di:e} pu");
    assert!(dv < 1e-10, "bus voltages differ by {dv:e} pu");
    // No phase shifters in case39: the reduced network is reciprocal.
    let asym = (&rn.y_red - rn.y_red.transpose()).camax();
    assert!(asym < 1e-10, "asymmetry {asym:e}");
}

/// At the power-flow point, Y_red·E' reproduces every generator's power-flow current, and
/// v_map·E' every bus voltage.
#[test]
fn reduced_network_reproduces_the_power_flow_point() {
    let net = case39();
    for slack in [31, 39] {
        let pf = solve_power_flow(
            &net,
            &PowerFlowOptions {
                slack: Some(slack),
                ..PowerFlowOptions::default()
            },
        )
        .unwrap();
        let x = case39_x_d_prime(&net);
        let red = NetworkReduction::new(&net, &pf, &x).unwrap();
        let v = pf.v();
        // Generator currents recomputed here from the definition I = conj(S/V).
        let i_pf: Vec<Complex64> = net
            .gens
            .iter()
            .enumerate()
            .map(|(g, gen_)| (c(pf.pg[g], pf.qg[g]) / v[net.bus_index(gen_.bus).unwrap()]).conj())
            .collect();
        let e: Vec<Complex64> = net
            .gens
            .iter()
            .enumerate()
            .map(|(g, gen_)| v[net.bus_index(gen_.bus).unwrap()] + c(0.0, x[g]) * i_pf[g])
            .collect();
        assert!(max_abs_diff(&e, red.e_prime_at_power_flow()) < 1e-14);
        let rn = red.reduce(&[]).unwrap();
        let di = max_abs_diff(&mat_vec(&rn.y_red, &e), &i_pf);
        let dv = max_abs_diff(&mat_vec(&rn.v_map, &e), &v);
        eprintln!(
            "slack {slack}: |Y_red E' - I_pf| = {di:.2e} pu, |v_map E' - V_pf| = {dv:.2e} pu"
        );
        assert!(di < 1e-9, "slack {slack}: |Y_red E' − I_pf| = {di:e} pu");
        assert!(dv < 1e-10, "slack {slack}: |v_map E' − V_pf| = {dv:e} pu");
        // Branch flows from the reduced network equal the power-flow flows.
        let flows = rn.branch_flows(&net, &e);
        for (k, br) in net.branches.iter().enumerate() {
            let (sf, st) = br.flows(
                v[net.bus_index(br.from).unwrap()],
                v[net.bus_index(br.to).unwrap()],
            );
            assert!((flows[k].0 - sf).norm() < 1e-9 && (flows[k].1 - st).norm() < 1e-9);
        }
    }
}

#[test]
fn bus_faults_match_the_full_network() {
    let cs = case39_setup();
    let i16 = cs.net.bus_index(16).unwrap();
    // Bolted: bus 16 eliminated with V = 0.
    let rn = cs
        .red
        .reduce(&[Disturbance::BusFault { bus: 16, z: BOLTED }])
        .unwrap();
    assert!((0..10).all(|k| rn.v_map[(i16, k)] == c(0.0, 0.0)));
    let (di, dv) = compare_with_full(&cs, &rn, 0, &[], &[], &[i16]);
    assert!(di < 1e-10 && dv < 1e-10, "bolted: {di:e} {dv:e}");
    // Through an impedance.
    let z = c(0.002, 0.01);
    let rn = cs
        .red
        .reduce(&[Disturbance::BusFault { bus: 16, z }])
        .unwrap();
    let (di, dv) = compare_with_full(&cs, &rn, 0, &[], &[(i16, z.inv())], &[]);
    assert!(di < 1e-10 && dv < 1e-10, "z fault: {di:e} {dv:e}");
    // Terminal fault of G3 (bus 32): G3 then sees only its own reactance.
    let rn = cs
        .red
        .reduce(&[Disturbance::BusFault { bus: 32, z: BOLTED }])
        .unwrap();
    let g3 = 2;
    assert!((rn.y_red[(g3, g3)] - c(0.0, -1.0 / cs.x[g3])).norm() < 1e-12);
    for k in (0..10).filter(|&k| k != g3) {
        assert!(rn.y_red[(g3, k)].norm() < 1e-12 && rn.y_red[(k, g3)].norm() < 1e-12);
    }
}

/// The line element of a section of branch `k` of case39.
fn section(
    net: &Network,
    k: usize,
    f_node: usize,
    t_node: usize,
    frac: f64,
    first: bool,
) -> Element {
    let br = &net.branches[k];
    Element {
        f: f_node,
        t: t_node,
        r: br.r * frac,
        x: br.x * frac,
        b: br.b * frac,
        ratio: if first { br.ratio } else { 1.0 },
        shift_deg: if first { br.angle_deg } else { 0.0 },
    }
}

#[test]
fn line_faults_match_the_full_network() {
    let cs = case39_setup();
    let net = &cs.net;
    let k = net.branch_index(16, 19).unwrap();
    let (i16, i19) = (net.bus_index(16).unwrap(), net.bus_index(19).unwrap());
    let node = 39; // the fault point is node n_bus
    for (fraction, z) in [(0.5, BOLTED), (0.3, c(0.0, 0.02)), (0.85, c(0.01, 0.0))] {
        let rn = cs
            .red
            .reduce(&[Disturbance::LineFault {
                from: 16,
                to: 19,
                fraction,
                z,
            }])
            .unwrap();
        assert!(rn.branch_in_service[k]);
        assert_eq!(rn.split_branches.len(), 1);
        assert_eq!(rn.split_branches[0].fraction, fraction);
        // The full network: branch 16-19 replaced by its two sections.
        let mut on = rn.branch_in_service.clone();
        on[k] = false;
        let phase = ReducedNetwork {
            branch_in_service: on,
            ..rn.clone()
        };
        let extra = [
            section(net, k, i16, node, fraction, true),
            section(net, k, node, i19, 1.0 - fraction, false),
        ];
        let (shunts, grounded) = if z == BOLTED {
            (vec![], vec![node])
        } else {
            (vec![(node, z.inv())], vec![])
        };
        let (di, dv) = compare_with_full(&cs, &phase, 1, &extra, &shunts, &grounded);
        assert!(di < 1e-10 && dv < 1e-10, "f = {fraction}: {di:e} {dv:e}");
    }
    // The same fault named from the other end: fraction measured from bus 19.
    let a = cs
        .red
        .reduce(&[Disturbance::LineFault {
            from: 16,
            to: 19,
            fraction: 0.3,
            z: BOLTED,
        }])
        .unwrap();
    let b = cs
        .red
        .reduce(&[Disturbance::LineFault {
            from: 19,
            to: 16,
            fraction: 0.7,
            z: BOLTED,
        }])
        .unwrap();
    assert!((&a.y_red - &b.y_red).camax() < 1e-12);
    assert!((b.split_branches[0].fraction - 0.3).abs() < 1e-15);
}

#[test]
fn opened_branches_match_the_full_network_and_reclose() {
    let cs = case39_setup();
    let pre = cs.red.reduce(&[]).unwrap();
    let rn = cs
        .red
        .reduce(&[
            Disturbance::BranchOpen { from: 14, to: 4 },
            Disturbance::BranchOpen { from: 26, to: 29 },
        ])
        .unwrap();
    let off: Vec<usize> = (0..46).filter(|&k| !rn.branch_in_service[k]).collect();
    assert_eq!(
        off,
        vec![
            cs.net.branch_index(4, 14).unwrap(),
            cs.net.branch_index(26, 29).unwrap()
        ]
    );
    let (di, dv) = compare_with_full(&cs, &rn, 0, &[], &[], &[]);
    assert!(di < 1e-10 && dv < 1e-10, "{di:e} {dv:e}");
    assert!(
        (&rn.y_red - &pre.y_red).camax() > 1e-3,
        "opening must change Y_red"
    );
    // Open branches carry no flow.
    let flows = rn.branch_flows(&cs.net, cs.red.e_prime_at_power_flow());
    for &k in &off {
        assert_eq!(flows[k], (c(0.0, 0.0), c(0.0, 0.0)));
    }
    // Reclosing: the phase without the opening is the pre-fault network again.
    assert_eq!(cs.red.reduce(&[]).unwrap(), pre);
    // Combined: a fault at bus 4 with a line open.
    let rn = cs
        .red
        .reduce(&[
            Disturbance::BusFault { bus: 4, z: BOLTED },
            Disturbance::BranchOpen { from: 14, to: 15 },
        ])
        .unwrap();
    let (di, dv) = compare_with_full(&cs, &rn, 0, &[], &[], &[cs.net.bus_index(4).unwrap()]);
    assert!(di < 1e-10 && dv < 1e-10, "{di:e} {dv:e}");
}

#[test]
fn islanding_in_case39_is_reported() {
    let cs = case39_setup();
    // Line 16-19 is the only path to 19, 20 and the generators at 33 and 34.
    let e = cs
        .red
        .reduce(&[Disturbance::BranchOpen { from: 16, to: 19 }])
        .unwrap_err();
    match &e {
        GridError::Islanded {
            buses, gen_buses, ..
        } => {
            assert_eq!(buses, &vec![19, 20, 33, 34]);
            assert_eq!(gen_buses, &vec![33, 34]);
        }
        other => panic!("{other:?}"),
    }
    assert!(
        e.to_string()
            .contains("branch 16-19 open: the network is islanded: bus(es) 19, 20, 33, 34"),
        "{e}"
    );
    // G10's step-up transformer.
    let e = cs
        .red
        .reduce(&[Disturbance::BranchOpen { from: 2, to: 30 }])
        .unwrap_err();
    assert!(
        matches!(&e, GridError::Islanded { buses, gen_buses, .. } if buses == &vec![30] && gen_buses == &vec![30])
    );
    // A fault does not island: the faulted line stays connected through the fault point.
    assert!(
        cs.red
            .reduce(&[Disturbance::LineFault {
                from: 16,
                to: 19,
                fraction: 0.5,
                z: BOLTED
            }])
            .is_ok()
    );
}

// ---------------------------------------------------------------------------------------
// Small networks derived by hand.
// ---------------------------------------------------------------------------------------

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

fn gen_(bus: u32) -> Generator {
    Generator {
        bus,
        pg: 0.0,
        qg: 0.0,
        vg: 1.0,
        in_service: true,
        mbase: 0.0,
    }
}

/// Reduction of a network with the generators' reactances `x`.
fn reduction(net: &Network, x: &[f64]) -> NetworkReduction {
    let pf = solve_power_flow(net, &PowerFlowOptions::default()).unwrap();
    NetworkReduction::new(net, &pf, x).unwrap()
}

/// Y_red of two sources joined through a series impedance z: y·[[1, −1], [−1, 1]].
fn series_pair(z: Complex64) -> [[Complex64; 2]; 2] {
    let y = z.inv();
    [[y, -y], [-y, y]]
}

/// Y_red of two sources (admittances a, b to a common node) with the node grounded
/// through admittance yf: Y = [[a − a²/Σ, −ab/Σ], [−ab/Σ, b − b²/Σ]], Σ = a + b + yf.
fn star(a: Complex64, b: Complex64, yf: Complex64) -> [[Complex64; 2]; 2] {
    let s = a + b + yf;
    [[a - a * a / s, -a * b / s], [-a * b / s, b - b * b / s]]
}

fn assert_y(y: &DMatrix<Complex64>, want: [[Complex64; 2]; 2], what: &str) {
    for r in 0..2 {
        for k in 0..2 {
            let d = (y[(r, k)] - want[r][k]).norm();
            assert!(
                d < 1e-12 * (1.0 + want[r][k].norm()),
                "{what}: entry ({r},{k}) off by {d:e}"
            );
        }
    }
}

/// G1 at bus 1, G2 at bus 2, one line z_l = r + jx (no charging, no load).
fn two_machines(r: f64, x: f64, b: f64) -> Network {
    Network::new(
        "two-machines",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pv, 0.0, 0.0),
        ],
        vec![line(1, 2, r, x, b)],
        vec![gen_(1), gen_(2)],
    )
    .unwrap()
}

#[test]
fn hand_derived_bus_faults() {
    let (x1, x2, zl) = (0.2, 0.3, c(0.02, 0.1));
    let net = two_machines(zl.re, zl.im, 0.0);
    let red = reduction(&net, &[x1, x2]);
    let (j1, j2) = (c(0.0, x1), c(0.0, x2));
    // Pre-fault: the two EMFs in series through j x1 + z_l + j x2.
    assert_y(
        &red.reduce(&[]).unwrap().y_red,
        series_pair(j1 + zl + j2),
        "pre-fault",
    );
    // Bolted at bus 1: G1 shorted through j x1, G2 through z_l + j x2; no coupling.
    let rn = red
        .reduce(&[Disturbance::BusFault { bus: 1, z: BOLTED }])
        .unwrap();
    let zero = c(0.0, 0.0);
    assert_y(
        &rn.y_red,
        [[j1.inv(), zero], [zero, (zl + j2).inv()]],
        "bolted at bus 1",
    );
    // Bus voltages: V1 = 0, V2 = E2·z_l/(z_l + j x2).
    assert_eq!(rn.v_map[(0, 0)], zero);
    assert_eq!(rn.v_map[(0, 1)], zero);
    assert!((rn.v_map[(1, 1)] - zl / (zl + j2)).norm() < 1e-12 && rn.v_map[(1, 0)].norm() < 1e-12);
    // Through z_f at bus 1: a star at bus 1 with admittances 1/(j x1), 1/(z_l + j x2), 1/z_f.
    let zf = c(0.01, 0.05);
    let rn = red
        .reduce(&[Disturbance::BusFault { bus: 1, z: zf }])
        .unwrap();
    assert_y(
        &rn.y_red,
        star(j1.inv(), (zl + j2).inv(), zf.inv()),
        "fault through z_f",
    );
}

#[test]
fn hand_derived_line_faults() {
    let (x1, x2) = (0.2, 0.3);
    let (j1, j2) = (c(0.0, x1), c(0.0, x2));
    // Lossless-shunt line (b = 0), fault through z_f at f = 0.25 from bus 1: a star at the
    // fault point with branches j x1 + f z_l and j x2 + (1 − f) z_l.
    let zl = c(0.02, 0.12);
    let f = 0.25;
    let zf = c(0.0, 0.04);
    let red = reduction(&two_machines(zl.re, zl.im, 0.0), &[x1, x2]);
    let rn = red
        .reduce(&[Disturbance::LineFault {
            from: 1,
            to: 2,
            fraction: f,
            z: zf,
        }])
        .unwrap();
    assert_y(
        &rn.y_red,
        star((j1 + zl * f).inv(), (j2 + zl * (1.0 - f)).inv(), zf.inv()),
        "z_f",
    );
    // With charging b, bolted at f: bus 1 sees G1 (1/(j x1)), its section shunt j b f/2 and
    // the section f·z_l to the grounded fault point, so
    // Y11 = y1 − y1²/(y1 + j b f/2 + 1/(f z_l)); likewise for G2; no coupling.
    let b = 0.3;
    let red = reduction(&two_machines(zl.re, zl.im, b), &[x1, x2]);
    let rn = red
        .reduce(&[Disturbance::LineFault {
            from: 1,
            to: 2,
            fraction: f,
            z: BOLTED,
        }])
        .unwrap();
    let y1 = j1.inv();
    let y2 = j2.inv();
    let d1 = y1 + c(0.0, b * f / 2.0) + (zl * f).inv();
    let d2 = y2 + c(0.0, b * (1.0 - f) / 2.0) + (zl * (1.0 - f)).inv();
    let zero = c(0.0, 0.0);
    assert_y(
        &rn.y_red,
        [[y1 - y1 * y1 / d1, zero], [zero, y2 - y2 * y2 / d2]],
        "bolted, b",
    );
    assert!(rn.split_branches[0].v_map.iter().all(|m| *m == zero));
}

/// A tapped branch keeps its transformer at its from terminal: bolted fault at f on a
/// 1→2 branch with ratio τ: bus 1 sees (1/τ²)·1/(f z) to ground, bus 2 sees 1/((1−f) z).
#[test]
fn hand_derived_fault_on_a_tapped_branch() {
    let (x1, x2, tau, f) = (0.2, 0.3, 1.05, 0.4);
    let zl = c(0.0, 0.1);
    let mut net = two_machines(zl.re, zl.im, 0.0);
    net.branches[0].ratio = tau;
    let red = reduction(&net, &[x1, x2]);
    let rn = red
        .reduce(&[Disturbance::LineFault {
            from: 1,
            to: 2,
            fraction: f,
            z: BOLTED,
        }])
        .unwrap();
    let (y1, y2) = (c(0.0, x1).inv(), c(0.0, x2).inv());
    let d1 = y1 + (zl * f).inv() / (tau * tau);
    let d2 = y2 + (zl * (1.0 - f)).inv();
    let zero = c(0.0, 0.0);
    assert_y(
        &rn.y_red,
        [[y1 - y1 * y1 / d1, zero], [zero, y2 - y2 * y2 / d2]],
        "tapped",
    );
}

/// Lines 1-2 (z_a) and 1-3-2 (z_b + z_c): opening 1-2 leaves the series path; closed, the
/// two paths are in parallel.
#[test]
fn hand_derived_branch_opening() {
    let (x1, x2) = (0.2, 0.3);
    let (za, zb, zc) = (c(0.01, 0.1), c(0.02, 0.15), c(0.01, 0.05));
    let net = Network::new(
        "triangle",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pv, 0.0, 0.0),
            bus(3, BusType::Pq, 0.0, 0.0),
        ],
        vec![
            line(1, 2, za.re, za.im, 0.0),
            line(1, 3, zb.re, zb.im, 0.0),
            line(3, 2, zc.re, zc.im, 0.0),
        ],
        vec![gen_(1), gen_(2)],
    )
    .unwrap();
    let red = reduction(&net, &[x1, x2]);
    let (j1, j2) = (c(0.0, x1), c(0.0, x2));
    let zpar = za * (zb + zc) / (za + zb + zc);
    assert_y(
        &red.reduce(&[]).unwrap().y_red,
        series_pair(j1 + zpar + j2),
        "closed",
    );
    let rn = red
        .reduce(&[Disturbance::BranchOpen { from: 2, to: 1 }])
        .unwrap();
    assert_y(&rn.y_red, series_pair(j1 + zb + zc + j2), "1-2 open");
    assert_eq!(rn.branch_in_service, vec![false, true, true]);
    // V3 = E1 − I·(j x1 + z_b) with I = (E1 − E2)/(j x1 + z_b + z_c + j x2).
    let y = (j1 + zb + zc + j2).inv();
    let m = y * (j1 + zb);
    assert!((rn.v_map[(2, 0)] - (1.0 - m)).norm() < 1e-12 && (rn.v_map[(2, 1)] - m).norm() < 1e-12);
    // Opening 1-3 as well islands bus 3.
    let e = red
        .reduce(&[
            Disturbance::BranchOpen { from: 1, to: 2 },
            Disturbance::BranchOpen { from: 3, to: 2 },
        ])
        .unwrap_err();
    assert!(
        matches!(&e, GridError::Islanded { buses, .. } if buses == &vec![2]),
        "{e:?}"
    );
}

/// One machine feeding a load P + jQ through z: Y_red = 1/(j x' + z + 1/y_L) with
/// y_L = (P − jQ)/|V2|² at the power-flow voltage; E' = V1 + j x' I reproduces I.
#[test]
fn hand_derived_constant_impedance_load() {
    let (x1, zl, p, q) = (0.25, c(0.01, 0.08), 0.6, 0.2);
    let net = Network::new(
        "load",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pq, p * 100.0, q * 100.0),
        ],
        vec![line(1, 2, zl.re, zl.im, 0.0)],
        vec![gen_(1)],
    )
    .unwrap();
    let pf = solve_power_flow(&net, &PowerFlowOptions::default()).unwrap();
    let red = NetworkReduction::new(&net, &pf, &[x1]).unwrap();
    let yl = c(p, -q) / (pf.vm[1] * pf.vm[1]);
    assert!((red.load_admittances()[1] - yl).norm() < 1e-15);
    let rn = red.reduce(&[]).unwrap();
    let want = (c(0.0, x1) + zl + yl.inv()).inv();
    assert!((rn.y_red[(0, 0)] - want).norm() < 1e-12);
    let e = red.e_prime_at_power_flow()[0];
    let i = red.gen_currents_at_power_flow()[0];
    assert!((rn.y_red[(0, 0)] * e - i).norm() < 1e-9);
}

/// A ZIP load (constant power p + jq, constant current a + jb) is the admittance that
/// draws the same power at the power-flow voltage: y = conj(S + S_I·|V|)/|V|².
#[test]
fn hand_derived_constant_current_load() {
    let (x1, zl, p, q, a, b) = (0.25, c(0.01, 0.08), 0.3, 0.1, 0.4, 0.15);
    let mut load = bus(2, BusType::Pq, p * 100.0, q * 100.0);
    load.pi = a * 100.0;
    load.qi = b * 100.0;
    let net = Network::new(
        "zip",
        100.0,
        vec![bus(1, BusType::Slack, 0.0, 0.0), load],
        vec![line(1, 2, zl.re, zl.im, 0.0)],
        vec![gen_(1)],
    )
    .unwrap();
    let pf = solve_power_flow(&net, &PowerFlowOptions::default()).unwrap();
    let red = NetworkReduction::new(&net, &pf, &[x1]).unwrap();
    let v = pf.vm[1];
    let yl = c(p + a * v, -(q + b * v)) / (v * v);
    assert!((red.load_admittances()[1] - yl).norm() < 1e-15);
    let rn = red.reduce(&[]).unwrap();
    let want = (c(0.0, x1) + zl + yl.inv()).inv();
    assert!((rn.y_red[(0, 0)] - want).norm() < 1e-12);
    // The reduced network reproduces the power-flow current of the machine.
    let e = red.e_prime_at_power_flow()[0];
    let i = red.gen_currents_at_power_flow()[0];
    assert!((rn.y_red[(0, 0)] * e - i).norm() < 1e-9);
}

// ---------------------------------------------------------------------------------------
// Bad arguments.
// ---------------------------------------------------------------------------------------

#[test]
fn bad_reactances_and_events_are_rejected() {
    let net = two_machines(0.01, 0.1, 0.0);
    let pf = solve_power_flow(&net, &PowerFlowOptions::default()).unwrap();
    for x in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let e = NetworkReduction::new(&net, &pf, &[0.2, x]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("x_internal[1] (generator 2 at bus 2)")
                && msg.contains("the internal reactance x'd must be a positive number of pu"),
            "{msg}"
        );
    }
    let e = NetworkReduction::new(&net, &pf, &[0.2]).unwrap_err();
    assert!(
        e.to_string()
            .contains("one reactance per in-service generator is required (2)"),
        "{e}"
    );
    let other = case39();
    let e = NetworkReduction::new(&other, &pf, &[0.2; 10]).unwrap_err();
    assert!(
        e.to_string()
            .contains("must be a converged solution of network `case39`"),
        "{e}"
    );

    let red = NetworkReduction::new(&net, &pf, &[0.2, 0.3]).unwrap();
    let err = |d: Disturbance| red.reduce(&[d]).unwrap_err().to_string();
    for fraction in [0.0, 1.0, -0.2, 1.5, f64::NAN] {
        let m = err(Disturbance::LineFault {
            from: 1,
            to: 2,
            fraction,
            z: BOLTED,
        });
        assert!(
            m.contains("fraction") && m.contains("strictly inside (0, 1)"),
            "{m}"
        );
    }
    let m = err(Disturbance::BusFault { bus: 7, z: BOLTED });
    assert!(
        m.contains("bus fault: bus 7 is not in network `two-machines`"),
        "{m}"
    );
    let m = err(Disturbance::BusFault {
        bus: 1,
        z: c(-0.01, 0.1),
    });
    assert!(
        m.contains("fault impedance at bus 1") && m.contains("non-negative resistance"),
        "{m}"
    );
    let m = err(Disturbance::BranchOpen { from: 1, to: 3 });
    assert!(
        m.contains("branch opening: no such branch (network `two-machines`, branch 1-3)"),
        "{m}"
    );
    let m = err(Disturbance::LineFault {
        from: 2,
        to: 5,
        fraction: 0.5,
        z: BOLTED,
    });
    assert!(m.contains("line fault: no such branch"), "{m}");
    let both = red
        .reduce(&[
            Disturbance::BranchOpen { from: 1, to: 2 },
            Disturbance::LineFault {
                from: 1,
                to: 2,
                fraction: 0.5,
                z: BOLTED,
            },
        ])
        .unwrap_err()
        .to_string();
    assert!(
        both.contains("the branch is out of service in this phase"),
        "{both}"
    );
    let twice = red
        .reduce(&[
            Disturbance::BusFault { bus: 1, z: BOLTED },
            Disturbance::BusFault {
                bus: 1,
                z: c(0.0, 0.1),
            },
        ])
        .unwrap_err()
        .to_string();
    assert!(twice.contains("two faults at the same bus"), "{twice}");
    // Parallel circuits cannot be named by their buses alone.
    let mut par = two_machines(0.01, 0.1, 0.0);
    par.branches.push(line(2, 1, 0.01, 0.1, 0.0));
    let pf = solve_power_flow(&par, &PowerFlowOptions::default()).unwrap();
    let red = NetworkReduction::new(&par, &pf, &[0.2, 0.3]).unwrap();
    let m = red
        .reduce(&[Disturbance::BranchOpen { from: 1, to: 2 }])
        .unwrap_err()
        .to_string();
    assert!(m.contains("ambiguous: 2 parallel branches"), "{m}");
    // An already open branch.
    let mut off = case39();
    let k = off.branch_index(1, 2).unwrap();
    off.branches[k].in_service = false;
    let pf = solve_power_flow(&off, &PowerFlowOptions::default()).unwrap();
    let red = NetworkReduction::new(&off, &pf, &case39_x_d_prime(&off)).unwrap();
    let m = red
        .reduce(&[Disturbance::BranchOpen { from: 2, to: 1 }])
        .unwrap_err()
        .to_string();
    assert!(m.contains("the branch is already out of service"), "{m}");
}

/// A node that resonates to an exact zero admittance once its only source is shorted:
/// line x = 1 with total charging b = 2 gives Y22 = 1/(j·1) + j·2/2 = 0 exactly. With a
/// bolted fault at bus 1, node 2 has no admittance at all: the matrix is singular.
#[test]
fn singular_node_matrix_is_reported() {
    let net = Network::new(
        "resonant",
        100.0,
        vec![
            bus(1, BusType::Slack, 0.0, 0.0),
            bus(2, BusType::Pq, 0.0, 0.0),
        ],
        vec![line(1, 2, 0.0, 1.0, 2.0)],
        vec![gen_(1)],
    )
    .unwrap();
    // The power flow of this network is degenerate; the reduction needs only |V| for the
    // (absent) loads and the generator's operating point, so a flat point is supplied.
    let pf = excite_grid::PowerFlowSolution {
        converged: true,
        iterations: 0,
        vm: vec![1.0, 1.0],
        va: vec![0.0, 0.0],
        pg: vec![0.0],
        qg: vec![0.0],
        losses_mw: 0.0,
        max_mismatch: 0.0,
    };
    let red = NetworkReduction::new(&net, &pf, &[0.2]).unwrap();
    // Pre-fault: regular ([[y_g, j], [j, 0]] has determinant 1).
    assert!(red.reduce(&[]).is_ok());
    let e = red
        .reduce(&[Disturbance::BusFault { bus: 1, z: BOLTED }])
        .unwrap_err();
    assert!(matches!(e, GridError::Singular { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("network `resonant` with fault at bus 1: singular network admittance matrix"),
        "{e}"
    );
}
