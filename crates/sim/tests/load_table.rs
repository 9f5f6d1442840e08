//! The per-bus load table on the IEEE 39-bus system (classical machines, algebraic
//! network), against two independent constructions of the same loads: the uniform model
//! given bus by bus, and a constant-impedance load written into the network data as a
//! shunt admittance.

use std::path::PathBuf;

use excite_grid::{Complex64, Disturbance, Network};
use excite_sim::{
    AvrOnly, LoadCharacteristic, LoadModel, LoadTable, MachineKind, MachineTable, ModelOptions,
    NetworkFormulation, NetworkModel, PowerSystem, Scenario, SimResult, SimSettings, Simulation,
    TimedDisturbance,
};

fn data(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../designs/ieee39")
        .join(file)
}

fn system(net: Network, loads: LoadModel, buses: LoadTable) -> PowerSystem {
    let table = MachineTable::from_csv_file(&data("machines.csv")).unwrap();
    let options = ModelOptions {
        kind: MachineKind::Classical,
        ..ModelOptions::default()
    };
    PowerSystem::new(net, table, Some(39), options)
        .unwrap()
        .with_network_model(NetworkModel {
            formulation: NetworkFormulation::Algebraic,
            loads,
            buses,
        })
        .unwrap()
}

fn constant_power() -> LoadModel {
    LoadModel {
        p: LoadCharacteristic::Exponential(0.0),
        q: LoadCharacteristic::Exponential(0.0),
        ..LoadModel::default()
    }
}

/// A bolted fault at bus 16 over [0.1, 0.2] s, run to 3 s.
fn run(sys: &PowerSystem) -> SimResult {
    let sc = Scenario {
        name: "fault16".into(),
        description: String::new(),
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::BusFault {
                bus: 16,
                z: Complex64::new(0.0, 0.0),
            }
            .into(),
            t_on: 0.1,
            t_off: Some(0.2),
        }],
        monitored_lines: Vec::new(),
        t_end: 3.0,
    };
    let settings = SimSettings {
        integrator: excite_sim::IntegratorSettings::Dopri5 {
            rtol: 1e-10,
            atol: 1e-12,
            h_max: 0.01,
        },
        ..SimSettings::default()
    };
    Simulation::from_scenario(sys, &sc, &settings)
        .unwrap()
        .run(&mut AvrOnly)
        .unwrap()
}

fn max_angle_difference(a: &SimResult, b: &SimResult) -> f64 {
    let (a, b) = (&a.trajectory, &b.trajectory);
    assert_eq!(a.t, b.t);
    a.machines
        .iter()
        .zip(&b.machines)
        .flat_map(|(p, q)| p.delta.iter().zip(&q.delta).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max)
}

fn load_buses(net: &Network) -> Vec<u32> {
    net.buses
        .iter()
        .filter(|b| b.pd != 0.0 || b.qd != 0.0)
        .map(|b| b.id)
        .collect()
}

const HEAD: &str = "bus,kp,kq,p_z,p_i,p_p,q_z,q_i,q_p\n";

#[test]
fn the_uniform_model_given_bus_by_bus_is_the_uniform_model() {
    let net = Network::from_matpower_file(&data("case39.m")).unwrap();
    let rows: String = load_buses(&net)
        .iter()
        .map(|b| format!("{b},0,0,,,,,,\n"))
        .collect();
    let uniform = constant_power();
    let table = LoadTable::from_csv_str(&format!("{HEAD}{rows}"), "loads.csv", &uniform).unwrap();
    // Under impedance loads everywhere else, the table makes every load constant power.
    let by_bus = run(&system(net.clone(), LoadModel::default(), table));
    let whole = run(&system(net, uniform, LoadTable::default()));
    assert_eq!(max_angle_difference(&by_bus, &whole), 0.0);
    // And it is not the impedance run (the check can fail).
    let net = Network::from_matpower_file(&data("case39.m")).unwrap();
    let z = run(&system(net, LoadModel::default(), LoadTable::default()));
    assert!(max_angle_difference(&by_bus, &z) > 1e-3);
}

#[test]
fn a_bus_made_constant_impedance_by_the_table_is_that_bus_as_a_shunt() {
    // Every load constant power, but bus 16's (the faulted bus's neighbour of most load:
    // 329 MW) constant impedance by the table …
    let net = Network::from_matpower_file(&data("case39.m")).unwrap();
    let bus = 16;
    let table = LoadTable::from_csv_str(
        &format!("{HEAD}{bus},2,2,,,,,,\n"),
        "loads.csv",
        &constant_power(),
    )
    .unwrap();
    let by_table = run(&system(net.clone(), constant_power(), table));
    // … against the network with bus 16's load written as its shunt admittance at the
    // power-flow voltage: y = (P0 − jQ0)/V0² [pu], i.e. gs = P0/V0², bs = −Q0/V0² [MW,
    // MVAr at 1 pu].
    let sys = system(net.clone(), constant_power(), LoadTable::default());
    let i = net.bus_index(bus).unwrap();
    let v0 = sys.power_flow.vm[i];
    let mut shunt = net;
    let b = &mut shunt.buses[i];
    b.gs += b.pd / (v0 * v0);
    b.bs -= b.qd / (v0 * v0);
    b.pd = 0.0;
    b.qd = 0.0;
    let by_shunt = run(&system(shunt, constant_power(), LoadTable::default()));
    let d = max_angle_difference(&by_table, &by_shunt);
    assert!(d < 1e-8, "table vs shunt: {d:e} rad");
    let all_p = run(&sys);
    assert!(max_angle_difference(&by_table, &all_p) > 1e-4);
}

#[test]
fn a_table_bus_without_load_or_not_in_the_network_is_refused() {
    let net = Network::from_matpower_file(&data("case39.m")).unwrap();
    for (row, needle) in [
        ("99,0,0,,,,,,", "no bus 99"),
        ("2,0,0,,,,,,", "bus 2 carries no load"),
    ] {
        let table =
            LoadTable::from_csv_str(&format!("{HEAD}{row}\n"), "loads.csv", &constant_power())
                .unwrap();
        let table_ok = MachineTable::from_csv_file(&data("machines.csv")).unwrap();
        let e = PowerSystem::new(net.clone(), table_ok, Some(39), ModelOptions::default())
            .unwrap()
            .with_network_model(NetworkModel {
                formulation: NetworkFormulation::Algebraic,
                loads: constant_power(),
                buses: table,
            })
            .unwrap_err()
            .to_string();
        assert!(e.contains("loads.csv:2: column `bus`"), "{e}");
        assert!(e.contains(needle), "{e}");
    }
    // A constant-power bus on the reduced network is refused by name.
    let table = LoadTable::from_csv_str(
        &format!("{HEAD}16,0,2,,,,,,\n"),
        "loads.csv",
        &LoadModel::default(),
    )
    .unwrap();
    let e = PowerSystem::new(
        net,
        MachineTable::from_csv_file(&data("machines.csv")).unwrap(),
        Some(39),
        ModelOptions::default(),
    )
    .unwrap()
    .with_network_model(NetworkModel {
        formulation: NetworkFormulation::Reduced,
        loads: LoadModel::default(),
        buses: table,
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("load table"), "{e}");
}
