//! Every table of the report, as Markdown, from the report data alone.
//!
//! Timing columns (CPU time, QP solve times) are the only numbers that differ between two
//! runs of the same report; they sit in their own columns.

use crate::data::{
    MarginCell, MarginTable, Matrix, ModeRow, Outcome, Pole, PssData, PssRow, Report, RobustRow,
    RunData, TestbedCell, TestbedTable,
};
use crate::format::{Align, Table, complex, fixed, num, opt, sig};

const L: Align = Align::Left;
const R: Align = Align::Right;

/// Significant digits of matrix entries and poles.
pub const DIGITS: usize = 6;

/// Key–value rows (system description, design notes).
pub fn key_values(rows: &[(String, String)]) -> Table {
    let mut t = Table::new(&[("", L), ("", L)]);
    for (k, v) in rows {
        t.row(vec![k.clone(), v.clone()]);
    }
    t
}

/// The design parameters.
pub fn parameters(report: &Report) -> Table {
    let mut t = Table::new(&[("parameter", L), ("value", R), ("unit", L), ("meaning", L)]);
    for p in &report.design.parameters {
        t.row(vec![
            p.name.clone(),
            p.value.clone(),
            p.unit.clone(),
            p.meaning.clone(),
        ]);
    }
    t
}

/// A matrix with named rows and columns.
pub fn matrix(m: &Matrix, row_names: &[String], col_names: &[String]) -> Table {
    let mut header: Vec<(&str, Align)> = vec![("", L)];
    header.extend(col_names.iter().map(|c| (c.as_str(), R)));
    let mut t = Table::new(&header);
    for i in 0..m.rows {
        let mut row = vec![
            row_names
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("{}", i + 1)),
        ];
        row.extend((0..m.cols).map(|j| num(m.get(i, j), DIGITS)));
        t.row(row);
    }
    t
}

/// L(0) of each input's basis: one row per input.
pub fn l0(report: &Report) -> Table {
    let n_max = report
        .design
        .l0
        .iter()
        .map(|(_, v)| v.len())
        .max()
        .unwrap_or(0);
    let names: Vec<String> = (1..=n_max).map(|i| format!("l{i}(0)")).collect();
    let mut header: Vec<(&str, Align)> = vec![("", L)];
    header.extend(names.iter().map(|c| (c.as_str(), R)));
    let mut t = Table::new(&header);
    for (label, v) in &report.design.l0 {
        let mut row = vec![label.clone()];
        row.extend((0..n_max).map(|i| v.get(i).map_or(String::new(), |x| num(*x, DIGITS))));
        t.row(row);
    }
    t
}

/// Poles with damping ratio, natural frequency and damped frequency.
pub fn poles(poles: &[Pole]) -> Table {
    let mut t = Table::new(&[("λ [1/s]", L), ("ζ", R), ("ωn [rad/s]", R), ("f [Hz]", R)]);
    for p in poles {
        t.row(vec![
            complex(p.re, p.im, DIGITS),
            fixed(p.zeta(), 4),
            sig(p.omega_n(), 5),
            fixed(p.freq_hz(), 4),
        ]);
    }
    t
}

/// The metrics of one case: a row per controller and machine.
pub fn metrics(report: &Report, case: &str) -> Table {
    let mut t = Table::new(&[
        ("controller", L),
        ("machine", L),
        ("verdict", L),
        ("max swing [°]", R),
        ("peak |Δω| [rad/s]", R),
        ("Δω settling [s]", R),
        ("min Vt [pu]", R),
        ("field held [s]", R),
        ("at field limit [s]", R),
        ("∫Vc² dt [pu²·s]", R),
        ("max |δ−δ_COI| [°]", R),
        ("CPU [ms]", R),
    ]);
    for run in report.runs_of(case) {
        for name in &report.machines {
            t.row(metrics_row(run, name));
        }
    }
    t
}

fn metrics_row(run: &RunData, machine: &str) -> Vec<String> {
    let dash = || "—".to_string();
    let mut row = vec![
        run.controller.label.clone(),
        machine.to_string(),
        run.verdict(),
    ];
    match run.metrics_of(machine) {
        Some(m) => row.extend([
            fixed(m.max_swing_rad.to_degrees(), 2),
            fixed(m.peak_dw, 4),
            opt(m.settling_time_s, |s| fixed(s, 2)),
            fixed(m.min_vt, 4),
            fixed(m.time_at_field_limit_s, 3),
            fixed(m.time_near_field_limit_s, 3),
            sig(m.vc_sq_integral, 4),
        ]),
        None => row.extend((0..7).map(|_| dash())),
    }
    row.push(opt(run.max_rel_angle_rad, |a| fixed(a.to_degrees(), 2)));
    row.push(opt(run.cpu_s, |s| fixed(s * 1e3, 1)));
    row
}

