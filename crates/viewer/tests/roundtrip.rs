//! Recordings written by `RerunSink` and read back with the SDK's decoder: entity paths,
//! row counts and values against the data that was logged, the design diagnostics against
//! independent computations, the blueprint, and the failure modes (no viewer, bad input).

use std::borrow::Cow;
use std::path::PathBuf;

use excite_design::{LinearModel, MpcDesign, design_mpc, lqr};
use excite_viewer::{
    AngleReference, EventLevel, EventRecord, LineSeries, LiveStatus, LiveViewer, MachineSeries,
    NullSink, QpStepSeries, RerunSink, RerunSinkOptions, RrdFile, RunPlan, RunRecord, Sink,
    ViewerError, design_record,
};
use nalgebra::{Complex, DMatrix};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("excite-viewer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Time rows 0, 0.01, …, with the event instant 0.5 s twice (left and right limit).
fn times(n: usize) -> Vec<f64> {
    let mut t: Vec<f64> = (0..n - 1).map(|k| k as f64 * 0.01).collect();
    t.insert(51, 0.5);
    t
}

/// A synthetic run whose every value is a known function of (row, machine, signal).
fn value(row: usize, machine: usize, signal: usize, ctrl: usize) -> f64 {
    (row as f64 * 0.37 + machine as f64 * 1.3 + signal as f64 * 0.11 + ctrl as f64).sin()
}

fn synthetic(controller: &str, ctrl: usize, t: &[f64], qp: bool) -> RunRecord<'static> {
    let n = t.len();
    let series = |m: usize, s: usize| -> Cow<'static, [f64]> {
        Cow::Owned((0..n).map(|r| value(r, m, s, ctrl)).collect())
    };
    let machines = ["G3", "G4"]
        .iter()
        .enumerate()
        .map(|(m, name)| MachineSeries {
            name: name.to_string(),
            delta: series(m, 0),
            dw: series(m, 1),
            vt: series(m, 2),
            efd: series(m, 3),
            vc: series(m, 4),
            pe: series(m, 5),
        })
        .collect();
    let qp = if qp {
        let tq: Vec<f64> = (0..20).map(|k| k as f64 * 0.05).collect();
        vec![QpStepSeries {
            machine: "G3".into(),
            solve_time_s: tq
                .iter()
                .map(|t| 1e-4 * (1.0 + t))
                .collect::<Vec<_>>()
                .into(),
            iterations: (0..20u32).map(|k| 5 + k % 3).collect::<Vec<_>>().into(),
            active: (0..20usize).map(|k| k % 2).collect::<Vec<_>>().into(),
            slack: tq
                .iter()
                .map(|t| if *t > 0.5 { 0.01 } else { 0.0 })
                .collect::<Vec<_>>()
                .into(),
            fallback: (0..20).map(|k| k == 7).collect::<Vec<_>>().into(),
            efd_pred: tq
                .iter()
                .map(|t| if *t > 0.0 { 1.5 + t } else { f64::NAN })
                .collect::<Vec<_>>()
                .into(),
            t: tq.into(),
        }]
    } else {
        vec![]
    };
    RunRecord {
        case: "case1".into(),
        controller: controller.into(),
        t: Cow::Owned(t.to_vec()),
        angle_reference: AngleReference::CentreOfInertia,
        efd_limits: Some((-5.0, 5.0)),
        machines,
        lines: vec![LineSeries {
            from: 16,
            to: 19,
            p_mw: Cow::Owned(
                (0..n)
                    .map(|r| 300.0 + 10.0 * value(r, 9, 9, ctrl))
                    .collect(),
            ),
        }],
        events: vec![
            EventRecord {
                t: 0.62,
                level: EventLevel::Info,
                text: "fault cleared".into(),
            },
            EventRecord {
                t: 0.5,
                level: EventLevel::Info,
                text: "fault on at bus 32".into(),
            },
        ],
        qp,
        summary: Some(format!("## case1 / {controller}\n\nstable")),
        local_stability: vec![],
    }
}

const SIGNALS: [&str; 6] = ["delta", "dw", "vt", "efd", "vc", "pe"];

