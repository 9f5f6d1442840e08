//! Micro-benchmark of the plant right-hand side on the IEEE 39-bus system (f64 path and
//! one dual-number pass): `cargo run --release -p excite-sim --example bench_rhs`.

use std::path::PathBuf;
use std::time::Instant;

use excite_grid::Network;
use excite_sim::{MachineTable, ModelOptions, NetworkSolution, PowerSystem, Scenario};
use num_dual::Dual64;

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39");
    let net = Network::from_matpower_file(&dir.join("case39.m")).expect("case39.m");
    let table = MachineTable::from_csv_file(&dir.join("machines.csv")).expect("machines.csv");
    let sys = PowerSystem::new(net, table, Some(39), ModelOptions::default()).expect("system");
    let (model, x0, _) = sys.plant(&Scenario::flat("flat", 1.0)).expect("plant");
    let n = model.n_machines();
    let mut sol = NetworkSolution::<f64>::new(n);
    let vc = vec![0.0; n];
    let mut dx = vec![0.0; x0.len()];
    let mut x = x0.clone();
    let reps = 1_000_000;
    let mut acc = 0.0;
    let t = Instant::now();
    for k in 0..reps {
        x[0] = x0[0] + (k % 7) as f64 * 1e-9;
        model.rhs_generic_with(&x, &vc, &mut dx, &mut sol);
        acc += dx[1];
    }
    let per = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "f64 rhs ({} machines, {} states): {:.3} µs per evaluation  [{acc:.3e}]",
        n,
        x0.len(),
        per * 1e6
    );

    let xd: Vec<Dual64> = x0.iter().map(|&v| Dual64::new(v, 1.0)).collect();
    let vcd = vec![Dual64::from(0.0); n];
    let mut dxd = vec![Dual64::from(0.0); x0.len()];
    let mut sold = NetworkSolution::<Dual64>::new(n);
    let reps = 200_000;
    let t = Instant::now();
    for _ in 0..reps {
        model.rhs_generic_with(&xd, &vcd, &mut dxd, &mut sold);
    }
    let per = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "Dual64 rhs: {:.3} µs per evaluation  [{:.3e}]",
        per * 1e6,
        dxd[1].eps
    );
}
