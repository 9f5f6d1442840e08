//! Device components (DC1A, TGOV1, PSS1A, SEXS, TYPE2) integrated alone as hybrid systems and checked
//! against independent solutions of their block diagrams, limits included.
//!
//! The harness (`harness/mod.rs`, shared with `psse_devices.rs`) integrates one device driven by prescribed inputs with classical RK4 on a
//! fixed grid (h = 10⁻⁴ s), evaluates every limit's guards after each step, locates a
//! crossing by bisection on a re-integration from the step start (to 10⁻¹² s), switches
//! with `Limiter::after_crossing` and resets a lag's state with `Limiter::switched`.
//! References never call the device code:
//! - TGOV1: exact exponentials, piecewise over the valve's modes (hit time in closed form);
//! - PSS1A: matrix exponential of a controllable canonical realisation of
//!   K·sTw(1 + sT1)(1 + sT3)/((1 + sTw)(1 + sT2)(1 + sT4)), the clamp applied to it;
//! - DC1A: matrix exponential of a state space in other coordinates (no saturation), and
//!   an adaptive Dormand–Prince 5(4) integration (tolerance 10⁻¹³) of an independently
//!   written right-hand side with the saturation constants of the data table and the
//!   regulator limit written as VR = VRMAX·Vt(t) while held, released when KA·y < VRMAX·Vt;
//! - SEXS: the closed-form solution of the lead-lag and the lag under a constant input
//!   from any initial state, piece by piece, with the field held at EMAX from the
//!   closed-form hit instant until the input drops.

use excite_sim::SimError;
use excite_sim::device::dc1a::{Dc1a, Dc1aParams};
use excite_sim::device::pss1a::{Pss1aParams, PssInput};
use excite_sim::device::sexs::SexsParams;
use excite_sim::device::tgov1::Tgov1Params;
use excite_sim::device::{Device, DeviceData, DeviceInput, DeviceModel, Equilibrium, LimitState};
use nalgebra::{DMatrix, DVector};

mod harness;
use harness::*;

// ------------------------------------------------------------------------------------
// TGOV1 against exact exponentials.
// ------------------------------------------------------------------------------------

/// G1's governor of the benchmark table (system base).
fn tgov_g1(dt: f64) -> Tgov1Params {
    Tgov1Params {
        r: 0.00417014178482,
        t1: 0.05,
        t2: 1.0,
        t3: 2.1,
        dt,
        v_min: 1.199,
        v_max: 12.5895,
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Valve {
    Free,
    Upper,
    Lower,
}

/// One interval of the exact solution: PV, XL at its start, Pd constant on it.
#[derive(Debug, Clone, Copy)]
struct TgovSeg {
    t0: f64,
    valve: Valve,
    pv0: f64,
    xl0: f64,
    pd: f64,
}

/// PV, XL after τ from (pv0, xl0): PV free toward Pd, or held at pv0 (a bound).
/// T1·PV' = Pd − PV, T3·XL' = PV − XL:
/// PV = Pd + (PV0 − Pd) e^{−τ/T1}, XL = Pd + c1 e^{−τ/T1} + (XL0 − Pd − c1) e^{−τ/T3},
/// c1 = (PV0 − Pd)·T1/(T1 − T3); held: XL = V + (XL0 − V) e^{−τ/T3}.
fn tgov_exact(p: &Tgov1Params, s: &TgovSeg, tau: f64) -> (f64, f64) {
    let e3 = (-tau / p.t3).exp();
    match s.valve {
        Valve::Free => {
            let e1 = (-tau / p.t1).exp();
            let c1 = (s.pv0 - s.pd) * p.t1 / (p.t1 - p.t3);
            (
                s.pd + (s.pv0 - s.pd) * e1,
                s.pd + c1 * e1 + (s.xl0 - s.pd - c1) * e3,
            )
        }
        _ => (s.pv0, s.pv0 + (s.xl0 - s.pv0) * e3),
    }
}

/// The exact hybrid solution for a piecewise-constant Δω (t_k, Δω_k) from PV = XL = Pm0:
/// its intervals and its switchings (the hit time −T1 ln((Pd − V)/(Pd − PV0)) in closed
/// form; a held valve is released when Pd returns inside the limits).
fn tgov_solution(
    p: &Tgov1Params,
    pm0: f64,
    dws: &[(f64, f64)],
    t_end: f64,
) -> (Vec<TgovSeg>, Vec<(f64, Valve, Valve)>) {
    let (mut pv, mut xl, mut valve) = (pm0, pm0, Valve::Free);
    let mut segs = Vec::new();
    let mut events = Vec::new();
    for (k, &(ta, dw)) in dws.iter().enumerate() {
        let tb = dws.get(k + 1).map_or(t_end, |s| s.0);
        let pd = pm0 - dw / OMEGA0 / p.r;
        let released = match valve {
            Valve::Upper => pd < p.v_max,
            Valve::Lower => pd > p.v_min,
            Valve::Free => false,
        };
        if released {
            events.push((ta, valve, Valve::Free));
            valve = Valve::Free;
        }
        let mut t = ta;
        loop {
            let seg = TgovSeg {
                t0: t,
                valve,
                pv0: pv,
                xl0: xl,
                pd,
            };
            let bound = if valve == Valve::Free && pd > p.v_max {
                Some((p.v_max, Valve::Upper))
            } else if valve == Valve::Free && pd < p.v_min {
                Some((p.v_min, Valve::Lower))
            } else {
                None
            };
            let hit = bound.map(|(v, m)| (-p.t1 * ((pd - v) / (pd - pv)).ln(), v, m));
            segs.push(seg);
            match hit {
                Some((tau, v, m)) if t + tau < tb => {
                    xl = tgov_exact(p, &seg, tau).1;
                    pv = v;
                    t += tau;
                    events.push((t, Valve::Free, m));
                    valve = m;
                }
                _ => {
                    (pv, xl) = tgov_exact(p, &seg, tb - t);
                    break;
                }
            }
        }
    }
    (segs, events)
}

/// PV, XL and Pm of the exact solution at t.
fn tgov_at(p: &Tgov1Params, segs: &[TgovSeg], dw: f64, t: f64) -> (f64, f64, f64) {
    let s = segs.iter().rev().find(|s| s.t0 <= t).unwrap();
    let (pv, xl) = tgov_exact(p, s, t - s.t0);
    let w = dw / OMEGA0;
    (pv, xl, p.t2 / p.t3 * (pv - xl) + xl - p.dt * w)
}

fn valve_state(v: Valve) -> LimitState {
    match v {
        Valve::Free => LimitState::Free,
        Valve::Upper => LimitState::AtUpper,
        Valve::Lower => LimitState::AtLower,
    }
}

/// Run TGOV1 under the Δω steps and compare with the exact solution; max errors
/// (Pm, PV, XL, switching instants).
fn tgov_case(
    name: &str,
    p: Tgov1Params,
    pm0: f64,
    dws: &[(f64, f64)],
    t_end: f64,
    want: &[Valve],
) -> [f64; 4] {
    let eq = Equilibrium {
        efd: 0.0,
        v_t: 1.0,
        p_m: pm0,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    };
    let (dev, x0) = DeviceData::Tgov1(p).initialize("G1", &eq).unwrap();
    let mut sig = Signal::new();
    for &(t0, dw) in dws {
        sig = sig.then(t0, move |_| input(1.0, dw, pm0, 0.0));
    }
    let run = simulate(&dev, &x0, &sig, t_end);
    let (segs, events) = tgov_solution(&p, pm0, dws, t_end);
    let modes: Vec<Valve> = events.iter().map(|e| e.2).collect();
    assert_eq!(modes, want, "{name}: the reference's switchings");
    let want_sw: Vec<_> = events
        .iter()
        .map(|e| (e.0, valve_state(e.1), valve_state(e.2)))
        .collect();
    let e_sw = check_switches(name, &run.switches, &want_sw);
    let (mut e_pm, mut e_pv, mut e_xl) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..run.t.len() {
        let t = run.t[i];
        let dw = input_at(&sig, t).dw;
        let (pv, xl, pm) = tgov_at(&p, &segs, dw, t);
        e_pm = e_pm.max((run.out[i] - pm).abs());
        e_pv = e_pv.max((run.x[i][0] - pv).abs());
        e_xl = e_xl.max((run.x[i][1] - xl).abs());
        assert!(pv <= p.v_max + 1e-12 && pv >= p.v_min - 1e-12);
    }
    report(
        name,
        &[("Pm", e_pm), ("PV", e_pv), ("XL", e_xl), ("t_switch", e_sw)],
    );
    for e in [e_pm, e_pv, e_xl] {
        assert!(e < TOL_OUT, "{name}: error {e:e}");
    }
    [e_pm, e_pv, e_xl, e_sw]
}

#[test]
fn tgov1_below_the_valve_limits_matches_the_exact_exponentials() {
    // Δω = +0.5 rad/s for 2 s (Pd = Pm0 − 0.32), then 0; with and without turbine damping.
    for dt in [0.0, 0.8] {
        let p = tgov_g1(dt);
        tgov_case(
            &format!("TGOV1 linear Dt={dt}"),
            p,
            10.0,
            &[(0.0, 0.5), (2.0, 0.0)],
            6.0,
            &[],
        );
        tgov_case(
            &format!("TGOV1 linear Dt={dt}, Δω<0"),
            p,
            10.0,
            &[(0.0, -0.5), (2.0, 0.0)],
            6.0,
            &[],
        );
    }
}

#[test]
fn tgov1_valve_upper_limit_is_hit_at_the_closed_form_instant_held_and_released() {
    // Δω = −5 rad/s: Pd = Pm0 + 3.18 > VMAX; removed at 1 s (Pd = Pm0 < VMAX).
    let p = tgov_g1(0.0);
    let pd = 10.0 + 5.0 / OMEGA0 / p.r;
    let t_star = -p.t1 * ((pd - p.v_max) / (pd - 10.0)).ln();
    assert!(t_star > 0.05 && t_star < 0.2, "{t_star}");
    let [_, _, _, e] = tgov_case(
        "TGOV1 VMAX",
        p,
        10.0,
        &[(0.0, -5.0), (1.0, 0.0)],
        5.0,
        &[Valve::Upper, Valve::Free],
    );
    assert!(e < TOL_SWITCH);
    // With damping the output is Pm = P_LL − Dt·ω_dev throughout.
    tgov_case(
        "TGOV1 VMAX Dt=0.8",
        tgov_g1(0.8),
        10.0,
        &[(0.0, -5.0), (1.0, 0.0)],
        5.0,
        &[Valve::Upper, Valve::Free],
    );
}

#[test]
fn tgov1_valve_lower_limit_is_hit_held_and_released() {
    // Δω = +15 rad/s: Pd = Pm0 − 9.54 < VMIN; removed at 1.5 s. Then a second overspeed.
    let p = tgov_g1(0.0);
    tgov_case(
        "TGOV1 VMIN",
        p,
        10.0,
        &[(0.0, 15.0), (1.5, 0.0), (3.0, 16.0), (3.4, 0.0)],
        6.0,
        &[Valve::Lower, Valve::Free, Valve::Lower, Valve::Free],
    );
}

// ------------------------------------------------------------------------------------
// PSS1A against the matrix exponential of a canonical realisation.
// ------------------------------------------------------------------------------------

fn pss_params(input: PssInput) -> Pss1aParams {
    Pss1aParams {
        input,
        k: 20.0,
        t_w: 2.0,
        t1: 0.15,
        t2: 0.05,
        t3: 0.02,
        t4: 0.3,
        vs_min: -0.1,
        vs_max: 0.1,
    }
}

/// Controllable canonical form of G(s) = K·sTw(1 + sT1)(1 + sT3)/((1 + sTw)(1 + sT2)(1 + sT4)),
/// written from the expanded polynomials.
fn pss_lti(p: &Pss1aParams) -> Lti {
    let (tw, t1, t2, t3, t4, k) = (p.t_w, p.t1, p.t2, p.t3, p.t4, p.k);
    let d3 = tw * t2 * t4;
    let d2 = tw * t2 + tw * t4 + t2 * t4;
    let d1 = tw + t2 + t4;
    let (a2, a1, a0) = (d2 / d3, d1 / d3, 1.0 / d3);
    let (n3, n2, n1, n0) = (
        k * tw * t1 * t3 / d3,
        k * tw * (t1 + t3) / d3,
        k * tw / d3,
        0.0,
    );
    Lti {
        a: DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -a0, -a1, -a2]),
        b: DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]),
        c: DMatrix::from_row_slice(1, 3, &[n0 - n3 * a0, n1 - n3 * a1, n2 - n3 * a2]),
        d: DMatrix::from_element(1, 1, n3),
    }
}

