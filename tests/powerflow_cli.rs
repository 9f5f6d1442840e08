//! End-to-end tests of `excite powerflow` (run the binary).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use excite_study::grid::Network;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn case39() -> PathBuf {
    root().join("designs/ieee39/case39.m")
}

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures/grid").join(name)
}

fn excite(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_excite"))
        .arg("powerflow")
        .args(args)
        .output()
        .expect("the binary runs")
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

fn json(o: &Output) -> serde_json::Value {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
    serde_json::from_slice(&o.stdout).expect("valid JSON")
}

/// Compare a JSON result with the stored solution of case39 (angles relative to `slack`).
fn check_against_stored(v: &serde_json::Value, slack: u32) {
    let net = Network::from_matpower_file(&case39()).unwrap();
    let buses = v["buses"].as_array().unwrap();
    assert_eq!(buses.len(), 39);
    let stored_ref = net.buses[net.bus_index(slack).unwrap()].va_deg;
    let out_ref = buses.iter().find(|b| b["id"] == slack).unwrap()["va_deg"]
        .as_f64()
        .unwrap();
    for (b, want) in buses.iter().zip(&net.buses) {
        assert_eq!(b["id"].as_u64().unwrap(), u64::from(want.id));
        let vm = b["vm"].as_f64().unwrap();
        let va = b["va_deg"].as_f64().unwrap();
        assert!(
            (vm - want.vm).abs() < 1e-6,
            "bus {}: Vm {vm} vs {}",
            want.id,
            want.vm
        );
        assert!(
            ((va - out_ref) - (want.va_deg - stored_ref)).abs() < 1e-5,
            "bus {}: Va {va} vs {}",
            want.id,
            want.va_deg
        );
    }
    let gens = v["gens"].as_array().unwrap();
    assert_eq!(gens.len(), 10);
    for (g, want) in gens.iter().zip(&net.gens) {
        assert_eq!(g["bus"].as_u64().unwrap(), u64::from(want.bus));
        assert!((g["pg_mw"].as_f64().unwrap() - want.pg).abs() < 1e-3);
        assert!((g["qg_mvar"].as_f64().unwrap() - want.qg).abs() < 1e-3);
    }
    let pg: f64 = gens.iter().map(|g| g["pg_mw"].as_f64().unwrap()).sum();
    assert!((pg - 6254.23 - v["losses_mw"].as_f64().unwrap()).abs() < 1e-6);
}

#[test]
fn json_has_exactly_the_documented_shape() {
    let o = excite(&[p(&case39()), "--json"]);
    let v = json(&o);
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let mut want = vec!["converged", "iterations", "buses", "gens", "losses_mw"];
    let mut sorted = keys.clone();
    sorted.sort_unstable();
    want.sort_unstable();
    assert_eq!(sorted, want);
    // And in the documented order in the text.
    let text = stdout(&o);
    let pos: Vec<usize> = [
        "\"converged\"",
        "\"iterations\"",
        "\"buses\"",
        "\"gens\"",
        "\"losses_mw\"",
    ]
    .iter()
    .map(|k| text.find(k).unwrap())
    .collect();
    assert!(pos.windows(2).all(|w| w[0] < w[1]), "key order {pos:?}");
    assert_eq!(v["converged"], true);
    assert!(v["iterations"].as_u64().unwrap() <= 3);
    let bus_keys: Vec<&String> = v["buses"][0].as_object().unwrap().keys().collect();
    assert_eq!(bus_keys.len(), 3);
    for k in ["id", "vm", "va_deg"] {
        assert!(v["buses"][0].get(k).is_some(), "bus key {k}");
    }
    let gen_keys: Vec<&String> = v["gens"][0].as_object().unwrap().keys().collect();
    assert_eq!(gen_keys.len(), 3);
    for k in ["bus", "pg_mw", "qg_mvar"] {
        assert!(v["gens"][0].get(k).is_some(), "gen key {k}");
    }
    check_against_stored(&v, 31);
}

#[test]
fn slack_override_and_design_file() {
    let v = json(&excite(&[p(&case39()), "--slack", "39", "--json"]));
    check_against_stored(&v, 39);
    // The reference angle is the slack bus's stored angle.
    let b39 = v["buses"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| b["id"] == 39)
        .unwrap()
        .clone();
    assert!((b39["va_deg"].as_f64().unwrap() - (-14.535256)).abs() < 1e-12);
    // The design file names the case and slack bus 39: same result.
    let d = json(&excite(&[p(&root().join("designs/paper.toml")), "--json"]));
    assert_eq!(d["buses"], v["buses"]);
    assert_eq!(d["gens"], v["gens"]);
    // --slack overrides the design file.
    let d31 = json(&excite(&[
        p(&root().join("designs/paper.toml")),
        "--slack",
        "31",
        "--json",
    ]));
    let b31 = d31["buses"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| b["id"] == 31)
        .unwrap()
        .clone();
    assert_eq!(b31["va_deg"].as_f64().unwrap(), 0.0);
    check_against_stored(&d31, 31);
}

#[test]
fn flat_start_reaches_the_same_solution() {
    let a = json(&excite(&[p(&case39()), "--json"]));
    let b = json(&excite(&[p(&case39()), "--json", "--flat-start"]));
    assert!(b["iterations"].as_u64().unwrap() > a["iterations"].as_u64().unwrap());
    for (x, y) in a["buses"]
        .as_array()
        .unwrap()
        .iter()
        .zip(b["buses"].as_array().unwrap())
    {
        assert!((x["vm"].as_f64().unwrap() - y["vm"].as_f64().unwrap()).abs() < 1e-9);
        assert!((x["va_deg"].as_f64().unwrap() - y["va_deg"].as_f64().unwrap()).abs() < 1e-8);
    }
}

#[test]
fn table_lists_buses_generators_iterations_and_losses() {
    let o = excite(&[p(&case39())]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let t = stdout(&o);
    assert!(t.contains("converged in 1 Newton iteration(s)"), "{t}");
    assert!(t.contains("slack bus 31"), "{t}");
    assert!(t.contains("reactive limits are not enforced"));
    // Bus 39 row: id, type, Vm, Va (degrees), Pd, Qd.
    let row = t
        .lines()
        .find(|l| l.split_whitespace().next() == Some("39") && l.contains("PV"))
        .expect("bus 39 row");
    let f: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(f[1], "PV");
    assert!((f[2].parse::<f64>().unwrap() - 1.03).abs() < 1e-6);
    assert!((f[3].parse::<f64>().unwrap() - (-14.535256)).abs() < 1e-5);
    // Generator at bus 31 (the slack): Pg 677.871 MW.
    let gen_row = t
        .lines()
        .skip_while(|l| !l.starts_with("Generators"))
        .find(|l| l.split_whitespace().next() == Some("31"))
        .unwrap();
    let f: Vec<&str> = gen_row.split_whitespace().collect();
    assert!((f[1].parse::<f64>().unwrap() - 677.871).abs() < 1e-3);
    let losses = t.lines().find(|l| l.starts_with("Losses:")).unwrap();
    let mw: f64 = losses.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((mw - 43.641).abs() < 1e-3, "{losses}");
}

/// (fixture, message fragment naming file, line and field)
const BAD: [(&str, &str); 7] = [
    (
        "bad_row.m",
        "bad_row.m:8: mpc.bus: malformed row: 9 columns",
    ),
    (
        "bad_unknown_bus.m",
        "bad_unknown_bus.m:18: mpc.branch column 2 (T_BUS): bus 7 is not in mpc.bus",
    ),
    ("bad_no_slack.m", "bad_no_slack.m: no slack bus"),
    (
        "bad_two_slacks.m",
        "bad_two_slacks.m:8: mpc.bus column 2 (BUS_TYPE): bus 3 is a second slack bus",
    ),
    (
        "bad_zero_impedance.m",
        "bad_zero_impedance.m:20: branch 3-4: mpc.branch column 4 (BR_X): zero series impedance",
    ),
    (
        "bad_nonnumeric.m",
        "bad_nonnumeric.m:9: mpc.bus column 6 (BS): `abc` is not a number",
    ),
    ("bad_empty.m", "bad_empty.m: mpc: empty file"),
];

#[test]
fn malformed_files_exit_2_with_file_line_and_field() {
    for (file, want) in BAD {
        let o = excite(&[p(&fixture(file))]);
        assert_eq!(o.status.code(), Some(2), "{file}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{file}: {}", stderr(&o));
        assert!(o.stdout.is_empty());
    }
    // Two slack buses are fine once a slack bus is chosen.
    let o = excite(&[p(&fixture("bad_two_slacks.m")), "--slack", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn bad_flags_and_paths_exit_2() {
    let o = excite(&[p(&case39()), "--slack", "99"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("bus 99 is not in network `case39`"),
        "{}",
        stderr(&o)
    );
    let o = excite(&[p(&case39()), "--slack", "3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("slack bus = 3: the bus has no in-service generator"),
        "{}",
        stderr(&o)
    );
    let o = excite(&[p(&case39()), "--slack", "abc"]);
    assert_eq!(o.status.code(), Some(2));
    let o = excite(&[p(&fixture("missing.m"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("missing.m: cannot read case file"),
        "{}",
        stderr(&o)
    );
    let o = excite(&[p(&fixture("missing.toml"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"), "{}", stderr(&o));
    let o = excite(&[]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn numerical_failures_exit_1() {
    let o = excite(&[p(&fixture("diverging.m"))]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("power flow diverged"), "{}", stderr(&o));
    // … naming the case it failed on.
    assert!(stderr(&o).contains("diverging.m: "), "{}", stderr(&o));
    let o = excite(&[p(&fixture("singular_start.m")), "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("singular Jacobian at iteration 1"),
        "{}",
        stderr(&o)
    );
    assert!(o.stdout.is_empty());
}

/// A slack bus that cannot take the slack names the file and the flag it came from.
#[test]
fn a_bad_slack_bus_names_the_file_and_the_flag() {
    let case = case39();
    let o = excite(&[p(&case), "--slack", "1"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains(&format!("{}: invalid slack bus = 1", case.display()))
            && e.ends_with("(--slack)\n"),
        "{e}"
    );
}

/// A PSS/E RAW case: ANDES's IEEE 14 against its stored solution (1e-4 pu; the machines
/// at their reactive limit are noted on stderr), and a RAW error exits 2 with its line.
#[test]
fn raw_case_reproduces_its_stored_solution() {
    let raw = root().join("data/psse/andes/ieee14.raw");
    let o = excite(&[p(&raw), "--json"]);
    let v = json(&o);
    let case = excite_study::grid::psse::RawCase::from_file(&raw).unwrap();
    let buses = v["buses"].as_array().unwrap();
    assert_eq!(buses.len(), 14);
    for (b, want) in buses.iter().zip(&case.network.buses) {
        assert_eq!(b["id"].as_u64().unwrap(), u64::from(want.id));
        let dv = (b["vm"].as_f64().unwrap() - want.vm).abs();
        let da = (b["va_deg"].as_f64().unwrap() - want.va_deg)
            .to_radians()
            .abs();
        assert!(
            dv < 1e-4 && da < 1e-4,
            "bus {}: |ΔVm| {dv}, |ΔVa| {da} rad",
            want.id
        );
    }
    assert_eq!(stderr(&o).matches("note: ").count(), 4, "{}", stderr(&o));
    let dir = std::env::temp_dir().join(format!("excite-pf-raw-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.raw");
    let text = std::fs::read_to_string(&raw)
        .unwrap()
        .replacen("1.01970", "1.0197x", 1);
    std::fs::write(&bad, text).unwrap();
    let o = excite(&[p(&bad)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("bad.raw:5: BUS DATA field 8 (VM): \"1.0197x\" is not a finite number"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
