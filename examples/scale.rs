//! How excite's cost grows with the system: MATPOWER cases of 2,000–10,000 buses with a
//! classical machine per in-service generator (`MachineTable::classical_default`: H = 5 s,
//! x'_d = 0.3 pu on each generator's MBASE), constant-impedance loads, the algebraic
//! network, a bolted bus fault at 1 s cleared at 1.1 s, 10 s, Dormand–Prince (rtol 1e-6,
//! atol 1e-7, h_max 0.05 s), a row every 10 ms streamed as `excite run` streams it (no
//! file written). Prints, per case, the time of each stage, the integrator's work, the
//! time per right-hand side and the process's peak memory (each case in a process of its
//! own, so the peaks do not mix); then the 39-bus paper case 1 (AVR) on the reduced and
//! the algebraic formulations (best of several runs) and their ratio.
//!
//! Run: `cargo run --release --example scale -- [CASE.m …] [--mirror DIR]`
//!
//! With no case given it runs `designs/activsg2000/case_ACTIVSg2000.m`. `--mirror DIR`
//! adds `case2869pegase.m`, `case9241pegase.m` and `case_ACTIVSg10k.m` from a MATPOWER
//! `data/` folder (or a
//! MATPOWER git directory, read with `git show HEAD:data/…`); a case that is absent is
//! skipped with a message. The fault bus is the highest-voltage bus with the most
//! branches (ties: the lowest number), unless given as `CASE.m:BUS`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use excite_study::design_file::{DesignFile, Setting};
use excite_study::grid::{Complex64, Disturbance, Network};
use excite_study::sim::scenario::{Disturbance as PlantDisturbance, TimedDisturbance};
use excite_study::sim::{
    AvrOnly, ClassicalDefaults, IntegratorSettings, MachineKind, MachineTable, ModelOptions,
    NetworkFormulation, NetworkModel, PowerSystem, RowObserver, Scenario, SimSettings, Simulation,
    Trajectory,
};
use excite_study::{ScenarioOverrides, Study};

struct Nothing;
impl RowObserver for Nothing {
    fn recorded(&mut self, _: &Trajectory) {}
}

/// The peak resident memory of this process [MB] (Linux: VmHWM).
fn peak_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// The fault bus by the rule of the module doc.
fn default_fault_bus(net: &Network) -> u32 {
    let mut degree = std::collections::HashMap::<u32, usize>::new();
    for b in net.branches.iter().filter(|b| b.in_service) {
        *degree.entry(b.from).or_default() += 1;
        *degree.entry(b.to).or_default() += 1;
    }
    net.buses
        .iter()
        .max_by(|a, b| {
            a.base_kv
                .total_cmp(&b.base_kv)
                .then(degree.get(&a.id).cmp(&degree.get(&b.id)))
                .then(b.id.cmp(&a.id))
        })
        .map_or(0, |b| b.id)
}

/// The time of one network solution of `phase` [s] on the sparse and the dense path
/// (best of 3 × `n` solutions at the initial state), with the work of each: nnz(L + U)
/// and 2·n_machines² complex multiply-adds.
fn solve_costs(sim: &Simulation, n: usize) -> Option<[f64; 4]> {
    let model = sim.model();
    let mut phase = model.phases()[0].clone();
    let (_, nnz) = phase.sparse_size()?;
    let ng = model.n_machines();
    let x0 = sim.initial_state();
    let mut sol = excite_study::sim::network::NetworkSolution::<f64>::new(ng);
    model.solve_network(x0, &mut sol);
    let mut time = |dense: bool| {
        phase.set_dense(dense);
        phase.solve(&mut sol);
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            for _ in 0..n {
                phase.solve(std::hint::black_box(&mut sol));
            }
            best = best.min(t.elapsed().as_secs_f64() / n as f64);
        }
        best
    };
    let (sparse, dense) = (time(false), time(true));
    Some([sparse, dense, nnz as f64, 2.0 * (ng * ng) as f64])
}

