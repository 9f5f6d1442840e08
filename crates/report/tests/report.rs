//! The report crate on a synthetic report with analytic signals: files, tables, CSV,
//! figures read back from the SVG, determinism, atomic writing and bad input.

mod common;

use std::path::{Path, PathBuf};

use common::svg;
use excite_report::*;

/// A fresh, empty folder under the system's temporary folder.
fn scratch(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("excite-report-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

fn written(name: &str) -> (PathBuf, Written, Report) {
    let r = common::report();
    let dir = scratch(name);
    let w = write_report(&r, &dir).unwrap();
    (dir, w, r)
}

/// Cells of the Markdown table that follows the line `after` (header excluded).
fn table_after<'a>(md: &'a str, after: &str) -> Vec<Vec<&'a str>> {
    let start = md
        .find(after)
        .unwrap_or_else(|| panic!("`{after}` not in the document"));
    md[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(str::trim)
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn every_file_is_written_and_every_link_resolves() {
    let (dir, w, r) = written("files");
    // 8 CSVs, 2 design figures, 2 × (5 signals + 1 line) case figures, the margins
    // figure, README.
    assert_eq!(w.files.len(), 8 + 2 + 12 + 1 + 1, "{:?}", w.files);
    assert!(w.files.contains(&"figures/margins_cct_5s.svg".to_string()));
    assert!(w.files.contains(&"README.md".to_string()));
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let mut links = 0;
    for part in md.split("](").skip(1) {
        let target = &part[..part.find(')').unwrap()];
        if target.starts_with('#') {
            continue;
        }
        assert!(dir.join(target).is_file(), "broken link {target}");
        links += 1;
    }
    // 15 figures + 8 CSVs (no summary.json, no recording in this test).
    assert_eq!(links, 23);
    // Every controller of every case is named in its metrics table.
    for c in &r.cases {
        let rows = table_after(&md, &format!("## Case `{}`", c.name));
        let labels: Vec<&str> = rows.iter().map(|r| r[0]).collect();
        for ctl in &r.controllers {
            assert_eq!(labels.iter().filter(|l| **l == ctl.label).count(), 2);
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn metrics_tables_hold_the_run_numbers() {
    let (dir, _, r) = written("metrics");
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for case in ["case1", "case2"] {
        let rows = table_after(&md, &format!("## Case `{case}`"));
        assert_eq!(rows.len(), 8);
        for row in rows {
            assert_eq!(row.len(), 12, "{row:?}");
            let run = r
                .runs
                .iter()
                .find(|x| x.case == case && x.controller.label == row[0])
                .unwrap();
            let m = run.metrics_of(row[1]).unwrap();
            let val =
                |k: usize| -> f64 { row[k].parse().unwrap_or_else(|_| panic!("{row:?}[{k}]")) };
            assert!((val(3) - m.max_swing_rad.to_degrees()).abs() <= 0.005 + 1e-12);
            assert!((val(4) - m.peak_dw).abs() <= 0.00005 + 1e-12);
            match m.settling_time_s {
                Some(s) => assert!((val(5) - s).abs() <= 0.005 + 1e-12),
                None => assert_eq!(row[5], "—"),
            }
            assert!((val(6) - m.min_vt).abs() <= 0.00005);
            assert!((val(7) - m.time_at_field_limit_s).abs() <= 0.0005);
            assert!((val(8) - m.time_near_field_limit_s).abs() <= 0.0005);
            assert!((val(9) - m.vc_sq_integral).abs() <= 1e-4 * m.vc_sq_integral.max(1e-12));
            assert!((val(10) - run.max_rel_angle_rad.unwrap().to_degrees()).abs() <= 0.005 + 1e-12);
            assert!((val(11) - run.cpu_s.unwrap() * 1e3).abs() <= 0.05 + 1e-12);
            let expected_verdict = if case == "case2" && row[0] == "FBL-LQR" {
                "unstable (G3 at 12.50 s)"
            } else {
                "stable"
            };
            assert_eq!(row[2], expected_verdict);
        }
    }
    // The failure is stated in the findings.
    assert!(md.contains("**FBL-LQR loses synchronism** (first at 12.500 s: G3 at 12.500 s)"));
    // Both tables of statistics are present with their numbers.
    let qp = table_after(&md, "## Constrained MPC: QP statistics");
    assert_eq!(qp.len(), 2);
    assert_eq!(
        &qp[0][2..],
        &[
            "G3, G4",
            "1000",
            "10",
            "3",
            "1",
            "2",
            "11.50",
            "25.0",
            "90.0",
            "120.0",
            "12.3",
            "7",
            "—",
            "field",
            "0.0100 / 0.0500"
        ]
    );
    // The margins: a CCT per cell, the reasons for the others, the robustness row.
    let cct = table_after(&md, "### CCT [ms], unstable when max |δᵢ − δⱼ| ≥ 180°, 5 s");
    assert_eq!(cct[0], vec!["1", "bus:16", "152.8", "123.5"]);
    assert_eq!(cct[1], vec!["2", "line:2-30@0.5", "—", "> 1000"]);
    let robust = table_after(&md, "### Robustness");
    assert_eq!(robust[0][4], "75 % at 120 ms");
    assert_eq!(robust[0][6], "130.0 – 170.0");
    // The small-signal verdict: λ = 0.05 ± 6j grows; f = 6/2π = 0.955 Hz.
    assert!(md.contains("**small-signal unstable**: 1 oscillatory mode(s) with Re λ > 0, the fastest growing λ = 0.05 + 6j 1/s (0.955 Hz)"), "{md}");
    let modes = table_after(&md, "## Small-signal stability");
    assert_eq!(modes[1], vec!["-0.3 + 4j", "0.0748", "4.0112", "0.6366"]);
    let lie = table_after(&md, "## Lie derivatives");
    assert_eq!(
        lie,
        vec![vec![
            "case1",
            "FBL-MPC",
            "G3",
            "L_f² Δω",
            "0.5000",
            "2.000",
            "4.000",
            "0.125"
        ]]
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn pole_tables_give_damping_and_frequencies() {
    let (dir, _, r) = written("poles");
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let rows = table_after(&md, "FBL-MPC (A − B·K_mpc, augmented model):");
    assert_eq!(rows.len(), r.design.mpc_poles.len());
    // λ = −1/2 ± j√3/2: ζ = cos 60° = 0.5, ωn = 1, f = (√3/2)/(2π) = 0.137832 Hz.
    assert_eq!(
        rows[0],
        vec!["-0.5 + 0.866025j", "0.5000", "1.0000", "0.1378"]
    );
    assert_eq!(
        rows[1],
        vec!["-0.5 − 0.866025j", "0.5000", "1.0000", "0.1378"]
    );
    // Real poles: ζ = 1, ωn = |λ|, no oscillation.
    assert_eq!(rows[3], vec!["-2", "1.0000", "2.0000", "0.0000"]);
    // Matrices: entries with 6 significant digits, trailing zeros dropped.
    let k = table_after(&md, "K_mpc:\n");
    assert_eq!(k, vec![vec!["K", "1.23457", "2", "3", "0.5"]]);
    let psi = table_after(&md, "Ψ:\n");
    assert_eq!(psi[1], vec!["η2", "0.5", "0.25", "0.125", "1e-7"]);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn trajectory_csv_reproduces_the_signals() {
    let r = common::report();
    let run = &r.runs[2];
    let tr = run.traces.as_ref().unwrap();
    let text = excite_report::csv::trajectory_csv(tr, &r.machines);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 2 * 6 + 1);
    assert_eq!(header[0], "t");
    assert_eq!(header[1], "G3.delta_coi");
    assert_eq!(header[8], "G4.dw");
    assert_eq!(header[13], "line.15-16.p_mw");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), tr.t.len());
    let g4 = tr.machine("G4").unwrap();
    for (k, row) in rows.iter().enumerate() {
        assert!((row[0] - tr.t[k]).abs() <= 1e-9 * tr.t[k]);
        for (got, want) in [
            (row[8], g4.dw[k]),
            (row[13], tr.lines[0].p_mw[k]),
            (row[3], tr.machines[0].vt[k]),
        ] {
            assert!(
                (got - want).abs() <= 5e-7 * want.abs() + 1e-300,
                "row {k}: {got} vs {want}"
            );
        }
    }
    // The event rows survive: two rows at t = T_ON and at t = T_OFF.
    for te in [common::T_ON, common::T_OFF] {
        assert_eq!(rows.iter().filter(|r| (r[0] - te).abs() < 1e-9).count(), 2);
    }
}

#[test]
fn decimation_keeps_the_grid_and_the_events() {
    let r = common::report();
    let tr = r.runs[0].traces.as_ref().unwrap();
    let d = excite_report::csv::decimate(tr, 0.05);
    // 0, 0.05, …, 20 (401 rows) + the second row at 10.0 + both rows at 10.12 (off grid).
    assert_eq!(d.t.len(), 401 + 1 + 2);
    assert_eq!(
        d.t.iter()
            .filter(|&&t| (t - common::T_OFF).abs() < 1e-9)
            .count(),
        2
    );
    for (k, &t) in d.t.iter().enumerate() {
        let j = tr.t.iter().position(|&x| x == t).unwrap();
        let j = if k > 0 && d.t[k - 1] == t { j + 1 } else { j };
        assert_eq!(d.machines[1].efd[k], tr.machines[1].efd[j]);
    }
}

/// Check that a drawn curve (stroke `color`) in the panel left of pixel column `x_in`
/// lies on y = f(x): every vertex within `tol` px of the true curve, inside the frame.
fn curve_on(svg: &svg::Svg, color: &str, x_in: f64, f: impl Fn(f64) -> f64, tol: f64) -> usize {
    let fr = svg::frame(svg, "#969696", x_in);
    let ((ax, bx), (ay, by)) = svg::axis_maps(svg, fr);
    let to_px_x = |t: f64| (t - ax) / bx;
    let to_px_y = |v: f64| (v - ay) / by;
    let mut n = 0;
    // (Polylines entirely in the header strip are legend samples.)
    let header = 56.0;
    for p in svg
        .polylines
        .iter()
        .filter(|p| p.stroke == color && p.points.iter().any(|q| q.1 > header))
    {
        for &(px, py) in &p.points {
            if px < fr.0 - 1.0 || px > fr.1 + 1.0 {
                continue; // another panel
            }
            assert!(
                py >= fr.2 - 1.0 && py <= fr.3 + 1.0,
                "({px}, {py}) outside {fr:?}"
            );
            // Distance to the true curve sampled finely around the point (pixels).
            let t = ax + bx * px;
            let d = (-400..=400)
                .map(|k| {
                    let tk = t + k as f64 * 0.0005;
                    (to_px_x(tk) - px).hypot(to_px_y(f(tk)) - py)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                d <= tol,
                "vertex ({px}, {py}) at t = {t} is {d} px off the curve"
            );
            n += 1;
        }
    }
    // And the other way round: every point of the true curve inside the frame lies within
    // `tol` of the drawn segments (catches a too coarse simplification).
    let segs: Vec<((f64, f64), (f64, f64))> = svg
        .polylines
        .iter()
        .filter(|p| p.stroke == color && p.points.iter().any(|q| q.1 > header))
        .flat_map(|p| {
            p.points
                .windows(2)
                .map(|w| (w[0], w[1]))
                .collect::<Vec<_>>()
        })
        .filter(|(a, _)| a.0 >= fr.0 - 1.0 && a.0 <= fr.1 + 1.0)
        .collect();
    let (t0, t1) = (ax + bx * fr.0, ax + bx * fr.1);
    for k in 0..=2000 {
        let t = t0 + (t1 - t0) * k as f64 / 2000.0;
        let p = (to_px_x(t), to_px_y(f(t)));
        if p.1 < fr.2 || p.1 > fr.3 {
            continue;
        }
        let d = segs
            .iter()
            .map(|&(a, b)| seg_dist(p, a, b))
            .fold(f64::INFINITY, f64::min);
        assert!(
            d <= tol,
            "the curve at t = {t} is {d} px from the drawn line"
        );
    }
    n
}

fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let s = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - s * dx).hypot(p.1 - a.1 - s * dy)
}

#[test]
fn figures_draw_the_data_where_the_axes_say() {
    let (dir, _, _) = written("figures");
    let text = std::fs::read_to_string(dir.join("figures/case1_dw.svg")).unwrap();
    let s = svg::parse(&text).unwrap();
    assert_eq!((s.width, s.height), (1000.0, 400.0));
    // Δω of G3 under FBL-MPC (k = 2, green) and of G4 under the AVR (gain −0.7, grey).
    let n = curve_on(&s, "#2CA02C", 400.0, |t| common::dw_signal(t, 2), 1.0);
    assert!(n >= 10, "{n} vertices");
    let n = curve_on(
        &s,
        "#7F7F7F",
        900.0,
        |t| -0.7 * common::dw_signal(t, 0),
        1.0,
    );
    assert!(n >= 20);
    // Legend: every controller by name; axis titles with units; CMPC dashed.
    let texts: Vec<&str> = s.labels.iter().map(|l| l.text.as_str()).collect();
    for name in [
        "AVR",
        "FBL-LQR",
        "FBL-MPC",
        "FBL-CMPC",
        "disturbance",
        "time t [s]",
        "Δω [rad/s]",
        "G3",
        "G4",
    ] {
        assert!(texts.contains(&name), "`{name}` missing: {texts:?}");
    }
    assert!(
        s.polylines
            .iter()
            .filter(|p| p.stroke == "#FF7F0E")
            .all(|p| p.dash.is_some())
    );
    assert!(
        s.polylines
            .iter()
            .filter(|p| p.stroke == "#2CA02C")
            .all(|p| p.dash.is_none())
    );
    // The unstable run of case2 (FBL-LQR, G3 angle 0.3 + s²/2 rad) is cut at the frame,
    // drawn faded (#1F77B4 towards white by 0.65: #B1CFE5) after its loss.
    let text = std::fs::read_to_string(dir.join("figures/case2_delta.svg")).unwrap();
    let s = svg::parse(&text).unwrap();
    let fr = svg::frame(&s, "#969696", 400.0);
    assert!(
        s.polylines.iter().any(|p| p.stroke == "#B1CFE5"),
        "the faded part"
    );
    let lqr: Vec<(f64, f64)> = s
        .polylines
        .iter()
        .filter(|p| {
            (p.stroke == "#1F77B4" || p.stroke == "#B1CFE5") && p.points.iter().any(|q| q.1 > 56.0)
        })
        .flat_map(|p| p.points.clone())
        .filter(|p| p.0 <= fr.1 + 1.0)
        .collect();
    assert!(!lqr.is_empty());
    assert!(lqr.iter().all(|p| p.1 >= fr.2 - 1.0 && p.1 <= fr.3 + 1.0));
    assert!(
        lqr.iter().any(|p| (p.1 - fr.2).abs() <= 1.0),
        "the curve reaches the top edge"
    );
    assert!(s.labels.iter().any(|l| l.text == "FBL-LQR (unstable)"));
    assert!(s.labels[0].text.contains("cut at the frame"));
    // Efd: both field limits drawn dashed at ±5 pu.
    let text = std::fs::read_to_string(dir.join("figures/case1_efd.svg")).unwrap();
    let s = svg::parse(&text).unwrap();
    let fr = svg::frame(&s, "#969696", 400.0);
    let (_, (ay, by)) = svg::axis_maps(&s, fr);
    let mut limits: Vec<f64> = s
        .polylines
        .iter()
        .filter(|p| p.stroke == "#B22222" && p.points.len() == 2 && p.points[0].0 < fr.1)
        .filter(|p| p.points[0].1 == p.points[1].1 && p.points[0].1 > 56.0)
        .map(|p| ay + by * p.points[0].1)
        .collect();
    limits.sort_by(f64::total_cmp);
    assert_eq!(limits.len(), 2, "{limits:?}");
    assert!(
        (limits[0] + 5.0).abs() < 0.05 && (limits[1] - 5.0).abs() < 0.05,
        "{limits:?}"
    );
    // Laguerre functions: l_i(τ) drawn where the axes say.
    let text = std::fs::read_to_string(dir.join("figures/design_laguerre.svg")).unwrap();
    let s = svg::parse(&text).unwrap();
    let lag = common::laguerre_curves(1.5, 4, 4.0);
    let interp = |i: usize| {
        let lag = lag.clone();
        move |t: f64| {
            let t = t.clamp(0.0, 4.0);
            let k = ((t / 4.0 * 400.0).floor() as usize).min(399);
            let s = (t - lag.tau[k]) / (lag.tau[k + 1] - lag.tau[k]);
            lag.l[i][k] * (1.0 - s) + lag.l[i][k + 1] * s
        }
    };
    for (i, color) in ["#1F77B4", "#FF7F0E", "#2CA02C", "#D62728"]
        .iter()
        .enumerate()
    {
        assert!(curve_on(&s, color, 600.0, interp(i), 1.0) >= 10);
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn every_svg_is_well_formed() {
    let (dir, w, _) = written("parse");
    let mut n = 0;
    for f in w.files.iter().filter(|f| f.ends_with(".svg")) {
        let text = std::fs::read_to_string(dir.join(f)).unwrap();
        let s = svg::parse(&text).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(s.width > 0.0 && s.height > 0.0);
        assert!(text.len() < 60_000, "{f} is {} bytes", text.len());
        n += 1;
    }
    assert_eq!(n, 15);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn equal_data_give_byte_equal_files() {
    let (a, wa, _) = written("det-a");
    let (b, wb, _) = written("det-b");
    assert_eq!(wa.files, wb.files);
    for f in &wa.files {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let _ = std::fs::remove_dir_all(a);
    let _ = std::fs::remove_dir_all(b);
}

fn marker(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("marker")).unwrap()
}

/// A staged report: the README that marks it as a report, and a marker.
fn stage(dir: &Path, text: &str) {
    std::fs::write(dir.join("README.md"), format!("# Design report: {text}\n")).unwrap();
    std::fs::write(dir.join("marker"), text).unwrap();
}

#[test]
fn staging_swaps_the_folder_in_atomically() {
    let base = scratch("staging");
    let target = base.join("reports").join("paper");
    // First report: the parent folder is created.
    let st = Staging::new(&target).unwrap();
    assert!(st.path().starts_with(target.parent().unwrap()));
    stage(st.path(), "one");
    st.commit().unwrap();
    assert_eq!(marker(&target), "one");
    // An abandoned build (error, panic): the old report stays, the staging folder goes.
    let st = Staging::new(&target).unwrap();
    let tmp = st.path().to_path_buf();
    stage(&tmp, "half");
    drop(st);
    assert!(!tmp.exists());
    assert_eq!(marker(&target), "one");
    // A completed build replaces the old report whole.
    let st = Staging::new(&target).unwrap();
    stage(st.path(), "two");
    std::fs::create_dir(st.path().join("data")).unwrap();
    st.commit().unwrap();
    assert_eq!(marker(&target), "two");
    assert!(target.join("data").is_dir());
    let hidden: Vec<_> = std::fs::read_dir(target.parent().unwrap())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
    // A process killed between its two renames left only `.paper.old-<pid>`: the next
    // run puts the previous report back before building.
    let dead = target.parent().unwrap().join(".paper.old-999999999");
    std::fs::rename(&target, &dead).unwrap();
    let stale = target.parent().unwrap().join(".paper.staging-999999998");
    std::fs::create_dir(&stale).unwrap();
    let st = Staging::new(&target).unwrap();
    assert_eq!(marker(&target), "two");
    assert!(!dead.exists() && !stale.exists());
    drop(st);
    // A folder that is not a report is never replaced.
    let src = base.join("src");
    std::fs::create_dir(&src).unwrap();
    std::fs::write(src.join("main.rs"), "fn main() {}").unwrap();
    let e = Staging::new(&src).unwrap_err().to_string();
    assert!(
        e.contains("is not a report") && e.contains("refusing to replace it"),
        "{e}"
    );
    assert!(src.join("main.rs").is_file());
    // An empty folder is.
    let empty = base.join("empty");
    std::fs::create_dir(&empty).unwrap();
    let st = Staging::new(&empty).unwrap();
    stage(st.path(), "three");
    st.commit().unwrap();
    assert_eq!(marker(&empty), "three");
    // A file in the way is an error naming it.
    let file = base.join("file");
    std::fs::write(&file, "x").unwrap();
    let e = Staging::new(&file).unwrap_err().to_string();
    assert!(
        e.contains("exists and is not a folder") && e.contains("file"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn inconsistent_data_are_rejected_with_the_culprit_named() {
    let mut r = common::report();
    r.runs[3].traces.as_mut().unwrap().machines[1].vt.pop();
    let e = r.validate().unwrap_err().to_string();
    assert!(
        e.contains("run case1 / cmpc") && e.contains("G4.vt has 2002 samples, t has 2003"),
        "{e}"
    );

    let mut r = common::report();
    let dup = r.runs[0].clone();
    r.runs.push(dup);
    let e = r.validate().unwrap_err().to_string();
    assert!(
        e.contains("run case1 / avr") && e.contains("duplicate run"),
        "{e}"
    );

    let mut r = common::report();
    r.cases[0].name = "../escape".into();
    let e = r.validate().unwrap_err().to_string();
    assert!(
        e.contains("`../escape` is not usable as a file name"),
        "{e}"
    );

    let mut r = common::report();
    r.design.k_mpc.data[1] = f64::NAN;
    let e = r.validate().unwrap_err().to_string();
    assert!(e.contains("K_mpc") && e.contains("entry 1 is NaN"), "{e}");

    let mut r = common::report();
    r.efd_limits = (5.0, -5.0);
    assert!(
        r.validate()
            .unwrap_err()
            .to_string()
            .contains("field-voltage limits")
    );

    // Nothing is written for invalid data.
    let dir = scratch("invalid");
    assert!(write_report(&r, &dir).is_err());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_run_that_could_not_start_is_reported_as_such() {
    let mut r = common::report();
    let c = r.runs[3].controller.clone();
    r.runs[3] = RunData::not_run("case1", c, "the QP settings are invalid".into());
    let dir = scratch("notrun");
    let w = write_report(&r, &dir).unwrap();
    assert_eq!(w.files.iter().filter(|f| f.ends_with(".csv")).count(), 7);
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();
    assert!(md.contains("**FBL-CMPC could not be run**: the QP settings are invalid"));
    let rows = table_after(&md, "## Case `case1`");
    let cmpc: Vec<_> = rows.iter().filter(|r| r[0] == "FBL-CMPC").collect();
    assert_eq!(cmpc.len(), 2);
    assert_eq!(cmpc[0][2], "not run");
    assert!(cmpc[0][3..].iter().all(|c| *c == "—"));
    let _ = std::fs::remove_dir_all(dir);
}

/// The local stability of a losing run: its figure draws max Re λ through every sample
/// and a vertical line at the verdict, and the section's table lists one sample per whole
/// second (and the last) with its participating states.
#[test]
fn a_losing_runs_local_stability_has_its_figure_and_table() {
    let mut r = common::report();
    let t: Vec<f64> = (0..=25).map(|k| 10.0 + 0.1 * k as f64).collect();
    // A real mode that grows from −0.5 to +2 1/s.
    let max_re: Vec<f64> = t.iter().map(|t| -0.5 + (t - 10.0)).collect();
    r.local_stability = vec![LocalStabilityData {
        case: "case1".into(),
        controller: "lqr".into(),
        verdict: "unstable: G3 lost synchronism at 12.30 s".into(),
        t_violation: Some(12.3),
        dt: 0.1,
        im: vec![0.0; t.len()],
        participation: t
            .iter()
            .map(|_| {
                vec![
                    ("G3.e_q_prime".to_string(), 0.6),
                    ("G3.dw".to_string(), 0.2),
                ]
            })
            .collect(),
        t: t.clone(),
        max_re: max_re.clone(),
    }];
    let dir = scratch("local-stability");
    write_report(&r, &dir).unwrap();
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let rows = table_after(
        &md,
        "### `case1` / `lqr`, unstable: G3 lost synchronism at 12.30 s",
    );
    let times: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(times, ["10.00", "11.00", "12.00", "12.50"]);
    assert_eq!(rows[2][1], "1.5000");
    assert_eq!(rows[2][3], "G3.e_q_prime 0.60, G3.dw 0.20");
    let file = dir.join("figures/case1_local_stability_lqr.svg");
    let svg = std::fs::read_to_string(&file).unwrap();
    assert!(md.contains("(figures/case1_local_stability_lqr.svg)"));
    // The verdict line: the limit colour, vertical at one x (the legend's sample, drawn
    // first, is horizontal).
    let red = svg
        .lines()
        .rfind(|l| l.contains("<polyline") && l.contains("#B22222"))
        .expect("the verdict line");
    let xs: Vec<&str> = red
        .split("points=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .split_whitespace()
        .map(|p| p.split(',').next().unwrap())
        .collect();
    assert_eq!(xs.len(), 2);
    assert_eq!(xs[0], xs[1]);
    // The series is a straight line: simplified to its two ends, from y(−0.5) to y(2).
    let blue = svg
        .lines()
        .rfind(|l| l.contains("<polyline") && l.contains("#1F77B4"))
        .expect("the series");
    assert_eq!(blue.matches(',').count(), 2, "{blue}");
}

/// The load-model section: a row per (load model, controller) with the short model
/// name, a verdict per case (a voltage collapse named as such) and a CCT per fault [ms],
/// then its notes.
#[test]
fn the_load_model_section_lists_verdicts_and_ccts_per_model() {
    let mut r = common::report();
    r.load_sensitivity = Some(LoadSensitivity {
        models: vec![
            "constant impedance (Z) (the reduced network)".into(),
            "constant power (P) (the algebraic network, kp = kq = 0)".into(),
        ],
        cases: vec!["case1".into()],
        faults: vec!["bus:32".into()],
        horizon_s: 5.0,
        criterion: "max |δᵢ − δⱼ| ≥ 180°".into(),
        rows: vec![
            LoadSensitivityRow {
                model: 0,
                controller: "avr".into(),
                verdicts: vec![(Outcome::Stable, None)],
                ccts: vec![MarginCell::Cct(0.1578)],
            },
            LoadSensitivityRow {
                model: 1,
                controller: "avr".into(),
                verdicts: vec![(
                    Outcome::Violated {
                        criterion: "voltage_collapse".into(),
                        text: "voltage collapse at bus 1 at 15.14 s".into(),
                        t: 15.14,
                    },
                    None,
                )],
                ccts: vec![MarginCell::UnstableFrom(0.01)],
            },
        ],
        notes: vec!["line:16-19@0.5: no CCT: islanded".into()],
    });
    let dir = scratch("load-models");
    write_report(&r, &dir).unwrap();
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let rows = table_after(&md, "## Load models");
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0], ["constant impedance", "avr", "stable", "157.8"]);
    assert_eq!(
        rows[1],
        [
            "constant power",
            "avr",
            "unstable: voltage collapse at bus 1 at 15.14 s",
            "< 10"
        ]
    );
    assert!(md.contains("| loads | controller | case1 | CCT bus:32 [ms] |"));
    assert!(md.contains("- line:16-19@0.5: no CCT: islanded"));
    assert!(md.contains(
        "- Load models (CCT at bus:32 [ms], 5 s after the onset): constant impedance: avr \
         157.8; constant power: avr < 10."
    ));
    let _ = std::fs::remove_dir_all(dir);
}

/// With a main comparison, the case figures draw its controllers and the further
/// variants get figures of their own with the AVR for reference, linked under the case.
#[test]
fn the_main_comparison_and_the_further_variants_have_their_own_figures() {
    let mut r = common::report();
    r.main_controllers = vec!["avr".into(), "lqr".into()];
    let dir = scratch("variants");
    write_report(&r, &dir).unwrap();
    let labels = |file: &str| -> Vec<String> {
        let text = std::fs::read_to_string(dir.join("figures").join(file)).unwrap();
        svg::parse(&text)
            .unwrap()
            .labels
            .iter()
            .map(|l| l.text.clone())
            .collect()
    };
    let main = labels("case1_dw.svg");
    let rest = labels("case1_dw_variants.svg");
    for (names, yes, no) in [
        (&main, ["AVR", "FBL-LQR"], ["FBL-MPC", "FBL-CMPC"]),
        (&rest, ["AVR", "FBL-MPC"], ["FBL-LQR", "FBL-LQR"]),
    ] {
        for y in yes {
            assert!(names.iter().any(|n| n == y), "`{y}` missing: {names:?}");
        }
        for n in no {
            assert!(!names.iter().any(|x| x == n), "`{n}` drawn: {names:?}");
        }
    }
    assert!(rest.iter().any(|n| n == "FBL-CMPC"));
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();
    assert!(md.contains("### `case1`: the further variants"));
    assert!(md.contains("(figures/case1_dw_variants.svg)"));
    let _ = std::fs::remove_dir_all(dir);
}
