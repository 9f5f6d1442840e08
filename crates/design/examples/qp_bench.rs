//! Benchmark of the constrained-MPC QP.
//!
//! 1. The paper's design (p = 1.5, N = 4, Tp = 4 s, Q = CᵀC, R = 1) with the default
//!    constraint set (10 uniform points over Tp, soft amplitude limits, no rate bounds).
//! 2. Two inputs with state constraints: two of the paper's chains (one per machine,
//!    the same Laguerre basis each), coupled through the weight Q = Cᵀ W C on the outputs
//!    (Δω₁, Δω₂) with W = [[1.5, −0.5], [−0.5, 1.5]] (the relative speed is weighted too),
//!    10 points, the amplitude limits |ṽ_k| ≤ v_max and one state row per input: the
//!    acceleration dΔω_k/dt = X[3k] bounded by ±a_max (some runs start at or beyond
//!    a_max, so σ_x is in use at their first instants).
//!
//! `cargo run --release -p excite-design --example qp_bench [-- REPEATS]`
//!
//! Instances come from closed-loop runs of the linearized chains: the augmented state
//! Z = [ż̃; Δω] is driven by v̇ = L(0)ᵀη from the QP (RK4 per 10 ms control step) from
//! several initial disturbances, with limits tight enough to be active early in each
//! run. Printed per case: median / p99 / max of the whole `solve` call over every
//! instant, over the constrained instants (those the unconstrained short-cut does not
//! answer), split into the warm-started ones and those that call Clarabel (and
//! Clarabel's solve alone); and, for comparison, the same instants solved by a second QP
//! with the warm start off, whose solutions the warm-started ones must reproduce.

use std::time::Instant;

use excite_design::{
    ConstrainedMpc, LinearModel, MpcDesign, MpcGains, QpMethod, QpSettings, QpStatus, StateRow,
    design_mpc,
};
use nalgebra::DMatrix;

/// CPU time of the calling thread [s] (Linux `CLOCK_THREAD_CPUTIME_ID`): unlike the wall
/// clock it does not count time the thread spent preempted on a busy machine.
#[cfg(target_os = "linux")]
fn thread_cpu_s() -> f64 {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a Linux constant.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

#[cfg(not(target_os = "linux"))]
fn thread_cpu_s() -> f64 {
    f64::NAN
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() as f64 * q).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("REPEATS must be a positive integer"))
        .unwrap_or(5);

    let model = LinearModel::triple_integrator();
    let design = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    let gains = design_mpc(&model, &design).expect("paper design");
    run(&Case {
        title: "paper design (N = 4)".into(),
        gains,
        settings: QpSettings::default(),
        initial: vec![
            vec![0.0, 0.0, 0.0, 0.2],
            vec![0.2, 0.0, 0.0, 0.0],
            vec![0.0, -0.1, 0.04, 0.05],
            vec![-0.1, 0.05, -0.03, -0.1],
        ],
        v_index: vec![2],
        v_max: 0.05,
        state_bounds: vec![],
        repeats,
    });

    // Two chains: x_m = [z̃₁; z̃₂] (6 states), X = [ż̃₁; ż̃₂; Δω₁; Δω₂] (8), ṽ_k = X[3k + 2].
    let mut am = DMatrix::<f64>::zeros(6, 6);
    let mut bm = DMatrix::<f64>::zeros(6, 2);
    let mut cm = DMatrix::<f64>::zeros(2, 6);
    for k in 0..2 {
        am[(3 * k, 3 * k + 1)] = 1.0;
        am[(3 * k + 1, 3 * k + 2)] = 1.0;
        bm[(3 * k + 2, k)] = 1.0;
        cm[(k, 3 * k)] = 1.0;
    }
    let model = LinearModel::new(am, bm, cm).expect("two chains");
    let (_, _, c) = model.augmented();
    let w = DMatrix::from_row_slice(2, 2, &[1.5, -0.5, -0.5, 1.5]);
    let design = MpcDesign {
        p: vec![1.5, 1.5],
        n: vec![4, 4],
        tp: 4.0,
        q: c.transpose() * w * &c,
        r: vec![1.0, 1.0],
    };
    let gains = design_mpc(&model, &design).expect("two-chain design");
    let a_max = 0.02;
    run(&Case {
        title: "2 inputs (N = 4 + 4), one state row per input".into(),
        gains,
        settings: QpSettings {
            state_rows: vec![StateRow::unit(8, 0), StateRow::unit(8, 3)],
            ..QpSettings::default()
        },
        initial: vec![
            vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2, -0.1],
            vec![0.1, 0.0, 0.0, -0.05, 0.0, 0.0, 0.0, 0.0],
            vec![0.0, -0.05, 0.02, 0.0, 0.03, 0.0, 0.05, 0.1],
            vec![-0.02, 0.05, -0.03, 0.01, 0.0, 0.02, -0.1, 0.0],
        ],
        v_index: vec![2, 5],
        v_max: 0.05,
        state_bounds: vec![(-a_max, a_max); 2],
        repeats,
    });
}

