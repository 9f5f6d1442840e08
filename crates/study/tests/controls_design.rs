//! Design files with `extends` and `[system] controls`: the merge semantics, the
//! refusals, and the IEEE 39-bus testbed with the benchmark's standard controls
//! (`designs/ieee39-controls.toml`).

use std::path::{Path, PathBuf};

use excite_sim::device::DeviceData;
use excite_sim::device::Type2Params;
use excite_sim::{AvrOnly, MachineTable, SimStatus};
use excite_study::design_file::DesignFile;
use excite_study::{ScenarioOverrides, Study};

fn designs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs")
}

/// A fresh folder for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "excite-controls-design-{}-{test}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// paper.toml's text (a complete design) with its data paths replaced.
fn paper_with_paths(network: &str, machines: &str) -> String {
    std::fs::read_to_string(designs().join("paper.toml"))
        .unwrap()
        .replace("\"ieee39/case39.m\"", &format!("{network:?}"))
        .replace("\"ieee39/machines.csv\"", &format!("{machines:?}"))
}

fn load_err(path: &Path) -> String {
    DesignFile::load(path).unwrap_err().to_string()
}

/// The design's machine table as `Study::load` builds it (read, amended by the controls).
fn machine_table(file: &DesignFile) -> MachineTable {
    let mut t = MachineTable::from_csv_file(&file.resolve(&file.spec.system.machines)).unwrap();
    file.apply_controls(&mut t).unwrap();
    t
}

#[test]
fn extends_merges_tables_key_by_key_and_replaces_other_values() {
    let dir = scratch("merge");
    write(
        &dir.join("paper.toml"),
        &paper_with_paths("ieee39/case39.m", "ieee39/machines.csv"),
    );
    let child = dir.join("child.toml");
    write(
        &child,
        "extends = \"paper.toml\"\nname = \"child\"\n\
         [simulation]\nt_end = 5.0\n\
         [mpc]\np = [2.0]\n\
         [[case]]\nname = \"only\"\n",
    );
    let f = DesignFile::load(&child).unwrap();
    let parent = DesignFile::load(&dir.join("paper.toml")).unwrap();
    let s = &f.spec;
    assert_eq!(s.name, "child");
    assert_eq!(s.description, parent.spec.description, "inherited");
    // A table: the child's key replaced, the parent's other keys kept.
    assert_eq!(s.simulation.t_end, 5.0);
    assert_eq!(s.simulation.output_dt, 0.01);
    assert_eq!(s.simulation.h_max, 0.05);
    assert_eq!(s.mpc.tp, parent.spec.mpc.tp);
    assert_eq!(format!("{:?}", s.mpc.n), format!("{:?}", parent.spec.mpc.n));
    // Arrays replace: [mpc] p and the whole [[case]] list.
    assert_eq!(format!("{:?}", s.mpc.p), "[2.0]");
    assert_eq!(s.case.len(), 1);
    assert_eq!(s.case[0].name, "only");
    assert_eq!(f.origin.files, [child.clone(), dir.join("paper.toml")]);
    // The merged document, untyped (what `--design` sweeps modify).
    let doc = DesignFile::merged_table(&child).unwrap();
    assert!(!doc.contains_key("extends"));
    assert_eq!(doc["simulation"]["t_end"].as_float(), Some(5.0));
    assert_eq!(doc["simulation"]["rk4_dt"].as_float(), Some(0.001));
}