/// Run PSS1A under steps of its input signal (speed Δω [rad/s] or Pe [pu]) and compare with
/// clamp(linear response); returns (max output error, max switching error).
fn pss_case(
    name: &str,
    p: Pss1aParams,
    steps: &[(f64, f64)],
    t_end: f64,
    want: &[(LimitState, LimitState)],
) -> (f64, f64) {
    let pe0 = 6.5;
    let eq = Equilibrium {
        efd: 0.0,
        v_t: 1.0,
        p_m: pe0,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    };
    let (dev, x0) = DeviceData::Pss1a(p).initialize("G5", &eq).unwrap();
    let mut sig = Signal::new();
    let mut lin_steps = Vec::new();
    for &(t0, s) in steps {
        sig = match p.input {
            PssInput::Speed => sig.then(t0, move |_| input(1.0, s, pe0, 0.0)),
            PssInput::Power => sig.then(t0, move |_| input(1.0, 0.0, pe0 + s, 0.0)),
        };
        let u = match p.input {
            PssInput::Speed => s / OMEGA0,
            PssInput::Power => s,
        };
        lin_steps.push((t0, DVector::from_element(1, u)));
    }
    let run = simulate(&dev, &x0, &sig, t_end);
    let lti = pss_lti(&p);
    let z0 = DVector::zeros(3);
    let y_lin = |t: f64| lti.at(&z0, &lin_steps, t).1[0];
    let lin: Vec<f64> = run.t.iter().map(|&t| y_lin(t)).collect();
    // The switching instants of the reference: roots of y_lin − VSMAX, y_lin − VSMIN
    // (bracketed on the record, the input is continuous there).
    let mut events = Vec::new();
    let mut state = LimitState::Free;
    for i in 1..run.t.len() {
        let (t0, t1) = (run.t[i - 1], run.t[i]);
        if steps.iter().any(|s| s.0 > t0 && s.0 <= t1) {
            // a jump of the input: no crossing at it in these cases
            let (a, b) = (lin[i - 1], lin[i]);
            assert!(
                (a - p.vs_max).signum() == (b - p.vs_max).signum()
                    && (a - p.vs_min).signum() == (b - p.vs_min).signum()
            );
            continue;
        }
        for (bound, held) in [
            (p.vs_max, LimitState::AtUpper),
            (p.vs_min, LimitState::AtLower),
        ] {
            let (a, b) = (lin[i - 1] - bound, lin[i] - bound);
            if a != 0.0 && a.signum() != b.signum() {
                let tr = bisect(|t| y_lin(t) - bound, t0, t1);
                let next = if state == LimitState::Free {
                    held
                } else {
                    LimitState::Free
                };
                events.push((tr, state, next));
                state = next;
            }
        }
    }
    let kinds: Vec<_> = events.iter().map(|e| (e.1, e.2)).collect();
    assert_eq!(kinds, want, "{name}: the reference's switchings");
    let e_sw = check_switches(name, &run.switches, &events);
    let mut e_out: f64 = 0.0;
    for (out, y) in run.out.iter().zip(&lin) {
        e_out = e_out.max((out - y.clamp(p.vs_min, p.vs_max)).abs());
    }
    // Washout state: Tw·XW' = u − XW exactly.
    let mut e_xw: f64 = 0.0;
    for i in 0..run.t.len() {
        let t = run.t[i];
        let (mut xw, mut tk) = (x0[0], 0.0);
        let mut u_now = 0.0;
        for (k, &(t0, s)) in steps.iter().enumerate() {
            if t0 > t {
                break;
            }
            let u = match p.input {
                PssInput::Speed => s / OMEGA0,
                PssInput::Power => pe0 + s,
            };
            if k > 0 {
                xw = u_now + (xw - u_now) * (-(t0 - tk) / p.t_w).exp();
            }
            tk = t0;
            u_now = u;
        }
        let xw = u_now + (xw - u_now) * (-(t - tk) / p.t_w).exp();
        e_xw = e_xw.max((run.x[i][0] - xw).abs());
    }
    report(name, &[("Vs", e_out), ("XW", e_xw), ("t_switch", e_sw)]);
    assert!(
        e_out < TOL_OUT && e_xw < TOL_OUT,
        "{name}: {e_out:e} {e_xw:e}"
    );
    (e_out, e_sw)
}

#[test]
fn pss1a_linear_step_response_matches_the_matrix_exponential() {
    // Δω = 0.5 rad/s for 3 s (K·u = 0.027 < VSMAX), then 0; and a step of Pe.
    let (e, _) = pss_case(
        "PSS1A linear (speed)",
        pss_params(PssInput::Speed),
        &[(0.0, 0.5), (3.0, 0.0)],
        6.0,
        &[],
    );
    assert!(e < TOL_OUT);
    pss_case(
        "PSS1A linear (power)",
        pss_params(PssInput::Power),
        &[(0.0, 0.003), (2.0, -0.002)],
        5.0,
        &[],
    );
}

#[test]
fn pss1a_output_clamp_entered_and_left_at_the_linear_response_crossings() {
    // Δω = 3.77 rad/s (K·u = 0.2): the output rises through VSMAX, washes out below it;
    // removed at 3 s, the response falls through VSMIN and returns.
    use LimitState::*;
    pss_case(
        "PSS1A clamp",
        pss_params(PssInput::Speed),
        &[(0.0, 3.77), (3.0, 0.0)],
        6.0,
        &[
            (Free, AtUpper),
            (AtUpper, Free),
            (Free, AtLower),
            (AtLower, Free),
        ],
    );
}