#[test]
fn a_comparison_round_trips_paths_rows_and_values() {
    let t = times(101);
    let n = t.len();
    assert_eq!(n, 101);
    let path = tmp("comparison.rrd");
    let mut sink =
        RerunSink::new(RerunSinkOptions::file(&path).with_recording_name("excite compare test"))
            .unwrap();
    sink.run(&synthetic("avr", 0, &t, false)).unwrap();
    sink.run(&synthetic("cmpc", 1, &t, true)).unwrap();
    let report = sink.finish().unwrap();
    assert_eq!(report.file.as_deref(), Some(path.as_path()));
    assert!(report.file_bytes > 0);
    assert_eq!(report.blocks, 2);
    assert_eq!(report.rows, 2 * n);
    assert!(report.notices.is_empty(), "{:?}", report.notices);

    let rrd = RrdFile::read(&path).unwrap();
    // Every chunk (run data, styles, blueprint) is indexed by the footer.
    assert!(rrd.verify_footer().unwrap() > 70);
    assert_eq!(rrd.n_recordings(), 1, "one recording per comparison");
    assert!(rrd.application_ids().contains("excite"));
    let entities = rrd.entities();

    // The documented layout, literally.
    let mut expected: Vec<String> = Vec::new();
    for ctrl in ["avr", "cmpc"] {
        for m in ["G3", "G4"] {
            for s in SIGNALS {
                expected.push(format!("/case1/{ctrl}/{m}/{s}"));
            }
        }
        expected.push(format!("/case1/{ctrl}/efd_limits"));
        expected.push(format!("/case1/{ctrl}/lines/16-19/p_mw"));
        expected.push(format!("/case1/{ctrl}/events"));
        expected.push(format!("/case1/{ctrl}/summary"));
    }
    for s in [
        "solve_time_ms",
        "iterations",
        "active",
        "slack",
        "fallback",
        "efd_pred",
    ] {
        expected.push(format!("/case1/cmpc/qp/G3/{s}"));
    }
    let mut got: Vec<String> = entities.keys().cloned().collect();
    expected.sort();
    got.sort();
    assert_eq!(got, expected, "entity paths");

    for (ci, ctrl) in ["avr", "cmpc"].iter().enumerate() {
        for (mi, m) in ["G3", "G4"].iter().enumerate() {
            for (si, s) in SIGNALS.iter().enumerate() {
                let e = format!("/case1/{ctrl}/{m}/{s}");
                let summary = &entities[&e];
                assert_eq!(summary.temporal_rows, n, "{e}");
                assert_eq!(summary.static_rows, 1, "{e}: the static SeriesLines style");
                assert_eq!(summary.component_rows["Scalars:scalars"], n, "{e}");
                assert_eq!(summary.component_rows["SeriesLines:names"], 1, "{e}");
                assert_eq!(summary.component_rows["SeriesLines:colors"], 1, "{e}");
                assert!(summary.timelines.contains("sim_time"), "{e}");
                let rows = rrd.scalars(&e, "sim_time");
                assert_eq!(rows.len(), n, "{e}");
                for (r, (tr, v)) in rows.iter().enumerate() {
                    // The timeline stores integer nanoseconds.
                    assert!(
                        (tr - t[r]).abs() <= 0.5e-9,
                        "{e} row {r}: t {tr} vs {}",
                        t[r]
                    );
                    assert_eq!(v.as_slice(), &[value(r, mi, si, ci)], "{e} row {r}");
                }
            }
            let names = rrd.series_names(&format!("/case1/{ctrl}/{m}/dw"));
            assert_eq!(names, vec![format!("{ctrl} {m} Δω [rad/s]")]);
        }
        // Two rows at the event instant (left and right limit) are kept.
        let rows = rrd.scalars(&format!("/case1/{ctrl}/G3/vt"), "sim_time");
        assert_eq!(
            rows.iter().filter(|(t, _)| (t - 0.5).abs() < 1e-12).count(),
            2
        );

        let lim = rrd.scalars(&format!("/case1/{ctrl}/efd_limits"), "sim_time");
        assert_eq!(lim.len(), n);
        assert!(lim.iter().all(|(_, v)| v == &vec![-5.0, 5.0]));
        assert_eq!(
            rrd.series_names(&format!("/case1/{ctrl}/efd_limits")),
            vec![
                format!("{ctrl} Efd_min [pu]"),
                format!("{ctrl} Efd_max [pu]")
            ]
        );

        let flow = rrd.scalars(&format!("/case1/{ctrl}/lines/16-19/p_mw"), "sim_time");
        assert_eq!(flow.len(), n);
        assert_eq!(flow[17].1, vec![300.0 + 10.0 * value(17, 9, 9, ci)]);

        let ev = rrd.text_log(&format!("/case1/{ctrl}/events"), "sim_time");
        assert_eq!(
            ev,
            vec![
                (0.5, "INFO".to_string(), "fault on at bus 32".to_string()),
                (0.62, "INFO".to_string(), "fault cleared".to_string()),
            ]
        );
        let doc = rrd
            .text_document(&format!("/case1/{ctrl}/summary"))
            .unwrap();
        assert!(doc.starts_with(&format!("## case1 / {ctrl}")));
    }

    // QP diagnostics: 20 solve instants, values converted as documented.
    let qt = rrd.scalars("/case1/cmpc/qp/G3/solve_time_ms", "sim_time");
    assert_eq!(qt.len(), 20);
    for (k, (t, v)) in qt.iter().enumerate() {
        let tk = k as f64 * 0.05;
        assert!((t - tk).abs() < 1e-9);
        assert!((v[0] - 0.1 * (1.0 + tk)).abs() < 1e-12, "ms");
    }
    let it = rrd.scalars("/case1/cmpc/qp/G3/iterations", "sim_time");
    assert_eq!(it[4].1, vec![f64::from(5 + 4 % 3)]);
    let fb = rrd.scalars("/case1/cmpc/qp/G3/fallback", "sim_time");
    assert_eq!(fb.iter().filter(|(_, v)| v[0] == 1.0).count(), 1);
    assert_eq!(fb[7].1, vec![1.0]);

    // Blueprint: G3 | G4 side by side per signal, every controller of the case in the plot.
    assert!(rrd.has_blueprint());
    let views = rrd.blueprint_views();
    let find = |name: &str| {
        views
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no view {name:?} in {views:#?}"))
    };
    let dw3 = find("case1 · G3 Δω [rad/s]");
    assert_eq!(dw3.class, "TimeSeries");
    assert_eq!(
        dw3.contents,
        vec!["+ /case1/avr/G3/dw", "+ /case1/cmpc/G3/dw"]
    );
    let efd3 = find("case1 · G3 Efd [pu]");
    assert!(
        efd3.contents
            .contains(&"+ /case1/cmpc/efd_limits".to_string())
    );
    let efd4 = find("case1 · G4 Efd [pu]");
    assert_eq!(
        efd4.contents,
        vec![
            "+ /case1/avr/G4/efd",
            "+ /case1/avr/efd_limits",
            "+ /case1/cmpc/G4/efd",
            "+ /case1/cmpc/efd_limits"
        ]
    );
    let series_views = views
        .iter()
        .filter(|v| v.name.starts_with("case1 · G"))
        .count();
    assert_eq!(series_views, 12, "6 signals × (G3, G4)");
    assert_eq!(find("case1 · events").class, "TextLog");
    assert_eq!(
        find("case1 · cmpc · G3 QP solve time [ms]").class,
        "TimeSeries"
    );
    // No design was logged: no design tab.
    assert!(views.iter().all(|v| !v.origin.starts_with("/design")));
}

#[test]
fn a_run_streamed_in_blocks_equals_the_whole_run() {
    let t = times(101);
    let whole = synthetic("mpc", 2, &t, false);
    let cut = |lo: usize, hi: usize, first: bool| {
        let mut b = whole.clone();
        b.t = Cow::Owned(t[lo..hi].to_vec());
        for m in &mut b.machines {
            for s in [
                &mut m.delta,
                &mut m.dw,
                &mut m.vt,
                &mut m.efd,
                &mut m.vc,
                &mut m.pe,
            ] {
                *s = Cow::Owned(s[lo..hi].to_vec());
            }
        }
        for l in &mut b.lines {
            l.p_mw = Cow::Owned(l.p_mw[lo..hi].to_vec());
        }
        if !first {
            b.events.clear();
        }
        b
    };
    let path = tmp("blocks.rrd");
    let mut sink = RerunSink::to_file(&path).unwrap();
    // Split between the two rows at the event instant: equal times across blocks are fine.
    for (lo, hi) in [(0, 30), (30, 51), (51, 101)] {
        sink.run(&cut(lo, hi, lo == 0)).unwrap();
    }
    // A block that starts before the previous one ended is refused.
    let e = sink.run(&cut(40, 60, false)).unwrap_err();
    assert!(matches!(e, ViewerError::BlockOrder { .. }), "{e}");
    assert!(e.to_string().contains("run case1/mpc"), "{e}");
    let report = sink.finish().unwrap();
    assert_eq!(report.blocks, 3);

    let rrd = RrdFile::read(&path).unwrap();
    for m in ["G3", "G4"] {
        for s in SIGNALS {
            let e = format!("/case1/mpc/{m}/{s}");
            let rows = rrd.scalars(&e, "sim_time");
            let mi = if m == "G3" { 0 } else { 1 };
            let si = SIGNALS.iter().position(|x| *x == s).unwrap();
            assert_eq!(rows.len(), t.len(), "{e}");
            for (r, (_, v)) in rows.iter().enumerate() {
                assert_eq!(v[0], value(r, mi, si, 2), "{e} row {r}");
            }
            // Styling once, however many blocks.
            assert_eq!(
                rrd.entities()[&e].component_rows["SeriesLines:names"],
                1,
                "{e}"
            );
        }
    }
    assert_eq!(
        rrd.scalars("/case1/mpc/efd_limits", "sim_time").len(),
        t.len()
    );
}

/// What a reader sees of a recording: every entity with its rows and components, the
/// legend names, the scalar rows and the blueprint's views (without their random ids).
fn content(rrd: &RrdFile) -> (String, Vec<Vec<String>>, Vec<String>) {
    let entities = format!("{:?}", rrd.entities());
    let per_entity = rrd
        .entities()
        .keys()
        .map(|e| {
            let mut v = rrd.series_names(e);
            v.push(format!("{:?}", rrd.series_colors(e)));
            v.push(format!("{:?}", rrd.scalars(e, "sim_time")));
            v.push(format!("{:?}", rrd.text_log(e, "sim_time")));
            v.push(format!("{:?}", rrd.text_document(e)));
            v
        })
        .collect();
    let mut views: Vec<String> = rrd
        .blueprint_views()
        .iter()
        .map(|v| format!("{} {} {} {:?}", v.class, v.name, v.origin, v.contents))
        .collect();
    views.sort();
    (entities, per_entity, views)
}

#[test]
fn an_announced_run_is_recorded_like_one_that_was_not() {
    let t = times(101);
    let runs = [
        synthetic("avr", 0, &t, false),
        synthetic("cmpc", 1, &t, true),
    ];
    for compress in [false, true] {
        let plain = tmp(&format!("plain-{compress}.rrd"));
        let mut sink =
            RerunSink::new(RerunSinkOptions::file(&plain).with_compression(compress)).unwrap();
        for r in &runs {
            sink.run(r).unwrap();
        }
        sink.finish().unwrap();

        let announced = tmp(&format!("announced-{compress}.rrd"));
        let mut sink =
            RerunSink::new(RerunSinkOptions::file(&announced).with_compression(compress)).unwrap();
        let plans: Vec<RunPlan> = runs.iter().map(RunRecord::plan).collect();
        sink.announce(&plans).unwrap();
        for r in &runs {
            sink.run(r).unwrap();
        }
        let report = sink.finish().unwrap();
        assert_eq!(report.rows, 2 * t.len());

        let (a, b) = (
            RrdFile::read(&plain).unwrap(),
            RrdFile::read(&announced).unwrap(),
        );
        let chunks = a.verify_footer().unwrap();
        assert_eq!(
            b.verify_footer().unwrap(),
            chunks,
            "same chunks, all indexed"
        );
        let (ca, cb) = (content(&a), content(&b));
        assert_eq!(ca.0, cb.0, "entities, rows and components");
        assert_eq!(ca.1, cb.1, "names, colours and values");
        // One blueprint, sent when the runs were announced (a second one would double
        // the views).
        assert_eq!(ca.2, cb.2, "blueprint views");
        assert_eq!(cb.2.iter().filter(|v| v.contains("case1 · G")).count(), 12);
    }
}

#[test]
fn a_run_that_differs_from_its_announcement_is_laid_out_again_or_refused() {
    let t = times(101);
    let avr = synthetic("avr", 0, &t, false);
    let cmpc = synthetic("cmpc", 1, &t, true);

    // Data bringing entities that were not announced: the layout is sent again at the
    // end and covers them.
    let path = tmp("unannounced.rrd");
    let mut sink = RerunSink::to_file(&path).unwrap();
    let mut plan = avr.plan();
    plan.lines.clear();
    sink.announce(&[plan]).unwrap();
    sink.run(&avr).unwrap();
    sink.run(&cmpc).unwrap();
    sink.finish().unwrap();
    let rrd = RrdFile::read(&path).unwrap();
    rrd.verify_footer().unwrap();
    let views = rrd.blueprint_views();
    let lines = views
        .iter()
        .filter(|v| v.name == "case1 · line flows P [MW]")
        .map(|v| v.contents.clone())
        .collect::<Vec<_>>();
    assert!(
        lines.contains(&vec![
            "+ /case1/avr/lines/16-19/p_mw".to_string(),
            "+ /case1/cmpc/lines/16-19/p_mw".to_string()
        ]),
        "{lines:?}"
    );
    assert!(
        views
            .iter()
            .any(|v| v.name == "case1 · cmpc · G3 slack [pu]")
    );

    // Data contradicting a legend already logged is refused, naming the run.
    let mut sink = RerunSink::to_file(tmp("mismatch.rrd")).unwrap();
    let mut plan = avr.plan();
    plan.angle_reference = AngleReference::Absolute;
    sink.announce(&[plan]).unwrap();
    let e = sink.run(&avr).unwrap_err();
    assert!(matches!(e, ViewerError::PlanMismatch { .. }), "{e}");
    assert!(
        e.to_string().starts_with("run case1/avr: angle_reference"),
        "{e}"
    );

    // Bad plans are refused before anything is logged, by the null sink too.
    let mut bad = avr.plan();
    bad.machines.push("G3".into());
    for sink in [
        &mut RerunSink::to_file(tmp("bad-plan.rrd")).unwrap() as &mut dyn Sink,
        &mut NullSink::default(),
    ] {
        let e = sink.announce(std::slice::from_ref(&bad)).unwrap_err();
        assert!(matches!(e, ViewerError::Duplicate { .. }), "{e}");
    }
}

/// Laguerre polynomial L_k(x) by the three-term recurrence.
fn laguerre_poly(k: usize, x: f64) -> f64 {
    let (mut a, mut b) = (1.0, 1.0 - x);
    if k == 0 {
        return a;
    }
    for j in 1..k {
        let j = j as f64;
        let c = ((2.0 * j + 1.0 - x) * b - j * a) / (j + 1.0);
        a = b;
        b = c;
    }
    b
}

/// |det(λI − M)| relative to the scale of the characteristic polynomial at |λ|.
fn char_residual(m: &DMatrix<f64>, re: f64, im: f64) -> f64 {
    let n = m.nrows();
    let lam = Complex::new(re, im);
    let mc = DMatrix::from_fn(n, n, |i, j| {
        let d = if i == j { lam } else { Complex::new(0.0, 0.0) };
        d - Complex::new(m[(i, j)], 0.0)
    });
    let scale = (lam.norm() + m.norm()).powi(n as i32);
    mc.determinant().norm() / scale
}

#[test]
fn the_design_panel_holds_the_gains_poles_and_laguerre_functions() {
    // The paper's design: chain of three integrators, p = 1.5, N = 4, Tp = 4 s, Q = CᵀC,
    // r = 1; LQR with Q = CmᵀCm, R = 1.
    let model = LinearModel::triple_integrator();
    let d = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    let mpc = design_mpc(&model, &d).unwrap();
    let q = model.cm.transpose() * &model.cm;
    let r = DMatrix::from_element(1, 1, 1.0);
    let lq = lqr(&model.am, &model.bm, &q, &r).unwrap();
    let rec = design_record("paper", &model, &mpc, &lq, 201).unwrap();

    let path = tmp("design.rrd");
    let mut sink = RerunSink::to_file(&path).unwrap();
    sink.design(&rec).unwrap();
    let e = sink.design(&rec).unwrap_err();
    assert!(matches!(e, ViewerError::DuplicateDesign { .. }), "{e}");
    sink.finish().unwrap();
    let rrd = RrdFile::read(&path).unwrap();

    // Gains and integrals, bit for bit (row-major).
    let k: Vec<f64> = (0..4).map(|j| mpc.k_mpc[(0, j)]).collect();
    assert_eq!(rrd.bar_chart("/design/k_mpc").unwrap(), k);
    let kl: Vec<f64> = (0..3).map(|j| lq.k[(0, j)]).collect();
    assert_eq!(rrd.bar_chart("/design/k_lqr").unwrap(), kl);
    let (shape, om) = rrd.tensor("/design/omega").unwrap();
    assert_eq!(shape, vec![4, 4]);
    for i in 0..4 {
        for j in 0..4 {
            assert_eq!(om[i * 4 + j], mpc.omega[(i, j)]);
        }
    }
    let (shape, psi) = rrd.tensor("/design/psi").unwrap();
    assert_eq!(shape, vec![4, 4]);
    assert_eq!(psi[4 + 2], mpc.psi[(1, 2)]);

    // Poles: every logged point (Re λ, −Im λ) is a root of det(λI − (A − BK)), checked by
    // a complex LU determinant (independent of the Schur method that found them); the
    // LQR poles also as roots of s³ + k3 s² + k2 s + k1 (the chain's companion form).
    let a_mpc = &mpc.a - &mpc.b * &mpc.k_mpc;
    let a_lqr = &model.am - &model.bm * &lq.k;
    for (entity, m, count) in [
        ("/design/poles/mpc", &a_mpc, 4),
        ("/design/poles/lqr", &a_lqr, 3),
    ] {
        let (pos, labels) = rrd.points2d(entity).unwrap();
        assert_eq!(pos.len(), count, "{entity}");
        assert_eq!(labels.len(), count, "{entity}");
        for (p, l) in pos.iter().zip(&labels) {
            let (re, im) = (f64::from(p[0]), -f64::from(p[1]));
            let res = char_residual(m, re, im);
            assert!(res < 1e-6, "{entity}: λ = {re} + j{im}: residual {res:e}");
            // The label carries the true λ of its point: "TAG RE ± jIM (ζ Z)".
            let mut it = l.split_whitespace().skip(1);
            let l_re: f64 = it.next().unwrap().parse().unwrap();
            let sign = if it.next().unwrap() == "−" {
                -1.0
            } else {
                1.0
            };
            let l_im: f64 = sign * it.next().unwrap()[1..].parse::<f64>().unwrap();
            assert!(
                (l_re - re).abs() < 1e-4 && (l_im - im).abs() < 1e-4,
                "{l} at ({re}, {im})"
            );
            assert!(l.contains("(ζ "), "{l}");
        }
        // Conjugate pairs: the set of points is symmetric about the real axis.
        let sum_im: f64 = pos.iter().map(|p| f64::from(p[1])).sum();
        assert!(sum_im.abs() < 1e-5, "{entity}");
    }
    let (pos, _) = rrd.points2d("/design/poles/lqr").unwrap();
    for p in &pos {
        let s = Complex::new(f64::from(p[0]), -f64::from(p[1]));
        let c = s * s * s + s * s * lq.k[(0, 2)] + s * lq.k[(0, 1)] + lq.k[(0, 0)];
        assert!(c.norm() < 1e-5 * (1.0 + s.norm().powi(3)), "{s}: {c}");
    }
    // The LQR of the chain with Q = CmᵀCm, R = 1 is the third-order Butterworth pattern:
    // K = [1, 2, 2] and poles on the unit circle at angles 180°, ±120° (independent).
    assert!((lq.k[(0, 0)] - 1.0).abs() < 1e-9 && (lq.k[(0, 1)] - 2.0).abs() < 1e-9);
    assert!((lq.k[(0, 2)] - 2.0).abs() < 1e-9);
    for p in &pos {
        let r = f64::from(p[0]).hypot(f64::from(p[1]));
        assert!((r - 1.0).abs() < 1e-6, "|λ| = {r}");
    }

    // Laguerre functions: l_i(τ) = √(2p) e^{−pτ} L_{i−1}(2pτ) on the `tau` timeline.
    let p: f64 = 1.5;
    for i in 1..=4 {
        let e = format!("/design/laguerre/u1/l{i}");
        let rows = rrd.scalars(&e, "tau");
        assert_eq!(rows.len(), 201, "{e}");
        assert!((rows[200].0 - 4.0).abs() < 1e-9);
        for (tau, v) in &rows {
            let exact = (2.0 * p).sqrt() * (-p * tau).exp() * laguerre_poly(i - 1, 2.0 * p * tau);
            assert!(
                (v[0] - exact).abs() < 1e-9,
                "{e}: τ = {tau}: {} vs {exact}",
                v[0]
            );
        }
        assert!(rrd.scalars(&e, "sim_time").is_empty(), "not on sim_time");
    }
    let doc = rrd.text_document("/design/summary").unwrap();
    assert!(
        doc.contains("Design `paper`") && doc.contains("Tp = 4 s"),
        "{doc}"
    );

    let views = rrd.blueprint_views();
    let classes: Vec<(&str, &str)> = views
        .iter()
        .filter(|v| v.origin.starts_with("/design"))
        .map(|v| (v.class.as_str(), v.origin.as_str()))
        .collect();
    for want in [
        ("BarChart", "/design/k_mpc"),
        ("BarChart", "/design/k_lqr"),
        ("Tensor", "/design/omega"),
        ("Tensor", "/design/psi"),
        ("2D", "/design/poles"),
        ("TextDocument", "/design/summary"),
    ] {
        assert!(classes.contains(&want), "{want:?} in {classes:?}");
    }
    let lag = views
        .iter()
        .find(|v| v.name.starts_with("Laguerre"))
        .unwrap();
    assert_eq!(lag.contents.len(), 4);
}

#[test]
fn every_run_label_has_its_own_colour() {
    let t = times(101);
    let path = tmp("colours.rrd");
    let mut sink = RerunSink::to_file(&path).unwrap();
    for (k, label) in ["avr", "mpc-exact", "mpc-paper", "cmpc-paper", "custom"]
        .iter()
        .enumerate()
    {
        sink.run(&synthetic(label, k, &t, false)).unwrap();
    }
    sink.finish().unwrap();
    let rrd = RrdFile::read(&path).unwrap();
    let colour = |label: &str| rrd.series_colors(&format!("/case1/{label}/G3/dw"))[0];
    // Family colours for the first label of each family, palette colours after that.
    assert_eq!(colour("avr"), [127, 127, 127, 255]);
    assert_eq!(colour("mpc-exact"), [44, 160, 44, 255]);
    assert_eq!(colour("cmpc-paper"), [255, 127, 14, 255]);
    assert_eq!(colour("mpc-paper"), [148, 103, 189, 255]);
    assert_eq!(colour("custom"), [140, 86, 75, 255]);
    // Limit lines in their own colour.
    let lim = rrd.series_colors("/case1/avr/efd_limits");
    assert_eq!(lim, vec![[178, 34, 34, 255]; 2]);
}

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

#[test]
fn no_viewer_at_the_address_still_writes_the_file() {
    let port = free_port();
    let path = tmp("connect.rrd");
    let mut sink = RerunSink::new(
        RerunSinkOptions::file(&path).with_live(LiveViewer::Connect(format!("127.0.0.1:{port}"))),
    )
    .unwrap();
    assert_eq!(sink.live_status(), &LiveStatus::Unavailable);
    let t = times(101);
    sink.run(&synthetic("avr", 0, &t, false)).unwrap();
    let report = sink.finish().unwrap();
    assert_eq!(report.live, LiveStatus::Unavailable);
    let text = report.to_string();
    assert!(
        text.contains(&format!("no Rerun viewer is listening at 127.0.0.1:{port}")),
        "{text}"
    );
    assert!(text.contains("still written to"), "{text}");
    let rrd = RrdFile::read(&path).unwrap();
    assert_eq!(rrd.scalars("/case1/avr/G4/pe", "sim_time").len(), t.len());
}

#[test]
fn no_viewer_executable_still_writes_the_file() {
    let path = tmp("spawn.rrd");
    let opts = RerunSinkOptions {
        viewer_executable: Some(PathBuf::from("/nonexistent/dir/rerun")),
        ..RerunSinkOptions::file(&path).with_live(LiveViewer::Spawn)
    };
    let mut sink = RerunSink::new(opts).unwrap();
    sink.run(&synthetic("avr", 0, &times(101), false)).unwrap();
    let report = sink.finish().unwrap();
    assert_eq!(report.live, LiveStatus::Unavailable);
    let text = report.to_string();
    assert!(
        text.contains("--spawn: no Rerun viewer executable `/nonexistent/dir/rerun` found"),
        "{text}"
    );
    assert!(text.contains("pip install 'rerun-sdk==0.36.3'"), "{text}");
    assert!(
        RrdFile::read(&path)
            .unwrap()
            .entities()
            .contains_key("/case1/avr/G3/dw")
    );
}

#[test]
fn bad_input_is_refused_before_logging() {
    // Unwritable file.
    let e = RerunSink::to_file("/nonexistent/dir/x.rrd").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("cannot create the recording /nonexistent/dir/x.rrd"),
        "{e}"
    );
    // Bad address and application id.
    let e = RerunSink::new(
        RerunSinkOptions::file(tmp("bad.rrd")).with_live(LiveViewer::Connect("http://x:1".into())),
    )
    .unwrap_err();
    assert!(matches!(e, ViewerError::InvalidAddress { .. }), "{e}");
    let e = RerunSink::new(RerunSinkOptions {
        application_id: "excite/run".into(),
        ..RerunSinkOptions::file(tmp("bad.rrd"))
    })
    .unwrap_err();
    assert!(
        e.to_string().starts_with("application_id = \"excite/run\""),
        "{e}"
    );

    // A bad record fails with the field named, and nothing of it is written.
    let path = tmp("refused.rrd");
    let mut sink = RerunSink::to_file(&path).unwrap();
    let t = times(101);
    let mut r = synthetic("avr", 0, &t, false);
    r.machines[1].pe.to_mut()[7] = f64::INFINITY;
    let e = sink.run(&r).unwrap_err();
    assert_eq!(
        e.to_string(),
        "run case1/avr: G4.pe[7] = inf: values must be finite"
    );
    let mut r = synthetic("avr", 0, &t, false);
    r.lines[0].p_mw.to_mut().pop();
    let e = sink.run(&r).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("run case1/avr: line 16-19.p_mw: expected 101 values"),
        "{e}"
    );
    sink.finish().unwrap();
    assert!(matches!(sink.finish(), Err(ViewerError::Finished)));
    assert!(matches!(
        sink.run(&synthetic("avr", 0, &t, false)),
        Err(ViewerError::Finished)
    ));
    let rrd = RrdFile::read(&path).unwrap();
    assert!(rrd.entities().is_empty(), "{:?}", rrd.entities().keys());

    // The null sink checks the same way.
    let mut null = NullSink::default();
    assert!(null.run(&r).is_err());
    null.run(&synthetic("avr", 0, &t, false)).unwrap();
    assert_eq!(null.finish().unwrap().rows, t.len());
}