#[test]
fn extends_keeps_the_parents_paths_relative_to_the_parent() {
    let dir = scratch("paths");
    write(
        &dir.join("base/paper.toml"),
        &paper_with_paths("data/case.m", "/abs/machines.csv"),
    );
    let child = dir.join("studies/deep/child.toml");
    write(
        &child,
        "extends = \"../../base/paper.toml\"\nname = \"child\"\n[system]\ncontrols = \"mine.csv\"\n",
    );
    let f = DesignFile::load(&child).unwrap();
    let sys = &f.spec.system;
    assert_eq!(sys.network, "../../base/data/case.m");
    assert_eq!(sys.machines, "/abs/machines.csv", "an absolute path stays");
    assert_eq!(
        sys.controls.as_deref(),
        Some("mine.csv"),
        "the child's own path stays"
    );
    assert_eq!(
        sys.slack_bus,
        Some(39),
        "the parent's other [system] keys kept"
    );
    assert_eq!(
        f.resolve(&sys.network),
        dir.join("studies/deep/../../base/data/case.m")
    );
    // Through two levels: the grandparent's paths relative to the grandparent.
    let grandchild = dir.join("gc.toml");
    write(
        &grandchild,
        "extends = \"studies/deep/child.toml\"\nname = \"gc\"\n",
    );
    let g = DesignFile::load(&grandchild).unwrap();
    assert_eq!(g.spec.system.network, "studies/deep/../../base/data/case.m");
    assert_eq!(
        g.spec.system.controls.as_deref(),
        Some("studies/deep/mine.csv")
    );
    assert_eq!(g.origin.files.len(), 3);
}

#[test]
fn extends_refuses_a_cycle_naming_the_chain() {
    let dir = scratch("cycle");
    let (a, b) = (dir.join("a.toml"), dir.join("b.toml"));
    write(&a, "extends = \"b.toml\"\nname = \"a\"\n");
    write(&b, "extends = \"a.toml\"\nname = \"b\"\n");
    let e = load_err(&a);
    assert_eq!(
        e,
        format!(
            "{}: extends = \"a.toml\": the design files extend each other in a cycle: {} → {} → {}",
            b.display(),
            a.display(),
            b.display(),
            a.display()
        )
    );
    let c = dir.join("c.toml");
    write(&c, "extends = \"c.toml\"\nname = \"c\"\n");
    let e = load_err(&c);
    assert!(
        e.ends_with(&format!("in a cycle: {} → {}", c.display(), c.display())),
        "{e}"
    );
}

#[test]
fn extends_refuses_a_missing_parent_and_a_non_string() {
    let dir = scratch("missing");
    let child = dir.join("child.toml");
    write(&child, "extends = \"nowhere.toml\"\nname = \"child\"\n");
    let e = load_err(&child);
    assert!(
        e.starts_with(&format!(
            "{}: extends = \"nowhere.toml\": cannot read design file {}:",
            child.display(),
            dir.join("nowhere.toml").display()
        )),
        "{e}"
    );
    write(&child, "extends = 3\nname = \"child\"\n");
    let e = load_err(&child);
    assert!(
        e.starts_with(&format!(
            "{}: extends = 3: must be a string",
            child.display()
        )),
        "{e}"
    );
}