/// QP statistics of every run that has them.
pub fn qp(report: &Report) -> Table {
    let mut t = Table::new(&[
        ("case", L),
        ("controller", L),
        ("machines", L),
        ("QPs", R),
        ("solver calls", R),
        ("warm starts", R),
        ("fallbacks", R),
        ("slack used", R),
        ("mean iterations", R),
        ("median solve [µs]", R),
        ("p99 solve [µs]", R),
        ("max solve [µs]", R),
        ("total [ms]", R),
        ("clipped instants", R),
        ("max field violation [pu]", R),
        ("constraints", L),
        ("Efd prediction RMS 1Δt / 5Δt [pu]", R),
    ]);
    let us = |s: f64| fixed(s * 1e6, 1);
    for case in &report.cases {
        for run in report.runs_of(&case.name) {
            for q in &run.qp {
                t.row(vec![
                    run.case.clone(),
                    run.controller.label.clone(),
                    q.machines.clone(),
                    q.solves.to_string(),
                    q.solver_calls.map_or("—".into(), |c| c.to_string()),
                    q.warm_starts.map_or("—".into(), |c| c.to_string()),
                    q.fallbacks.to_string(),
                    q.slack_used.to_string(),
                    opt(q.iterations_mean, |i| fixed(i, 2)),
                    opt(q.solve_median_s, us),
                    opt(q.solve_p99_s, us),
                    opt(q.solve_max_s, us),
                    opt(q.total_s, |s| fixed(s * 1e3, 1)),
                    q.clipped.map_or("—".into(), |c| c.to_string()),
                    opt(q.max_field_violation_pu, |v| sig(v, 3)),
                    q.constraints.clone().unwrap_or_else(|| "—".into()),
                    q.efd_pred_rms.map_or("—".into(), |(a, b)| {
                        format!("{} / {}", sig(a, 3), sig(b, 3))
                    }),
                ]);
            }
        }
    }
    t
}

/// CCT per fault location (rows) and controller (columns) [ms].
pub fn margins(t: &MarginTable) -> Table {
    let mut header: Vec<(&str, Align)> = vec![("#", R), ("fault", L)];
    header.extend(t.controllers.iter().map(|c| (c.as_str(), R)));
    let mut tab = Table::new(&header);
    for (i, (loc, row)) in t.locations.iter().zip(&t.cells).enumerate() {
        let mut cells = vec![(i + 1).to_string(), loc.clone()];
        cells.extend(row.iter().map(margin_cell));
        tab.row(cells);
    }
    tab
}

/// A margin cell in ms (`> 1000`: stable up to the longest duration searched).
pub(crate) fn margin_cell(c: &MarginCell) -> String {
    match c {
        MarginCell::Cct(x) => fixed(x * 1e3, 1),
        MarginCell::StableUpTo(d) => format!("> {}", fixed(d * 1e3, 0)),
        MarginCell::UnstableFrom(d) => format!("< {}", fixed(d * 1e3, 0)),
        MarginCell::NonMonotone => "non-monotone".into(),
        MarginCell::Skipped(_) => "—".into(),
    }
}

/// The load-model table: a row per (load model, controller), the verdict of each case
/// and the CCT at each fault location [ms].
pub fn load_sensitivity(ls: &crate::data::LoadSensitivity) -> Table {
    let heads: Vec<String> = ["loads".to_string(), "controller".to_string()]
        .into_iter()
        .chain(ls.cases.iter().cloned())
        .chain(ls.faults.iter().map(|f| format!("CCT {f} [ms]")))
        .collect();
    let mut header: Vec<(&str, Align)> = vec![(heads[0].as_str(), L), (heads[1].as_str(), L)];
    header.extend(heads[2..2 + ls.cases.len()].iter().map(|h| (h.as_str(), L)));
    header.extend(heads[2 + ls.cases.len()..].iter().map(|h| (h.as_str(), R)));
    let mut t = Table::new(&header);
    for r in &ls.rows {
        let short = ls.models[r.model]
            .split(" (")
            .next()
            .unwrap_or(&ls.models[r.model])
            .to_string();
        let mut cells = vec![short, r.controller.clone()];
        cells.extend(
            r.verdicts
                .iter()
                .map(|(o, df)| format!("{}{}", outcome_text(o), crate::data::off_nominal(*df))),
        );
        cells.extend(r.ccts.iter().map(margin_cell));
        t.row(cells);
    }
    t
}