// ------------------------------------------------------------------------------------
// DC1A.
// ------------------------------------------------------------------------------------

/// A benchmark row (ieee39_controls.csv): DC1A parameters and the table's A, B.
struct Row {
    name: &'static str,
    p: Dc1aParams,
    a: f64,
    b: f64,
}

#[allow(clippy::too_many_arguments)]
fn dc1a_row(
    name: &'static str,
    k_a: f64,
    t_a: f64,
    k_e: f64,
    t_e: f64,
    vr_max: f64,
    vr_min: f64,
    e1: f64,
    se1: f64,
    e2: f64,
    se2: f64,
    a: f64,
    b: f64,
) -> Row {
    Row {
        name,
        p: Dc1aParams {
            t_r: 0.0,
            k_a,
            t_a,
            t_b: 0.0,
            t_c: 0.0,
            k_e,
            t_e,
            k_f: 0.23,
            t_f: 1.3,
            vr_min,
            vr_max,
            e1,
            se1,
            e2,
            se2,
        },
        a,
        b,
    }
}

fn g1() -> Row {
    dc1a_row(
        "G1",
        10.1,
        0.02,
        1.0,
        0.95,
        9.9,
        -9.9,
        3.0,
        0.03,
        4.0,
        0.85,
        2.80568801588,
        2.38365466512,
    )
}
fn g2() -> Row {
    dc1a_row(
        "G2", 10.1, 0.05, -0.05, 0.41, 5.2, -5.0, 3.0, 0.66, 4.0, 0.88, 0.0, 0.22,
    )
}
fn g8() -> Row {
    dc1a_row(
        "G8",
        10.1,
        0.02,
        -0.05,
        0.528,
        5.0,
        -5.0,
        3.0,
        0.09,
        4.0,
        0.28,
        2.03540107836,
        0.290181833211,
    )
}
fn g10() -> Row {
    dc1a_row(
        "G10",
        10.1,
        0.06,
        -0.05,
        0.25,
        8.0,
        -8.0,
        1.7,
        0.5,
        3.0,
        2.0,
        0.915376049405,
        1.38068880695,
    )
}

/// SE(Efd)·Efd from the table's A, B.
fn sat_table(r: &Row, efd: f64) -> f64 {
    if efd > r.a {
        r.b * (efd - r.a).powi(2)
    } else {
        0.0
    }
}

fn dc1a_eq(efd: f64, v_t: f64) -> Equilibrium {
    Equilibrium {
        efd,
        v_t,
        p_m: 7.0,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    }
}

/// Parameters with every block present (sensor, lead-lag) and no saturation.
fn dc1a_full_linear() -> Dc1aParams {
    Dc1aParams {
        t_r: 0.02,
        k_a: 50.0,
        t_a: 0.05,
        t_b: 1.0,
        t_c: 0.4,
        k_e: 1.0,
        t_e: 0.5,
        k_f: 0.05,
        t_f: 1.0,
        vr_min: -5.0,
        vr_max: 5.0,
        e1: 3.0,
        se1: 0.0,
        e2: 4.0,
        se2: 0.0,
    }
}

/// DC1A without saturation in other coordinates: z = [Vm, w, VR, Efd, VF], inputs
/// u = [Vt, Vref, Vs]; lead-lag in observer form y = (TC/TB)·e + w,
/// TB·w' = (1 − TC/TB)·e − w; the rate feedback VF itself a state:
/// TF·VF' = KF·Efd' − VF.
fn dc1a_lti(p: &Dc1aParams) -> Lti {
    let c = p.t_c / p.t_b;
    let e_z = [-1.0, 0.0, 0.0, 0.0, -1.0];
    let e_u = [0.0, 1.0, 1.0];
    let mut a = DMatrix::zeros(5, 5);
    let mut b = DMatrix::zeros(5, 3);
    a[(0, 0)] = -1.0 / p.t_r;
    b[(0, 0)] = 1.0 / p.t_r;
    for j in 0..5 {
        a[(1, j)] = (1.0 - c) / p.t_b * e_z[j];
        a[(2, j)] = p.k_a * c / p.t_a * e_z[j];
    }
    for j in 0..3 {
        b[(1, j)] = (1.0 - c) / p.t_b * e_u[j];
        b[(2, j)] = p.k_a * c / p.t_a * e_u[j];
    }
    a[(1, 1)] -= 1.0 / p.t_b;
    a[(2, 1)] += p.k_a / p.t_a;
    a[(2, 2)] -= 1.0 / p.t_a;
    a[(3, 2)] = 1.0 / p.t_e;
    a[(3, 3)] = -p.k_e / p.t_e;
    a[(4, 2)] = p.k_f / p.t_f / p.t_e;
    a[(4, 3)] = -p.k_f / p.t_f * p.k_e / p.t_e;
    a[(4, 4)] = -1.0 / p.t_f;
    let mut cm = DMatrix::zeros(1, 5);
    cm[(0, 3)] = 1.0;
    Lti {
        a,
        b,
        c: cm,
        d: DMatrix::zeros(1, 3),
    }
}

#[test]
fn dc1a_linear_response_matches_the_matrix_exponential() {
    let p = dc1a_full_linear();
    let (efd0, vt0) = (2.0, 1.0);
    let (dev, x0) = DeviceData::Dc1a(p)
        .initialize("G7", &dc1a_eq(efd0, vt0))
        .unwrap();
    let names: Vec<_> = dev.states().iter().map(|s| s.name).collect();
    assert_eq!(names, ["vm", "xll", "vr", "efd", "xf"]);
    // Vt steps down 0.02 pu at 0; Vs steps 0.01 pu at 2 s.
    let sig = Signal::new()
        .then(0.0, |_| input(0.98, 0.0, 7.0, 0.0))
        .then(2.0, |_| input(0.98, 0.0, 7.0, 0.01));
    let run = simulate(&dev, &x0, &sig, 5.0);
    assert!(run.switches.is_empty());
    // Independent equilibrium: VR0 = KE·Efd0, e0 = VR0/KA, w0 = (1 − TC/TB)·e0.
    let c = p.t_c / p.t_b;
    let vr0 = p.k_e * efd0;
    let e0 = vr0 / p.k_a;
    let vref = vt0 + e0;
    let z0 = DVector::from_vec(vec![vt0, (1.0 - c) * e0, vr0, efd0, 0.0]);
    let lti = dc1a_lti(&p);
    let u0 = DVector::from_vec(vec![vt0, vref, 0.0]);
    assert!(
        (&lti.a * &z0 + &lti.b * &u0).amax() < 1e-13,
        "not an equilibrium of the reference"
    );
    let steps = [
        (0.0, DVector::from_vec(vec![0.98, vref, 0.0])),
        (2.0, DVector::from_vec(vec![0.98, vref, 0.01])),
    ];
    let (mut e_out, mut e_x) = (0.0f64, 0.0f64);
    for i in 0..run.t.len() {
        let (z, y) = lti.at(&z0, &steps, run.t[i]);
        // the device's coordinates: XLL = w/(1 − TC/TB), XF = Efd − VF·TF/KF
        let xd = [
            z[0],
            z[1] / (1.0 - c),
            z[2],
            z[3],
            z[3] - z[4] * p.t_f / p.k_f,
        ];
        assert!(
            z[2].abs() < 0.98 * p.vr_max,
            "the reference must stay inside the VR limits"
        );
        e_out = e_out.max((run.out[i] - y[0]).abs());
        for (a, b) in run.x[i].iter().zip(xd) {
            e_x = e_x.max((a - b).abs());
        }
    }
    report("DC1A linear", &[("Efd", e_out), ("states", e_x)]);
    assert!(e_out < TOL_OUT && e_x < TOL_OUT, "{e_out:e} {e_x:e}");
}

// --- DC1A with saturation and limits: an independent right-hand side, Dormand–Prince ---

#[derive(Debug, Clone, Copy, PartialEq)]
enum Held {
    Free,
    Upper,
    Lower,
}

/// DC1A of a benchmark row (TR = TB = TC = 0), written from the README's equations with
/// the table's A, B: z = [VR, Efd, XF]; while held, VR = VRMAX·Vt(t) (VRMIN·Vt(t)) and
/// z[0] is not integrated.
struct Dc1aRef {
    ka: f64,
    ta: f64,
    ke: f64,
    te: f64,
    kf: f64,
    tf: f64,
    vrmax: f64,
    vrmin: f64,
    a: f64,
    b: f64,
    vref: f64,
}

type VtVs = Box<dyn Fn(f64) -> (f64, f64)>;
/// Pieces of (Vt(t), Vs(t)) from their start times.
type Pieces = Vec<(f64, fn(f64) -> (f64, f64))>;
/// [VR, Efd, XF] at the requested times, and the switchings (t, from, to).
type RefSolution = (Vec<[f64; 3]>, Vec<(f64, Held, Held)>);