/// One case in this process: prints one tab-separated line of figures.
fn one(path: &Path, bus: Option<u32>) -> Result<(), Box<dyn std::error::Error>> {
    let t0 = Instant::now();
    let network = Network::from_matpower_file(path)?;
    let t_parse = t0.elapsed().as_secs_f64();
    let machines = MachineTable::classical_default(&network, &ClassicalDefaults::default())?;
    let options = ModelOptions {
        kind: MachineKind::Classical,
        ..ModelOptions::default()
    };
    let (n_bus, n_branch) = (network.buses.len(), network.branches.len());
    let bus = bus.unwrap_or_else(|| default_fault_bus(&network));
    let t1 = Instant::now();
    let system =
        PowerSystem::new(network, machines, None, options)?.with_network_model(NetworkModel {
            formulation: NetworkFormulation::Algebraic,
            ..NetworkModel::default()
        })?;
    let t_pf = t1.elapsed().as_secs_f64();
    let scenario = Scenario {
        name: "fault".into(),
        description: String::new(),
        disturbances: vec![TimedDisturbance {
            disturbance: PlantDisturbance::Network(Disturbance::BusFault {
                bus,
                z: Complex64::new(0.0, 0.0),
            }),
            t_on: 1.0,
            t_off: Some(1.1),
        }],
        monitored_lines: Vec::new(),
        t_end: 10.0,
    };
    let settings = SimSettings {
        integrator: IntegratorSettings::Dopri5 {
            rtol: 1e-6,
            atol: 1e-7,
            h_max: 0.05,
        },
        output_dt: 0.01,
        stop_on_loss: false,
        ..SimSettings::default()
    };
    let t2 = Instant::now();
    let sim = Simulation::from_scenario(&system, &scenario, &settings)?;
    let t_prep = t2.elapsed().as_secs_f64();
    let (nodes, nnz) = sim.model().phases()[0].sparse_size().unwrap_or((0, 0));
    let costs = if std::env::var_os("SCALE_NO_COSTS").is_some() {
        None
    } else {
        solve_costs(&sim, if n_bus > 5000 { 20 } else { 200 })
    };
    let t3 = Instant::now();
    let r = sim.run_streamed(&mut AvrOnly, &mut Nothing, 4096)?;
    let t_run = t3.elapsed().as_secs_f64();
    let s = &r.summary;
    println!(
        "{}\t{n_bus}\t{n_branch}\t{}\t{bus}\t{nodes}\t{nnz}\t{t_parse:.4}\t{t_pf:.4}\t{t_prep:.4}\t\
         {t_run:.4}\t{}\t{}\t{:.1}\t{:.1}\t{:.2}\t{:.2}\t{:.1}\t{}",
        network_name(path),
        system.machines.machines.len(),
        s.steps,
        s.rhs_evals,
        t_run / s.rhs_evals as f64 * 1e6,
        costs.map_or(f64::NAN, |c| c[0] * 1e6),
        costs.map_or(f64::NAN, |c| c[0] / c[2] * 1e9),
        costs.map_or(f64::NAN, |c| c[1] / c[3] * 1e9),
        peak_mb(),
        s.status.failure().map_or_else(
            || if s.stable { "stable" } else { "unstable" }.to_string(),
            |(t, why)| format!("failed at {t:.3} s: {why}")
        ),
    );
    Ok(())
}

fn network_name(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into(),
    )
}

