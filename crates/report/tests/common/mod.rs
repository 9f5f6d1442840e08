//! A synthetic report with analytic signals, shared by the tests.
#![allow(dead_code)]

use excite_report::*;

/// Output interval of the synthetic runs [s].
pub const DT: f64 = 0.01;
pub const T_ON: f64 = 10.0;
pub const T_OFF: f64 = 10.12;
pub const T_END: f64 = 20.0;

/// Time grid 0, DT, …, T_END with both rows at T_ON and T_OFF (left and right limits).
pub fn time_grid() -> Vec<f64> {
    let mut t = Vec::new();
    let n = (T_END / DT).round() as usize;
    for k in 0..=n {
        let tk = k as f64 * DT;
        t.push(tk);
        if (tk - T_ON).abs() < 1e-9 || (tk - T_OFF).abs() < 1e-9 {
            t.push(tk);
        }
    }
    t
}

/// Δω of controller `k`: A e^{−σ s} sin(ω s), s = t − T_ON, σ = 0.3 (k + 1).
pub fn dw_signal(t: f64, k: usize) -> f64 {
    let s = t - T_ON;
    if s <= 0.0 {
        0.0
    } else {
        0.02 * (-0.3 * (k as f64 + 1.0) * s).exp() * (2.0 * std::f64::consts::PI * 1.1 * s).sin()
    }
}

fn trace(t: &[f64], name: &str, k: usize, unstable: bool, g: f64) -> MachineTrace {
    let n = t.len();
    let mut m = MachineTrace {
        name: name.into(),
        ..Default::default()
    };
    for i in 0..n {
        let ti = t[i];
        // During the fault (including its right-limit row at T_ON, excluding the left-limit
        // row), Vt drops to 0.2 pu.
        let faulted = (ti > T_ON && ti < T_OFF)
            || (ti == T_ON && i > 0 && t[i - 1] == T_ON)
            || (ti == T_OFF && i + 1 < n && t[i + 1] == T_OFF);
        let s = (ti - T_ON).max(0.0);
        let dw = g * dw_signal(ti, k);
        let delta = if unstable && ti > T_ON {
            0.3 + 0.5 * s * s
        } else {
            0.3 + 5.0 * dw
        };
        m.delta_coi.push(delta);
        m.dw.push(if unstable && ti > T_ON { 0.5 * s } else { dw });
        m.vt.push(if faulted { 0.2 } else { 1.0 - 2.0 * dw.abs() });
        m.efd.push(if faulted { 5.0 } else { 2.0 + 50.0 * dw });
        m.vc.push(if k == 0 { 0.0 } else { -10.0 * dw });
        m.pe.push(7.0 + 30.0 * dw);
    }
    m
}

pub fn controllers() -> Vec<ControllerInfo> {
    [
        ("avr", "AVR"),
        ("lqr", "FBL-LQR"),
        ("mpc", "FBL-MPC"),
        ("cmpc", "FBL-CMPC"),
    ]
    .iter()
    .map(|(k, l)| ControllerInfo {
        key: k.to_string(),
        label: l.to_string(),
    })
    .collect()
}

fn metrics(name: &str, k: usize) -> MachineMetrics {
    MachineMetrics {
        name: name.into(),
        max_swing_rad: 0.1 / (k as f64 + 1.0),
        peak_dw: 0.02 / (k as f64 + 1.0),
        settling_time_s: if k == 0 {
            None
        } else {
            Some(13.0 / (k as f64 + 1.0))
        },
        min_vt: 0.2,
        time_at_field_limit_s: if k == 2 { 0.123 } else { 0.0 },
        time_near_field_limit_s: if k >= 2 { 0.5 * k as f64 } else { 0.0 },
        vc_sq_integral: 1e-3 * k as f64,
    }
}

