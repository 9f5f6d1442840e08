//! Benchmark: power flow and network reduction of the 39-bus case, and of a synthetic
//! network of about 3000 buses (tiled copies of case39) to show how they scale.
//!
//! Run: `cargo run -p excite-grid --release --example bench_pf [-- CASE.m]`

use std::path::PathBuf;
use std::time::{Duration, Instant};

use excite_grid::{
    Branch, Complex64, Disturbance, InitialGuess, Network, NetworkReduction, PowerFlowOptions,
    solve_power_flow_from,
};

/// Median and minimum of `reps` timings of `f` (after one warm-up call).
fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (Duration, Duration) {
    std::hint::black_box(f());
    let mut t: Vec<Duration> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            std::hint::black_box(f());
            s.elapsed()
        })
        .collect();
    t.sort_unstable();
    (t[reps / 2], t[0])
}

fn show(what: &str, (median, min): (Duration, Duration)) {
    println!(
        "{what:<58} median {:>10.3} ms   min {:>10.3} ms",
        median.as_secs_f64() * 1e3,
        min.as_secs_f64() * 1e3
    );
}

/// x'd per in-service generator: the project's machine table for case39 buses, else 0.05.
fn x_d_prime(net: &Network, root: &std::path::Path) -> Vec<f64> {
    let text =
        std::fs::read_to_string(root.join("designs/ieee39/machines.csv")).unwrap_or_default();
    let mut rows = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<&str> = rows.next().unwrap_or("").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n);
    let table: Vec<(u32, f64)> = match (col("bus"), col("xd_p")) {
        (Some(b), Some(x)) => rows
            .filter_map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                Some((f.get(b)?.parse().ok()?, f.get(x)?.parse().ok()?))
            })
            .collect(),
        _ => Vec::new(),
    };
    net.gens
        .iter()
        .filter(|g| g.in_service)
        .map(|g| {
            let local = g.bus % 1000;
            table.iter().find(|r| r.0 == local).map_or(0.05, |r| r.1)
        })
        .collect()
}

/// `copies` renumbered copies of `net` (bus id + 1000·k), chained by tie lines from bus 16
/// of copy k to bus 3 of copy k+1 and from bus 26 of copy k to bus 5 of copy k+1 (x = 0.05,
/// r = 0.004). Only copy 0 keeps its slack bus.
fn tiled(net: &Network, copies: u32) -> Network {
    let mut buses = Vec::new();
    let mut branches = Vec::new();
    let mut gens = Vec::new();
    for k in 0..copies {
        let off = 1000 * k;
        for b in &net.buses {
            let mut b = b.clone();
            b.id += off;
            if k > 0 && b.kind == excite_grid::BusType::Slack {
                b.kind = excite_grid::BusType::Pv;
            }
            buses.push(b);
        }
        for br in &net.branches {
            let mut br = br.clone();
            br.from += off;
            br.to += off;
            branches.push(br);
        }
        for g in &net.gens {
            let mut g = g.clone();
            g.bus += off;
            gens.push(g);
        }
        if k + 1 < copies {
            for (a, b) in [(16, 3), (26, 5)] {
                branches.push(Branch {
                    from: off + a,
                    to: off + 1000 + b,
                    r: 0.004,
                    x: 0.05,
                    b: 0.1,
                    ratio: 1.0,
                    angle_deg: 0.0,
                    in_service: true,
                });
            }
        }
    }
    Network::new(
        &format!("{}x{copies}", net.name),
        net.base_mva,
        buses,
        branches,
        gens,
    )
    .expect("tiled network is valid")
}

fn bench(net: &Network, root: &std::path::Path, reps: usize) {
    let opts = PowerFlowOptions::default();
    println!(
        "\n{}: {} buses, {} branches, {} generators",
        net.name,
        net.buses.len(),
        net.branches.len(),
        net.gens.len()
    );
    for start in [InitialGuess::Case, InitialGuess::Flat] {
        let pf = solve_power_flow_from(net, &opts, start).expect("power flow converges");
        show(
            &format!(
                "power flow, {start:?} start ({} iterations, mismatch {:.1e})",
                pf.iterations, pf.max_mismatch
            ),
            time(reps, || solve_power_flow_from(net, &opts, start).unwrap()),
        );
    }
    let pf = solve_power_flow_from(net, &opts, InitialGuess::Flat).unwrap();
    let x = x_d_prime(net, root);
    show(
        "NetworkReduction::new (loads, E', I at the power flow)",
        time(reps, || NetworkReduction::new(net, &pf, &x).unwrap()),
    );
    let red = NetworkReduction::new(net, &pf, &x).unwrap();
    let b16 = net.buses[net.bus_index(16).expect("bus 16")].id;
    let phases: [(&str, Vec<Disturbance>); 3] = [
        ("reduce: pre-fault", vec![]),
        (
            "reduce: bolted fault at bus 16",
            vec![Disturbance::BusFault {
                bus: b16,
                z: Complex64::new(0.0, 0.0),
            }],
        ),
        (
            "reduce: bolted fault in the middle of line 16-19",
            vec![Disturbance::LineFault {
                from: 16,
                to: 19,
                fraction: 0.5,
                z: Complex64::new(0.0, 0.0),
            }],
        ),
    ];
    for (what, d) in &phases {
        show(what, time(reps, || red.reduce(d).unwrap()));
    }
    show(
        "total: flat-start power flow + new + 3 phases",
        time(reps, || {
            let pf = solve_power_flow_from(net, &opts, InitialGuess::Flat).unwrap();
            let red = NetworkReduction::new(net, &pf, &x).unwrap();
            for (_, d) in &phases {
                std::hint::black_box(red.reduce(d).unwrap());
            }
        }),
    );
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let case = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("designs/ieee39/case39.m"));
    let net = Network::from_matpower_file(&case).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    bench(&net, &root, 200);
    if net.name == "case39" {
        bench(&tiled(&net, 77), &root, 5);
    }
}