impl Dc1aRef {
    fn new(r: &Row, efd0: f64, vt0: f64) -> (Self, [f64; 3]) {
        let p = &r.p;
        let vr0 = p.k_e * efd0 + sat_table(r, efd0);
        let s = Dc1aRef {
            ka: p.k_a,
            ta: p.t_a,
            ke: p.k_e,
            te: p.t_e,
            kf: p.k_f,
            tf: p.t_f,
            vrmax: p.vr_max,
            vrmin: p.vr_min,
            a: r.a,
            b: r.b,
            vref: vt0 + vr0 / p.k_a,
        };
        (s, [vr0, efd0, efd0])
    }
    /// The regulator's input KA·(Vref + Vs − Vt − VF).
    fn command(&self, z: &[f64], (vt, vs): (f64, f64)) -> f64 {
        let vf = self.kf * (z[1] - z[2]) / self.tf;
        self.ka * (self.vref + vs - vt - vf)
    }
    fn vr(&self, z: &[f64], vt: f64, m: Held) -> f64 {
        match m {
            Held::Free => z[0],
            Held::Upper => self.vrmax * vt,
            Held::Lower => self.vrmin * vt,
        }
    }
    fn rhs(&self, z: &[f64], inp: (f64, f64), m: Held) -> Vec<f64> {
        let vr = self.vr(z, inp.0, m);
        let dvr = if m == Held::Free {
            (self.command(z, inp) - z[0]) / self.ta
        } else {
            0.0
        };
        let efd = z[1];
        let sat = if efd > self.a {
            self.b * (efd - self.a) * (efd - self.a)
        } else {
            0.0
        };
        vec![
            dvr,
            (vr - self.ke * efd - sat) / self.te,
            (efd - z[2]) / self.tf,
        ]
    }
    /// Event functions (a crossing from < 0 to ≥ 0 switches): free: VR reaches a bound;
    /// held at a bound b (moving at db/dt with Vt): the free rate (u − b)/TA falls below
    /// db/dt, i.e. u < b + TA·db/dt.
    fn events(&self, z: &[f64], inp: (f64, f64), dvt: f64, m: Held) -> [f64; 2] {
        let (lo, hi) = (self.vrmin * inp.0, self.vrmax * inp.0);
        match m {
            Held::Free => [z[0] - hi, lo - z[0]],
            Held::Upper => [hi + self.ta * self.vrmax * dvt - self.command(z, inp), -1.0],
            Held::Lower => [self.command(z, inp) - lo - self.ta * self.vrmin * dvt, -1.0],
        }
    }
    /// Switch after event `which`; VR's state takes the bound's value.
    fn switch(&self, z: &mut [f64], inp: (f64, f64), m: Held, which: usize) -> Held {
        let to = match (m, which) {
            (Held::Free, 0) => Held::Upper,
            (Held::Free, _) => Held::Lower,
            _ => Held::Free,
        };
        z[0] = self.vr(z, inp.0, if m == Held::Free { to } else { m });
        to
    }
    /// At a jump of the input: release a held VR whose command is now inside the bound,
    /// capture a free one at or beyond a bound with the command beyond it.
    fn at_jump(&self, z: &mut [f64], inp: (f64, f64), dvt: f64, m: Held) -> Option<Held> {
        let (lo, hi) = (self.vrmin * inp.0, self.vrmax * inp.0);
        let (r_lo, r_hi) = (
            lo + self.ta * self.vrmin * dvt,
            hi + self.ta * self.vrmax * dvt,
        );
        let u = self.command(z, inp);
        let which = match m {
            Held::Upper if u < r_hi => 0,
            Held::Lower if u > r_lo => 0,
            Held::Free if z[0] >= hi && u > r_hi => 0,
            Held::Free if z[0] <= lo && u < r_lo => 1,
            _ => return None,
        };
        Some(self.switch(z, inp, m, which))
    }
}

const DP_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const DP_C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const DP_B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
const DP_B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];
const REF_TOL: f64 = 1e-13;

/// One Dormand–Prince 5(4) step: the 5th-order solution and the scaled error norm.
fn dopri(f: &dyn Fn(f64, &[f64]) -> Vec<f64>, t: f64, y: &[f64], h: f64) -> (Vec<f64>, f64) {
    let n = y.len();
    let mut k: Vec<Vec<f64>> = Vec::with_capacity(7);
    for s in 0..7 {
        let ys: Vec<f64> = (0..n)
            .map(|i| y[i] + h * (0..s).map(|j| DP_A[s][j] * k[j][i]).sum::<f64>())
            .collect();
        k.push(f(t + DP_C[s] * h, &ys));
    }
    let y5: Vec<f64> = (0..n)
        .map(|i| y[i] + h * (0..7).map(|s| DP_B5[s] * k[s][i]).sum::<f64>())
        .collect();
    let err = (0..n)
        .map(|i| {
            let e = h * (0..7).map(|s| (DP_B5[s] - DP_B4[s]) * k[s][i]).sum::<f64>();
            e.abs() / (REF_TOL + REF_TOL * y[i].abs().max(y5[i].abs()))
        })
        .fold(0.0, f64::max);
    (y5, err)
}

