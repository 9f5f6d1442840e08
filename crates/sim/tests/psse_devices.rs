//! The PSS/E device models (EXDC2, IEEEX1, IEEET1, ESDC1A, EXST1, ESST1A, ESST3A, IEEEG1,
//! HYGOV, GAST, IEEEST, ST2CUT) against
//! independent solutions of their block diagrams, their initialisation on ANDES's DYR
//! data (Kundur, IEEE 14, NPCC, WECC) and their refusals of bad parameters.
//!
//! References never call the device code:
//! - linear responses: the transfer function of each block diagram multiplied out here
//!   as polynomials (feedback loops closed algebraically), realised in controllable
//!   canonical form and propagated by the matrix exponential ([`Lti`]);
//! - nonlinear responses (limits, saturation, cuts): trajectories integrated by
//!   `tests/reference/devices/devices.py` (its own reading of the PSS/E diagrams, scipy's
//!   DOP853 at 1e-12 with event location), read from its CSV files: outputs and states
//!   at every sample, switching sequence and instants.
//!
//! The device runs in the hybrid harness of `harness/mod.rs` (RK4, h = 10⁻⁴ s).

use std::path::PathBuf;

use excite_grid::psse::{DyrRecord, RawCase, read_dyr};
use excite_sim::device::dyr::device_from_dyr;
use excite_sim::device::{DeviceData, DeviceInput, DeviceModel, Equilibrium, LimitState};
use nalgebra::{DMatrix, DVector};

mod common;
mod harness;
use harness::*;

/// Required agreement with the scipy reference: outputs and states [pu], switching
/// instants [s].
const TOL_REF: f64 = 1e-8;
const TOL_REF_SWITCH: f64 = 1e-9;

fn dev(model: &str, values: &[f64]) -> DeviceData {
    DeviceData::from_table(model, "G1", values)
        .expect("registered")
        .unwrap_or_else(|e| panic!("{model}: {e}"))
}

fn eq(efd: f64, v_t: f64, p_m: f64) -> Equilibrium {
    Equilibrium {
        efd,
        v_t,
        p_m,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    }
}

fn inp(v_t: f64, dv_t: f64, dw: f64, p_e: f64) -> DeviceInput<f64> {
    DeviceInput {
        v_t,
        dw,
        p_e,
        v_s: 0.0,
        dv_t,
    }
}

/// A constant input piece.
fn konst(v_t: f64, dw: f64, p_e: f64) -> impl Fn(f64) -> DeviceInput<f64> {
    move |_| inp(v_t, 0.0, dw, p_e)
}

// ------------------------------------------------------------------------------------
// Data (PSS/E's order; the base ratio MBASE/SBASE last where declared).
// ------------------------------------------------------------------------------------

/// Kundur's EXDC2 record.
const EXDC2_KUNDUR: [f64; 16] = [
    0.02, 20.0, 0.02, 1.0, 1.0, 5.2, -4.16, 1.0, 0.83, 0.0754, 1.246, 0.0, 0.0, 0.0, 1.0, 1.0,
];
/// NPCC's IEEEX1 record at bus 21.
const IEEEX1_NPCC: [f64; 16] = [
    0.0, 50.0, 0.06, 0.0, 0.0, 1.0, -1.0, -0.02, 0.5, 0.08, 1.0, 0.0, 2.0, 0.0016, 3.0, 1.73,
];
/// IEEE 14's EXST1 record with tighter limits (VIMAX, VIMIN, VRMAX, VRMIN).
const EXST1_CASE: [f64; 12] = [
    0.02, 0.1, -0.1, 0.0, 0.02, 50.0, 0.02, 4.0, -2.0, 0.0, 0.01, 1.0,
];
/// IEEE 14's ESST3A record with KI = XL = KC = 0 and VGMAX = 3.
const ESST3A_CASE: [f64; 21] = [
    0.02, 0.2, -0.2, 8.0, 1.0, 5.0, 20.0, 0.0, 99.0, -99.0, 1.0, 3.67, 0.0, 5.48, 0.0, 0.0, 3.0,
    3.33, 0.4, 99.0, 0.0,
];
/// IEEE 14's IEEEG1 record, MBASE/SBASE = 0.6.
const IEEEG1_IEEE14: [f64; 23] = [
    0.0, 0.0, 20.0, 0.1, 0.0, 0.2, 1.0, -1.0, 0.95, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3,
    0.0, 8.72, 0.7, 0.0, 0.6,
];
/// IEEE 14's IEEEST record (ICS = 3, electrical power), MBASE/SBASE = 0.5.
const IEEEST_IEEE14: [f64; 20] = [
    3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.75, 1.0, 4.2, -2.0, 0.1, -0.1, 0.0,
    0.0, 0.5,
];
/// An IEEEST with a fourth-order filter, lead-lags, speed input and an output cut.
const IEEEST_FILTER: [f64; 20] = [
    1.0, 0.0, 0.05, 0.002, 0.03, 0.001, 0.02, 0.0005, 0.2, 0.05, 0.3, 0.1, 2.0, 2.0, 5.0, 0.05,
    -0.05, 1.1, 0.9, 1.0,
];
/// IEEE 14's ST2CUT record at bus 2 with a power input (K2 = 0.5, T2 = 0.1) and a cut at
/// Vt0 ± 0.1, MBASE/SBASE = 0.8.
const ST2CUT_CASE: [f64; 21] = [
    1.0, 0.0, 3.0, 0.0, 10.0, 0.5, 0.0, 0.1, 3.0, 3.0, 0.15, 0.05, 0.15, 0.05, 0.15, 0.05, 0.05,
    -0.05, 0.1, -0.1, 0.8,
];

/// IEEET1 with typical data and saturation (PSS/E's order: no TB, TC).
const IEEET1_TYPICAL: [f64; 14] = [
    0.0, 400.0, 0.04, 7.3, -7.3, 1.0, 0.8, 0.03, 1.0, 0.0, 2.8, 0.04, 3.73, 0.33,
];
/// ESDC1A with IEEE 421.5's typical DC1A data, KE = 0 (computed), a sensor and a
/// lead-lag.
const ESDC1A_TYPICAL: [f64; 16] = [
    0.01, 46.0, 0.06, 1.0, 0.5, 1.0, -0.9, 0.0, 0.46, 0.1, 1.0, 0.0, 3.1, 0.33, 2.3, 0.1,
];
/// ESST1A (UEL, VOS, then CONs).
const ESST1A_TYPICAL: [f64; 20] = [
    1.0, 1.0, 0.02, 0.1, -0.1, 0.5, 2.0, 0.0, 0.1, 200.0, 0.02, 6.0, -5.0, 5.0, -4.0, 0.0, 0.02,
    1.0, 0.0, 0.0,
];
/// HYGOV, MBASE/SBASE = 0.8.
const HYGOV_TYPICAL: [f64; 13] = [
    0.05, 0.1, 2.0, 0.05, 0.5, 0.2, 0.9, 0.2, 1.25, 1.2, 0.5, 0.08, 0.8,
];
/// GAST, MBASE/SBASE = 1.
const GAST_TYPICAL: [f64; 10] = [0.05, 0.4, 0.1, 3.0, 0.9, 2.0, 0.95, -0.05, 0.1, 1.0];

// ------------------------------------------------------------------------------------
// Linear references: transfer functions as polynomials (ascending powers of s).
// ------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
struct Poly(Vec<f64>);