/// Robustness rows: stable share and CCT distribution per controller.
pub fn robustness(rows: &[RobustRow]) -> Table {
    let mut t = Table::new(&[
        ("fault", L),
        ("controller", L),
        ("perturbation", L),
        ("samples (skipped)", R),
        ("stable at", R),
        ("CCT median [ms]", R),
        ("CCT 5–95 % [ms]", R),
        ("criterion, horizon", L),
    ]);
    let ms = |x: Option<f64>| opt(x, |v| fixed(v * 1e3, 1));
    for r in rows {
        t.row(vec![
            r.fault.clone(),
            r.controller.clone(),
            r.perturbation.clone(),
            format!("{} ({})", r.samples, r.skipped),
            format!(
                "{} % at {} ms",
                fixed(100.0 * r.stable_share, 0),
                fixed(r.stable_at_s * 1e3, 0)
            ),
            ms(r.cct_median_s),
            format!("{} – {}", ms(r.cct_p5_s), ms(r.cct_p95_s)),
            format!("{}, {} s", r.criterion, r.horizon_s),
        ]);
    }
    t
}

/// Small-signal modes (eigenvalues) with damping and frequency.
pub fn modes(modes: &[Pole]) -> Table {
    poles(modes)
}

/// The paper-versus-exact Lie-derivative table.
pub fn lie(report: &Report) -> Table {
    let mut t = Table::new(&[
        ("case", L),
        ("controller", L),
        ("machine", L),
        ("quantity", L),
        ("RMS(paper − exact)", R),
        ("max |paper − exact|", R),
        ("RMS(exact)", R),
        ("relative RMS", R),
    ]);
    for r in &report.lie {
        let rel = if r.rms_exact > 0.0 {
            sig(r.rms_diff / r.rms_exact, 3)
        } else {
            "—".into()
        };
        t.row(vec![
            r.case.clone(),
            r.controller.clone(),
            r.machine.clone(),
            r.quantity.symbol().to_string(),
            sig(r.rms_diff, 4),
            sig(r.max_diff, 4),
            sig(r.rms_exact, 4),
            rel,
        ]);
    }
    t
}

/// Software versions.
pub fn versions(report: &Report) -> Table {
    let mut t = Table::new(&[("software", L), ("version", L)]);
    for (n, v) in &report.meta.versions {
        t.row(vec![n.clone(), v.clone()]);
    }
    t
}

/// `a` if `a` and `b` agree, else `a / b`.
fn pair(a: f64, b: f64, digits: usize) -> String {
    if a == b {
        num(a, digits)
    } else {
        format!("{} / {}", num(a, digits), num(b, digits))
    }
}

/// The PSS tuning rows: the local mode without and with the stabilizer, the GEP at the
/// mode, the compensation and the parameters (one row per machine).
pub fn pss(rows: &[PssRow]) -> Table {
    let mut t = Table::new(&[
        ("machine", L),
        ("local mode without PSS λ [1/s]", L),
        ("f [Hz]", R),
        ("ζ", R),
        ("speed participation", R),
        ("∠GEP [°]", R),
        ("|GEP| [pu/pu]", R),
        ("lead-lag compensation [°]", R),
        ("K [pu/pu]", R),
        ("Tw [s]", R),
        ("T1 = T3 [s]", R),
        ("T2 = T4 [s]", R),
        ("limits [pu]", R),
        ("mode with PSS λ [1/s]", L),
        ("ζ with PSS", L),
    ]);
    for r in rows {
        let b = r.mode_before;
        let a = r.mode_after;
        t.row(vec![
            r.machine.clone(),
            complex(b.re, b.im, 5),
            fixed(b.freq_hz(), 3),
            fixed(b.zeta(), 4),
            fixed(r.participation, 3),
            fixed(r.gep_phase_deg, 1),
            sig(r.gep_gain, 4),
            fixed(r.compensation_deg, 1),
            fixed(r.k, 3),
            num(r.t_w, 4),
            pair(r.t1, r.t3, 4),
            pair(r.t2, r.t4, 4),
            format!("[{}, {}]", num(r.vs_min, 4), num(r.vs_max, 4)),
            complex(a.re, a.im, 5),
            if r.target_reached {
                fixed(a.zeta(), 4)
            } else {
                format!("{} (target not reached)", fixed(a.zeta(), 4))
            },
        ]);
    }
    t
}