/// A run of controller `k` of `controllers()` on `case`; `unstable` makes it lose
/// synchronism (G3 at 12.5 s).
pub fn run(case: &str, k: usize, unstable: bool) -> RunData {
    let t = time_grid();
    let c = controllers()[k].clone();
    let machines = vec![
        trace(&t, "G3", k, unstable, 1.0),
        trace(&t, "G4", k, false, -0.7),
    ];
    let p: Vec<f64> = t
        .iter()
        .map(|&x| 500.0 + 4000.0 * dw_signal(x, k))
        .collect();
    RunData {
        case: case.into(),
        controller: c,
        outcome: if unstable {
            Outcome::LostSynchronism {
                lost: vec![("G3".into(), 12.5)],
            }
        } else {
            Outcome::Stable
        },
        final_offset_hz: Some(0.0),
        max_rel_angle_rad: Some(0.5 + k as f64),
        metrics: vec![metrics("G3", k), metrics("G4", k)],
        cpu_s: Some(0.01 * (k + 1) as f64),
        steps: 100,
        rhs_evals: 700,
        traces: Some(Traces {
            t,
            machines,
            lines: vec![LineTrace {
                from: 15,
                to: 16,
                p_mw: p,
            }],
        }),
        qp: if k == 3 {
            vec![QpStats {
                machines: "G3, G4".into(),
                solves: 1000,
                solver_calls: Some(10),
                warm_starts: Some(3),
                fallbacks: 1,
                slack_used: 2,
                iterations_mean: Some(11.5),
                solve_median_s: Some(25e-6),
                solve_p99_s: Some(90e-6),
                solve_max_s: Some(120e-6),
                total_s: Some(0.0123),
                clipped: Some(7),
                max_field_violation_pu: None,
                constraints: Some("field".into()),
                efd_pred_rms: Some((0.01, 0.05)),
            }]
        } else {
            Vec::new()
        },
    }
}

/// Laguerre functions l_i(τ) = √(2p) e^{−pτ} L_{i−1}(2pτ) (closed form, Laguerre
/// polynomials by their recurrence).
pub fn laguerre_curves(p: f64, n: usize, tp: f64) -> LaguerreCurves {
    let tau: Vec<f64> = (0..=400).map(|k| tp * k as f64 / 400.0).collect();
    let l = (0..n)
        .map(|i| {
            tau.iter()
                .map(|&t| {
                    let x = 2.0 * p * t;
                    let (mut l0, mut l1) = (1.0, 1.0 - x);
                    let li = if i == 0 {
                        l0
                    } else {
                        for k in 1..i {
                            let l2 = ((2 * k + 1) as f64 - x) * l1 / (k + 1) as f64
                                - k as f64 * l0 / (k + 1) as f64;
                            l0 = l1;
                            l1 = l2;
                        }
                        l1
                    };
                    (2.0 * p).sqrt() * (-p * t).exp() * li
                })
                .collect()
        })
        .collect();
    LaguerreCurves {
        label: "input 1".into(),
        p,
        tau,
        l,
    }
}

pub fn design() -> DesignData {
    DesignData {
        parameters: vec![Parameter {
            name: "p".into(),
            value: "1.5".into(),
            unit: "1/s".into(),
            meaning: "Laguerre pole".into(),
        }],
        l0: vec![("input 1".into(), vec![3f64.sqrt(); 4])],
        omega: Matrix::from_rows(&[
            vec![2.0, 0.1, 0.0, 0.0],
            vec![0.1, 2.0, 0.1, 0.0],
            vec![0.0, 0.1, 2.0, 0.1],
            vec![0.0, 0.0, 0.1, 2.0],
        ])
        .unwrap(),
        psi: Matrix::from_rows(&[
            vec![1.0, 2.0, 3.0, 4.0],
            vec![0.5, 0.25, 0.125, 1e-7],
            vec![0.0, 0.0, 0.0, 0.0],
            vec![-1.0, -2.0, -3.0, -4.0],
        ])
        .unwrap(),
        k_mpc: Matrix::from_rows(&[vec![1.23456789, 2.0, 3.0, 0.5]]).unwrap(),
        mpc_states: vec!["ż1".into(), "ż2".into(), "ż3".into(), "y".into()],
        k_lqr: Matrix::from_rows(&[vec![1.0, 2.0, 2.0]]).unwrap(),
        lqr_states: vec!["z1".into(), "z2".into(), "z3".into()],
        // Butterworth-like poles: −1, −1/2 ± j√3/2 (ζ = 0.5, ωn = 1).
        mpc_poles: vec![
            Pole {
                re: -0.5,
                im: 3f64.sqrt() / 2.0,
            },
            Pole {
                re: -0.5,
                im: -(3f64.sqrt()) / 2.0,
            },
            Pole { re: -1.0, im: 0.0 },
            Pole { re: -2.0, im: 0.0 },
        ],
        lqr_poles: vec![
            Pole {
                re: -0.5,
                im: 3f64.sqrt() / 2.0,
            },
            Pole {
                re: -0.5,
                im: -(3f64.sqrt()) / 2.0,
            },
            Pole { re: -1.0, im: 0.0 },
        ],
        laguerre: vec![laguerre_curves(1.5, 4, 4.0)],
        notes: vec![("Riccati residual".into(), "1e-15".into())],
    }
}