/// One benchmark case: the design, the QP settings, the initial augmented states, where
/// ṽ_k sits in Z (for the chains ṽ_k = dz̃₃/dt is itself a state), the amplitude limit and
/// the state bounds (one pair per state row).
struct Case {
    title: String,
    gains: MpcGains,
    settings: QpSettings,
    initial: Vec<Vec<f64>>,
    v_index: Vec<usize>,
    v_max: f64,
    state_bounds: Vec<(f64, f64)>,
    repeats: usize,
}

fn run(case: &Case) {
    let gains = &case.gains;
    let settings = &case.settings;
    let (a, b) = (&gains.a, &gains.b);
    let na = a.nrows();
    let m = b.ncols();
    let t_setup = Instant::now();
    let mut qp = ConstrainedMpc::new(gains, settings).expect("QP set-up");
    let setup_s = t_setup.elapsed().as_secs_f64();
    // The same QP without the warm start, solving the same instants: the Clarabel path
    // for comparison, and a second method for the solutions.
    let cold_settings = QpSettings {
        warm_start: false,
        ..settings.clone()
    };
    let mut cold = ConstrainedMpc::new(gains, &cold_settings).expect("QP set-up");
    let state_rows = qp.rows().state;

    let dt = 0.01;
    let steps = 4000; // 40 s per run
    let (v_lo, v_hi) = (vec![-case.v_max; m], vec![case.v_max; m]);
    let mut call_us = Vec::new(); // solve() call, every instant
    let mut constrained_us = Vec::new(); // solve() call, instants the short-cut does not answer
    let mut constrained_cpu_us = Vec::new(); // the same in thread CPU time
    let mut warm_us = Vec::new(); // solve() call, instants answered by the warm start
    let mut clarabel_call_us = Vec::new(); // solve() call, instants that call Clarabel
    let mut clarabel_us = Vec::new(); // Clarabel's solve alone, same instants
    let mut cold_us = Vec::new(); // warm start off: solve() call, the constrained instants
    let mut cold_clarabel_us = Vec::new(); // warm start off: Clarabel's solve alone
    let mut iterations = Vec::new();
    let mut state_active = 0usize;
    let mut worst_final: f64 = 0.0;
    let mut worst_diff: f64 = 0.0;
    for _ in 0..case.repeats {
        for z0 in &case.initial {
            // Ż = A Z + B v̇ with v̇ held over the step.
            let mut z = z0.clone();
            for _ in 0..steps {
                let v: Vec<f64> = case.v_index.iter().map(|&i| z[i]).collect();
                let t0 = Instant::now();
                let out = cold.solve_with_states(&z, &v, &v_lo, &v_hi, &case.state_bounds);
                let cold_call = t0.elapsed().as_secs_f64();
                assert_eq!(
                    out.status,
                    QpStatus::Solved,
                    "benchmark instance not solved"
                );
                let cold_method = out.method;
                let cold_clarabel = out.solve_time_s;
                let eta_cold = out.eta.to_vec();

                let c0 = thread_cpu_s();
                let t0 = Instant::now();
                let out = qp.solve_with_states(&z, &v, &v_lo, &v_hi, &case.state_bounds);
                let call = t0.elapsed().as_secs_f64();
                let cpu = thread_cpu_s() - c0;
                assert_eq!(
                    out.status,
                    QpStatus::Solved,
                    "benchmark instance not solved"
                );
                let scale = eta_cold.iter().fold(1.0f64, |m, e| m.max(e.abs()));
                for (x, y) in out.eta.iter().zip(&eta_cold) {
                    worst_diff = worst_diff.max((x - y).abs() / scale);
                }
                let method = out.method;
                let v_dot = out.v_dot.to_vec();
                call_us.push(call * 1e6);
                if method != QpMethod::Unconstrained {
                    constrained_us.push(call * 1e6);
                    constrained_cpu_us.push(cpu * 1e6);
                    if method == QpMethod::WarmStart {
                        warm_us.push(call * 1e6);
                    } else {
                        clarabel_call_us.push(call * 1e6);
                        clarabel_us.push(out.solve_time_s * 1e6);
                        iterations.push(out.iterations as f64);
                    }
                    state_active +=
                        usize::from(qp.duals()[state_rows.clone()].iter().any(|&d| d > 0.0));
                }
                if cold_method != QpMethod::Unconstrained {
                    cold_us.push(cold_call * 1e6);
                    cold_clarabel_us.push(cold_clarabel * 1e6);
                }
                let f = |z: &[f64]| -> Vec<f64> {
                    (0..na)
                        .map(|i| {
                            (0..na).map(|j| a[(i, j)] * z[j]).sum::<f64>()
                                + (0..m).map(|k| b[(i, k)] * v_dot[k]).sum::<f64>()
                        })
                        .collect()
                };
                let add = |z: &[f64], k: &[f64], h: f64| -> Vec<f64> {
                    z.iter().zip(k).map(|(z, k)| z + h * k).collect()
                };
                let k1 = f(&z);
                let k2 = f(&add(&z, &k1, dt / 2.0));
                let k3 = f(&add(&z, &k2, dt / 2.0));
                let k4 = f(&add(&z, &k3, dt));
                for i in 0..na {
                    z[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
            let fin = z.iter().fold(0.0f64, |a, x| a.max(x.abs()))
                / z0.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if std::env::var("QP_BENCH_DEBUG").is_ok() {
                eprintln!("run from {z0:?}: final max |Z| / initial = {fin:e}");
            }
            worst_final = worst_final.max(fin);
        }
    }
    assert!(
        worst_final < 0.05,
        "closed-loop runs must settle (final/initial max |Z| = {worst_final})"
    );
    let n = call_us.len();
    let nc = constrained_us.len();
    for v in [
        &mut call_us,
        &mut constrained_us,
        &mut constrained_cpu_us,
        &mut warm_us,
        &mut clarabel_call_us,
        &mut clarabel_us,
        &mut cold_us,
        &mut cold_clarabel_us,
        &mut iterations,
    ] {
        v.sort_by(f64::total_cmp);
    }
    let st = qp.stats();
    println!(
        "constrained MPC QP, {} ({} inputs, {} uniform points over Tp, rate bounds: {:?}, \
         state rows: {}), {n} instants from {} closed-loop runs of {} s",
        case.title,
        m,
        settings.n_points,
        settings.rate_bounds,
        settings.state_rows.len(),
        case.repeats * case.initial.len(),
        steps as f64 * dt
    );
    let (n_amp, n_hard) = qp.n_rows();
    println!(
        "  {} rows of G ({n_amp} amplitude, {} state, {} slack signs), {} unknowns",
        n_hard + qp.n_slack(),
        state_rows.len(),
        qp.n_slack(),
        qp.primal().len()
    );
    println!(
        "  set-up (ConstrainedMpc::new): {:.1} µs; limits active at {nc} instants ({:.1} %, a \
         state row at {state_active}): warm start {} , Clarabel {} (polished {}), slack used \
         {} (σ_x {}), fallbacks {}; Clarabel iterations median {} max {}",
        setup_s * 1e6,
        100.0 * nc as f64 / n as f64,
        st.warm,
        st.clarabel,
        st.polished,
        st.slack_used,
        st.state_slack_used,
        st.fallbacks,
        percentile_or_nan(&iterations, 0.5),
        iterations.last().copied().unwrap_or(f64::NAN)
    );
    println!(
        "  warm-started against Clarabel-only solutions: worst |Δη| / max(1, |η|) = {worst_diff:.1e}"
    );
    println!(
        "  {:<58}{:>8}{:>10}{:>10}{:>10}",
        "[µs]", "count", "median", "p99", "max"
    );
    for (name, v) in [
        ("solve() call, every instant (defaults)", &call_us),
        (
            "solve() call, constrained instants (defaults)",
            &constrained_us,
        ),
        ("  the same in thread CPU time", &constrained_cpu_us),
        ("  of which answered by the warm start", &warm_us),
        ("  of which calling Clarabel", &clarabel_call_us),
        ("    Clarabel's solve alone", &clarabel_us),
        (
            "warm start off: solve() call, constrained instants",
            &cold_us,
        ),
        ("warm start off: Clarabel's solve alone", &cold_clarabel_us),
    ] {
        println!(
            "  {:<58}{:>8}{:>10.2}{:>10.2}{:>10.2}",
            name,
            v.len(),
            percentile_or_nan(v, 0.5),
            percentile_or_nan(v, 0.99),
            v.last().copied().unwrap_or(f64::NAN)
        );
    }
}

fn percentile_or_nan(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        f64::NAN
    } else {
        percentile(sorted, q)
    }
}