#[cfg(target_os = "linux")]
#[test]
fn a_failing_write_is_an_error_not_a_truncated_file() {
    // /dev/full accepts the open and fails every write with ENOSPC: the SDK's file sink
    // fails on its stream header already, or (were that buffered) the flush at the end.
    let e = RerunSink::to_file("/dev/full").and_then(|mut sink| {
        sink.run(&synthetic("avr", 0, &times(101), false))?;
        sink.finish()
    });
    let e = e.unwrap_err().to_string();
    assert!(
        e.starts_with("cannot create the recording /dev/full: writing failed"),
        "{e}"
    );
}

/// A recording written over a longer one replaces it (the SDK's file sink truncates the
/// file), footer included; one that never reaches its footer (the process killed)
/// leaves a file without any.
#[test]
fn a_recording_written_over_another_is_its_own() {
    use rerun::external::re_log_encoding::{Decodable, StreamFooter};
    let record = |path: &std::path::Path, rows: usize| {
        let mut sink = RerunSink::to_file(path).unwrap();
        sink.run(&synthetic("avr", 0, &times(rows), false)).unwrap();
        sink.finish().unwrap()
    };
    let over = tmp("over.rrd");
    let long = record(&over, 301).file_bytes;
    let short = record(&over, 101);
    assert!(
        short.file_bytes < long,
        "{} of {long} bytes",
        short.file_bytes
    );
    assert_eq!(std::fs::metadata(&over).unwrap().len(), short.file_bytes);
    let rrd = RrdFile::read(&over).unwrap();
    rrd.verify_footer().unwrap();
    assert_eq!(rrd.scalars("/case1/avr/G3/efd", "sim_time").len(), 101);

    // Interrupted: announced and flushed, then never finished (no Drop runs).
    let long = record(&over, 301).file_bytes;
    let mut sink = RerunSink::to_file(&over).unwrap();
    sink.announce(&[synthetic("avr", 0, &times(101), false).plan()])
        .unwrap();
    std::mem::forget(sink);
    let bytes = std::fs::read(&over).unwrap();
    assert!(
        !bytes.is_empty() && (bytes.len() as u64) < long,
        "{} bytes",
        bytes.len()
    );
    let e = StreamFooter::from_rrd_bytes(&bytes)
        .unwrap_err()
        .to_string();
    assert!(e.contains("FourCC"), "{e}");
    // The decoder reads what was written, but nothing says it is complete: no footer.
    let rrd = RrdFile::read(&over).unwrap();
    let e = rrd.verify_footer().unwrap_err();
    assert!(e.contains("no RRD footer"), "{e}");
    assert_eq!(rrd.n_recordings(), 1, "only the new recording's messages");
    assert!(rrd.scalars("/case1/avr/G3/efd", "sim_time").is_empty());
}