/// The reference solution at the given times (sorted, right-continuous at the input's
/// jumps): [VR, Efd, XF] per time, and the switchings.
fn dc1a_reference(
    r: &Dc1aRef,
    z0: [f64; 3],
    pieces: &[(f64, VtVs)],
    times: &[f64],
    t_end: f64,
) -> RefSolution {
    let mut z = z0.to_vec();
    let mut m = Held::Free;
    let mut t = 0.0;
    let mut h: f64 = 1e-5;
    let mut out = Vec::with_capacity(times.len());
    let mut events = Vec::new();
    let mut ti = 0;
    for (k, (t0, inp)) in pieces.iter().enumerate() {
        let t1 = pieces.get(k + 1).map_or(t_end, |p| p.0);
        assert_eq!(t, *t0);
        if k > 0
            && let Some(to) = r.at_jump(&mut z, inp(t), rate(|s| inp(s).0, t), m)
        {
            events.push((t, m, to));
            m = to;
        }
        let last = k + 1 == pieces.len();
        loop {
            let (target, rec) = match times.get(ti) {
                Some(&tt) if tt < t1 || (last && tt <= t1) => (tt, true),
                _ => (t1, false),
            };
            while t < target {
                let hs = h.min(target - t);
                let f = |s: f64, y: &[f64]| r.rhs(y, inp(s), m);
                let (zn, err) = dopri(&f, t, &z, hs);
                if err > 1.0 {
                    h = hs * (0.9 * err.powf(-0.2)).max(0.2);
                    continue;
                }
                let t_new = if hs == target - t { target } else { t + hs };
                let dvt = |s: f64| rate(|q| inp(q).0, s);
                let e0 = r.events(&z, inp(t), dvt(t), m);
                let e1 = r.events(&zn, inp(t_new), dvt(t_new), m);
                let hit = |e: &[f64; 2]| (0..2).find(|&j| e0[j] < 0.0 && e[j] >= 0.0);
                if hit(&e1).is_some() {
                    let (mut lo, mut hi) = (0.0, hs);
                    while hi - lo > 1e-14 {
                        let mid = 0.5 * (lo + hi);
                        let (zm, _) = dopri(&f, t, &z, mid);
                        if hit(&r.events(&zm, inp(t + mid), dvt(t + mid), m)).is_some() {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    let (mut ze, _) = dopri(&f, t, &z, hi);
                    t += hi;
                    let which = hit(&r.events(&ze, inp(t), dvt(t), m)).unwrap();
                    let to = r.switch(&mut ze, inp(t), m, which);
                    events.push((t, m, to));
                    m = to;
                    z = ze;
                } else {
                    t = t_new;
                    z = zn;
                }
                if hs == h {
                    h = hs * (0.9 * err.max(1e-10).powf(-0.2)).min(4.0);
                }
            }
            if !rec {
                break;
            }
            out.push([r.vr(&z, inp(t).0, m), z[1], z[2]]);
            ti += 1;
        }
        t = t1;
    }
    assert_eq!(out.len(), times.len());
    (out, events)
}

fn held_state(m: Held) -> LimitState {
    match m {
        Held::Free => LimitState::Free,
        Held::Upper => LimitState::AtUpper,
        Held::Lower => LimitState::AtLower,
    }
}

/// Run a DC1A row under Vt(t), Vs(t) and compare with the reference; returns
/// (max Efd error, max VR error, max XF error, max switching error) and the switchings.
fn dc1a_case(
    name: &str,
    row: &Row,
    efd0: f64,
    vt0: f64,
    pieces: Pieces,
    t_end: f64,
    want: &[(LimitState, LimitState)],
) -> ([f64; 4], Vec<Switch>) {
    let (dev, x0) = DeviceData::Dc1a(row.p)
        .initialize(row.name, &dc1a_eq(efd0, vt0))
        .unwrap();
    let names: Vec<_> = dev.states().iter().map(|s| s.name).collect();
    assert_eq!(names, ["vr", "efd", "xf"]);
    let mut sig = Signal::new();
    let mut ref_pieces: Vec<(f64, VtVs)> = Vec::new();
    for &(t0, f) in &pieces {
        sig = sig.then(t0, move |t| {
            let (vt, vs) = f(t);
            DeviceInput {
                dv_t: rate(|s| f(s).0, t),
                ..input(vt, 0.0, 7.0, vs)
            }
        });
        ref_pieces.push((t0, Box::new(f)));
    }
    let run = simulate(&dev, &x0, &sig, t_end);
    let (r, z0) = Dc1aRef::new(row, efd0, vt0);
    for (a, b) in x0.iter().zip(z0) {
        assert!((a - b).abs() < 1e-10, "initial state {x0:?} vs {z0:?}");
    }
    let (refs, events) = dc1a_reference(&r, z0, &ref_pieces, &run.t, t_end);
    let kinds: Vec<_> = events
        .iter()
        .map(|e| (held_state(e.1), held_state(e.2)))
        .collect();
    assert_eq!(kinds, want, "{name}: the reference's switchings {events:?}");
    let want_sw: Vec<_> = events
        .iter()
        .map(|e| (e.0, held_state(e.1), held_state(e.2)))
        .collect();
    let e_sw = check_switches(name, &run.switches, &want_sw);
    let (mut e_efd, mut e_vr, mut e_xf) = (0.0f64, 0.0f64, 0.0f64);
    for (i, r) in refs.iter().enumerate() {
        let vt = input_at(&sig, run.t[i]).v_t;
        let x = &run.x[i];
        let vr = match run.modes[i][0] {
            LimitState::Free => x[0],
            LimitState::AtUpper => row.p.vr_max * vt,
            LimitState::AtLower => row.p.vr_min * vt,
        };
        e_efd = e_efd.max((run.out[i] - r[1]).abs().max((x[1] - r[1]).abs()));
        e_vr = e_vr.max((vr - r[0]).abs());
        e_xf = e_xf.max((x[2] - r[2]).abs());
    }
    report(
        name,
        &[
            ("Efd", e_efd),
            ("VR", e_vr),
            ("XF", e_xf),
            ("t_switch", e_sw),
        ],
    );
    assert!(
        e_efd < TOL_OUT && e_vr < TOL_OUT && e_xf < TOL_OUT,
        "{name}: {e_efd:e} {e_vr:e} {e_xf:e}"
    );
    ([e_efd, e_vr, e_xf, e_sw], run.switches)
}

#[test]
fn dc1a_with_the_benchmark_saturation_matches_an_independent_integration() {
    // G1 at Efd0 = 3.2 (> A: saturated), Vt0 = 1: Vt steps to 0.97, back at 2 s with a
    // Vs step of 0.02 pu; no limit reached.
    let row = g1();
    let pieces: Pieces = vec![(0.0, |_| (0.97, 0.0)), (2.0, |_| (1.0, 0.02))];
    dc1a_case("DC1A saturated (G1)", &row, 3.2, 1.0, pieces, 5.0, &[]);
    // G10 (A = 0.915 < Efd0, strong saturation), a Vt ramp.
    let pieces: Pieces = vec![(0.0, |t| (1.01 - 0.02 * t, 0.0)), (1.0, |_| (0.99, 0.0))];
    dc1a_case("DC1A saturated (G10)", &g10(), 2.4, 1.01, pieces, 4.0, &[]);
}

#[test]
fn dc1a_regulator_upper_limit_with_a_moving_bound() {
    // G1: Vt drops to 0.5 pu (VR hits VRMAX·Vt = 4.95), ramps back to 1 pu in 1–2 s; held
    // VR follows VRMAX·Vt(t) until KA·y < VRMAX·Vt.
    use LimitState::*;
    let pieces: Pieces = vec![
        (0.0, |_| (0.5, 0.0)),
        (1.0, |t| (0.5 + 0.5 * (t - 1.0), 0.0)),
        (2.0, |_| (1.0, 0.0)),
    ];
    let (_, sw) = dc1a_case(
        "DC1A VRMAX·Vt",
        &g1(),
        3.2,
        1.0,
        pieces,
        4.0,
        &[(Free, AtUpper), (AtUpper, Free)],
    );
    // The release is located inside the ramp (not at a breakpoint).
    assert!(sw[1].t > 1.0 + 1e-3 && sw[1].t < 2.0 - 1e-3, "{sw:?}");
}

#[test]
fn dc1a_regulator_lower_limit_then_upper_limit() {
    // G1 with KA = 50: Vt steps up to 1.5 pu, VR hits VRMIN·Vt; the rate feedback (Efd
    // falling) brings KA·y back above VRMIN·Vt during the step (a located release); Vt
    // returns to 1 pu at 0.3 s and VR overshoots to VRMAX·Vt, held, released again.
    use LimitState::*;
    let mut row = g1();
    row.p.k_a = 50.0;
    let pieces: Pieces = vec![(0.0, |_| (1.5, 0.0)), (0.3, |_| (1.0, 0.0))];
    let (_, sw) = dc1a_case(
        "DC1A VRMIN·Vt, then VRMAX·Vt",
        &row,
        3.2,
        1.0,
        pieces,
        4.0,
        &[
            (Free, AtLower),
            (AtLower, Free),
            (Free, AtUpper),
            (AtUpper, Free),
        ],
    );
    assert!(sw[1].t > sw[0].t + 1e-3 && sw[1].t < 0.3 - 1e-3, "{sw:?}");
    assert!(sw[2].t > 0.3, "{sw:?}");
    // Vt up to 2 pu, back at 0.08 s while VR is still held at VRMIN·Vt: released at the
    // jump itself, VR restarting from VRMIN·Vt(0.08⁺).
    let pieces: Pieces = vec![(0.0, |_| (2.0, 0.0)), (0.08, |_| (1.0, 0.0))];
    let (_, sw) = dc1a_case(
        "DC1A VRMIN·Vt released at a jump",
        &row,
        3.2,
        1.0,
        pieces,
        4.0,
        &[
            (Free, AtLower),
            (AtLower, Free),
            (Free, AtUpper),
            (AtUpper, Free),
        ],
    );
    assert_eq!(sw[1].t, 0.08, "{sw:?}");
}

// ------------------------------------------------------------------------------------
// Initialisation, saturation constants.
// ------------------------------------------------------------------------------------

fn assert_equilibrium(
    name: &str,
    dev: &DeviceModel,
    x0: &[f64],
    inp: &DeviceInput<f64>,
    out: f64,
) -> f64 {
    let modes = vec![LimitState::Free; dev.n_limits()];
    let mut dx = vec![0.0; x0.len()];
    dev.derivatives(x0, inp, &modes, &mut dx);
    let d = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(d < 1e-12, "{name}: derivatives {dx:?}");
    assert_eq!(dev.output(x0, inp, &modes), out, "{name}: output");
    for j in 0..dev.n_limits() {
        let lim = dev.limiter(j, x0, inp, &modes);
        assert_eq!(lim.settled(LimitState::Free), LimitState::Free, "{name}");
    }
    d
}

#[test]
fn initial_states_are_equilibria_with_the_equilibrium_output() {
    let mut worst: f64 = 0.0;
    // DC1A: benchmark rows (G2: KE < 0; G8: VR0 = −0.092 < 0), and every block present.
    let mut cases: Vec<(Row, f64, f64)> = vec![
        (g1(), 3.2, 1.0),
        (g1(), 2.5, 1.03),
        (g2(), 2.0, 0.98),
        (g8(), 1.84, 1.0),
        (g10(), 2.4, 1.01),
    ];
    let full = Row {
        name: "G7",
        p: dc1a_full_linear(),
        a: 0.0,
        b: 0.0,
    };
    cases.push((full, 2.0, 1.0));
    let mut tr_row = g8();
    tr_row.p.t_r = 0.015;
    tr_row.p.t_b = 0.8;
    tr_row.p.t_c = 2.0;
    cases.push((tr_row, 2.6, 1.04));
    for (row, efd0, vt0) in &cases {
        let eq = dc1a_eq(*efd0, *vt0);
        let (d, x0) = <Dc1a as Device>::initialize(row.name, &row.p, &eq).unwrap();
        let vr0 = row.p.k_e * efd0 + sat_table(row, *efd0);
        assert!(
            (d.v_ref - (vt0 + vr0 / row.p.k_a)).abs() < 1e-10,
            "{}: Vref {}",
            row.name,
            d.v_ref
        );
        assert!((x0[d.vr_index()] - vr0).abs() < 1e-10);
        assert_eq!(x0[d.efd_index()], *efd0);
        if row.name == "G8" && row.p.t_r == 0.0 {
            assert!((vr0 - -0.092).abs() < 1e-12, "{vr0}");
        }
        let dev = DeviceModel::Dc1a(d);
        let inp = input(*vt0, 0.0, 7.0, 0.0);
        worst = worst.max(assert_equilibrium(row.name, &dev, &x0, &inp, *efd0));
    }
    // TGOV1: G1, G2 at interior points, at each valve limit, and with damping.
    let g2_gov = Tgov1Params {
        r: 0.00598086124402,
        v_min: 0.836,
        v_max: 8.778,
        ..tgov_g1(0.0)
    };
    for (p, pm0) in [
        (tgov_g1(0.0), 10.0),
        (tgov_g1(0.0), 12.5895),
        (tgov_g1(0.0), 1.199),
        (tgov_g1(1.5), 7.3),
        (g2_gov, 5.2),
    ] {
        let eq = Equilibrium {
            efd: 2.0,
            v_t: 1.0,
            p_m: pm0,
            omega0: OMEGA0,
            efd_limits: (-5.0, 5.0),
        };
        let (dev, x0) = DeviceData::Tgov1(p).initialize("G2", &eq).unwrap();
        assert_eq!(x0, [pm0, pm0]);
        worst = worst.max(assert_equilibrium(
            "TGOV1",
            &dev,
            &x0,
            &input(1.0, 0.0, pm0, 0.0),
            pm0,
        ));
    }
    // PSS1A: speed and power input (XW0 = Pe0).
    for inp_kind in [PssInput::Speed, PssInput::Power] {
        let eq = Equilibrium {
            efd: 2.0,
            v_t: 1.0,
            p_m: 6.5,
            omega0: OMEGA0,
            efd_limits: (-5.0, 5.0),
        };
        let (dev, x0) = DeviceData::Pss1a(pss_params(inp_kind))
            .initialize("G5", &eq)
            .unwrap();
        worst = worst.max(assert_equilibrium(
            "PSS1A",
            &dev,
            &x0,
            &input(1.0, 0.0, 6.5, 0.0),
            0.0,
        ));
    }
    report("initialisation", &[("max |dx/dt|", worst)]);
}

#[test]
fn saturation_constants_match_the_table() {
    let mut worst: f64 = 0.0;
    for row in [g1(), g2(), g8(), g10()] {
        let (d, _) = <Dc1a as Device>::initialize(row.name, &row.p, &dc1a_eq(1.5, 1.0)).unwrap();
        // independent: a = √(SE1·E1/(SE2·E2)), A = E2 − (E1 − E2)/(a − 1),
        // B = SE2·E2·(a − 1)²/(E1 − E2)²; and the curve passes through both points
        let p = &row.p;
        let a = (p.se1 * p.e1 / (p.se2 * p.e2)).sqrt();
        let big_a = p.e2 - (p.e1 - p.e2) / (a - 1.0);
        let big_b = p.se2 * p.e2 * (a - 1.0).powi(2) / (p.e1 - p.e2).powi(2);
        assert!(
            (big_a - row.a).abs() < 1e-10 && (big_b - row.b).abs() < 1e-10,
            "{}",
            row.name
        );
        assert!(
            (d.saturation.a - row.a).abs() < 1e-10,
            "{}: A {}",
            row.name,
            d.saturation.a
        );
        assert!(
            (d.saturation.b - row.b).abs() < 1e-10,
            "{}: B {}",
            row.name,
            d.saturation.b
        );
        assert!((d.saturation.eval(p.e1) - p.se1 * p.e1).abs() < 1e-12);
        assert!((d.saturation.eval(p.e2) - p.se2 * p.e2).abs() < 1e-12);
        worst = worst
            .max((d.saturation.a - row.a).abs())
            .max((d.saturation.b - row.b).abs());
    }
    let (d, _) = <Dc1a as Device>::initialize("G1", &g1().p, &dc1a_eq(1.5, 1.0)).unwrap();
    assert!((d.saturation.a - 2.80568801588).abs() < 1e-11);
    assert!((d.saturation.b - 2.38365466512).abs() < 1e-11);
    report("saturation A, B vs table", &[("max", worst)]);
}

// ------------------------------------------------------------------------------------
// Validation.
// ------------------------------------------------------------------------------------

fn dc1a_err(machine: &str, p: Dc1aParams, eq: Equilibrium) -> String {
    let e: SimError = DeviceData::Dc1a(p).initialize(machine, &eq).unwrap_err();
    e.to_string()
}

#[test]
fn bad_parameters_are_named_with_machine_device_and_value() {
    let eq = dc1a_eq(2.0, 1.0);
    let g = g1().p;
    let cases: Vec<(Dc1aParams, &str)> = vec![
        (
            Dc1aParams { t_a: 0.0, ..g },
            "machine G1: DC1A parameter `TA` = 0: must be a finite number > 0 [s]",
        ),
        (
            Dc1aParams {
                vr_min: 5.0,
                vr_max: -5.0,
                ..g
            },
            "machine G1: DC1A parameter `VRMIN` = 5: must be < VRMAX = -5",
        ),
        (
            Dc1aParams { vr_min: 9.9, ..g },
            "machine G1: DC1A parameter `VRMIN` = 9.9: must be < VRMAX = 9.9",
        ),
        (
            Dc1aParams { t_c: 0.5, ..g },
            "machine G1: DC1A parameter `TC` = 0.5: must be 0 when TB = 0 (a lead without lag)",
        ),
        (
            Dc1aParams { k_f: f64::NAN, ..g },
            "machine G1: DC1A parameter `KF` = NaN: must be a finite number ≥ 0 [pu]",
        ),
        (
            Dc1aParams {
                k_e: f64::INFINITY,
                ..g
            },
            "machine G1: DC1A parameter `KE` = inf: must be a finite number [pu]",
        ),
        (
            Dc1aParams { t_r: -0.01, ..g },
            "machine G1: DC1A parameter `TR` = -0.01: must be a finite number ≥ 0 [s]",
        ),
        (
            Dc1aParams { k_a: 0.0, ..g },
            "machine G1: DC1A parameter `KA` = 0: must be a finite number > 0 [pu/pu]",
        ),
        (
            Dc1aParams { se1: 0.0, ..g },
            "machine G1: DC1A parameter `SE2` = 0.85: the saturation points (E1, SE1) = (3, 0), \
             (E2, SE2) = (4, 0.85) define no curve B·(Efd − A)²: both SE must be > 0 (or both 0) and E1 ≠ E2",
        ),
    ];
    for (p, want) in cases {
        assert_eq!(dc1a_err("G1", p, eq), want);
    }
    let gov = |p: Tgov1Params| {
        let eq = Equilibrium {
            efd: 2.0,
            v_t: 1.0,
            p_m: 5.0,
            omega0: OMEGA0,
            efd_limits: (-5.0, 5.0),
        };
        DeviceData::Tgov1(p)
            .initialize("G9", &eq)
            .unwrap_err()
            .to_string()
    };
    let g = tgov_g1(0.0);
    assert_eq!(
        gov(Tgov1Params { t1: 0.0, ..g }),
        "machine G9: TGOV1 parameter `T1` = 0: must be a finite number > 0 [s]"
    );
    assert_eq!(
        gov(Tgov1Params { r: f64::NAN, ..g }),
        "machine G9: TGOV1 parameter `R` = NaN: must be a finite number > 0 [pu/pu]"
    );
    assert_eq!(
        gov(Tgov1Params { dt: -1.0, ..g }),
        "machine G9: TGOV1 parameter `Dt` = -1: must be a finite number ≥ 0 [pu/pu]"
    );
    assert_eq!(
        gov(Tgov1Params { v_min: 13.0, ..g }),
        "machine G9: TGOV1 parameter `VMIN` = 13: must be < VMAX = 12.5895"
    );
    let pss = |p: Pss1aParams| {
        let eq = Equilibrium {
            efd: 2.0,
            v_t: 1.0,
            p_m: 5.0,
            omega0: OMEGA0,
            efd_limits: (-5.0, 5.0),
        };
        DeviceData::Pss1a(p)
            .initialize("G5", &eq)
            .unwrap_err()
            .to_string()
    };
    let s = pss_params(PssInput::Speed);
    assert_eq!(
        pss(Pss1aParams { t_w: 0.0, ..s }),
        "machine G5: PSS1A parameter `TW` = 0: must be a finite number > 0 [s]"
    );
    assert_eq!(
        pss(Pss1aParams { t4: f64::NAN, ..s }),
        "machine G5: PSS1A parameter `T4` = NaN: must be a finite number > 0 [s]"
    );
    assert_eq!(
        pss(Pss1aParams { vs_min: 0.1, ..s }),
        "machine G5: PSS1A parameter `VSMIN` = 0.1: must be < 0 (Vs0 = 0 inside the limits)"
    );
    assert_eq!(
        pss(Pss1aParams { vs_max: -0.2, ..s }),
        "machine G5: PSS1A parameter `VSMAX` = -0.2: must be > 0 (Vs0 = 0 inside the limits)"
    );
}

#[test]
fn infeasible_initial_points_are_refused_clearly() {
    // VR0 = KE·Efd0 = 6 above VRMAX·Vt0 = 5 (no saturation).
    let p = dc1a_full_linear();
    assert_eq!(
        dc1a_err("G7", p, dc1a_eq(6.0, 1.0)),
        "machine G7: DC1A: initial regulator output VR0 = (KE + SE(Efd0))·Efd0 = 6.000000 pu \
         (Efd0 = 6.000000 pu) is outside its limits [VRMIN·Vt0, VRMAX·Vt0] = [-5.000000, 5.000000] pu"
    );
    // G8: VR0 = −0.092 below VRMIN·Vt0 = −5 × 0.01.
    assert_eq!(
        dc1a_err("G8", g8().p, dc1a_eq(1.84, 0.01)),
        "machine G8: DC1A: initial regulator output VR0 = (KE + SE(Efd0))·Efd0 = -0.092000 pu \
         (Efd0 = 1.840000 pu) is outside its limits [VRMIN·Vt0, VRMAX·Vt0] = [-0.050000, 0.050000] pu"
    );
    // TGOV1: Pm0 above VMAX and below VMIN.
    for (pm0, s) in [(13.0, "13.000000"), (0.5, "0.500000")] {
        let eq = Equilibrium {
            efd: 2.0,
            v_t: 1.0,
            p_m: pm0,
            omega0: OMEGA0,
            efd_limits: (-5.0, 5.0),
        };
        let e = DeviceData::Tgov1(tgov_g1(0.0))
            .initialize("G1", &eq)
            .unwrap_err();
        assert!(matches!(e, SimError::DeviceInit { .. }));
        assert_eq!(
            e.to_string(),
            format!(
                "machine G1: TGOV1: initial mechanical power Pm0 = {s} pu is outside the valve \
                 limits [1.199, 12.5895] pu"
            )
        );
    }
}

/// A ceiling falling faster than VR can follow: Vs and Vt fall together so KA·y stays
/// just below VRMAX·Vt while the bound falls at 9.9 pu/s, faster than VR's free rate
/// (KA·y − VR)/TA ≈ −1 pu/s. The solution slides on the bound (VR = VRMAX·Vt while
/// KA·y ≥ VRMAX·Vt + TA·VRMAX·dVt/dt): one capture, then held — not a capture and a
/// release at every step, which the rule "KA·y < VRMAX·Vt" (exact
/// for a constant bound only) gave.
#[test]
fn dc1a_slides_on_a_ceiling_falling_faster_than_vr() {
    let (dev, x0) = DeviceData::Dc1a(g1().p)
        .initialize("G1", &dc1a_eq(4.3, 1.0))
        .unwrap();
    let sig = Signal::new()
        .then(0.0, |t| DeviceInput {
            dv_t: -1.0,
            ..input(1.0 - t, 0.0, 7.0, -0.05 - t)
        })
        .then(0.3, |_| input(0.7, 0.0, 7.0, -0.35));
    let run = simulate(&dev, &x0, &sig, 0.5);
    let kinds: Vec<_> = run.switches.iter().map(|s| (s.from, s.to)).collect();
    println!("sliding: switchings {:?}", run.switches);
    // One capture during the ramp, and held from then on (the command stays above the
    // ceiling once it stops falling): no chattering.
    assert_eq!(kinds, [(LimitState::Free, LimitState::AtUpper)]);
    assert!(run.switches[0].t < 0.3);
    let x_end = run.x.last().unwrap();
    let lim = dev.limiter(0, x_end, &input_at(&sig, 0.5), &[LimitState::AtUpper]);
    assert!(lim.u > lim.hi, "{lim:?}");
    for i in 0..run.t.len() {
        let hi = g1().p.vr_max * input_at(&sig, run.t[i]).v_t;
        let vr = if run.modes[i][0] == LimitState::AtUpper {
            hi
        } else {
            run.x[i][0]
        };
        assert!(
            vr <= hi + 1e-9,
            "t = {}: VR = {vr} > VRMAX·Vt = {hi}",
            run.t[i]
        );
    }
}

// ------------------------------------------------------------------------------------
// SEXS: closed form of (1 + sTA)/(1 + sTB) · K/(1 + sTE), the field limited.
// ------------------------------------------------------------------------------------

fn sexs_params() -> SexsParams {
    SexsParams {
        ta_tb: 0.1,
        t_b: 10.0,
        k: 100.0,
        t_e: 0.05,
        e_min: -5.0,
        e_max: 5.0,
    }
}

/// (XLL, Efd) τ after (xll0, efd0) with the error held at e_c, the field free:
/// XLL = e_c + (xll0 − e_c)e^{−τ/TB}, y = e_c + (1 − a)(xll0 − e_c)e^{−τ/TB} (a = TA/TB),
/// Efd = K e_c + K(1 − a)(xll0 − e_c)·TB/(TB − TE)·e^{−τ/TB} + C e^{−τ/TE}, C from efd0.
fn sexs_free(p: &SexsParams, xll0: f64, efd0: f64, e_c: f64, tau: f64) -> (f64, f64) {
    let (a, tb, te, k) = (p.ta_tb, p.t_b, p.t_e, p.k);
    let d = xll0 - e_c;
    let g = k * (1.0 - a) * d * tb / (tb - te);
    let c = efd0 - k * e_c - g;
    (
        e_c + d * (-tau / tb).exp(),
        k * e_c + g * (-tau / tb).exp() + c * (-tau / te).exp(),
    )
}

/// Simulate SEXS from rest (Efd0 = 2 pu, Vt = 1 pu) under Vs = `du` on [0, t_off), then
/// 0 until `t_end`; compare with the closed form, piece by piece, the field held at EMAX
/// from the closed-form hit instant (if any) until the input drops. Returns the largest
/// errors (Efd, XLL) and the switchings.
fn sexs_case(du: f64, t_off: f64, t_end: f64) -> (f64, f64, Vec<Switch>, Option<f64>) {
    let p = sexs_params();
    let eq = Equilibrium {
        efd: 2.0,
        v_t: 1.0,
        p_m: 0.8,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    };
    let (dev, x0) = DeviceData::Sexs(p).initialize("G1", &eq).unwrap();
    let y0 = eq.efd / p.k;
    assert_eq!(x0, vec![y0, eq.efd]);
    let sig = Signal::new()
        .then(0.0, move |_| input(1.0, 0.0, 0.8, du))
        .then(t_off, |_| input(1.0, 0.0, 0.8, 0.0));
    let run = simulate(&dev, &x0, &sig, t_end);
    // Vref = Vt0 + y0, so the error is y0 + Vs.
    let e_on = y0 + du;
    let hit = (sexs_free(&p, y0, eq.efd, e_on, t_off).1 > p.e_max).then(|| {
        bisect(
            |t| sexs_free(&p, y0, eq.efd, e_on, t).1 - p.e_max,
            0.0,
            t_off,
        )
    });
    let (xll_off, efd_off) = match hit {
        Some(_) => (sexs_free(&p, y0, eq.efd, e_on, t_off).0, p.e_max),
        None => sexs_free(&p, y0, eq.efd, e_on, t_off),
    };
    let reference = |t: f64| -> (f64, f64) {
        if t < t_off {
            let (xll, efd) = sexs_free(&p, y0, eq.efd, e_on, t);
            match hit {
                Some(th) if t >= th => (xll, p.e_max),
                _ => (xll, efd),
            }
        } else {
            sexs_free(&p, xll_off, efd_off, y0, t - t_off)
        }
    };
    let (mut e_efd, mut e_xll) = (0.0f64, 0.0f64);
    for (i, &t) in run.t.iter().enumerate() {
        let (xll, efd) = reference(t);
        e_xll = e_xll.max((run.x[i][0] - xll).abs());
        e_efd = e_efd.max((run.out[i] - efd).abs());
    }
    (e_efd, e_xll, run.switches, hit)
}

#[test]
fn sexs_linear_response_matches_the_closed_form() {
    // Vs = 0.01 pu for 3 s (Efd rises toward 3 pu), then 0.
    let (e_efd, e_xll, switches, hit) = sexs_case(0.01, 3.0, 8.0);
    report("SEXS linear", &[("Efd", e_efd), ("XLL", e_xll)]);
    assert!(hit.is_none() && switches.is_empty(), "{switches:?}");
    assert!(e_efd <= TOL_OUT && e_xll <= TOL_OUT, "{e_efd:e} {e_xll:e}");
}

#[test]
fn sexs_field_limit_is_hit_at_the_closed_form_instant_held_and_released() {
    // Vs = 0.1 pu: K·y heads for 12 pu, the field is held at EMAX = 5 pu from the hit
    // (≈ 2.6 s); at 3.5 s the input drops and the lead part takes K·y to 4.66 pu, below
    // EMAX at once: released then.
    let (e_efd, e_xll, switches, hit) = sexs_case(0.1, 3.5, 8.0);
    let hit = hit.expect("the closed form reaches EMAX");
    report("SEXS limited", &[("Efd", e_efd), ("XLL", e_xll)]);
    let e_sw = check_switches(
        "SEXS",
        &switches,
        &[
            (hit, LimitState::Free, LimitState::AtUpper),
            (3.5, LimitState::AtUpper, LimitState::Free),
        ],
    );
    assert!(hit > 2.0 && hit < 3.5, "hit at {hit}");
    assert!(
        e_efd <= TOL_OUT && e_xll <= TOL_OUT,
        "{e_efd:e} {e_xll:e} {e_sw:e}"
    );
}

#[test]
fn sexs_parameters_are_checked_and_the_initial_field_must_be_inside_its_limits() {
    let eq = Equilibrium {
        efd: 2.0,
        v_t: 1.0,
        p_m: 0.8,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    };
    let bad = SexsParams {
        e_min: 5.0,
        ..sexs_params()
    };
    let e = DeviceData::Sexs(bad)
        .initialize("G1", &eq)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("SEXS") && e.contains("EMIN") && e.contains("EMAX"),
        "{e}"
    );
    let bad = SexsParams {
        t_e: 0.0,
        ..sexs_params()
    };
    let e = DeviceData::Sexs(bad)
        .initialize("G1", &eq)
        .unwrap_err()
        .to_string();
    assert!(e.contains("TE") && e.contains("> 0"), "{e}");
    let high = Equilibrium { efd: 6.0, ..eq };
    let e = DeviceData::Sexs(sexs_params())
        .initialize("G1", &high)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("Efd0 = 6.000000") && e.contains("[EMIN, EMAX]"),
        "{e}"
    );
}