#[test]
fn unknown_keys_and_bad_values_are_refused_naming_the_file_that_holds_them() {
    let dir = scratch("refusals");
    let parent = dir.join("paper.toml");
    write(
        &parent,
        &paper_with_paths("ieee39/case39.m", "ieee39/machines.csv"),
    );
    let child = dir.join("child.toml");

    // An unknown key in the child.
    write(
        &child,
        "extends = \"paper.toml\"\nname = \"child\"\n[system]\ncontrol = \"c.csv\"\n",
    );
    let e = load_err(&child);
    assert!(
        e.starts_with(&format!(
            "{}: unknown field `control`, expected one of",
            child.display()
        )),
        "{e}"
    );
    assert!(e.ends_with("in `system`"), "{e}");
    write(
        &child,
        "extends = \"paper.toml\"\nname = \"child\"\nbogus = 1\n",
    );
    let e = load_err(&child);
    assert!(
        e.starts_with(&format!("{}: unknown field `bogus`", child.display())),
        "{e}"
    );

    // A bad value in the child: the same check as in a single file.
    write(
        &child,
        "extends = \"paper.toml\"\nname = \"child\"\n[simulation]\nrtol = -1.0\n",
    );
    let e = load_err(&child);
    assert_eq!(
        e,
        format!(
            "{}: key `simulation.rtol` = -1: must be a number > 0",
            child.display()
        )
    );
    write(
        &child,
        "extends = \"paper.toml\"\nname = \"child\"\n[system]\nmachine_model = \"zero-axis\"\n",
    );
    let e = load_err(&child);
    assert!(
        e.starts_with(&format!(
            "{}: unknown machine model `zero-axis`; the models are: classical, one-axis, \
             two-axis",
            child.display()
        )),
        "{e}"
    );
    assert!(e.ends_with("in `system.machine_model`"), "{e}");

    // An unknown key or a bad value in the parent: named by the parent, inherited.
    write(&child, "extends = \"paper.toml\"\nname = \"child\"\n");
    let text = std::fs::read_to_string(&parent).unwrap();
    write(
        &parent,
        &text.replace(
            "stop_on_loss = false",
            "stop_on_loss = false\nstop_on_lost = true",
        ),
    );
    let e = load_err(&child);
    assert!(
        e.starts_with(&format!(
            "{}: unknown field `stop_on_lost`",
            parent.display()
        )),
        "{e}"
    );
    assert!(
        e.ends_with(&format!(
            "(inherited by {} through `extends`)",
            child.display()
        )),
        "{e}"
    );
    write(
        &parent,
        &text.replace("efd_limits = [-5.0, 5.0]", "efd_limits = [5.0, -5.0]"),
    );
    let e = load_err(&child);
    assert_eq!(
        e,
        format!(
            "{}: key `system.efd_limits` = [5, -5]: must be [min, max] with min < max \
             (inherited by {} through `extends`)",
            parent.display(),
            child.display()
        )
    );
    // ... unless the child overrides it: the merged result is what is validated.
    write(
        &child,
        "extends = \"paper.toml\"\nname = \"child\"\n[system]\nefd_limits = [-6.0, 6.0]\n",
    );
    assert_eq!(
        DesignFile::load(&child).unwrap().spec.system.efd_limits,
        [-6.0, 6.0]
    );

    // A key no file holds: the child, with what it is merged with.
    write(
        &parent,
        &text.replace("[lqr]\nq = \"output\"\nr = [[1.0]]\n", ""),
    );
    write(&child, "extends = \"paper.toml\"\nname = \"child\"\n");
    let e = load_err(&child);
    assert_eq!(
        e,
        format!(
            "{} (merged with {}): missing field `lqr`",
            child.display(),
            parent.display()
        )
    );
}

#[test]
fn the_controls_testbed_amends_the_machines_and_paper_has_no_devices() {
    let f = DesignFile::load(&designs().join("ieee39-controls.toml")).unwrap();
    let paper = DesignFile::load(&designs().join("paper.toml")).unwrap();
    assert_eq!(f.spec.name, "ieee39-controls");
    assert_eq!(
        f.spec.system.controls.as_deref(),
        Some("ieee39/controls.csv")
    );
    // Everything else is paper.toml's.
    let mut inherited = f.spec.clone();
    inherited.name = paper.spec.name.clone();
    inherited.description = paper.spec.description.clone();
    inherited.system.controls = None;
    assert_eq!(format!("{inherited:?}"), format!("{:?}", paper.spec));

    let t = machine_table(&f);
    assert_eq!(t.machines.len(), 10);
    for m in &t.machines {
        let devices: Vec<&str> = m.devices.iter().map(DeviceData::name).collect();
        if m.name == "G3" || m.name == "G4" {
            assert_eq!(
                m.devices,
                [DeviceData::Type2(Type2Params {
                    k_a: 5.0,
                    t_a: 0.06
                })],
                "{}",
                m.name
            );
        } else {
            assert_eq!(devices, ["DC1A", "TGOV1"], "{}", m.name);
        }
    }
    let g9 = &t.machines[t.index_of("G9").unwrap()];
    let DeviceData::Dc1a(dc) = &g9.devices[0] else {
        panic!()
    };
    assert_eq!(dc.k_a, 40.0);

    // paper.toml: no controls, the machine table as read (its `type2` rows are TYPE2
    // devices, the only devices).
    assert_eq!(paper.spec.system.controls, None);
    let p = machine_table(&paper);
    assert!(
        p.machines
            .iter()
            .all(|m| m.devices.iter().all(|d| d.type2().is_some()))
    );
    assert_eq!(
        p,
        MachineTable::from_csv_file(&designs().join("ieee39/machines.csv")).unwrap()
    );
}