impl Poly {
    fn c(v: &[f64]) -> Poly {
        Poly(v.to_vec())
    }
    /// 1 + s·t.
    fn lag(t: f64) -> Poly {
        Poly(vec![1.0, t])
    }
    fn mul(&self, o: &Poly) -> Poly {
        let mut r = vec![0.0; self.0.len() + o.0.len() - 1];
        for (i, a) in self.0.iter().enumerate() {
            for (j, b) in o.0.iter().enumerate() {
                r[i + j] += a * b;
            }
        }
        Poly(r)
    }
    fn add(&self, o: &Poly) -> Poly {
        let n = self.0.len().max(o.0.len());
        Poly(
            (0..n)
                .map(|i| self.0.get(i).unwrap_or(&0.0) + o.0.get(i).unwrap_or(&0.0))
                .collect(),
        )
    }
    fn scale(&self, k: f64) -> Poly {
        Poly(self.0.iter().map(|v| v * k).collect())
    }
    fn trimmed(&self) -> Vec<f64> {
        let mut v = self.0.clone();
        while v.len() > 1 && *v.last().unwrap() == 0.0 {
            v.pop();
        }
        v
    }
}

/// The controllable canonical realisation of N(s)/D(s) (deg N ≤ deg D).
fn realise(num: &Poly, den: &Poly) -> Lti {
    let d = den.trimmed();
    let n = d.len() - 1;
    let lead = d[n];
    let a: Vec<f64> = d.iter().map(|v| v / lead).collect();
    let mut b: Vec<f64> = num.trimmed().iter().map(|v| v / lead).collect();
    assert!(b.len() <= n + 1, "improper");
    b.resize(n + 1, 0.0);
    let mut am = DMatrix::zeros(n, n);
    for i in 0..n.saturating_sub(1) {
        am[(i, i + 1)] = 1.0;
    }
    for j in 0..n {
        am[(n - 1, j)] = -a[j];
    }
    let mut bm = DMatrix::zeros(n, 1);
    bm[(n - 1, 0)] = 1.0;
    let mut cm = DMatrix::zeros(1, n);
    for j in 0..n {
        cm[(0, j)] = b[j] - b[n] * a[j];
    }
    Lti {
        a: am,
        b: bm,
        c: cm,
        d: DMatrix::from_element(1, 1, b[n]),
    }
}

/// Run `dev` from its equilibrium under the input steps and compare its output's
/// deviation with the linear system's response to the input deviations (steps of one
/// scalar `du`, applied through `apply`); returns the largest error.
fn linear_case(
    name: &str,
    (dev, x0): (&DeviceModel, &[f64]),
    u0: DeviceInput<f64>,
    apply: fn(DeviceInput<f64>, f64) -> DeviceInput<f64>,
    lti: &Lti,
    steps: &[(f64, f64)],
    t_end: f64,
) -> f64 {
    let modes = vec![LimitState::Free; dev.n_limits()];
    let out0 = dev.output(x0, &u0, &modes);
    let mut sig = Signal::new();
    if steps[0].0 > 0.0 {
        sig = sig.then(0.0, move |_| u0);
    }
    for &(t0, du) in steps {
        sig = sig.then(t0, move |_| apply(u0, du));
    }
    let run = simulate(dev, x0, &sig, t_end);
    assert!(run.switches.is_empty(), "{name}: a limit was reached");
    let n = lti.a.nrows();
    let mut lin = vec![(0.0, DVector::from_element(1, 0.0))];
    lin.extend(
        steps
            .iter()
            .map(|&(t, du)| (t, DVector::from_element(1, du))),
    );
    let mut err: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for (i, &t) in run.t.iter().enumerate() {
        let (_, y) = lti.at(&DVector::zeros(n), &lin, t);
        err = err.max((run.out[i] - out0 - y[0]).abs());
        scale = scale.max(y[0].abs());
    }
    report(name, &[("output", err), ("response peak", scale)]);
    assert!(
        scale > 1e-3,
        "{name}: the response is too small to test anything"
    );
    assert!(err < 1e-7, "{name}: error {err:e}");
    err
}

/// ΔEfd/ΔVt of a DC exciter: −S·G/(1 + G·H), S = 1/(1 + sTR), G = KA(1 + sTC)/((1 + sTB)
/// (1 + sTA)(KE + sTE)), H = sKF/(1 + sTF1) (no saturation; limits not reached).
fn dc_tf(v: &[f64; 16]) -> Lti {
    let [tr, ka, ta, tb, tc, _, _, ke, te, kf, tf, ..] = *v;
    let ng = Poly::lag(tc).scale(ka);
    let dg = Poly::lag(tb).mul(&Poly::lag(ta)).mul(&Poly::c(&[ke, te]));
    let (nh, dh) = (Poly::c(&[0.0, kf]), Poly::lag(tf));
    let num = ng.mul(&dh).scale(-1.0);
    let den = Poly::lag(tr).mul(&dg.mul(&dh).add(&ng.mul(&nh)));
    realise(&num, &den)
}

fn vt_step(u: DeviceInput<f64>, du: f64) -> DeviceInput<f64> {
    DeviceInput {
        v_t: u.v_t + du,
        ..u
    }
}
fn dw_step(u: DeviceInput<f64>, du: f64) -> DeviceInput<f64> {
    DeviceInput {
        dw: u.dw + du * OMEGA0,
        ..u
    }
}
fn vs_step(u: DeviceInput<f64>, du: f64) -> DeviceInput<f64> {
    DeviceInput {
        v_s: u.v_s + du,
        ..u
    }
}
fn pe_step(u: DeviceInput<f64>, du: f64) -> DeviceInput<f64> {
    DeviceInput {
        p_e: u.p_e + du,
        ..u
    }
}

#[test]
fn dc_exciters_linear_response_matches_the_transfer_function() {
    // IEEEX1 with NPCC's data, no saturation, a sensor and a lead-lag; EXDC2 with
    // Kundur's. Small Vt steps (the regulator stays inside its limits).
    let mut ieeex1 = IEEEX1_NPCC;
    ieeex1[0] = 0.02; // TR
    ieeex1[3] = 1.0; // TB
    ieeex1[4] = 0.5; // TC
    ieeex1[13] = 0.0; // SE(E1) = 0: no saturation
    let mut esdc1a = ESDC1A_TYPICAL;
    esdc1a[7] = 0.4; // KE (KE = 0 computes it from the saturation)
    esdc1a[13] = 0.0; // no saturation
    // IEEET1: DC1 without the lead-lag; its 14 values, and the 16 of the DC layout.
    let t1 = IEEET1_TYPICAL;
    let ieeet1_16 = [
        0.02, t1[1], t1[2], 0.0, 0.0, t1[3], t1[4], t1[5], t1[6], t1[7], t1[8], 0.0, 0.0, 0.0, 0.0,
        0.0,
    ];
    let mut ieeet1 = t1.to_vec();
    ieeet1[0] = 0.02; // TR
    ieeet1[11] = 0.0; // no saturation
    for (model, v, table, efd0, vt0) in [
        ("IEEEX1", ieeex1, ieeex1.to_vec(), 2.2, 1.0),
        ("EXDC2", EXDC2_KUNDUR, EXDC2_KUNDUR.to_vec(), 1.8, 1.03),
        ("ESDC1A", esdc1a, esdc1a.to_vec(), 2.0, 1.0),
        ("IEEET1", ieeet1_16, ieeet1, 2.5, 1.0),
    ] {
        let (d, x0) = dev(model, &table)
            .initialize("G1", &eq(efd0, vt0, 0.0))
            .unwrap();
        let lti = dc_tf(&v);
        let steps = [(0.1, -0.0004), (2.0, 0.0003)];
        linear_case(
            model,
            (&d, &x0),
            inp(vt0, 0.0, 0.0, 0.0),
            vt_step,
            &lti,
            &steps,
            6.0,
        );
    }
}

