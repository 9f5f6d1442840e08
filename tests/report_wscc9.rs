//! The second system: the WSCC 3-machine, 9-bus design (designs/wscc9/) against the
//! published load flow and initial conditions, and its report end to end.
//!
//! References: P. M. Anderson and A. A. Fouad, "Power System Control and Stability",
//! Fig. 2.19 (load flow); P. W. Sauer and M. A. Pai, "Power System Dynamics and
//! Stability", Example 7.1 (initial rotor angles and field voltages, two-axis model).
//! The published numbers have 3–4 significant digits; the tolerances are half a unit of
//! their last digit plus the rounding of the published input data.

use std::path::{Path, PathBuf};

use excite_study::design_file::DesignFile;
use excite_study::{ScenarioOverrides, Study};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn study() -> Study {
    let file = DesignFile::load(&root().join("designs/wscc9/wscc9.toml")).unwrap();
    Study::load(file, None).unwrap()
}

#[test]
fn power_flow_matches_the_published_load_flow() {
    let s = study();
    let pf = &s.system.power_flow;
    // (bus, |V| [pu], angle [°]) as published, 3 decimals / 1 decimal.
    let published = [
        (1, 1.040, 0.0),
        (2, 1.025, 9.3),
        (3, 1.025, 4.7),
        (4, 1.026, -2.2),
        (5, 0.996, -4.0),
        (6, 1.013, -3.7),
        (7, 1.026, 3.7),
        (8, 1.016, 0.7),
        (9, 1.032, 2.0),
    ];
    for (bus, vm, va) in published {
        let k = s.system.network.bus_index(bus).unwrap();
        assert!(
            (pf.vm[k] - vm).abs() <= 0.0006,
            "bus {bus}: |V| = {}",
            pf.vm[k]
        );
        assert!(
            (pf.va[k].to_degrees() - va).abs() <= 0.06,
            "bus {bus}: angle = {}°",
            pf.va[k].to_degrees()
        );
    }
    // Swing-bus output 71.6 MW, 27.0 Mvar; Q2 = 6.7 Mvar, Q3 = −10.9 Mvar.
    let base = s.system.network.base_mva;
    let gen_at = |bus: u32| {
        s.system
            .network
            .gens
            .iter()
            .position(|g| g.bus == bus)
            .unwrap()
    };
    assert!(
        (pf.pg[gen_at(1)] * base - 71.6).abs() <= 0.06,
        "P1 = {}",
        pf.pg[gen_at(1)] * base
    );
    for (bus, q) in [(1, 27.0), (2, 6.7), (3, -10.9)] {
        let got = pf.qg[gen_at(bus)] * base;
        assert!((got - q).abs() <= 0.1, "Q{bus} = {got} Mvar");
    }
}

#[test]
fn initial_rotor_angles_and_field_voltages_match_sauer_and_pai() {
    let s = study();
    let sc = s
        .scenario(Some("fault7"), &ScenarioOverrides::default())
        .unwrap();
    let sim = s.simulation(&sc).unwrap();
    let model = sim.model();
    let x0 = sim.initial_state();
    // δ (angle of the q axis, from xq; independent of x'q) and
    // Efd = E'q + (xd − x'd) Id (independent of x'q): Sauer & Pai, Example 7.1.
    let published = [
        ("G1", 3.58, 1.082),
        ("G2", 61.1, 1.789),
        ("G3", 54.2, 1.403),
    ];
    for (k, (name, delta_deg, efd)) in published.iter().enumerate() {
        assert_eq!(model.machine_names()[k], *name);
        let slots = &model.layout().machines[k];
        let d = x0[slots.delta].to_degrees();
        let e = x0[slots.efd.unwrap()];
        assert!((d - delta_deg).abs() <= 0.1, "{name}: δ = {d}°");
        assert!((e - efd).abs() <= 0.002, "{name}: Efd = {e}");
    }
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn the_report_runs_on_the_second_system() {
    let out = std::env::temp_dir().join(format!("excite-report-wscc9-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_excite"))
        .args(["report", "designs/wscc9/wscc9.toml", "--quick", "--out"])
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = read(&out.join("README.md"));
    assert!(md.starts_with("# Design report: `wscc9`"));
    // The controlled machines of this design are G2 and G3, in every metrics table.
    for case in ["fault7", "trip69"] {
        let section = &md[md.find(&format!("## Case `{case}`")).unwrap()..];
        let table: Vec<&str> = section
            .lines()
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'))
            .skip(2)
            .collect();
        assert!(!table.is_empty());
        for row in &table {
            let cells: Vec<&str> = row.trim_matches('|').split(" | ").map(str::trim).collect();
            assert!(cells[1] == "G2" || cells[1] == "G3", "{row}");
        }
        assert!(out.join(format!("figures/{case}_line_7-8.svg")).is_file());
    }
    let _ = std::fs::remove_dir_all(&out);
}