/// The 39-bus case 1 (AVR) on `formulation`: the best wall time of `n` runs [s].
fn ieee39(formulation: &str, n: usize) -> Result<(f64, usize), Box<dyn std::error::Error>> {
    let settings = [Setting {
        key: "network.formulation".into(),
        value: toml::Value::String(formulation.into()),
    }];
    let file = DesignFile::load_with(Path::new("designs/paper.toml"), &settings)?;
    let study = Study::load(file, None)?;
    let sc = study.scenario(Some("case1"), &ScenarioOverrides::default())?;
    let sim = study.simulation(&sc)?;
    if formulation == "algebraic" {
        let flat = Simulation::from_scenario(
            &study.system,
            &Scenario::flat("flat", 1.0),
            &SimSettings::default(),
        )?;
        if let Some(c) = solve_costs(&flat, 20000) {
            println!(
                "39-bus network solution: sparse {:.2} µs (nnz(L + U) {}, {:.2} ns per nnz), \
                 dense {:.2} µs (2n² = {}, {:.2} ns per multiply-add); automatic choice: {}",
                c[0] * 1e6,
                c[2],
                c[0] / c[2] * 1e9,
                c[1] * 1e6,
                c[3],
                c[1] / c[3] * 1e9,
                if sim.model().phases()[0].is_dense_algebraic() {
                    "dense"
                } else {
                    "sparse"
                }
            );
        }
    }
    let mut best = f64::INFINITY;
    let mut evals = 0;
    for _ in 0..n {
        let t = Instant::now();
        let r = sim.run(&mut AvrOnly)?;
        best = best.min(t.elapsed().as_secs_f64());
        evals = r.summary.rhs_evals;
    }
    Ok((best, evals))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--one") {
        let (path, bus) = match args[1].rsplit_once(':') {
            Some((p, b)) if b.parse::<u32>().is_ok() => (PathBuf::from(p), b.parse().ok()),
            _ => (PathBuf::from(&args[1]), None),
        };
        return one(&path, bus);
    }
    let mut cases: Vec<String> = Vec::new();
    let mut tmp = Vec::new();
    let mut i = 0;
    while i < args.len() {
        if args[i] == "--mirror" {
            let dir = PathBuf::from(args.get(i + 1).ok_or("--mirror needs a folder")?);
            for name in ["case2869pegase.m", "case9241pegase.m", "case_ACTIVSg10k.m"] {
                let plain = dir.join(name);
                if plain.is_file() {
                    cases.push(plain.display().to_string());
                    continue;
                }
                // A MATPOWER git directory: the file at HEAD.
                let out = std::process::Command::new("git")
                    .arg("-C")
                    .arg(&dir)
                    .args(["show", &format!("HEAD:data/{name}")])
                    .output();
                match out {
                    Ok(o) if o.status.success() => {
                        let p = std::env::temp_dir().join(format!("excite-scale-{name}"));
                        std::fs::write(&p, &o.stdout)?;
                        tmp.push(p.clone());
                        cases.push(p.display().to_string());
                    }
                    _ => println!("skipped {name}: not in {}", dir.display()),
                }
            }
            i += 2;
        } else {
            cases.push(args[i].clone());
            i += 1;
        }
    }
    if cases.is_empty() || !cases.iter().any(|c| c.contains("ACTIVSg2000")) {
        cases.insert(0, "designs/activsg2000/case_ACTIVSg2000.m:2002".into());
    }
    println!(
        "case\tbuses\tbranches\tmachines\tfault bus\tnodes\tnnz(L+U)\tparse [s]\t\
         power flow + set-up [s]\tphases + init [s]\trun [s]\tsteps\trhs evals\t\
         µs per rhs\tµs per sparse solve\tns per nnz (sparse)\tns per MAC (dense)\t\
         peak [MB]\tverdict"
    );
    let exe = std::env::current_exe()?;
    for c in &cases {
        let file =
            c.rsplit_once(':').map_or(
                c.as_str(),
                |(p, b)| {
                    if b.parse::<u32>().is_ok() { p } else { c }
                },
            );
        if !Path::new(file).is_file() {
            println!("skipped {c}: no such file");
            continue;
        }
        let out = std::process::Command::new(&exe)
            .args(["--one", c])
            .output()?;
        print!("{}", String::from_utf8_lossy(&out.stdout));
        if !out.status.success() {
            println!("{c}: failed: {}", String::from_utf8_lossy(&out.stderr));
        }
    }
    for p in tmp {
        let _ = std::fs::remove_file(p);
    }
    let (red, e1) = ieee39("reduced", 20)?;
    let (alg, e2) = ieee39("algebraic", 20)?;
    println!(
        "39-bus case 1, AVR, best of 20 runs: reduced {:.2} ms ({e1} rhs evals), \
         algebraic {:.2} ms ({e2} rhs evals): ratio {:.2}",
        red * 1e3,
        alg * 1e3,
        alg / red
    );
    Ok(())
}