#[test]
fn exst1_linear_response_matches_the_transfer_function() {
    // ΔEfd/ΔVt = −S·G/(1 + G·H), G = KA(1 + sTC)/((1 + sTB)(1 + sTA)), H = sKF/(1 + sTF).
    let mut v = EXST1_CASE;
    v[1] = 0.5; // VIMAX: no clamp
    v[2] = -0.5;
    v[3] = 0.05; // TC
    let [tr, _, _, tc, tb, ka, ta, _, _, _, kf, tf] = v;
    let ng = Poly::lag(tc).scale(ka);
    let dg = Poly::lag(tb).mul(&Poly::lag(ta));
    let (nh, dh) = (Poly::c(&[0.0, kf]), Poly::lag(tf));
    let lti = realise(
        &ng.mul(&dh).scale(-1.0),
        &Poly::lag(tr).mul(&dg.mul(&dh).add(&ng.mul(&nh))),
    );
    let (d, x0) = dev("EXST1", &v)
        .initialize("G1", &eq(1.6, 1.02, 0.0))
        .unwrap();
    let steps = [(0.1, -0.01), (1.0, 0.004)];
    linear_case(
        "EXST1",
        (&d, &x0),
        inp(1.02, 0.0, 0.0, 0.0),
        vt_step,
        &lti,
        &steps,
        3.0,
    );
}

#[test]
fn esst1a_linear_response_matches_the_transfer_function() {
    // ΔEfd/ΔVt = −S·G/(1 + G·H), G = KA(1 + sTC)(1 + sTC1)/((1 + sTB)(1 + sTB1)(1 + sTA)),
    // H = sKF/(1 + sTF).
    let mut v = ESST1A_TYPICAL;
    v[3] = 0.5; // VIMAX: no clamp
    v[4] = -0.5;
    v[7] = 0.05; // TC1
    let (tr, tc, tb, tc1, tb1, ka, ta, kf, tf) =
        (v[2], v[5], v[6], v[7], v[8], v[9], v[10], v[16], v[17]);
    let ng = Poly::lag(tc).mul(&Poly::lag(tc1)).scale(ka);
    let dg = Poly::lag(tb).mul(&Poly::lag(tb1)).mul(&Poly::lag(ta));
    let (nh, dh) = (Poly::c(&[0.0, kf]), Poly::lag(tf));
    let lti = realise(
        &ng.mul(&dh).scale(-1.0),
        &Poly::lag(tr).mul(&dg.mul(&dh).add(&ng.mul(&nh))),
    );
    let (d, x0) = dev("ESST1A", &v)
        .initialize("G1", &eq(1.8, 1.0, 0.0))
        .unwrap();
    let steps = [(0.1, -0.002), (1.0, 0.001)];
    linear_case(
        "ESST1A",
        (&d, &x0),
        inp(1.0, 0.0, 0.0, 0.0),
        vt_step,
        &lti,
        &steps,
        3.0,
    );
    // VOS = 2: Vs enters at the regulator output, ΔEfd/ΔVs = 1/(1 + G·H).
    v[1] = 2.0;
    let lti = realise(&dg.mul(&dh), &dg.mul(&dh).add(&ng.mul(&nh)));
    let (d, x0) = dev("ESST1A", &v)
        .initialize("G1", &eq(1.8, 1.0, 0.0))
        .unwrap();
    let steps = [(0.1, 0.05), (1.0, -0.02)];
    linear_case(
        "ESST1A (VOS = 2, Vs)",
        (&d, &x0),
        inp(1.0, 0.0, 0.0, 0.0),
        vs_step,
        &lti,
        &steps,
        3.0,
    );
}

#[test]
fn gast_linear_response_matches_the_transfer_function() {
    // ΔPm/Δω_dev = −ratio·[1/(R(1 + sT1)(1 + sT2)) + Dturb] (temperature limit not in
    // force).
    let v = GAST_TYPICAL;
    let (r, t1, t2, dturb, ratio) = (v[0], v[1], v[2], v[8], v[9]);
    let den = Poly::lag(t1).mul(&Poly::lag(t2));
    let num = Poly::c(&[1.0 / r]).add(&den.scale(dturb)).scale(-ratio);
    let (d, x0) = dev("GAST", &v)
        .initialize("G1", &eq(0.0, 1.0, 0.6))
        .unwrap();
    let steps = [(0.1, -0.001), (3.0, 0.0005)];
    linear_case(
        "GAST",
        (&d, &x0),
        inp(1.0, 0.0, 0.0, 0.6),
        dw_step,
        &realise(&num, &den),
        &steps,
        8.0,
    );
}

#[test]
fn ieeeg1_linear_response_matches_the_transfer_function() {
    // ΔPm/Δω_dev = −ratio·K(1 + sT2)/((1 + sT1)(1 + sT3)) · Σ_i K_i Π_{j ≤ i} 1/(1 + sT_j),
    // with T2, T5, T6 made non-zero to exercise every block.
    let mut v = IEEEG1_IEEE14;
    v[4] = 0.05; // T2
    v[13] = 0.3; // T5
    v[14] = 0.2; // K3
    v[16] = 0.5; // T6
    v[17] = 0.3; // K5
    v[20] = 0.5; // K7
    let (k, t1, t2, t3, ratio) = (v[2], v[3], v[4], v[5], v[22]);
    let stages = [
        (v[10], v[11]),
        (v[13], v[14]),
        (v[16], v[17]),
        (v[19], v[20]),
    ];
    // Σ K_i / Π_{j ≤ i}(1 + sT_j) over the common denominator Π_j (1 + sT_j).
    let all = stages
        .iter()
        .fold(Poly::c(&[1.0]), |p, s| p.mul(&Poly::lag(s.0)));
    let mut num = Poly::c(&[0.0]);
    for i in 0..4 {
        let rest = stages[i + 1..]
            .iter()
            .fold(Poly::c(&[1.0]), |p, s| p.mul(&Poly::lag(s.0)));
        num = num.add(&rest.scale(stages[i].1));
    }
    let lti = realise(
        &num.mul(&Poly::lag(t2)).scale(-ratio * k),
        &all.mul(&Poly::lag(t1)).mul(&Poly::lag(t3)),
    );
    let (d, x0) = dev("IEEEG1", &v)
        .initialize("G1", &eq(0.0, 1.0, 0.42))
        .unwrap();
    // Speed steps of 1e-3 pu: gate demand 0.02 pu, rate below UO.
    let steps = [(0.1, -0.001), (4.0, 0.0005)];
    linear_case(
        "IEEEG1",
        (&d, &x0),
        inp(1.0, 0.0, 0.0, 0.42),
        dw_step,
        &lti,
        &steps,
        12.0,
    );
}