/// A footer that does not match its file is caught: a changed checksum in the stream
/// footer, and chunks moved from where the footer says they are.
#[test]
fn the_footer_check_catches_a_wrong_checksum_or_offset() {
    use rerun::external::re_log_encoding::{Decodable, Encodable, StreamFooter};
    let path = tmp("bad-footer.rrd");
    let mut sink = RerunSink::to_file(&path).unwrap();
    sink.run(&synthetic("avr", 0, &times(101), false)).unwrap();
    sink.finish().unwrap();
    let good = std::fs::read(&path).unwrap();
    RrdFile::read(&path).unwrap().verify_footer().unwrap();
    // The stream footer ends with FourCC, identifier and entry count (12 bytes), after
    // its one entry's span (16) and checksum (4).
    let mut bad = good.clone();
    let crc = bad.len() - 12 - 4;
    bad[crc] ^= 1;
    std::fs::write(&path, &bad).unwrap();
    let e = RrdFile::read(&path).unwrap().verify_footer().unwrap_err();
    assert!(e.to_lowercase().contains("crc"), "{e}");
    // The first message (the store info, after the 12-byte stream header) repeated:
    // every message still decodes in order, but no chunk is where the footer says …
    let len = u64::from_le_bytes(good[12 + 8..12 + 16].try_into().unwrap()) as usize;
    let first = &good[12..12 + 16 + len];
    let mut shifted = good[..12].to_vec();
    shifted.extend_from_slice(first);
    shifted.extend_from_slice(&good[12..]);
    // … with a stream footer that points at the moved footer correctly, so that only
    // the chunk offsets inside the footer are wrong.
    let old = StreamFooter::from_rrd_bytes(&good).unwrap();
    let span = old.entries[0].rrd_footer_byte_span_from_start_excluding_header;
    let body = &good[span.start as usize..(span.start + span.len) as usize];
    let mut sf = Vec::new();
    StreamFooter::from_rrd_footer_bytes(span.start + first.len() as u64, body)
        .to_rrd_bytes(&mut sf)
        .unwrap();
    let n = shifted.len();
    shifted[n - sf.len()..].copy_from_slice(&sf);
    std::fs::write(&path, &shifted).unwrap();
    let verdict = RrdFile::read(&path)
        .map_err(|e| e.to_string())
        .and_then(|r| r.verify_footer());
    let e = verdict.unwrap_err();
    assert!(e.contains("chunk"), "{e}");
}

