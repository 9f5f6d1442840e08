//! End-to-end tests of the FBL controllers through `excite run` (the binary): the
//! `[control]` section, `--controller lqr|mpc`, `--lie paper|exact`, the diagnostics in
//! summary.json, and clear errors for bad `[control]` input.

mod common;

use std::path::{Path, PathBuf};

use common::{excite, root, stderr};

/// The paper design with its `[control]` section replaced by `control` (TOML text), the
/// data paths made absolute; written into `dir`.
fn design_with_control(dir: &Path, control: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join("designs/paper.toml")).unwrap();
    let data = root().join("designs/ieee39");
    let text = text
        .replace(
            "\"ieee39/case39.m\"",
            &format!("{:?}", data.join("case39.m")),
        )
        .replace(
            "\"ieee39/machines.csv\"",
            &format!("{:?}", data.join("machines.csv")),
        );
    let start = text.find("\n[control]").expect("paper.toml has [control]");
    let end = text[start + 1..]
        .find("\n[")
        .map_or(text.len(), |k| start + 1 + k);
    let text = format!("{}\n{control}\n{}", &text[..start], &text[end..]);
    let path = dir.join("design.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn run_fbl_controllers_with_both_lie_sources() {
    let design = root().join("designs/paper.toml");
    for (controller, lie) in [("lqr", "paper"), ("mpc", "exact")] {
        let out = common::temp_dir("fbl-cli", &format!("{controller}-{lie}"));
        let o = excite(&[
            "run",
            design.to_str().unwrap(),
            "--case",
            "case3",
            "--t-end",
            "12",
            "--controller",
            controller,
            "--lie",
            lie,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let s = summary(&out);
        assert_eq!(s["controller"], format!("{controller}-{lie}"));
        let d = &s["controller_diagnostics"];
        assert_eq!(d["lie"], lie);
        assert_eq!(d["law"], controller);
        let machines = d["machines"].as_array().unwrap();
        assert_eq!(machines.len(), 2);
        for (m, name) in machines.iter().zip(["G3", "G4"]) {
            assert_eq!(m["name"], name);
            // The line opening moves Vc; its largest value is reported.
            assert!(m["max_abs_vc"].as_f64().unwrap() > 1e-3, "{m}");
            assert!(m["singular_guard_entries"].is_u64());
            assert!(m["time_at_field_limit_s"].is_f64());
        }
        // Vc of G3 in the trajectory is not identically zero, that of G2 is.
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let (c3, c2) = (col("G3.vc"), col("G2.vc"));
        let mut max3 = 0.0f64;
        for line in csv.lines().skip(1) {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            max3 = max3.max(v[c3].abs());
            assert_eq!(v[c2], 0.0);
        }
        assert!(max3 > 1e-3);
        if lie == "paper" {
            let p = d["paper_vs_exact"].as_array().unwrap();
            assert_eq!(p.len(), 2);
            for q in p {
                for key in ["lf2", "lf3", "lglf2"] {
                    assert!(q[key]["rms"].as_f64().unwrap() > 0.0, "{q}");
                    assert!(q[key]["max"].as_f64().unwrap() >= q[key]["rms"].as_f64().unwrap());
                }
            }
        } else {
            assert!(d.get("paper_vs_exact").is_none());
        }
    }
}

#[test]
fn bad_control_sections_are_clear_errors() {
    let dir = common::temp_dir("fbl-cli", "bad");
    let cases: &[(&str, &[&str])] = &[
        (
            "[control]\nmachines = [\"G3\", \"G42\"]\nlie = \"paper\"",
            &["G42", "unknown machine"],
        ),
        (
            "[control]\nmachines = [\"G1\"]\nlie = \"exact\"",
            &["control.machines", "G1", "exciter"],
        ),
        (
            "[control]\nmachines = [\"G3\"]\nlie = \"approximate\"",
            &["approximate", "lie"],
        ),
        (
            "[control]\nmachines = [\"G3\"]\nlie = \"exact\"\nsingular_ratio = 1.5",
            &["control.singular_ratio", "1.5"],
        ),
        (
            "[control]\nmachines = [\"G3\", \"G3\"]\nlie = \"exact\"",
            &["control.machines", "G3"],
        ),
        (
            "[control]\nmachines = []\nlie = \"exact\"",
            &["control.machines"],
        ),
        (
            "[control]\nmachines = [\"G3\"]\nlie = \"exact\"\nomega_ref = -1.0",
            &["control.omega_ref", "-1"],
        ),
        (
            "[control]\nmachines = [\"G3\"]\nlie = \"exact\"\nomega_ref = \"fast\"",
            &["omega_ref", "`fast` is not a speed reference", "coi"],
        ),
        (
            "[control]\nmachines = [\"G3\"]\nlie = \"exact\"\ngain = 2.0",
            &["gain"],
        ),
    ];
    for (control, needles) in cases {
        let design = design_with_control(&dir, control);
        let o = excite(&[
            "run",
            design.to_str().unwrap(),
            "--case",
            "case3",
            "--controller",
            "lqr",
            "--t-end",
            "10.5",
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{control}: {err}");
        assert!(err.contains("design.toml"), "{control}: {err}");
        for n in *needles {
            assert!(err.contains(n), "{control}: `{n}` not in: {err}");
        }
    }
    // --lie with an unknown value is a usage error.
    let o = excite(&[
        "run",
        root().join("designs/paper.toml").to_str().unwrap(),
        "--case",
        "case3",
        "--controller",
        "lqr",
        "--lie",
        "approx",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("approx"));
}

#[test]
fn fbl_needs_a_control_section_and_the_chain() {
    let dir = common::temp_dir("fbl-cli", "nochain");
    // Without [control]: lqr/mpc are refused, avr still runs.
    let design = design_with_control(&dir, "");
    for c in ["lqr", "mpc"] {
        let o = excite(&[
            "run",
            design.to_str().unwrap(),
            "--case",
            "case3",
            "--controller",
            c,
            "--t-end",
            "10.5",
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("[control]"), "{}", stderr(&o));
    }
    // A [plant] other than the chain of three integrators contradicts the linearization.
    let text = std::fs::read_to_string(design_with_control(
        &dir,
        "[control]\nmachines = [\"G3\"]\nlie = \"exact\"",
    ))
    .unwrap()
    .replace(
        "am = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]",
        "am = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]",
    );
    let path = dir.join("design.toml");
    std::fs::write(&path, text).unwrap();
    let o = excite(&[
        "run",
        path.to_str().unwrap(),
        "--case",
        "case3",
        "--t-end",
        "10.5",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("plant.am"), "{}", stderr(&o));
}