/// The settings the stabilizers were tuned with.
pub fn pss_settings(p: &PssData) -> Table {
    key_values(&[
        ("damping-ratio target ζ".into(), num(p.zeta_target, 4)),
        ("washout Tw".into(), format!("{} s", num(p.t_w, 4))),
        (
            "output limits [VSMIN, VSMAX]".into(),
            format!("[{}, {}] pu", num(p.limits.0, 4), num(p.limits.1, 4)),
        ),
        (
            "largest gain tried".into(),
            format!("{} pu/pu", num(p.k_max, 4)),
        ),
    ])
}

fn participations(m: &ModeRow, n: usize) -> String {
    m.participation
        .iter()
        .take(n)
        .map(|(s, p)| format!("{s} {}", fixed(*p, 3)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Modes with damping, frequency, kind and their largest participations.
pub fn mode_rows(modes: &[ModeRow]) -> Table {
    let mut t = Table::new(&[
        ("σ [1/s]", R),
        ("ω [rad/s]", R),
        ("f [Hz]", R),
        ("ζ", R),
        ("kind", L),
        ("largest participations", L),
    ]);
    for m in modes {
        let mut kind = m.kind.clone();
        if let Some(o) = &m.origin {
            kind = format!("{kind} ({o})");
        }
        t.row(vec![
            sig(m.pole.re, 5),
            sig(m.pole.im, 5),
            fixed(m.pole.freq_hz(), 3),
            fixed(m.pole.zeta(), 4),
            kind,
            participations(m, 3),
        ]);
    }
    t
}

/// A cell's outcome in words: `stable`, `loses synchronism at t s (machines)`, …
pub fn outcome_text(o: &Outcome) -> String {
    match o {
        Outcome::Stable => "stable".into(),
        Outcome::LostSynchronism { lost } => {
            let t = lost.iter().map(|l| l.1).fold(f64::INFINITY, f64::min);
            let who: Vec<&str> = lost.iter().map(|l| l.0.as_str()).collect();
            format!(
                "loses synchronism at {} s ({})",
                fixed(t, 2),
                who.join(", ")
            )
        }
        Outcome::Violated { text, .. } => format!("unstable: {text}"),
        Outcome::IntegrationFailed { t, .. } => format!("integration failed at {} s", fixed(*t, 2)),
        Outcome::NotRun { .. } => "not run".into(),
    }
}

/// The testbed table: a row per controller, a column per (testbed, case); a cell holds
/// the outcome, max |δ − δ_COI| and the Δω settling time. Reasons of runs that were not
/// made are numbered notes (returned in order).
pub fn testbeds(t: &TestbedTable) -> (Table, Vec<String>) {
    let heads: Vec<String> = t
        .columns
        .iter()
        .map(|(i, case)| format!("{} / {case}", t.testbeds[*i].name))
        .collect();
    let mut header: Vec<(&str, Align)> = vec![("controller", L)];
    header.extend(heads.iter().map(|h| (h.as_str(), L)));
    let mut tab = Table::new(&header);
    let mut notes: Vec<String> = Vec::new();
    let mut note = |reason: &str| -> usize {
        match notes.iter().position(|n| n == reason) {
            Some(k) => k + 1,
            None => {
                notes.push(reason.to_string());
                notes.len()
            }
        }
    };
    for (label, cells) in &t.rows {
        let mut row = vec![label.clone()];
        for c in cells {
            row.push(match c {
                TestbedCell::Run {
                    outcome: Outcome::NotRun { reason },
                    ..
                } => format!("not run [{}]", note(reason)),
                TestbedCell::Run {
                    outcome,
                    max_rel_angle_rad,
                    settling_time_s,
                } => format!(
                    "{}; max |δ−δ_COI| {}°; settling {}",
                    outcome_text(outcome),
                    opt(*max_rel_angle_rad, |a| fixed(a.to_degrees(), 1)),
                    settling_time_s.map_or("not settled".into(), |s| format!("{} s", fixed(s, 2)))
                ),
                TestbedCell::Absent(reason) => format!("— [{}]", note(reason)),
            });
        }
        tab.row(row);
    }
    (tab, notes)
}
