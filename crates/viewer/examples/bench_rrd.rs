//! Overhead of the `.rrd` sink: `cargo run --release -p excite-viewer --example bench_rrd
//! [-- REPS]`.
//!
//! The 20-s case 1 of the paper (bolted fault at bus 32, 10 s → 10.12 s, line 15–16
//! monitored) on the IEEE 39-bus system, with the AVR alone (LZ4-compressed file, the
//! default, and uncompressed) and with FBL-MPC on G3 and G4 (exact Lie derivatives). For each: the median wall time of the run alone
//! (`Simulation::run`, trajectory included) and of the run followed by everything the CLI
//! does for the recording (record conversion with δ − δ_COI, sink open, design panel,
//! logging, blueprint, flush and footer), with the breakdown, the file size and the
//! ratio (run + recording) / run; medians and minima (the minima estimate an idle
//! machine), and the CPU time of the recording summed over all threads.

use std::path::PathBuf;
use std::time::Instant;

use excite_design::{LinearModel, MpcDesign, design_mpc, lqr};
use excite_grid::{Complex64, Disturbance, Network};
use excite_sim::control::fbl::{FblController, FblLaw, FblSettings, LieSource};
use excite_sim::{
    AvrOnly, Controller, MachineTable, ModelOptions, PowerSystem, Scenario, SimSettings,
    Simulation, TimedDisturbance,
};
use excite_viewer::{RerunSink, RerunSinkOptions, Sink, design_record, run_record};
use nalgebra::DMatrix;

/// (median, min) of a sample.
fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0])
}

/// CPU time of the whole process so far (all threads, finished ones included) [ms], from
/// /proc/self/stat (10-ms ticks: meaningful summed over many repetitions).
fn process_cpu_ms() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let f: Vec<&str> = s[s.rfind(')')? + 2..].split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks * 10.0)
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10)
        .max(1);
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39");
    let net = Network::from_matpower_file(&dir.join("case39.m")).expect("case39.m");
    let table = MachineTable::from_csv_file(&dir.join("machines.csv")).expect("machines.csv");
    let sys = PowerSystem::new(net, table, Some(39), ModelOptions::default()).expect("system");
    let case1 = Scenario {
        name: "case1".into(),
        description: "bolted fault at bus 32".into(),
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::BusFault {
                bus: 32,
                z: Complex64::new(0.0, 0.0),
            },
            t_on: 10.0,
            t_off: Some(10.12),
        }],
        monitored_lines: vec![(15, 16)],
        t_end: 20.0,
    };
    let sim = Simulation::from_scenario(&sys, &case1, &SimSettings::default()).expect("sim");

    let model = LinearModel::triple_integrator();
    let d = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    let mpc = design_mpc(&model, &d).expect("MPC design");
    let lq = lqr(
        &model.am,
        &model.bm,
        &(model.cm.transpose() * &model.cm),
        &DMatrix::from_element(1, 1, 1.0),
    )
    .expect("LQR design");
    let settings = FblSettings::new(&["G3", "G4"], LieSource::Exact);
    let make = |name: &str| -> Box<dyn Controller> {
        match name {
            "avr" => Box::new(AvrOnly),
            _ => Box::new(
                FblController::new(sim.model(), &settings, FblLaw::mpc(&mpc).expect("law"))
                    .expect("controller"),
            ),
        }
    };

    let out = std::env::temp_dir().join(format!("excite-bench-rrd-{}", std::process::id()));
    std::fs::create_dir_all(&out).expect("temp dir");
    println!(
        "case1, 20 s, {reps} repetitions (medians); rerun SDK {}",
        excite_viewer::launch::sdk_version()
    );
    for (name, compress) in [("avr", true), ("avr", false), ("mpc", true)] {
        let (mut run, mut total) = (Vec::new(), Vec::new());
        let (mut conv, mut open, mut log, mut fin) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut bytes, mut rows) = (0, 0);
        let mut cpu_run = 0.0;
        let mut cpu_rec = 0.0;
        for k in 0..reps + 1 {
            let mut c = make(name);
            let c0 = process_cpu_ms();
            let t0 = Instant::now();
            let result = sim.run(c.as_mut()).expect("run");
            let t1 = Instant::now();
            let c1 = process_cpu_ms();
            let rec = run_record(sim.model(), &result).expect("record");
            let design = design_record("paper", &model, &mpc, &lq, 201).expect("design");
            let t2 = Instant::now();
            let opts =
                RerunSinkOptions::file(out.join(format!("{name}.rrd"))).with_compression(compress);
            let mut sink = RerunSink::new(opts).expect("sink");
            let t3 = Instant::now();
            sink.design(&design).expect("design");
            sink.run(&rec).expect("log");
            let t4 = Instant::now();
            let report = sink.finish().expect("finish");
            let t5 = Instant::now();
            let c2 = process_cpu_ms();
            if k == 0 {
                // The first recording of the process also pays one-time set-up costs.
                if name == "avr" && compress {
                    println!(
                        "first recording of the process (cold): {:.2} ms",
                        (t5 - t1).as_secs_f64() * 1e3
                    );
                }
                continue; // warm-up
            }
            if let (Some(c0), Some(c1), Some(c2)) = (c0, c1, c2) {
                cpu_run += c1 - c0;
                cpu_rec += c2 - c1;
            }
            let s = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            run.push(s(t0, t1));
            total.push(s(t0, t5));
            conv.push(s(t1, t2));
            open.push(s(t2, t3));
            log.push(s(t3, t4));
            fin.push(s(t4, t5));
            bytes = report.file_bytes;
            rows = report.rows;
        }
        let ((r, r_min), (t, t_min)) = (stats(run), stats(total));
        let f = |v: Vec<f64>| {
            let (m, n) = stats(v);
            format!("{m:.2} ({n:.2})")
        };
        println!(
            "{name:>4} ({}): run {r:.2} ms (min {r_min:.2}); run + .rrd {t:.2} ms (min {t_min:.2}); \
             ratio {:.2} (of minima {:.2})",
            if compress { "LZ4" } else { "uncompressed" },
            t / r,
            t_min / r_min
        );
        println!(
            "      recording, median (min) [ms]: records {}, open {}, design + run logged {}, \
             finish {}; CPU per repetition (all threads): run {:.1} ms, recording {:.1} ms; \
             {rows} rows, {:.0} KiB",
            f(conv),
            f(open),
            f(log),
            f(fin),
            cpu_run / reps as f64,
            cpu_rec / reps as f64,
            bytes as f64 / 1024.0
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