#[test]
fn stabilizers_linear_response_matches_the_transfer_function() {
    // IEEEST: (1 + A5 s + A6 s²)/((1 + A1 s + A2 s²)(1 + A3 s + A4 s²)) · LL1 · LL2 ·
    // KS·sT5/(1 + sT6), speed input.
    let v = IEEEST_FILTER;
    let (a, t, ks) = (&v[2..8], &v[8..14], v[14]);
    let num = Poly::c(&[1.0, a[4], a[5]])
        .mul(&Poly::lag(t[0]))
        .mul(&Poly::lag(t[2]))
        .mul(&Poly::c(&[0.0, ks * t[4]]));
    let den = Poly::c(&[1.0, a[0], a[1]])
        .mul(&Poly::c(&[1.0, a[2], a[3]]))
        .mul(&Poly::lag(t[1]))
        .mul(&Poly::lag(t[3]))
        .mul(&Poly::lag(t[5]));
    let (d, x0) = dev("IEEEST", &v)
        .initialize("G1", &eq(0.0, 1.0, 0.5))
        .unwrap();
    let steps = [(0.1, 0.0005), (0.6, -0.0008)];
    let e1 = linear_case(
        "IEEEST (filter, speed)",
        (&d, &x0),
        inp(1.0, 0.0, 0.0, 0.5),
        dw_step,
        &realise(&num, &den),
        &steps,
        3.0,
    );
    // ST2CUT: [K1/(1 + sT1)·u1 + K2/(1 + sT2)·u2]·sT3/(1 + sT4)·LL5·LL7·LL9, each input
    // alone.
    let v = ST2CUT_CASE;
    let t = &v[6..16];
    let chain_num = Poly::c(&[0.0, t[2]])
        .mul(&Poly::lag(t[4]))
        .mul(&Poly::lag(t[6]))
        .mul(&Poly::lag(t[8]));
    let chain_den = Poly::lag(t[3])
        .mul(&Poly::lag(t[5]))
        .mul(&Poly::lag(t[7]))
        .mul(&Poly::lag(t[9]));
    let (d, x0) = dev("ST2CUT", &v)
        .initialize("G1", &eq(0.0, 1.02, 0.6))
        .unwrap();
    let u0 = inp(1.02, 0.0, 0.0, 0.6);
    let speed = realise(&chain_num.scale(v[4]), &chain_den.mul(&Poly::lag(t[0])));
    let e2 = linear_case(
        "ST2CUT (speed)",
        (&d, &x0),
        u0,
        dw_step,
        &speed,
        &[(0.1, 3e-5), (1.0, -5e-5)],
        3.0,
    );
    // Pe on the machine base: Pe_sys/0.8.
    let power = realise(
        &chain_num.scale(v[5] / v[20]),
        &chain_den.mul(&Poly::lag(t[1])),
    );
    let e3 = linear_case(
        "ST2CUT (power)",
        (&d, &x0),
        u0,
        pe_step,
        &power,
        &[(0.1, 0.005), (1.0, -0.003)],
        3.0,
    );
    assert!(e1.max(e2).max(e3) < 1e-7);
}

// ------------------------------------------------------------------------------------
// Nonlinear references (scipy).
// ------------------------------------------------------------------------------------

struct Reference {
    switches: Vec<(f64, usize, LimitState, LimitState)>,
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn mode(s: &str) -> LimitState {
    match s {
        "free" => LimitState::Free,
        "upper" => LimitState::AtUpper,
        "lower" => LimitState::AtLower,
        m => panic!("mode {m}"),
    }
}

fn reference(name: &str) -> Reference {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/reference/devices")
        .join(format!("{name}.csv"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let mut r = Reference {
        switches: Vec::new(),
        columns: Vec::new(),
        rows: Vec::new(),
    };
    for line in text.lines() {
        if let Some(s) = line.strip_prefix("# switch,") {
            let f: Vec<&str> = s.split(',').collect();
            r.switches.push((
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                mode(f[2]),
                mode(f[3]),
            ));
        } else if line.starts_with('#') {
            continue;
        } else if r.columns.is_empty() {
            r.columns = line.split(',').map(String::from).collect();
        } else {
            r.rows
                .push(line.split(',').map(|v| v.parse().unwrap()).collect());
        }
    }
    r
}

/// Run `data` from its equilibrium under `sig` and compare with the reference `name`:
/// the switchings (sequence and instants), the inputs, the output and every state the
/// reference names like the device. Returns (output error, state error, switch error).
fn reference_case(name: &str, data: DeviceData, e: Equilibrium, sig: Signal) -> [f64; 3] {
    let r = reference(name);
    let (d, x0) = data.initialize("G1", &e).unwrap();
    let t_end = r.rows.last().unwrap()[0];
    let run = simulate(&d, &x0, &sig, t_end);
    // Switchings.
    assert_eq!(
        run.switches.len(),
        r.switches.len(),
        "{name}: switchings {:?}, reference {:?}",
        run.switches,
        r.switches
    );
    let mut e_sw: f64 = 0.0;
    for (g, w) in run.switches.iter().zip(&r.switches) {
        assert_eq!(
            (g.limit, g.from, g.to),
            (w.1, w.2, w.3),
            "{name}: {g:?} vs {w:?}"
        );
        e_sw = e_sw.max((g.t - w.0).abs());
    }
    // Samples.
    let col = |c: &str| r.columns.iter().position(|n| n == c);
    let states: Vec<(usize, usize)> = d
        .states()
        .iter()
        .enumerate()
        .filter_map(|(i, s)| col(s.name).map(|c| (i, c)))
        .collect();
    let (mut e_out, mut e_x) = (0.0f64, 0.0f64);
    let mut k = 0;
    for row in &r.rows {
        let t = row[0];
        while k + 1 < run.t.len() && run.t[k] < t - 1e-9 {
            k += 1;
        }
        // The last record at t (right-continuous at the input's jumps and switchings).
        while k + 1 < run.t.len() && (run.t[k + 1] - t).abs() < 1e-9 {
            k += 1;
        }
        assert!((run.t[k] - t).abs() < 1e-9, "{name}: no record at t = {t}");
        let u = input_at(&sig, t);
        for (c, v) in [("vt", u.v_t), ("dw", u.dw), ("pe", u.p_e)] {
            let want = row[col(c).unwrap()];
            assert!(
                (v - want).abs() < 1e-12,
                "{name}: input {c} at t = {t}: {v} vs {want}"
            );
        }
        e_out = e_out.max((run.out[k] - row[col("out").unwrap()]).abs());
        for &(i, c) in &states {
            e_x = e_x.max((run.x[k][i] - row[c]).abs());
        }
    }
    report(
        name,
        &[
            ("output", e_out),
            ("states", e_x),
            ("t_switch", e_sw),
            ("switchings", r.switches.len() as f64),
            ("states compared", states.len() as f64),
        ],
    );
    assert!(
        e_out < TOL_REF && e_x < TOL_REF,
        "{name}: errors {e_out:e}, {e_x:e}"
    );
    assert!(
        e_sw < TOL_REF_SWITCH,
        "{name}: switching instants off by {e_sw:e} s"
    );
    [e_out, e_x, e_sw]
}

/// Vt = vt0 + amp·sin(2π f (t − t0)) with its rate.
fn vt_sine(t0: f64, vt0: f64, amp: f64, f: f64) -> impl Fn(f64) -> DeviceInput<f64> {
    let w = 2.0 * std::f64::consts::PI * f;
    move |t| {
        inp(
            vt0 + amp * (w * (t - t0)).sin(),
            amp * w * (w * (t - t0)).cos(),
            0.0,
            0.0,
        )
    }
}

#[test]
fn exdc2_with_moving_limits_matches_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.03, 0.0, 0.0))
        .then(0.1, konst(0.6, 0.0, 0.0))
        .then(0.6, vt_sine(0.6, 0.95, 0.25, 1.0));
    let d = dev("EXDC2", &EXDC2_KUNDUR);
    reference_case("exdc2_kundur", d, eq(1.8, 1.03, 0.0), sig);
}

