//! The main job end to end: `excite report designs/paper.toml --quick` (the same code
//! path as the full report, runs shortened) — files, numbers in the tables cross-checked
//! against the run summaries and recomputed from the trajectory CSVs, every SVG parsed,
//! reproducibility, and atomic replacement of the report folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn excite(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_excite"))
        .args(args)
        .arg("--out")
        .arg(out)
        .current_dir(root())
        .output()
        .expect("run excite")
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Rows (cells) of the first Markdown table after `heading`.
fn table<'a>(md: &'a str, heading: &str) -> Vec<Vec<&'a str>> {
    let at = md.find(heading).unwrap_or_else(|| panic!("no `{heading}`"));
    md[at..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| l.trim_matches('|').split(" | ").map(str::trim).collect())
        .collect()
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_string_lossy().into_owned());
            }
        }
    }
    out.sort();
    out
}

/// Every timing cell (a column whose header has the unit `[ms]` or `[µs]`) of every
/// Markdown table blanked: the only numbers that may change between two runs.
fn without_timings(md: &str) -> String {
    let mut out = Vec::new();
    let mut timing_cols: Vec<usize> = Vec::new();
    let mut in_table = false;
    for l in md.lines() {
        if !l.starts_with('|') {
            in_table = false;
            out.push(l.to_string());
            continue;
        }
        let cells: Vec<&str> = l.trim_matches('|').split(" | ").map(str::trim).collect();
        if !in_table {
            in_table = true;
            timing_cols = cells
                .iter()
                .enumerate()
                .filter(|(_, c)| c.ends_with("[ms]") || c.ends_with("[µs]"))
                .map(|(k, _)| k)
                .collect();
            out.push(l.to_string());
            continue;
        }
        let masked: Vec<&str> = cells
            .iter()
            .enumerate()
            .map(|(k, c)| if timing_cols.contains(&k) { "…" } else { c })
            .collect();
        out.push(masked.join(" | "));
    }
    out.join("\n")
}

/// The first differing line of two documents (for a readable failure).
fn first_difference(a: &str, b: &str) -> Option<(usize, String, String)> {
    a.lines()
        .zip(b.lines())
        .enumerate()
        .find(|(_, (x, y))| x != y)
        .map(|(k, (x, y))| (k + 1, x.to_string(), y.to_string()))
        .or_else(|| {
            (a.lines().count() != b.lines().count())
                .then(|| (0, "line counts differ".into(), String::new()))
        })
}