/// Devices are recordings too: there is no file to check at the end.
#[cfg(unix)]
#[test]
fn a_recording_to_dev_null_completes() {
    let mut sink = RerunSink::to_file("/dev/null").unwrap();
    sink.run(&synthetic("avr", 0, &times(101), false)).unwrap();
    assert!(sink.finish().is_ok());
}

#[test]
fn reading_something_that_is_not_a_recording_fails_clearly() {
    let p = tmp("not.rrd");
    std::fs::write(&p, "t,G1.delta\n0,0\n").unwrap();
    let e = RrdFile::read(&p).unwrap_err().to_string();
    assert!(e.contains("not an .rrd file"), "{e}");
    let e = RrdFile::read(&tmp("missing.rrd")).unwrap_err().to_string();
    assert!(e.starts_with("cannot read the recording"), "{e}");
}

#[cfg(unix)]
#[test]
fn open_recording_starts_the_viewer_on_the_file() {
    use std::os::unix::fs::PermissionsExt as _;
    // A stand-in viewer that records its arguments.
    let dir = tmp("fakebin");
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join("rerun");
    let args_out = dir.join("args.txt");
    std::fs::write(
        &exe,
        format!(
            "#!/bin/sh\nif [ \"$1\" = \"--version\" ]; then echo 'rerun-cli 0.35.1'; exit 0; fi\necho \"$@\" > {}\n",
            args_out.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();

    let rrd = tmp("open.rrd");
    let mut sink = RerunSink::to_file(&rrd).unwrap();
    sink.run(&synthetic("avr", 0, &times(101), false)).unwrap();
    sink.finish().unwrap();

    let launched = excite_viewer::open_recording(&rrd, Some(&exe)).unwrap();
    assert_eq!(launched.executable, exe);
    let w = launched.warning.expect("0.35 viewer vs 0.36 SDK");
    assert!(
        w.contains("version 0.35.1") && w.contains("SDK 0.36.3"),
        "{w}"
    );
    let mut text = String::new();
    for _ in 0..100 {
        if let Ok(t) = std::fs::read_to_string(&args_out)
            && !t.is_empty()
        {
            text = t;
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(text.trim(), rrd.display().to_string());

    // No executable: a clear error, with the install line.
    let e = excite_viewer::open_recording(&rrd, Some(&dir.join("nope"))).unwrap_err();
    assert!(
        e.to_string().contains("pip install 'rerun-sdk==0.36.3'"),
        "{e}"
    );
    // A viewer that fails at once (here: exit 3, as an old viewer on a new file) is an
    // error naming its status, not "opened".
    let failing = dir.join("failing-rerun");
    std::fs::write(
        &failing,
        "#!/bin/sh\nif [ \"$1\" = \"--version\" ]; then echo 'rerun-cli 0.36.3'; exit 0; fi\n\
         echo 'error: unsupported recording version' >&2\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&failing, std::fs::Permissions::from_mode(0o755)).unwrap();
    let e = excite_viewer::open_recording(&rrd, Some(&failing)).unwrap_err();
    assert!(matches!(e, ViewerError::ViewerLaunch { .. }), "{e}");
    assert!(e.to_string().contains("exit status: 3"), "{e}");
    // A viewer whose `--version` never answers is not waited for: a warning, then the
    // viewer is started as usual.
    let silent = dir.join("silent-rerun");
    std::fs::write(
        &silent,
        "#!/bin/sh\nif [ \"$1\" = \"--version\" ]; then exec sleep 600; fi\nexit 0\n",
    )
    .unwrap();
    std::fs::set_permissions(&silent, std::fs::Permissions::from_mode(0o755)).unwrap();
    let t0 = std::time::Instant::now();
    let launched = excite_viewer::open_recording(&rrd, Some(&silent)).unwrap();
    assert!(t0.elapsed() < std::time::Duration::from_secs(20));
    let w = launched.warning.expect("a timeout warning");
    assert!(w.contains("did not answer within 5 s"), "{w}");
    // Not a recording: refused before starting anything.
    let csv = tmp("x.csv");
    std::fs::write(&csv, "a,b\n").unwrap();
    assert!(matches!(
        excite_viewer::open_recording(&csv, Some(&exe)),
        Err(ViewerError::ReadFile { .. })
    ));
}

/// Live streaming to a real Rerun process (`rerun --port P --save FILE`: a gRPC server
/// that saves what it receives). Needs the `rerun` CLI of the SDK's version, which the
/// other tests do not: run with `cargo test --release -p excite-viewer -- --ignored`.
#[test]
#[ignore = "needs the `rerun` CLI 0.36 on PATH: pip install 'rerun-sdk==0.36.3'"]
fn live_streaming_reaches_a_running_rerun() {
    let rerun = excite_viewer::launch::find_executable(std::path::Path::new("rerun"))
        .expect("this test needs `rerun` on PATH: pip install 'rerun-sdk==0.36.3'");
    let port = free_port();
    let received = tmp("live-received.rrd");
    let _ = std::fs::remove_file(&received);
    let mut server = std::process::Command::new(&rerun)
        .args(["--port", &port.to_string(), "--save"])
        .arg(&received)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let addr = format!("127.0.0.1:{port}");
    let up = (0..100).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(100));
        excite_viewer::launch::probe(&addr)
    });
    assert!(up, "rerun did not listen on {addr}");

    let file = tmp("live-file.rrd");
    let mut sink =
        RerunSink::new(RerunSinkOptions::file(&file).with_live(LiveViewer::Connect(addr.clone())))
            .unwrap();
    assert_eq!(
        sink.live_status(),
        &LiveStatus::Streaming {
            url: format!("rerun+http://{addr}/proxy")
        }
    );
    let t = times(101);
    sink.run(&synthetic("avr", 0, &t, false)).unwrap();
    let report = sink.finish().unwrap();
    assert!(report.notices.is_empty(), "{:?}", report.notices);
    // Let the server write what it received, then stop it (SIGTERM by its pid).
    std::thread::sleep(std::time::Duration::from_millis(500));
    std::process::Command::new("kill")
        .arg(server.id().to_string())
        .status()
        .unwrap();
    server.wait().unwrap();

    let mine = RrdFile::read(&file).unwrap().entities();
    let theirs = RrdFile::read(&received).unwrap();
    for (path, e) in &mine {
        let got = theirs.entities();
        let g = got
            .get(path)
            .unwrap_or_else(|| panic!("{path} not received"));
        assert_eq!(g.temporal_rows, e.temporal_rows, "{path}");
    }
    assert_eq!(
        theirs.scalars("/case1/avr/G3/dw", "sim_time").len(),
        t.len()
    );
}

#[test]
fn a_recording_without_footer_fails_the_footer_check() {
    use rerun::external::re_log_encoding::{DecoderApp, Encoder, EncodingOptions};
    let t = times(101);
    let good = tmp("with-footer.rrd");
    let mut sink = RerunSink::to_file(&good).unwrap();
    sink.run(&synthetic("avr", 0, &t, false)).unwrap();
    sink.finish().unwrap();
    // The same messages re-encoded by the SDK without a footer.
    let file = std::io::BufReader::new(std::fs::File::open(&good).unwrap());
    let bare = tmp("without-footer.rrd");
    let mut enc = Encoder::new_eager(
        rerun::external::re_build_info::CrateVersion::LOCAL,
        EncodingOptions::PROTOBUF_UNCOMPRESSED,
        std::fs::File::create(&bare).unwrap(),
    )
    .unwrap();
    enc.do_not_emit_footer();
    for msg in DecoderApp::decode_lazy(file) {
        enc.append(&msg.unwrap()).unwrap();
    }
    enc.finish().unwrap();
    drop(enc);
    let a = RrdFile::read(&good).unwrap();
    let b = RrdFile::read(&bare).unwrap();
    assert_eq!(a.entities(), b.entities());
    assert!(a.verify_footer().is_ok());
    let e = b.verify_footer().unwrap_err();
    assert!(e.ends_with("without-footer.rrd: no RRD footer"), "{e}");
}

/// A listener that accepts connections and never answers is not taken for a viewer:
/// streaming to it waited forever. The recording is written to its file alone.
#[test]
fn a_silent_listener_is_not_a_viewer() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    // Accept and hold every connection, saying nothing.
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for c in listener.incoming().flatten() {
            held.push(c);
        }
    });
    assert_eq!(
        excite_viewer::launch::probe_viewer(&addr),
        excite_viewer::launch::Probe::NotAViewer
    );
    let file = tmp("silent.rrd");
    let t0 = std::time::Instant::now();
    let mut sink =
        RerunSink::new(RerunSinkOptions::file(&file).with_live(LiveViewer::Connect(addr.clone())))
            .unwrap();
    sink.run(&synthetic("avr", 0, &times(101), false)).unwrap();
    let report = sink.finish().unwrap();
    assert!(t0.elapsed() < std::time::Duration::from_secs(10));
    assert_eq!(report.live, LiveStatus::Unavailable);
    let text = report.to_string();
    assert!(text.contains("does not answer as a Rerun viewer"), "{text}");
    assert!(RrdFile::read(&file).is_ok());
}