#[test]
fn ieeex1_with_saturation_and_limits_matches_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.1, konst(0.85, 0.0, 0.0))
        .then(1.5, konst(1.08, 0.0, 0.0))
        .then(3.0, konst(1.0, 0.0, 0.0));
    let d = dev("IEEEX1", &IEEEX1_NPCC);
    reference_case("ieeex1_npcc", d, eq(2.2, 1.0, 0.0), sig);
}

#[test]
fn exst1_clamps_match_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.02, 0.0, 0.0))
        .then(0.1, konst(0.8, 0.0, 0.0))
        .then(0.5, vt_sine(0.5, 1.1, 0.05, 2.0))
        .then(1.5, konst(1.0, 0.0, 0.0));
    let d = dev("EXST1", &EXST1_CASE);
    reference_case("exst1_ieee14", d, eq(1.6, 1.02, 0.0), sig);
}

#[test]
fn esst3a_limits_match_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.03, 0.0, 0.0))
        .then(0.1, konst(0.7, 0.0, 0.0))
        .then(4.0, konst(1.5, 0.0, 0.0))
        .then(8.0, konst(1.03, 0.0, 0.0));
    let d = dev("ESST3A", &ESST3A_CASE);
    reference_case("esst3a_ieee14", d, eq(2.0, 1.03, 0.0), sig);
    // With a regulator lag TA = 0.05 s (VR a non-windup state), VRMAX = 3, VRMIN = −2.
    let mut v = ESST3A_CASE;
    v[7] = 0.05;
    v[8] = 3.0;
    v[9] = -2.0;
    let sig = Signal::new()
        .then(0.0, konst(1.03, 0.0, 0.0))
        .then(0.1, konst(0.7, 0.0, 0.0))
        .then(4.0, konst(1.5, 0.0, 0.0))
        .then(8.0, konst(1.03, 0.0, 0.0));
    reference_case("esst3a_lag", dev("ESST3A", &v), eq(2.0, 1.03, 0.0), sig);
}

#[test]
fn ieeeg1_rate_and_gate_limits_match_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.2, konst(1.0, -0.02 * OMEGA0, 0.0))
        .then(3.0, konst(1.0, 0.05 * OMEGA0, 0.0))
        .then(5.0, konst(1.0, 0.0, 0.0));
    let d = dev("IEEEG1", &IEEEG1_IEEE14);
    reference_case("ieeeg1_ieee14", d, eq(0.0, 1.0, 0.42), sig);
}

#[test]
fn ieeest_clamp_filter_and_cut_match_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.4))
        .then(0.2, konst(1.0, 0.0, 0.7))
        .then(6.0, konst(1.0, 0.0, 0.3));
    let d = dev("IEEEST", &IEEEST_IEEE14);
    reference_case("ieeest_ieee14", d, eq(0.0, 1.0, 0.4), sig);

    let w = 2.0 * std::f64::consts::PI * 1.2;
    let dwf = move |vt: f64| move |t: f64| inp(vt, 0.0, 0.02 * OMEGA0 * (w * (t - 0.1)).sin(), 0.0);
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.1, dwf(1.0))
        .then(1.5, dwf(1.15))
        .then(2.0, dwf(1.0));
    let d = dev("IEEEST", &IEEEST_FILTER);
    reference_case("ieeest_filter_cut", d, eq(0.0, 1.0, 0.0), sig);
}

#[test]
fn st2cut_clamp_and_relative_cut_match_the_reference_integration() {
    let w = 2.0 * std::f64::consts::PI * 0.8;
    let st = move |vt: f64, pe: f64| {
        move |t: f64| inp(vt, 0.0, 0.002 * OMEGA0 * (w * (t - 0.1)).sin(), pe)
    };
    let sig = Signal::new()
        .then(0.0, konst(1.02, 0.0, 0.6))
        .then(0.1, st(1.02, 0.6))
        .then(1.0, st(1.02, 0.75))
        .then(2.0, st(0.9, 0.75))
        .then(2.5, st(1.02, 0.75));
    let d = dev("ST2CUT", &ST2CUT_CASE);
    reference_case("st2cut_ieee14", d, eq(0.0, 1.02, 0.6), sig);
}

#[test]
fn esst3a_power_source_and_rectifier_curve_match_their_closed_forms() {
    use excite_sim::device::Device;
    use excite_sim::device::esst3a::{Esst3a, Esst3aParams, fex};
    let p = Esst3aParams {
        k_i: 0.435,
        x_l: 0.0098,
        ..Esst3a::from_table("G1", &ESST3A_CASE).unwrap()
    };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/reference/devices/esst3a_source.csv");
    let text = std::fs::read_to_string(path).unwrap();
    let mut err: f64 = 0.0;
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let ve = Esst3a::source_voltage(&p, (v[0], v[1]), (v[2], v[3]));
        err = err.max((ve - v[4]).abs());
    }
    report("ESST3A VE", &[("error", err)]);
    assert!(err < 1e-13);
    // FEX(IN): 1 − 0.577·IN, √(0.75 − IN²), 1.732·(1 − IN), 0.
    for (i_n, want) in [
        (-0.1, 1.0),
        (0.2, 1.0 - 0.577 * 0.2),
        (0.5, 0.5f64.sqrt()),
        (0.9, 1.732 * 0.1),
        (1.2, 0.0),
    ] {
        assert!((fex(i_n) - want).abs() < 1e-15, "FEX({i_n})");
    }
}

#[test]
fn ieeet1_and_esdc1a_match_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.1, konst(0.9, 0.0, 0.0))
        .then(1.0, konst(1.05, 0.0, 0.0))
        .then(2.0, konst(1.0, 0.0, 0.0));
    let d = dev("IEEET1", &IEEET1_TYPICAL);
    reference_case("ieeet1_typical", d, eq(2.5, 1.0, 0.0), sig);
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.1, konst(0.9, 0.0, 0.0))
        .then(2.0, konst(1.1, 0.0, 0.0))
        .then(4.0, konst(1.0, 0.0, 0.0));
    let d = dev("ESDC1A", &ESDC1A_TYPICAL);
    reference_case("esdc1a_typical", d, eq(2.0, 1.0, 0.0), sig);
}

#[test]
fn esst1a_limits_match_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.1, konst(0.85, 0.0, 0.0))
        .then(1.5, konst(1.1, 0.0, 0.0))
        .then(3.0, konst(1.0, 0.0, 0.0));
    let d = dev("ESST1A", &ESST1A_TYPICAL);
    reference_case("esst1a_typical", d, eq(1.8, 1.0, 0.0), sig);
}

