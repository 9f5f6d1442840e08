//! Hand-built test systems, independent of `excite-grid`: the reduced network is computed
//! here by a dense Kron reduction written for the tests.
#![allow(dead_code)]

use excite_grid::{Complex64, DMatrix};
use excite_sim::{
    MachineData, MachineKind, ModelOptions, NetworkPhase, PhaseSwitch, PlantModel, TerminalPoint,
    device::{DeviceData, Type2Params},
};

pub fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

/// A machine with the given inertia, reactances and first-order Type-II exciter (a
/// TYPE2 device; None: constant field voltage).
pub fn machine(name: &str, h: f64, x_d_prime: f64, exciter: Option<Type2Params>) -> MachineData {
    MachineData {
        name: name.into(),
        bus: 0,
        h,
        d: 0.0,
        x_d: 4.0 * x_d_prime,
        x_d_prime,
        x_q: 3.5 * x_d_prime,
        x_q_prime: x_d_prime,
        t_do_prime: 6.0,
        t_qo_prime: 0.8,
        model: None,
        devices: exciter.into_iter().map(DeviceData::Type2).collect(),
    }
}

/// Kron reduction of a full admittance matrix whose first `n` nodes are the machines'
/// internal nodes: Y_red = Y_ii − Y_ib Y_bb⁻¹ Y_bi, V_bus = −Y_bb⁻¹ Y_bi · E.
pub fn kron(y: &DMatrix<Complex64>, n: usize) -> (DMatrix<Complex64>, DMatrix<Complex64>) {
    let m = y.nrows() - n;
    let yii = y.view((0, 0), (n, n)).into_owned();
    let yib = y.view((0, n), (n, m)).into_owned();
    let ybi = y.view((n, 0), (m, n)).into_owned();
    let ybb = y.view((n, n), (m, m)).into_owned();
    let inv = ybb.try_inverse().expect("Y_bb invertible");
    let v_map = -(&inv * &ybi);
    let y_red = yii + &yib * &v_map;
    (y_red, v_map)
}

/// Add a branch of admittance `yb` between nodes a and b (None = ground).
pub fn add(y: &mut DMatrix<Complex64>, a: usize, b: Option<usize>, yb: Complex64) {
    y[(a, a)] += yb;
    if let Some(b) = b {
        y[(b, b)] += yb;
        y[(a, b)] -= yb;
        y[(b, a)] -= yb;
    }
}

/// A network phase from a full admittance matrix: machines' internal nodes first, then
/// buses; `terminal[k]` is machine k's terminal bus (index among the buses).
pub fn phase(y: &DMatrix<Complex64>, n: usize, terminal: &[usize]) -> NetworkPhase {
    let (y_red, v_map) = kron(y, n);
    let v_term = DMatrix::from_fn(n, n, |i, j| v_map[(terminal[i], j)]);
    NetworkPhase::from_matrices(&y_red, &v_term).unwrap()
}

/// Terminal operating points produced by EMFs `e` behind the network `y` (machines'
/// internal nodes first) — the "power flow" of a hand-built system.
pub fn operating_point(
    y: &DMatrix<Complex64>,
    n: usize,
    terminal: &[usize],
    e: &[Complex64],
) -> Vec<TerminalPoint> {
    let (y_red, v_map) = kron(y, n);
    let ev = nalgebra::DVector::from_column_slice(e);
    let i = &y_red * &ev;
    let v = &v_map * &ev;
    (0..n)
        .map(|k| {
            let vt = v[terminal[k]];
            TerminalPoint {
                v: vt,
                s: vt * i[k].conj(),
            }
        })
        .collect()
}

/// Single machine (G1: classical, H = 5 s, x'_d = 0.3) against an "infinite bus" (G2:
/// classical, H = 1e12 s, x'_d = 0.1) through a line x_L = 0.4, E1 = 1.2∠30°, E2 = 1∠0.
/// Phases: 0 = intact, 1 = bolted fault at G1's terminal bus.
pub struct Smib {
    pub model: PlantModel,
    pub x0: Vec<f64>,
    pub e1: f64,
    pub delta0: f64,
    pub x_total: f64,
    pub h: f64,
    pub pm: f64,
}

pub fn smib(kind: MachineKind) -> Smib {
    let (xd1, xl, xd2) = (0.3, 0.4, 0.1);
    let (e1, delta0) = (1.2, 30f64.to_radians());
    // Nodes: 0 = E1, 1 = E2, 2 = bus T1, 3 = bus T2.
    let j = |x: f64| c(0.0, -1.0 / x);
    let mut y = DMatrix::from_element(4, 4, c(0.0, 0.0));
    add(&mut y, 0, Some(2), j(xd1));
    add(&mut y, 1, Some(3), j(xd2));
    add(&mut y, 2, Some(3), j(xl));
    let terminal = [0, 1];
    let e = [Complex64::from_polar(e1, delta0), c(1.0, 0.0)];
    let op = operating_point(&y, 2, &terminal, &e);
    // Fault: bus T1 shorted (a huge shunt would only approximate it: build the faulted
    // network without bus T1 instead — E1 sees x'_d to ground, E2 sees x'_d2 + x_L).
    let mut yf = DMatrix::from_element(3, 3, c(0.0, 0.0));
    add(&mut yf, 0, None, j(xd1));
    add(&mut yf, 1, Some(2), j(xd2));
    add(&mut yf, 2, None, j(xl));
    let (yf_red, vf) = kron(&yf, 2);
    let vt_f = DMatrix::from_fn(2, 2, |i, jj| if i == 0 { c(0.0, 0.0) } else { vf[(0, jj)] });
    let faulted = NetworkPhase::from_matrices(&yf_red, &vt_f).unwrap();
    let machines = vec![
        machine("G1", 5.0, xd1, None),
        machine("G2", 1e12, xd2, None),
    ];
    let options = ModelOptions {
        kind,
        ..ModelOptions::default()
    };
    let (model, x0) = PlantModel::initialize(
        &machines,
        &options,
        vec![phase(&y, 2, &terminal), faulted],
        &op,
    )
    .unwrap();
    let x_total = xd1 + xl + xd2;
    Smib {
        model,
        x0,
        e1,
        delta0,
        x_total,
        h: 5.0,
        pm: e1 * delta0.sin() / x_total,
    }
}

/// Fault on at t_on, cleared at t_off (phase 1 then back to 0).
pub fn fault_schedule(t_on: f64, t_off: f64) -> Vec<PhaseSwitch> {
    vec![
        PhaseSwitch {
            t: t_on,
            phase: 1,
            label: "fault".into(),
        },
        PhaseSwitch {
            t: t_off,
            phase: 0,
            label: "cleared".into(),
        },
    ]
}
