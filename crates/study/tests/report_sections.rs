//! The report's PSS baseline, modes-by-controller and testbeds-side-by-side sections: a
//! quick report of the benchmark-controls testbed (whose PSS tuning is checked against
//! `Study::pss()`) with the paper's design as a second testbed.

use std::path::{Path, PathBuf};

use excite_study::design_file::DesignFile;
use excite_study::report::{ReportOptions, generate};
use excite_study::{ControllerKind, Study};

fn design(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../designs")
        .join(rel)
}

fn study(rel: &str) -> Study {
    Study::load(DesignFile::load(&design(rel)).unwrap(), None).unwrap()
}

fn options(out: &Path, testbeds: Vec<PathBuf>) -> ReportOptions {
    ReportOptions {
        out: out.to_path_buf(),
        quick: true,
        threads: 2,
        controllers: Some(vec![
            ControllerKind::Avr,
            ControllerKind::Pss,
            ControllerKind::Lqr,
        ]),
        recording: false,
        margins: false,
        testbeds,
        design_file: "designs/ieee39-controls.toml".into(),
        command: "excite report designs/ieee39-controls.toml --quick".into(),
    }
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("excite-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The Markdown between a heading and the next heading of the same or a higher level.
fn section<'a>(md: &'a str, heading: &str) -> &'a str {
    let start = md
        .find(&format!("\n{heading}\n"))
        .unwrap_or_else(|| panic!("no `{heading}` in the report"));
    let level = heading.split(' ').next().unwrap();
    let rest = &md[start + heading.len() + 2..];
    let end = rest
        .match_indices('\n')
        .map(|(i, _)| i + 1)
        .find(|&i| {
            let line = &rest[i..];
            line.starts_with('#')
                && line
                    .split(' ')
                    .next()
                    .is_some_and(|h| h.len() <= level.len())
        })
        .unwrap_or(rest.len());
    &rest[..end]
}

/// The cells of every row of the first table in `text` (header first).
fn table(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .filter(|l| !l.starts_with("|:") && !l.starts_with("|-"))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

#[test]
fn pss_baseline_modes_and_testbeds_sections() {
    let main = study("ieee39-controls.toml");
    let out = out_dir("report-sections");
    let summary = generate(&main, &options(&out, vec![design("paper.toml")]), &|_| {}).unwrap();
    let md = std::fs::read_to_string(summary.folder.join("README.md")).unwrap();

    // The PSS table: a row per tuned machine with the numbers of Study::pss().
    let pss = main.pss().unwrap();
    assert!(!pss.tunings.is_empty());
    let rows = table(section(&md, "## PSS baseline"));
    let head = &rows[0];
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), 1 + pss.tunings.len(), "{rows:?}");
    for (t, row) in pss.tunings.iter().zip(&rows[1..]) {
        println!("{row:?}");
        assert_eq!(row[col("machine")], t.machine);
        assert_eq!(row[col("K [pu/pu]")], format!("{:.3}", t.params.k));
        assert_eq!(row[col("∠GEP [°]")], format!("{:.1}", t.gep_phase_deg));
        assert_eq!(
            row[col("lead-lag compensation [°]")],
            format!("{:.1}", t.compensation_deg)
        );
        assert_eq!(row[col("ζ")], format!("{:.4}", t.zeta_before));
        let after = &row[col("ζ with PSS")];
        assert!(
            after.starts_with(&format!("{:.4}", t.zeta_after)),
            "{after}"
        );
        assert_eq!(after.contains("target not reached"), !t.target_reached);
    }
    let settings = section(&md, "## PSS baseline");
    assert!(settings.contains(&format!(
        "| damping-ratio target ζ | {} |",
        pss.settings.zeta_target
    )));

    // The phase figure: an SVG with a GEP and a compensated curve per machine.
    let svg = std::fs::read_to_string(summary.folder.join("figures/pss_phase.svg")).unwrap();
    assert!(svg.trim_start().starts_with("<svg"), "{}", &svg[..80]);
    assert!(svg.trim_end().ends_with("</svg>"));
    let curves = svg.matches("<polyline").count();
    assert!(curves >= 2 * pss.tunings.len(), "{curves} polylines");
    assert_eq!(
        svg.matches("stroke-dasharray=\"7 4\"").count(),
        pss.tunings.len(),
        "one dashed (compensated) curve per machine"
    );
    assert!(md.contains("](figures/pss_phase.svg)"));

    // Modes by controller: avr, pss and lqr, each with its pole map.
    let modes = section(&md, "## Small-signal modes by controller");
    for label in ["avr", "pss", "lqr-exact", "lqr-paper"] {
        if modes.contains(&format!("### Modes with `{label}`")) {
            assert!(
                summary
                    .folder
                    .join(format!("figures/modes_{label}.svg"))
                    .is_file()
            );
        }
    }
    assert!(modes.contains("### Modes with `avr`"));
    assert!(modes.contains("### Modes with `pss`"));

    // Testbeds: a column per (testbed, case), a row per controller.
    let tb = table(section(&md, "## Testbeds side by side"));
    let cases = main.case_names();
    let paper_cases = study("paper.toml").case_names();
    assert_eq!(
        tb[0].len(),
        1 + cases.len() + paper_cases.len(),
        "{:?}",
        tb[0]
    );
    for c in &cases {
        assert!(
            tb[0].contains(&format!("ieee39-controls / {c}")),
            "{:?}",
            tb[0]
        );
    }
    for c in &paper_cases {
        assert!(tb[0].contains(&format!("paper / {c}")), "{:?}", tb[0]);
    }
    let avr = tb.iter().find(|r| r[0] == "avr").expect("an avr row");
    assert!(
        avr[1..]
            .iter()
            .all(|c| c.starts_with("stable") || c.starts_with("loses"))
    );
    let least = table(section(&md, "### Least-damped mode with the AVRs alone"));
    assert_eq!(least.len(), 3, "{least:?}");
    let _ = std::fs::remove_dir_all(&out);
}