#[test]
fn hygov_and_gast_limits_match_the_reference_integration() {
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.5, konst(1.0, -0.01 * OMEGA0, 0.0))
        .then(15.0, konst(1.0, -0.02 * OMEGA0, 0.0))
        .then(30.0, konst(1.0, 0.03 * OMEGA0, 0.0))
        .then(40.0, konst(1.0, 0.0, 0.0));
    let d = dev("HYGOV", &HYGOV_TYPICAL);
    reference_case("hygov_typical", d, eq(0.0, 1.0, 0.5), sig);
    let sig = Signal::new()
        .then(0.0, konst(1.0, 0.0, 0.0))
        .then(0.5, konst(1.0, -0.02 * OMEGA0, 0.0))
        .then(15.0, konst(1.0, 0.05 * OMEGA0, 0.0))
        .then(20.0, konst(1.0, 0.0, 0.0));
    let d = dev("GAST", &GAST_TYPICAL);
    reference_case("gast_typical", d, eq(0.0, 1.0, 0.6), sig);
}

// ------------------------------------------------------------------------------------
// ANDES's DYR data: every record of these models converts and initialises.
// ------------------------------------------------------------------------------------

fn andes(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/psse/andes")
        .join(file)
}

/// The machine's equilibrium from the RAW's solved power flow: Vt, Pm0 = Pg and the
/// steady-state field voltage of the DYR's machine record (Efd = Vq + Xd·Id, unsaturated,
/// on MBASE, with the rotor's q axis along V + jXq·I).
fn raw_equilibrium(raw: &RawCase, machine: &DyrRecord, mbase: f64, k_gen: usize) -> Equilibrium {
    use excite_grid::Complex64 as C;
    let net = &raw.network;
    let g = &net.gens[k_gen];
    let bus = net.buses.iter().find(|b| b.id == g.bus).unwrap();
    let v = C::from_polar(bus.vm, bus.va_deg.to_radians());
    let s = C::new(g.pg, g.qg) / mbase;
    let i = (s / v).conj();
    let (xd, xq) = match (machine.param("Xd"), machine.param("Xq")) {
        (Some(xd), Some(xq)) => (xd, xq),
        _ => (0.0, 0.0), // GENCLS: no field
    };
    let e = v + C::new(0.0, xq) * i;
    let rot = C::from_polar(1.0, -(e.arg() - std::f64::consts::FRAC_PI_2));
    let (vdq, idq) = (v * rot, i * rot);
    Equilibrium {
        efd: vdq.im + xd * idq.re,
        v_t: bus.vm,
        p_m: g.pg / net.base_mva,
        omega0: 2.0 * std::f64::consts::PI * raw.frequency_hz,
        efd_limits: (-5.0, 5.0),
    }
}

#[test]
fn andes_dyr_records_convert_and_initialise_at_rest() {
    let models = [
        "EXDC2", "IEEEX1", "EXST1", "ESST3A", "IEEEG1", "IEEEST", "ST2CUT", "TGOV1", "ESDC2A",
        "SEXS",
    ];
    let mut counts = std::collections::BTreeMap::<String, (usize, usize)>::new();
    let mut worst: f64 = 0.0;
    for (raw, dyr) in [
        ("kundur.raw", "kundur_full.dyr"),
        ("ieee14.raw", "ieee14.dyr"),
        ("npcc.raw", "npcc_full.dyr"),
        ("wecc.raw", "wecc_full.dyr"),
    ] {
        let raw = RawCase::from_file(&andes(raw)).unwrap();
        let records = read_dyr(&andes(dyr)).unwrap();
        for rec in records
            .iter()
            .filter(|r| models.contains(&r.model.as_str()))
        {
            let name = rec.machine();
            let k_gen = raw
                .machines
                .iter()
                .position(|m| m.name == name)
                .unwrap_or_else(|| panic!("{dyr}: no RAW machine {name}"));
            let mbase = raw.machines[k_gen].mbase;
            let machine = records
                .iter()
                .find(|r| r.machine() == name && r.model.starts_with("GEN"))
                .unwrap();
            let e = raw_equilibrium(&raw, machine, mbase, k_gen);
            let data = device_from_dyr(rec, mbase, raw.network.base_mva)
                .expect("a registered model")
                .unwrap_or_else(|err| panic!("{dyr} line {}: {err}", rec.line));
            let c = counts.entry(rec.model.clone()).or_default();
            c.0 += 1;
            let (d, x0) = match data.initialize(&name, &e) {
                Ok(v) => v,
                Err(err) => {
                    // Only ESST3A's terminal-current terms are refused (no input yet).
                    let msg = err.to_string();
                    assert!(
                        rec.model == "ESST3A" && msg.contains("`KI`"),
                        "{dyr} line {}: {msg}",
                        rec.line
                    );
                    continue;
                }
            };
            c.1 += 1;
            let u = inp(e.v_t, 0.0, 0.0, e.p_m);
            let modes = vec![LimitState::Free; d.n_limits()];
            let mut dx = vec![0.0; x0.len()];
            d.derivatives(&x0, &u, &modes, &mut dx);
            let m = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            worst = worst.max(m);
            assert!(m < 1e-8, "{dyr} line {}: derivatives {dx:?}", rec.line);
            let out = d.output(&x0, &u, &modes);
            let want = match d.role() {
                excite_sim::device::Role::Exciter => e.efd,
                excite_sim::device::Role::Governor => e.p_m,
                excite_sim::device::Role::Stabilizer => 0.0,
            };
            assert!(
                (out - want).abs() < 1e-12,
                "{dyr} line {}: output {out}",
                rec.line
            );
            for j in 0..d.n_limits() {
                let lim = d.limiter(j, &x0, &u, &modes);
                assert_eq!(
                    lim.settled(LimitState::Free),
                    LimitState::Free,
                    "{dyr} {name}"
                );
            }
        }
    }
    println!("records (converted, initialised): {counts:?}; largest |dx/dt| {worst:e}");
    for m in &models[..9] {
        assert!(counts.contains_key(*m), "no {m} record in the ANDES cases");
    }
}