#[test]
fn quick_report_of_the_paper_design() {
    let base = std::env::temp_dir().join(format!("excite-report-quick-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let out = base.join("paper");
    let o = excite(&["report", "designs/paper.toml", "--quick"], &out);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    assert!(err.contains("runs"), "no progress output: {err}");

    let md = read(&out.join("README.md"));
    // Every run is named by its variant's label: folder, table row and legend alike.
    let controllers: Vec<(&str, &str)> = [
        ("avr", "avr"),
        ("pss", "pss"),
        ("lqr-paper", "lqr-paper"),
        ("mpc-paper", "mpc-paper"),
        ("mpc-paper-10ms", "mpc-paper-10ms"),
        ("mpc-paper-10ms-aw", "mpc-paper-10ms-aw"),
        ("cmpc-paper-10ms-field", "cmpc-paper-10ms-field"),
        ("cmpc-paper-10ms-command", "cmpc-paper-10ms-command"),
        ("lqr-paper-coi", "lqr-paper-coi"),
        ("lqr-exact", "lqr-exact"),
        ("lqr-exact-coi", "lqr-exact-coi"),
    ]
    .into_iter()
    .filter(|(k, _)| out.join("data/case1").join(k).is_dir())
    .collect();
    assert_eq!(controllers.len(), 11, "{controllers:?}");
    // Design figures and per case the five signal figures and the line flow.
    let mut svgs = vec!["design_poles.svg".to_string(), "design_laguerre.svg".into()];
    for case in ["case1", "case2", "case3"] {
        for s in ["vt", "dw", "delta", "efd", "vc", "line_15-16"] {
            svgs.push(format!("{case}_{s}.svg"));
            svgs.push(format!("{case}_{s}_variants.svg"));
        }
    }
    // The margins figure (quick: three line-midpoint faults, the 5-s horizon).
    svgs.push("margins_cct_5s.svg".into());
    // … and those of the benchmark-controls testbed.
    svgs.push("margins_ieee39-controls_cct_5s.svg".into());
    // The PSS tuning's phase curves and a pole map per continuous controller.
    svgs.push("pss_phase.svg".into());
    for label in [
        "avr",
        "pss",
        "lqr-paper",
        "mpc-paper",
        "lqr-paper-coi",
        "lqr-exact",
    ] {
        svgs.push(format!("modes_{label}.svg"));
    }
    // The exact law with the COI reference leaves the paper testbed's angle-reference
    // Jordan block in a finite-difference closed loop: the report says so instead of
    // drawing modes it could not compute.
    assert!(
        md.contains("The modes with `lqr-exact-coi` are not available"),
        "no note on lqr-exact-coi's modes"
    );
    // The margins judge the design's criteria (angle, frequency, voltage), on both
    // testbeds, with a column per controller: AVR, PSS, FBL-LQR, FBL-MPC, CMPC, and
    // FBL-MPC with the alternative output y = Δω + 32·Δδ at the sweep's weight.
    let words = "max |δᵢ − δⱼ| ≥ 180° or a frequency outside [57.8, 61.8] Hz or a terminal \
                 voltage below 0.8 pu 10 s after the clearing, 5 s after";
    for testbed in ["", " on `ieee39-controls`"] {
        let heading = format!("### CCT [ms]{testbed}, unstable when {words}");
        let cct = table(&md, &heading);
        assert_eq!(cct.len(), 3, "{heading}: {cct:?}");
        assert_eq!(cct[0][..2], ["1", "line:1-2@0.5"], "{cct:?}");
        for row in &cct {
            assert_eq!(row.len(), 2 + 6, "a column per controller: {row:?}");
        }
        let header = md
            .split(&heading)
            .nth(1)
            .and_then(|rest| rest.lines().find(|l| l.starts_with("| #")))
            .unwrap_or_default();
        assert!(
            header.ends_with("| mpc-paper | cmpc-paper-10ms-field | mpc-exact-angle32-q1000 |"),
            "{header}"
        );
        // The findings state the medians over the faults every controller brackets,
        // recomputed here from the table.
        let rows: Vec<Vec<f64>> = cct
            .iter()
            .filter_map(|r| r[2..].iter().map(|c| c.parse::<f64>().ok()).collect())
            .collect();
        if !rows.is_empty() {
            let mut avr: Vec<f64> = rows.iter().map(|r| r[0]).collect();
            avr.sort_by(f64::total_cmp);
            let n = avr.len();
            // An odd count's median is a cell of the table, rounded alike.
            let median = if n % 2 == 1 {
                format!(" {:.1} ms", avr[n / 2])
            } else {
                String::new()
            };
            let said = format!(
                "- Margins{testbed} (unstable when {words} the onset): Over the {n} of 3 \
                 faults that every controller brackets, the median CCT is avr{median}"
            );
            assert!(md.contains(&said), "{said}");
        }
    }
    let robust = table(&md, "### Robustness");
    assert_eq!(robust.len(), 5, "{robust:?}");
    for f in &svgs {
        let text = read(&out.join("figures").join(f));
        let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        assert!(md.contains(&format!("](figures/{f})")), "{f} not linked");
        if f.starts_with("case") {
            // The main comparison in the case figures, the further variants (and the AVR
            // for reference) in the `_variants` ones: a curve per controller in a colour
            // of its own, named in the legend; nobody else.
            let main = [
                "avr",
                "pss",
                "lqr-paper",
                "mpc-paper",
                "cmpc-paper-10ms-field",
            ];
            let variants = f.contains("_variants");
            let legend: Vec<String> = doc
                .descendants()
                .filter_map(|n| n.text())
                .map(|t| t.trim().to_string())
                .collect();
            let mut colours = Vec::new();
            for (key, label) in &controllers {
                let expected = if variants {
                    !main.contains(key) || *key == "avr"
                } else {
                    main.contains(key)
                };
                let named = legend
                    .iter()
                    .any(|t| t == label || t.starts_with(&format!("{label} (")));
                assert_eq!(named, expected, "{f}: {label} in the legend: {named}");
                if expected {
                    colours.push(*key);
                }
            }
            // Distinct stroke colours of the curves: at least one per controller (the
            // grid, the axes, the field limits and the faded tails come on top).
            let strokes: std::collections::BTreeSet<&str> = doc
                .descendants()
                .filter(|n| n.tag_name().name() == "polyline")
                .filter_map(|n| n.attribute("stroke"))
                .filter(|c| !["#E8E8E8", "#969696", "#B22222"].contains(c))
                .collect();
            assert!(
                strokes.len() >= colours.len(),
                "{f}: {} colours for {colours:?}",
                strokes.len()
            );
            assert!(
                doc.descendants()
                    .any(|n| n.text().is_some_and(|t| t.trim() == "time t [s]"))
            );
        }
    }
    assert_eq!(
        files(&out.join("figures")).len(),
        svgs.len(),
        "unexpected figures: {:?}",
        files(&out.join("figures"))
    );

    for case in ["case1", "case2", "case3"] {
        let rows = table(&md, &format!("## Case `{case}`"));
        assert_eq!(rows.len(), 2 * controllers.len(), "{case}");
        for row in &rows {
            assert_eq!(row.len(), 12, "{row:?}");
            let (label, machine) = (row[0], row[1]);
            let key = controllers.iter().find(|(_, l)| *l == label).unwrap().0;
            assert!(machine == "G3" || machine == "G4");
            let dir = out.join("data").join(case).join(key);
            if row[2] == "not run" {
                assert!(row[3..].iter().all(|c| *c == "—"), "{row:?}");
                continue;
            }
            // Numbers in every metric column (settling may be "—": not settled).
            let num = |k: usize| -> f64 {
                row[k]
                    .parse()
                    .unwrap_or_else(|_| panic!("{case}: `{}` in {row:?}", row[k]))
            };
            for k in [3, 4, 6, 7, 8, 9, 10, 11] {
                assert!(num(k).is_finite());
            }
            assert!(row[5] == "—" || num(5) >= 0.0);
            // The table agrees with summary.json …
            let summary: serde_json::Value =
                serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
            let m = summary["machines"]
                .as_array()
                .unwrap()
                .iter()
                .find(|m| m["name"] == machine)
                .unwrap();
            let f = |k: &str| m[k].as_f64().unwrap();
            assert!((num(3) - f("max_swing_rad").to_degrees()).abs() <= 0.005 + 1e-9);
            assert!((num(4) - f("peak_dw")).abs() <= 0.00005 + 1e-12);
            assert!((num(6) - f("min_vt")).abs() <= 0.00005 + 1e-12);
            assert!((num(7) - f("time_at_field_limit_s")).abs() <= 0.0005 + 1e-12);
            assert!((num(8) - f("time_near_field_limit_s")).abs() <= 0.0005 + 1e-12);
            let stable_cell = row[2] == "stable" || row[2].starts_with("stable;");
            assert_eq!(summary["stable"].as_bool().unwrap(), stable_cell, "{row:?}");
            // A run that ends ≥ 0.1 Hz from nominal says so, with its offset.
            let df = summary["final_frequency_offset_hz"].as_f64().unwrap();
            let said = format!(
                "ends {:.2} Hz {} nominal",
                df.abs(),
                if df > 0.0 { "above" } else { "below" }
            );
            assert_eq!(
                row[2].contains(&said),
                df.abs() >= 0.1,
                "{row:?} vs {df} Hz"
            );
            // … and with the trajectory CSV: peak |Δω| and min Vt after the onset (10 s),
            // recomputed from the decimated rows (7 significant digits).
            let csv = read(&dir.join("trajectory.csv"));
            let mut lines = csv.lines();
            let header: Vec<&str> = lines.next().unwrap().split(',').collect();
            let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
            let (cdw, cvt) = (col(&format!("{machine}.dw")), col(&format!("{machine}.vt")));
            let (mut peak, mut vmin, mut t_last) = (0.0f64, f64::INFINITY, 0.0);
            for l in lines {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                t_last = v[0];
                if v[0] >= 10.0 {
                    peak = peak.max(v[cdw].abs());
                    vmin = vmin.min(v[cvt]);
                }
            }
            assert!(
                (peak - f("peak_dw")).abs() <= 1e-6 * f("peak_dw") + 1e-12,
                "{case} {key} {machine}: {peak}"
            );
            assert!(
                (vmin - f("min_vt")).abs() <= 1e-6,
                "{case} {key} {machine}: {vmin}"
            );
            assert!((t_last - summary["t_final"].as_f64().unwrap()).abs() < 1e-9);
        }
    }
    // The design tables hold numbers.
    let k = table(&md, "K_mpc:");
    assert_eq!(k.len(), 1);
    assert!(k[0][1..].iter().all(|c| c.parse::<f64>().is_ok()), "{k:?}");
    let poles = table(&md, "FBL-MPC (A − B·K_mpc");
    assert_eq!(poles.len(), 4);
    for p in &poles {
        let zeta: f64 = p[1].parse().unwrap();
        assert!(zeta > 0.0 && zeta <= 1.0, "{p:?}");
    }
    assert!(md.contains("Quick mode"));
    assert!(md.contains("cargo run --release -- report designs/paper.toml --quick --out"));

    // Reproducible: a second run gives the same figures and the same document (CPU
    // column aside).
    let out2 = base.join("again");
    let o = excite(
        &["report", "designs/paper.toml", "--quick", "--jobs", "1"],
        &out2,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(files(&out), files(&out2));
    for f in files(&out) {
        if f.ends_with(".svg") || f.ends_with(".csv") {
            assert!(read(&out.join(&f)) == read(&out2.join(&f)), "{f} differs");
        }
    }
    let (a, b) = (read(&out.join("README.md")), read(&out2.join("README.md")));
    let strip = |s: &str| {
        without_timings(s)
            .replace(" --jobs 1", "")
            .replace(&*out2.to_string_lossy(), &out.to_string_lossy())
    };
    assert_eq!(first_difference(&strip(&a), &strip(&b)), None);

    // Bad input leaves the existing report untouched (and nothing half-written beside it).
    let o = excite(
        &[
            "report",
            "designs/paper.toml",
            "--quick",
            "--controllers",
            "nope",
        ],
        &out,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown controller `nope`"));
    assert_eq!(read(&out.join("README.md")), a);
    // A folder that is not a report is never replaced.
    let other = base.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "keep me").unwrap();
    let o = excite(&["report", "designs/paper.toml", "--quick"], &other);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a report"));
    assert_eq!(read(&other.join("notes.txt")), "keep me");
    let hidden: Vec<String> = std::fs::read_dir(&base)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
    let _ = std::fs::remove_dir_all(&base);
}
