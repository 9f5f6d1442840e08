//! End-to-end tests of the constrained FBL-MPC in the CLI: `excite run --controller cmpc`
//! (summary keys, limits, `--sample-dt`), the wide-limit equivalence with the sampled
//! analytic MPC through the written trajectories, bad `[cmpc]` input, and
//! `excite compare --json` with the cmpc and sampled-MPC rows.

mod common;

use common::{csv, design_variant, excite, json, ok, stderr};

#[test]
fn cmpc_run_writes_the_qp_statistics_and_keeps_the_field_within_limits() {
    let dir = common::temp_dir("cmpc-cli", "run");
    let out = dir.join("case1");
    let o = ok(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case1",
        "--controller",
        "cmpc",
        "--constraints",
        "command",
        "--t-end",
        "11",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(stderr(&o).contains("qp:"), "{}", stderr(&o));
    assert_eq!(s_constraints(&out), ["command"]);
    let s = json(&out.join("summary.json"));
    let qp = s["qp"].as_object().expect("qp object");
    let mut keys: Vec<&str> = qp.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "fallbacks",
            "iterations_mean",
            "max_us",
            "median_us",
            "p99_us",
            "slack_activations",
            "solves"
        ]
    );
    // Two machines, one QP per instant on [0, 11) unless the guard holds the input.
    let solves = qp["solves"].as_u64().unwrap();
    assert!((2 * 1100 - 40..=2 * 1100).contains(&solves), "{solves}");
    let (med, p99, max) = (
        qp["median_us"].as_f64().unwrap(),
        qp["p99_us"].as_f64().unwrap(),
        qp["max_us"].as_f64().unwrap(),
    );
    assert!(0.0 <= med && med <= p99 && p99 <= max, "{med} {p99} {max}");
    let viol = s["max_field_violation_pu"].as_f64().unwrap();
    assert!(viol <= 1e-9, "{viol}");
    // The terminal fault drives G3's field to its limit: the constraint was active.
    let d = &s["controller_diagnostics"];
    assert!(d["clipped_instants"].as_u64().unwrap() > 0);
    // Constrained instants: answered by Clarabel or certified from the previous active set.
    assert!(d["qp_clarabel_calls"].as_u64().unwrap() + d["qp_warm_starts"].as_u64().unwrap() > 0);
    assert_eq!(d["sample_dt"], 0.01);
    // The sampled analytic MPC with its own period.
    ok(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case3",
        "--controller",
        "mpc",
        "--sample-dt",
        "0.02",
        "--t-end",
        "10.5",
        "--out",
        dir.join("mpc").to_str().unwrap(),
    ]);
    let s = json(&dir.join("mpc/summary.json"));
    assert_eq!(s["controller_diagnostics"]["sample_dt"], 0.02);
    assert!(s.get("qp").is_none(), "the analytic law has no QP");
}

fn s_constraints(out: &std::path::Path) -> Vec<String> {
    json(&out.join("summary.json"))["constraints"]
        .as_array()
        .expect("constraints")
        .iter()
        .map(|c| c.as_str().unwrap().to_string())
        .collect()
}