#[test]
fn test_data_initialise_at_rest() {
    // Every data set of this file: derivatives below 1e-8 (measured: 1e-13), the output the
    // equilibrium's, every limit free.
    let cases: [(&str, &[f64], Equilibrium); 15] = [
        ("EXDC2", &EXDC2_KUNDUR, eq(1.8, 1.03, 0.0)),
        ("ESDC2A", &EXDC2_KUNDUR, eq(1.8, 1.03, 0.0)),
        ("IEEEX1", &IEEEX1_NPCC, eq(2.2, 1.0, 0.0)),
        ("IEEET1", &IEEET1_TYPICAL, eq(2.5, 1.0, 0.0)),
        ("ESDC1A", &ESDC1A_TYPICAL, eq(2.0, 1.0, 0.0)),
        ("EXST1", &EXST1_CASE, eq(1.6, 1.02, 0.0)),
        ("ESST1A", &ESST1A_TYPICAL, eq(1.8, 1.0, 0.0)),
        ("ESST3A", &ESST3A_CASE, eq(2.0, 1.03, 0.0)),
        ("IEEEG1", &IEEEG1_IEEE14, eq(0.0, 1.0, 0.42)),
        ("HYGOV", &HYGOV_TYPICAL, eq(0.0, 1.0, 0.5)),
        ("GAST", &GAST_TYPICAL, eq(0.0, 1.0, 0.6)),
        ("IEEEST", &IEEEST_IEEE14, eq(0.0, 1.0, 0.4)),
        ("IEEEST", &IEEEST_FILTER, eq(0.0, 1.0, 0.4)),
        ("ST2CUT", &ST2CUT_CASE, eq(0.0, 1.02, 0.6)),
        ("ST2CUT", &ST2CUT_CASE, eq(0.0, 0.95, 0.2)),
    ];
    let mut worst: f64 = 0.0;
    for (model, v, e) in cases {
        let (d, x0) = dev(model, v).initialize("G1", &e).unwrap();
        let u = inp(e.v_t, 0.0, 0.0, e.p_m);
        let modes = vec![LimitState::Free; d.n_limits()];
        let mut dx = vec![0.0; x0.len()];
        d.derivatives(&x0, &u, &modes, &mut dx);
        let m = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        worst = worst.max(m);
        assert!(m < 1e-8, "{model}: {dx:?}");
        let want = match d.role() {
            excite_sim::device::Role::Exciter => e.efd,
            excite_sim::device::Role::Governor => e.p_m,
            excite_sim::device::Role::Stabilizer => 0.0,
        };
        assert!((d.output(&x0, &u, &modes) - want).abs() < 1e-12, "{model}");
        for j in 0..d.n_limits() {
            let lim = d.limiter(j, &x0, &u, &modes);
            assert_eq!(
                lim.settled(LimitState::Free),
                LimitState::Free,
                "{model} limit {j}"
            );
        }
    }
    println!("largest |dx/dt| at rest: {worst:e}");
}

#[test]
fn dyr_records_convert_through_the_declared_names_and_bases() {
    use excite_grid::psse::parse_dyr;
    let text = "1 'TGOV1' 1 0.05 0.5 1.0 0.0 3.0 10.0 0.1 /\n\
                1 'IEEEST' 1 3 0 0 0 0 0 0 0 0 0 0 0.75 1 4.2 -2 0.1 -0.1 0 0 /\n\
                1 'GENCLS' 1 3.0 0.0 /\n";
    let recs = parse_dyr(text, "t.dyr").unwrap();
    // MBASE = 200 MVA on SBASE = 100: TGOV1's table is on the system base.
    let DeviceData::Tgov1(t) = device_from_dyr(&recs[0], 200.0, 100.0).unwrap().unwrap() else {
        panic!("TGOV1")
    };
    assert_eq!((t.r, t.v_max, t.v_min, t.dt), (0.025, 2.0, 0.0, 0.2));
    assert_eq!((t.t1, t.t2, t.t3), (0.5, 3.0, 10.0));
    let DeviceData::Ieeest(p) = device_from_dyr(&recs[1], 200.0, 100.0).unwrap().unwrap() else {
        panic!("IEEEST")
    };
    assert_eq!((p.ics, p.ks, p.t[3], p.base_ratio), (3.0, -2.0, 0.75, 2.0));
    assert!(
        device_from_dyr(&recs[2], 200.0, 100.0).is_none(),
        "a machine model"
    );
    // A bad value is refused naming the record's machine.
    let bad = parse_dyr("7 'TGOV1' 2 0.05 0.0 1.0 0.0 3.0 10.0 0.1 /", "t.dyr").unwrap();
    let msg = device_from_dyr(&bad[0], 100.0, 100.0)
        .unwrap()
        .unwrap_err()
        .to_string();
    assert!(msg.contains("G7-2") && msg.contains("`T1` = 0"), "{msg}");
}

// ------------------------------------------------------------------------------------
// In the plant: every model on a two-axis machine against an infinite bus.
// ------------------------------------------------------------------------------------

/// Each exciter with a governor and a stabilizer on G1 of the SMIB: at rest at the plant's
/// initial state, then through a 0.1 s fault to a completed run.
#[test]
fn every_model_runs_in_the_plant_from_rest_through_a_fault() {
    use excite_grid::Complex64;
    use excite_sim::{
        AvrOnly, IntegratorSettings, MachineKind, ModelOptions, PlantModel, SimSettings, SimStatus,
        Simulation,
    };
    let ieeeg1 = {
        let mut v = IEEEG1_IEEE14;
        v[22] = 1.0; // MBASE/SBASE: Pm0 = 0.75 pu within PMAX
        v
    };
    let exciters: [(&str, &[f64]); 10] = [
        ("EXDC2", &EXDC2_KUNDUR),
        ("ESDC2A", &EXDC2_KUNDUR),
        ("IEEEX1", &IEEEX1_NPCC),
        ("IEEET1", &IEEET1_TYPICAL),
        ("ESDC1A", &ESDC1A_TYPICAL),
        ("EXST1", &EXST1_CASE),
        ("ESST1A", &ESST1A_TYPICAL),
        ("ESST3A", &ESST3A_CASE),
        ("SEXS", &[0.1, 10.0, 100.0, 0.1, 0.0, 3.0]),
        ("EXDC2", &EXDC2_KUNDUR),
    ];
    let governors: [(&str, &[f64]); 3] = [
        ("IEEEG1", &ieeeg1),
        ("HYGOV", &HYGOV_TYPICAL),
        ("GAST", &GAST_TYPICAL),
    ];
    let stabilizers: [(&str, &[f64]); 2] = [("IEEEST", &IEEEST_IEEE14), ("ST2CUT", &ST2CUT_CASE)];
    let (xd1, xl, xd2) = (0.3, 0.4, 0.1);
    let j = |x: f64| common::c(0.0, -1.0 / x);
    let mut y = DMatrix::from_element(4, 4, common::c(0.0, 0.0));
    common::add(&mut y, 0, Some(2), j(xd1));
    common::add(&mut y, 1, Some(3), j(xd2));
    common::add(&mut y, 2, Some(3), j(xl));
    let e = [
        Complex64::from_polar(1.2, 30f64.to_radians()),
        common::c(1.0, 0.0),
    ];
    let op = common::operating_point(&y, 2, &[0, 1], &e);
    // Phase 1: a fault through a shunt admittance of −j5 pu at bus T1.
    let mut yf = y.clone();
    common::add(&mut yf, 2, None, common::c(0.0, -5.0));
    let phases = vec![
        common::phase(&y, 2, &[0, 1]),
        common::phase(&yf, 2, &[0, 1]),
    ];
    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-8,
            atol: 1e-8,
            h_max: 0.01,
        },
        output_dt: 0.01,
        stop_on_loss: false,
        ..SimSettings::default()
    };
    for (k, (ex, ev)) in exciters.iter().enumerate() {
        let (gov, gv) = governors[k % 3];
        let (pss, pv) = stabilizers[k % 2];
        let mut g1 = common::machine("G1", 5.0, xd1, None);
        g1.devices = vec![dev(ex, ev), dev(gov, gv), dev(pss, pv)];
        let machines = vec![g1, common::machine("G2", 1e12, xd2, None)];
        let options = ModelOptions {
            kind: MachineKind::TwoAxis,
            ..ModelOptions::default()
        };
        let label = format!("{ex} + {gov} + {pss}");
        let init = PlantModel::initialize(&machines, &options, phases.clone(), &op);
        if ["EXST1", "ESST1A", "ESST3A"].contains(ex) {
            // Their Efd is algebraic (a clamp, VB·VM): the plant keeps every exciter's
            // field voltage as a state (`Device::field_state`) and refuses them so far.
            let msg = init.expect_err(&label).to_string();
            assert!(msg.contains("field_state"), "{label}: {msg}");
            println!("{label}: refused by the plant: {msg}");
            continue;
        }
        let (model, x0) = init.unwrap_or_else(|e| panic!("{label}: {e}"));
        let mut dx = vec![0.0; x0.len()];
        model.rhs_generic(&x0, &[0.0, 0.0], &mut dx);
        let m = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(m < 1e-8, "{label}: |dx/dt| = {m:e} at rest");
        let sim = Simulation::new(
            model,
            x0,
            common::fault_schedule(0.5, 0.6),
            &settings,
            5.0,
            "fault",
        )
        .unwrap();
        let r = sim.run(&mut AvrOnly).unwrap();
        assert_eq!(r.summary.status, SimStatus::Completed, "{label}");
        let g = r.trajectory.machine("G1").unwrap();
        let last = r.trajectory.len() - 1;
        println!(
            "{label}: |dx/dt| at rest {m:.1e}; after the fault: δ {:.4} → {:.4} rad, \
             Vt {:.4} pu",
            g.delta[0], g.delta[last], g.vt[last]
        );
    }
}