// ------------------------------------------------------------------------------------
// TYPE2 (the paper's first-order exciter): TA·dEfd/dt = KA·(Vref + Vs − Vt) − Efd, the
// field held in the design's efd_limits. References: the exponential of a first-order lag
// under a constant input, E(τ) = u + (E0 − u)·e^{−τ/TA}, and under a ramp u = b − a·τ,
// E(τ) = b − a·τ + a·TA·(1 − e^{−τ/TA}) from E(0) = b; the hit instants in closed form.
// ------------------------------------------------------------------------------------

const T2_KA: f64 = 50.0;
const T2_TA: f64 = 0.05;

/// TYPE2 at rest at Efd0 = 2 pu, Vt0 = 1 pu, limits ±5 pu: Vref = 1 + 2/KA, and the
/// command u = 2 + KA·Vs at Vt = 1 pu.
fn type2_at_rest() -> (DeviceModel, Vec<f64>) {
    let eq = Equilibrium {
        efd: 2.0,
        v_t: 1.0,
        p_m: 0.8,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    };
    let p = excite_sim::device::Type2Params {
        k_a: T2_KA,
        t_a: T2_TA,
    };
    let (dev, x0) = DeviceData::Type2(p).initialize("G3", &eq).unwrap();
    assert_eq!(x0, vec![2.0]);
    let f = dev
        .first_order_field()
        .expect("TYPE2 is a first-order field");
    assert_eq!(f.v_ref, 1.0 + 2.0 / T2_KA);
    assert_eq!((f.efd_min, f.efd_max), (-5.0, 5.0));
    (dev, x0)
}

