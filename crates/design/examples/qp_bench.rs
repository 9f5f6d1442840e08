//! Benchmark of the constrained-MPC QP for the paper's design (p = 1.5, N = 4, Tp = 4 s,
//! Q = CᵀC, R = 1) with the default constraint set (10 uniform points over Tp, soft
//! amplitude limits, no rate bounds).
//!
//! `cargo run --release -p excite-design --example qp_bench [-- REPEATS]`
//!
//! Instances come from closed-loop runs of the linearized chain: the augmented state
//! Z = [ż̃; Δω] is driven by v̇ = L(0)ᵀη from the QP (RK4 per 10 ms control step) from
//! several initial disturbances, with |ṽ| ≤ v_max tight enough that the limits are
//! active early in each run. Printed: median / p99 / max of the whole `solve` call over
//! every instant, over the constrained instants (those the unconstrained short-cut does
//! not answer), split into the warm-started ones and those that call Clarabel (and
//! Clarabel's solve alone); and, for comparison, the same instants solved by a second QP
//! with the warm start off, whose solutions the warm-started ones must reproduce.

use std::time::Instant;

use excite_design::{
    ConstrainedMpc, LinearModel, MpcDesign, QpMethod, QpSettings, QpStatus, design_mpc,
};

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
    let settings = QpSettings::default();
    let t_setup = Instant::now();
    let mut qp = ConstrainedMpc::new(&gains, &settings).expect("QP set-up");
    let setup_s = t_setup.elapsed().as_secs_f64();
    // The same QP without the warm start, solving the same instants: the Clarabel path
    // for comparison, and a second method for the solutions.
    let cold_settings = QpSettings {
        warm_start: false,
        ..settings.clone()
    };
    let mut cold = ConstrainedMpc::new(&gains, &cold_settings).expect("QP set-up");

    let dt = 0.01;
    let steps = 4000; // 40 s per run
    let v_max = 0.05;
    let initial: [[f64; 4]; 4] = [
        [0.0, 0.0, 0.0, 0.2],
        [0.2, 0.0, 0.0, 0.0],
        [0.0, -0.1, 0.04, 0.05],
        [-0.1, 0.05, -0.03, -0.1],
    ];
    let mut call_us = Vec::new(); // solve() call, every instant
    let mut constrained_us = Vec::new(); // solve() call, instants the short-cut does not answer
    let mut constrained_cpu_us = Vec::new(); // the same in thread CPU time
    let mut warm_us = Vec::new(); // solve() call, instants answered by the warm start
    let mut clarabel_call_us = Vec::new(); // solve() call, instants that call Clarabel
    let mut clarabel_us = Vec::new(); // Clarabel's solve alone, same instants
    let mut cold_us = Vec::new(); // warm start off: solve() call, the constrained instants
    let mut cold_clarabel_us = Vec::new(); // warm start off: Clarabel's solve alone
    let mut iterations = Vec::new();
    let mut worst_final: f64 = 0.0;
    let mut worst_diff: f64 = 0.0;
    for _ in 0..repeats {
        for z0 in &initial {
            // x = [Z (4); ṽ]; Ż = A Z + B v̇, ṽ̇ = v̇ with v̇ held over the step.
            let (a, b, _) = model.augmented();
            let mut z = *z0;
            // For the chain the third augmented state is ṽ itself (dz̃₃/dt = ṽ).
            let mut v = z0[2];
            for _ in 0..steps {
                let t0 = Instant::now();
                let out = cold.solve(&z, v, -v_max, v_max);
                let cold_call = t0.elapsed().as_secs_f64();
                assert_eq!(
                    out.status,
                    QpStatus::Solved,
                    "benchmark instance not solved"
                );
                let cold_method = out.method;
                let cold_clarabel = out.solve_time_s;
                let eta_cold: [f64; 4] = std::array::from_fn(|i| out.eta[i]);

                let c0 = thread_cpu_s();
                let t0 = Instant::now();
                let out = qp.solve(&z, v, -v_max, v_max);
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
                call_us.push(call * 1e6);
                if out.method != QpMethod::Unconstrained {
                    constrained_us.push(call * 1e6);
                    constrained_cpu_us.push(cpu * 1e6);
                    if out.method == QpMethod::WarmStart {
                        warm_us.push(call * 1e6);
                    } else {
                        clarabel_call_us.push(call * 1e6);
                        clarabel_us.push(out.solve_time_s * 1e6);
                        iterations.push(out.iterations as f64);
                    }
                }
                if cold_method != QpMethod::Unconstrained {
                    cold_us.push(cold_call * 1e6);
                    cold_clarabel_us.push(cold_clarabel * 1e6);
                }
                let v_dot = out.v_dot[0];
                let f = |z: &[f64; 4]| -> [f64; 4] {
                    let mut d = [0.0; 4];
                    for i in 0..4 {
                        for j in 0..4 {
                            d[i] += a[(i, j)] * z[j];
                        }
                        d[i] += b[(i, 0)] * v_dot;
                    }
                    d
                };
                let add = |z: &[f64; 4], k: &[f64; 4], h: f64| -> [f64; 4] {
                    std::array::from_fn(|i| z[i] + h * k[i])
                };
                let k1 = f(&z);
                let k2 = f(&add(&z, &k1, dt / 2.0));
                let k3 = f(&add(&z, &k2, dt / 2.0));
                let k4 = f(&add(&z, &k3, dt));
                for i in 0..4 {
                    z[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
                v += dt * v_dot;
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
        "constrained MPC QP, paper design (N = 4, {} uniform points over Tp, rate bounds: {:?}), \
         {n} instants from {} closed-loop runs of {} s",
        settings.n_points,
        settings.rate_bounds,
        repeats * initial.len(),
        steps as f64 * dt
    );
    println!(
        "  set-up (ConstrainedMpc::new): {:.1} µs; limits active at {nc} instants ({:.1} %): \
         warm start {} , Clarabel {} (polished {}), slack used {}, fallbacks {}; \
         Clarabel iterations median {} max {}",
        setup_s * 1e6,
        100.0 * nc as f64 / n as f64,
        st.warm,
        st.clarabel,
        st.polished,
        st.slack_used,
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