// ------------------------------------------------------------------------------------
// Bad parameters.
// ------------------------------------------------------------------------------------

fn refusal(model: &str, values: &[f64], e: Equilibrium) -> String {
    let r = DeviceData::from_table(model, "G7", values)
        .expect("registered")
        .and_then(|d| d.initialize("G7", &e).map(|_| ()));
    r.expect_err(model).to_string()
}

#[test]
fn bad_parameters_are_refused_naming_the_parameter_and_value() {
    let e = eq(1.8, 1.0, 0.4);
    let with = |base: &[f64], i: usize, v: f64| {
        let mut x = base.to_vec();
        x[i] = v;
        x
    };
    let cases: Vec<(&str, Vec<f64>, &str)> = vec![
        ("EXDC2", with(&EXDC2_KUNDUR, 2, 0.0), "`TA` = 0"),
        ("EXDC2", with(&EXDC2_KUNDUR, 6, 6.0), "`VRMIN` = 6"),
        ("EXDC2", with(&EXDC2_KUNDUR, 11, 1.0), "`SWITCH` = 1"),
        ("IEEEX1", with(&IEEEX1_NPCC, 10, 0.0), "`TF1` = 0"),
        ("IEEEX1", with(&IEEEX1_NPCC, 15, 0.0), "`SE(E2)` = 0"),
        ("EXST1", with(&EXST1_CASE, 11, 0.0), "`TF` = 0"),
        ("EXST1", with(&EXST1_CASE, 9, 0.2), "`KC` = 0.2"),
        ("EXST1", with(&EXST1_CASE, 2, 0.5), "`VIMIN` = 0.5"),
        ("ESST3A", with(&ESST3A_CASE, 12, 0.435), "`KI` = 0.435"),
        ("ESST3A", with(&ESST3A_CASE, 18, 0.0), "`TM` = 0"),
        ("ESST3A", with(&ESST3A_CASE, 20, 100.0), "`VMMIN` = 100"),
        ("IEEEG1", with(&IEEEG1_IEEE14, 5, 0.0), "`T3` = 0"),
        ("IEEEG1", with(&IEEEG1_IEEE14, 9, 1.0), "`PMIN` = 1"),
        ("IEEEG1", with(&IEEEG1_IEEE14, 0, 5.0), "`JBUS` = 5"),
        (
            "IEEEG1",
            with(&with(&IEEEG1_IEEE14, 3, 0.0), 4, 0.3),
            "`T2` = 0.3",
        ),
        ("IEEEST", with(&IEEEST_IEEE14, 0, 2.0), "`ICS` = 2"),
        ("IEEEST", with(&IEEEST_IEEE14, 13, 0.0), "`T6` = 0"),
        ("IEEEST", with(&IEEEST_IEEE14, 7, 0.01), "`A6` = 0.01"),
        ("IEEEST", with(&IEEEST_IEEE14, 16, 0.05), "`LSMIN` = 0.05"),
        ("ST2CUT", with(&ST2CUT_CASE, 9, 0.0), "`T4` = 0"),
        ("ST2CUT", with(&ST2CUT_CASE, 1, 7.0), "`IB1` = 7"),
        ("ST2CUT", with(&ST2CUT_CASE, 20, 0.0), "`MBASE/SBASE` = 0"),
        ("IEEET1", with(&IEEET1_TYPICAL, 8, 0.0), "`TF` = 0"),
        ("IEEET1", with(&IEEET1_TYPICAL, 4, 8.0), "`VRMIN` = 8"),
        ("ESDC1A", with(&ESDC1A_TYPICAL, 8, 0.0), "`TE` = 0"),
        ("ESST1A", with(&ESST1A_TYPICAL, 1, 3.0), "`VOS` = 3"),
        ("ESST1A", with(&ESST1A_TYPICAL, 15, 0.1), "`KC` = 0.1"),
        ("ESST1A", with(&ESST1A_TYPICAL, 18, 2.0), "`KLR` = 2"),
        ("ESST1A", with(&ESST1A_TYPICAL, 12, 7.0), "`VAMIN` = 7"),
        ("HYGOV", with(&HYGOV_TYPICAL, 3, 0.0), "`Tf` = 0"),
        ("HYGOV", with(&HYGOV_TYPICAL, 7, 1.0), "`GMIN` = 1"),
        ("HYGOV", with(&HYGOV_TYPICAL, 1, 0.0), "`r` = 0"),
        ("GAST", with(&GAST_TYPICAL, 3, 0.0), "`T3` = 0"),
        ("GAST", with(&GAST_TYPICAL, 7, 1.0), "`VMIN` = 1"),
    ];
    for (model, v, want) in cases {
        let msg = refusal(model, &v, e);
        assert!(
            msg.contains(model) && msg.contains("G7") && msg.contains(want),
            "{model}: {msg} (expected {want})"
        );
        println!("{msg}");
    }
    // A lead without a lag.
    let v = with(&with(&IEEEX1_NPCC, 3, 0.0), 4, 0.5);
    assert!(refusal("IEEEX1", &v, e).contains("`TC` = 0.5"));
    // Operating points the limits exclude.
    let msg = refusal("IEEEX1", &IEEEX1_NPCC, eq(5.0, 1.0, 0.0));
    assert!(msg.contains("VR0") && msg.contains("IEEEX1"), "{msg}");
    let msg = refusal("IEEEG1", &IEEEG1_IEEE14, eq(0.0, 1.0, 0.9));
    assert!(msg.contains("GV0") && msg.contains("PMAX"), "{msg}");
    let msg = refusal("IEEEST", &IEEEST_FILTER, eq(0.0, 1.2, 0.0));
    assert!(msg.contains("Vt0") && msg.contains("VCU"), "{msg}");
    let msg = refusal("GAST", &GAST_TYPICAL, eq(0.0, 1.0, 0.92));
    assert!(msg.contains("AT") && msg.contains("GAST"), "{msg}");
    let msg = refusal("HYGOV", &HYGOV_TYPICAL, eq(0.0, 1.0, 0.9));
    assert!(msg.contains("GMAX") && msg.contains("HYGOV"), "{msg}");
}