/// Largest |Efd − reference| over the run's rows.
fn max_err(run: &Run, reference: impl Fn(f64) -> f64) -> f64 {
    run.t
        .iter()
        .zip(&run.out)
        .map(|(&t, &e)| (e - reference(t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn type2_step_response_matches_the_exponential() {
    let (dev, x0) = type2_at_rest();
    // Vs = 0.02 pu for 0.3 s (u = 3 pu), then −0.01 pu (u = 1.5 pu).
    let sig = Signal::new()
        .then(0.0, |_| input(1.0, 0.0, 0.8, 0.02))
        .then(0.3, |_| input(1.0, 0.0, 0.8, -0.01));
    let run = simulate(&dev, &x0, &sig, 0.6);
    let e_off = 3.0 + (2.0 - 3.0) * (-0.3 / T2_TA).exp();
    let err = max_err(&run, |t| {
        if t < 0.3 {
            3.0 + (2.0 - 3.0) * (-t / T2_TA).exp()
        } else {
            1.5 + (e_off - 1.5) * (-(t - 0.3) / T2_TA).exp()
        }
    });
    report("TYPE2 step", &[("Efd", err)]);
    assert!(run.switches.is_empty(), "{:?}", run.switches);
    assert!(err <= TOL_OUT, "{err:e}");
}

#[test]
fn type2_field_limit_is_hit_at_the_closed_form_instant_held_and_released_on_a_ramp() {
    let (dev, x0) = type2_at_rest();
    // Vs = 0.1 pu: u = 7 pu, Efd hits EFD_MAX = 5 pu at t_h = TA·ln((7 − 2)/(7 − 5)). From
    // 0.3 s the command falls as u = 7 − 10·(t − 0.3): held while u ≥ 5, released at
    // t_r = 0.5 s (to the release margin 10⁻¹²·5 pu, 5·10⁻¹³ s); then the lag under the
    // ramp from 5 pu.
    let a = 10.0;
    let sig = Signal::new()
        .then(0.0, |_| input(1.0, 0.0, 0.8, 0.1))
        .then(0.3, move |t| {
            input(1.0, 0.0, 0.8, (5.0 - a * (t - 0.3)) / T2_KA)
        });
    let run = simulate(&dev, &x0, &sig, 0.8);
    let t_h = T2_TA * (5.0f64 / 2.0).ln();
    let t_r = 0.5;
    check_switches(
        "TYPE2 upper",
        &run.switches,
        &[
            (t_h, LimitState::Free, LimitState::AtUpper),
            (t_r, LimitState::AtUpper, LimitState::Free),
        ],
    );
    let err = max_err(&run, |t| {
        if t < t_h {
            7.0 + (2.0 - 7.0) * (-t / T2_TA).exp()
        } else if t < t_r {
            5.0
        } else {
            let tau = t - t_r;
            5.0 - a * tau + a * T2_TA * (1.0 - (-tau / T2_TA).exp())
        }
    });
    report("TYPE2 limit", &[("Efd", err)]);
    assert!(err <= TOL_OUT, "{err:e}");
    // Held, the field stays exactly at the limit (dEfd/dt = 0, no wind-up).
    for (i, &t) in run.t.iter().enumerate() {
        if t > t_h + 1e-9 && t < t_r - 1e-9 {
            assert_eq!(run.out[i], 5.0, "t = {t}");
        }
    }
}

#[test]
fn type2_lower_limit_is_held_and_released_when_the_command_jumps_back() {
    let (dev, x0) = type2_at_rest();
    // Vs = −0.2 pu: u = −8 pu, EFD_MIN = −5 pu reached at TA·ln((2 + 8)/(−5 + 8)); at
    // 0.4 s Vs = 0 (u = 2 pu): released at once, then back toward 2 pu from −5 pu.
    let sig = Signal::new()
        .then(0.0, |_| input(1.0, 0.0, 0.8, -0.2))
        .then(0.4, |_| input(1.0, 0.0, 0.8, 0.0));
    let run = simulate(&dev, &x0, &sig, 0.7);
    let t_h = T2_TA * (10.0f64 / 3.0).ln();
    check_switches(
        "TYPE2 lower",
        &run.switches,
        &[
            (t_h, LimitState::Free, LimitState::AtLower),
            (0.4, LimitState::AtLower, LimitState::Free),
        ],
    );
    let err = max_err(&run, |t| {
        if t < t_h {
            -8.0 + (2.0 + 8.0) * (-t / T2_TA).exp()
        } else if t < 0.4 {
            -5.0
        } else {
            2.0 + (-5.0 - 2.0) * (-(t - 0.4) / T2_TA).exp()
        }
    });
    assert!(err <= TOL_OUT, "{err:e}");
}

#[test]
fn type2_initial_field_outside_the_limits_is_refused_and_a_huge_gain_is_named() {
    let eq = Equilibrium {
        efd: 5.2,
        v_t: 1.0,
        p_m: 0.8,
        omega0: OMEGA0,
        efd_limits: (-5.0, 5.0),
    };
    let p = excite_sim::device::Type2Params {
        k_a: 40.0,
        t_a: 0.02,
    };
    let e = DeviceData::Type2(p).initialize("G7", &eq).unwrap_err();
    assert!(
        matches!(e, SimError::InitialFieldOutOfLimits { ref machine, efd, .. }
            if machine == "G7" && efd == 5.2),
        "{e}"
    );
    // Inside the limits: no note for a physical gain; KA = 1e12 is named with KA·ε.
    let ok = Equilibrium { efd: 2.0, ..eq };
    let (dev, _) = DeviceData::Type2(p).initialize("G7", &ok).unwrap();
    assert_eq!(dev.equilibrium_note("G7"), None);
    let huge = excite_sim::device::Type2Params { k_a: 1e12, ..p };
    let (dev, _) = DeviceData::Type2(huge).initialize("G7", &ok).unwrap();
    let note = dev.equilibrium_note("G7").unwrap();
    assert!(
        note.contains("KA = 1e12") && note.contains("KA·ε = 2.2e-4"),
        "{note}"
    );
    // The table reads KA, TA by the declared names and ranges.
    let e = DeviceData::from_table("TYPE2", "G7", &[-1.0, 0.02])
        .unwrap()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("G7") && e.contains("KA") && e.contains("-1"),
        "{e}"
    );
}