#[test]
fn a_bad_controls_table_is_refused_naming_the_design_and_the_table() {
    let dir = scratch("bad-controls");
    let csv = std::fs::read_to_string(designs().join("ieee39/controls.csv")).unwrap();
    write(&dir.join("c.csv"), &csv.replace("G10,30,", "G10,29,"));
    let design = dir.join("d.toml");
    write(
        &design,
        &format!(
            "extends = {:?}\nname = \"d\"\n[system]\ncontrols = \"c.csv\"\n",
            designs().join("ieee39-controls.toml").display().to_string()
        ),
    );
    let f = DesignFile::load(&design).unwrap();
    let mut t = MachineTable::from_csv_file(&f.resolve(&f.spec.system.machines)).unwrap();
    let e = f.apply_controls(&mut t).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}: [system] controls: {}:",
            design.display(),
            dir.join("c.csv").display()
        )),
        "{e}"
    );
    assert!(
        e.contains("machine G10 is at bus 30 in the machine table"),
        "{e}"
    );
}

/// The plant on the new testbed: initialised at the power flow with the devices, small-
/// signal stable with the README's least damping, and the line 15–16 trip decays.
/// Needs the plant integration of the devices (model.rs / system.rs).
#[test]
fn the_controls_testbed_initialises_and_matches_the_independent_results() {
    let f = DesignFile::load(&designs().join("ieee39-controls.toml")).unwrap();
    let study = Study::load(f, None).unwrap();
    let ov = ScenarioOverrides {
        t_fault: Some(1.0),
        t_clear: Some(1.12),
        t_end: Some(5.0),
        ..ScenarioOverrides::default()
    };
    let scenario = study.scenario(Some("case3"), &ov).unwrap();
    let sim = study.simulation(&scenario).unwrap();

    let jac = excite_sim::analysis::jacobian(sim.model(), sim.initial_state());
    let modes = excite_sim::analysis::modes(&jac);
    let least = modes
        .iter()
        .filter(|m| m.freq_hz > 0.05)
        .min_by(|a, b| a.zeta.total_cmp(&b.zeta))
        .unwrap();
    assert!(
        modes.iter().all(|m| m.re < 1e-6),
        "small-signal stable: {least:?}"
    );
    assert!(
        (least.zeta - 0.066).abs() < 0.002,
        "least damping {least:?}"
    );
    assert!(
        (least.freq_hz - 1.46).abs() < 0.02,
        "least-damped mode {least:?}"
    );

    let r = sim.run(&mut AvrOnly).unwrap();
    assert_eq!(
        r.summary.status,
        SimStatus::Completed,
        "{:?}",
        r.summary.status
    );
    let tr = &r.trajectory;
    let max_dw = (0..tr.len())
        .filter(|&k| tr.t[k] >= 1.0)
        .flat_map(|k| tr.machines.iter().map(move |m| m.dw[k].abs()))
        .fold(0.0, f64::max);
    assert!(
        (max_dw - 0.13).abs() < 0.01,
        "max |ω − ω0| in 1–5 s = {max_dw}"
    );
}

#[test]
fn a_design_space_point_of_an_extending_design_keeps_what_it_inherits() {
    let f = DesignFile::load(&designs().join("ieee39-controls.toml")).unwrap();
    let point = [("mpc.p".to_string(), 2.5)];
    let d = excite_study::margins::design_space::design_at(&f, &point).unwrap();
    assert_eq!(format!("{:?}", d.spec.mpc.p), "[2.5]");
    assert_eq!(d.spec.mpc.tp, f.spec.mpc.tp);
    assert_eq!(d.spec.name, "ieee39-controls");
    assert_eq!(d.spec.system.controls, f.spec.system.controls);
    assert_eq!(d.spec.case.len(), 3);
}