/// The default set bounds the field voltage itself: on case 1 and case 2 (terminal
/// faults of G3 and of G4's step-up transformer side) the controlled machines ride at
/// their ceiling, no field voltage ever leaves [−5, 5] pu, and the prediction of Efd one
/// and five control periods ahead is reported.
#[test]
fn cmpc_field_bounds_the_field_voltage_and_reports_its_prediction() {
    let dir = common::temp_dir("cmpc-cli", "field");
    for case in ["case1", "case2"] {
        let out = dir.join(case);
        ok(&[
            "run",
            "designs/paper.toml",
            "--case",
            case,
            "--controller",
            "cmpc",
            "--no-rrd",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(s_constraints(&out), ["field"]);
        let s = json(&out.join("summary.json"));
        assert_eq!(s["controller"], "cmpc-paper-10ms-field");
        let p = &s["efd_prediction"];
        for k in ["rms_1", "max_1", "rms_5", "max_5"] {
            let v = p[k]
                .as_f64()
                .unwrap_or_else(|| panic!("{case}: {k} in {p}"));
            assert!(v.is_finite() && v >= 0.0, "{case} {k} = {v}");
        }
        // Five periods ahead the frozen-coefficient prediction is worse than one ahead.
        assert!(p["rms_5"].as_f64().unwrap() > p["rms_1"].as_f64().unwrap());
        assert!(s["qp"]["solves"].as_u64().unwrap() > 3000);
        let (h, rows) = csv(&out.join("trajectory.csv"));
        let mut peak = [0.0f64; 2];
        for (k, name) in h.iter().enumerate() {
            if !name.ends_with(".efd") {
                continue;
            }
            for r in &rows {
                assert!(r[k].abs() <= 5.0 + 1e-9, "{case}: {name} = {}", r[k]);
                for (j, g) in ["G3.efd", "G4.efd"].iter().enumerate() {
                    if name == g {
                        peak[j] = peak[j].max(r[k].abs());
                    }
                }
            }
        }
        // Forcing is allowed: a controlled machine reaches its ceiling.
        assert!(
            peak.iter().any(|&p| p >= 5.0 - 1e-3),
            "{case}: peaks {peak:?}"
        );
        // … for a time: `time_near_field_limit_s` (Efd within 1e-3 pu of a limit, located
        // on the dense output) is positive on a controlled machine, and a second count from
        // the rows of trajectory.csv (linear interpolation) agrees within one row interval
        // per band crossing.
        let it = h.iter().position(|c| c == "t").unwrap();
        let mut near_any = false;
        for g in ["G3", "G4"] {
            let k = h.iter().position(|c| *c == format!("{g}.efd")).unwrap();
            let (mut count, mut crossings, mut dt) = (0.0, 0usize, 0.0f64);
            let c = 5.0 - 1e-3;
            for w in rows.windows(2) {
                let (ta, tb, ya, yb) = (w[0][it], w[1][it], w[0][k].abs(), w[1][k].abs());
                dt = dt.max(tb - ta);
                count += match (ya >= c, yb >= c) {
                    (true, true) => tb - ta,
                    (false, false) => 0.0,
                    (true, false) => (tb - ta) * (ya - c) / (ya - yb),
                    (false, true) => (tb - ta) * (yb - c) / (yb - ya),
                };
                crossings += usize::from((ya >= c) != (yb >= c));
            }
            let m = s["machines"]
                .as_array()
                .unwrap()
                .iter()
                .find(|m| m["name"] == g)
                .unwrap();
            let near = m["time_near_field_limit_s"].as_f64().unwrap();
            let tol = (crossings + 2) as f64 * dt;
            assert!(
                (near - count).abs() <= tol,
                "{case} {g}: {near} vs {count} ({crossings} crossings)"
            );
            near_any |= near > 0.0;
        }
        assert!(near_any, "{case}: no controlled machine at its field limit");
    }
}

#[test]
fn with_wide_limits_cmpc_and_sampled_mpc_write_the_same_trajectory() {
    let dir = common::temp_dir("cmpc-cli", "wide");
    let design = design_variant(&dir, |t| {
        t.replace(
            "limit_handling = \"saturate\"",
            "limit_handling = \"saturate\"\nfield_limits = [-1e6, 1e6]\nskip_unconstrained = false\nwarm_start = false",
        )
    });
    let run = |c: &str, extra: &[&str]| {
        let out = dir.join(c);
        let mut args = vec![
            "run",
            design.to_str().unwrap(),
            "--case",
            "case1",
            "--controller",
            c,
            "--t-end",
            "11.5",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        ok(&args);
        out
    };
    let a = run("mpc", &["--sample-dt", "0.01"]);
    let c = run("cmpc", &[]);
    let (ha, ra) = csv(&a.join("trajectory.csv"));
    let (hc, rc) = csv(&c.join("trajectory.csv"));
    assert_eq!(ha, hc);
    assert_eq!(ra.len(), rc.len());
    let mut worst = 0.0f64;
    for (x, y) in ra.iter().zip(&rc) {
        for (k, (p, q)) in x.iter().zip(y).enumerate() {
            if ha[k].ends_with(".omega") {
                continue; // ω ≈ 377 rad/s: 11 digits in the file are ~4e-8 rad/s
            }
            worst = worst.max((p - q).abs() / p.abs().max(1.0));
        }
    }
    assert!(worst <= 1e-8, "{worst}");
    let s = json(&c.join("summary.json"));
    assert_eq!(s["qp"]["fallbacks"], 0);
    assert_eq!(s["qp"]["slack_activations"], 0);
    assert!(s["qp"]["iterations_mean"].as_f64().unwrap() > 1.0);
}

#[test]
fn bad_cmpc_input_is_refused_with_the_key_named() {
    let dir = common::temp_dir("cmpc-cli", "bad");
    let o = excite(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case1",
        "--controller",
        "cmpc",
        "--sample-dt",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--sample-dt 0"), "{}", stderr(&o));
    let o = excite(&[
        "run",
        "designs/paper.toml",
        "--case",
        "case1",
        "--controller",
        "lqr",
        "--sample-dt",
        "0.01",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("lqr"), "{}", stderr(&o));
    for (edit, want) in [
        ("sample_dt = -0.01", "cmpc.sample_dt"),
        (
            "sample_dt = 0.01\nfield_limits = [5.0, -5.0]",
            "cmpc.field_limits",
        ),
        ("sample_dt = 0.01\nsample_period = 0.01", "sample_period"),
    ] {
        let design = design_variant(&dir, |t| t.replace("sample_dt = 0.01", edit));
        let o = excite(&[
            "run",
            design.to_str().unwrap(),
            "--case",
            "case1",
            "--controller",
            "cmpc",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{edit}: {err}");
        assert!(
            err.contains(want) && err.contains("design.toml"),
            "{edit}: {err}"
        );
    }
}

#[test]
fn compare_json_has_the_cmpc_and_sampled_mpc_rows() {
    let o = ok(&[
        "compare",
        "designs/paper.toml",
        "--cases",
        "case3",
        "--controllers",
        "mpc,cmpc",
        "--lie",
        "paper",
        "--json",
    ]);
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let runs = doc["runs"].as_array().unwrap();
    let labels: Vec<&str> = runs.iter().map(|r| r["label"].as_str().unwrap()).collect();
    assert_eq!(
        labels,
        [
            "mpc-paper",
            "mpc-paper-10ms",
            "cmpc-paper-10ms-field",
            "cmpc-paper-10ms-command"
        ]
    );
    let cmpc = &runs[2];
    assert!(cmpc["qp"]["solves"].as_u64().unwrap() > 3000);
    assert_eq!(cmpc["max_field_violation_pu"], 0.0);
    assert!(runs[0]["qp"].is_null());
    // Case 3 keeps every field far from its limits: CMPC is the sampled analytic MPC.
    for m in ["G3", "G4"] {
        let a = &runs[1]["machines"][m];
        let c = &cmpc["machines"][m];
        for k in ["max_swing_rad", "peak_dw", "vc_sq_integral"] {
            let (x, y) = (a[k].as_f64().unwrap(), c[k].as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                "{m} {k}: {x} vs {y}"
            );
        }
    }
    // The table has the QP columns.
    let o = ok(&[
        "compare",
        "designs/paper.toml",
        "--cases",
        "case3",
        "--controllers",
        "cmpc",
        "--lie",
        "paper",
    ]);
    let table = String::from_utf8_lossy(&o.stdout);
    for col in [
        "QP solves",
        "QP p99 [µs]",
        "slack",
        "∫Vc² dt",
        "max field viol.",
    ] {
        assert!(table.contains(col), "{col}: {table}");
    }
}