/// A report with two cases; in case2 FBL-LQR loses synchronism.
pub fn report() -> Report {
    let cases = ["case1", "case2"];
    let mut runs = Vec::new();
    for c in cases {
        for k in 0..4 {
            runs.push(run(c, k, c == "case2" && k == 1));
        }
    }
    Report {
        meta: Meta {
            design: "synthetic".into(),
            description: "a synthetic test report".into(),
            design_file: "designs/synthetic.toml".into(),
            command: "excite report designs/synthetic.toml".into(),
            versions: vec![("excite".into(), "0.1.0".into())],
            remarks: vec![],
        },
        system: vec![("network".into(), "none".into())],
        design: design(),
        cases: cases
            .iter()
            .map(|c| CaseData {
                name: c.to_string(),
                description: format!("{c}: a fault"),
                t_end: T_END,
                events: vec![EventSpan {
                    t_on: T_ON,
                    t_off: Some(T_OFF),
                    label: "bolted fault at bus 32".into(),
                }],
            })
            .collect(),
        controllers: controllers(),
        machines: vec!["G3".into(), "G4".into()],
        efd_limits: (-5.0, 5.0),
        lines: vec![(15, 16)],
        runs,
        lie: vec![LieRow {
            case: "case1".into(),
            controller: "FBL-MPC".into(),
            machine: "G3".into(),
            quantity: LieQuantity::Lf2,
            rms_diff: 0.5,
            max_diff: 2.0,
            rms_exact: 4.0,
        }],
        // An oscillatory unstable pair and a damped one (one eigenvalue of each pair).
        modes: vec![Pole { re: 0.05, im: 6.0 }, Pole { re: -0.3, im: 4.0 }],
        margins: vec![MarginTable {
            testbed: None,
            criterion: "max |δᵢ − δⱼ| ≥ 180°".into(),
            horizon_s: 5.0,
            locations: vec!["bus:16".into(), "line:2-30@0.5".into()],
            controllers: vec!["avr".into(), "lqr".into()],
            cells: vec![
                vec![MarginCell::Cct(0.1528), MarginCell::Cct(0.1235)],
                vec![
                    MarginCell::Skipped("islands G10".into()),
                    MarginCell::StableUpTo(1.0),
                ],
            ],
        }],
        robustness: vec![RobustRow {
            fault: "bus:16".into(),
            controller: "avr".into(),
            perturbation: "H=±20%; 8 samples, seed 1".into(),
            samples: 8,
            skipped: 0,
            stable_at_s: 0.12,
            stable_share: 0.75,
            cct_median_s: Some(0.15),
            cct_p5_s: Some(0.13),
            cct_p95_s: Some(0.17),
            criterion: "pairwise 180°".into(),
            horizon_s: 5.0,
        }],
        pss: None,
        mode_sets: Vec::new(),
        mode_notes: Vec::new(),
        testbeds: None,
        local_stability: Vec::new(),
        load_sensitivity: None,
        main_controllers: Vec::new(),
    }
}
pub mod svg;
