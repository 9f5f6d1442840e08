//! The comparison of a study's runs as a table (terminal or Markdown) and as the
//! Markdown document `docs/results.md` is generated as (`excite compare --markdown`):
//! per run the verdict, the first loss of synchronism, the largest angle relative to the
//! centre of inertia, and for each listed machine its swing, peak |Δω| and Δω settling
//! time (definitions in `excite_sim::metrics`), the QP statistics of a constrained MPC,
//! and the small-signal modes of the initial equilibrium with and without the FBL laws.

use excite_control::FblDiagnosticsExt as _;
use std::fmt::Write as _;

use excite_control::diagnostics::QpSummary;
use excite_sim::ControllerDiagnostics;
use excite_sim::analysis;
use excite_sim::metrics::MachineMetrics;
use excite_sim::simulator::closed_loop_jacobian;
use excite_sim::{RunSummary, Scenario};

use crate::Error as CliError;
use excite_control::cmpc::Constraint;
use excite_control::fbl::LieSource;

use crate::{ControlOverrides, ControllerKind, Study, Variant};

/// One run of the comparison.
pub struct Row {
    pub scenario: Scenario,
    /// The controller configuration's label (`avr`, `lqr-paper`, `mpc-exact-10ms-aw`, …).
    pub label: String,
    pub variant: Variant,
    pub summary: RunSummary,
    pub wall_median_s: f64,
}

fn metrics<'a>(s: &'a RunSummary, name: &str) -> &'a MachineMetrics {
    s.machines
        .iter()
        .find(|m| m.name == name)
        .expect("machine names are checked up front")
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

fn verdict(s: &RunSummary) -> String {
    let off = excite_report::off_nominal(Some(s.final_frequency_offset_hz));
    format!("{}{off}", verdict_of(s))
}

fn verdict_of(s: &RunSummary) -> String {
    if s.stable {
        "stable".into()
    } else if let Some(c) = excite_sim::criteria::first_violation(&s.criteria)
        && (c.name != "angle" || s.lost.is_empty())
        && !s.status.failed()
    {
        format!("unstable: {}", c.text)
    } else if let Some(t) = s.t_loss {
        format!(
            "unstable ({} first)",
            s.lost
                .iter()
                .filter(|l| l.t == t)
                .map(|l| l.machine.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        match s.failure() {
            Some((t, why)) => format!("integration failed at {t:.3} s: {why}"),
            None => "not stable".into(),
        }
    }
}

/// The constrained MPC's `qp` statistics and largest field violation of a run (None for
/// the other controllers).
fn qp_stats(s: &RunSummary) -> Option<(&QpSummary, f64)> {
    let d = &s.controller_diagnostics;
    Some((&d.qp()?.qp, d.sampled()?.max_field_violation_pu))
}

pub fn table(rows: &[Row], machines: &[String], markdown: bool) -> String {
    let mut header = vec![
        "case".to_string(),
        "controller".into(),
        "verdict".into(),
        "t_loss [s]".into(),
        "max |δ−δ_COI| [°]".into(),
    ];
    for m in machines {
        header.push(format!("{m} swing [°]"));
        header.push(format!("{m} peak |Δω| [rad/s]"));
        header.push(format!("{m} settling [s]"));
        header.push(format!("{m} held [s]"));
        header.push(format!("{m} at limit [s]"));
        header.push(format!("{m} ∫Vc² dt [pu²·s]"));
    }
    let with_qp = rows.iter().any(|r| qp_stats(&r.summary).is_some());
    if with_qp {
        for h in [
            "QP solves",
            "QP median [µs]",
            "QP p99 [µs]",
            "QP max [µs]",
            "QP iter",
            "fallbacks",
            "slack",
            "max field viol. [pu]",
            "Efd pred. RMS 1Δt/5Δt [pu]",
        ] {
            header.push(h.into());
        }
    }
    header.push("steps".into());
    header.push("rhs evals".into());
    if !markdown {
        header.push("wall [ms]".into());
    }
    let mut body: Vec<Vec<String>> = Vec::new();
    for r in rows {
        let s = &r.summary;
        let mut line = vec![
            r.scenario.name.clone(),
            r.label.clone(),
            verdict(s),
            fmt_opt(s.t_loss, 3),
            format!("{:.1}", s.max_rel_angle_rad.to_degrees()),
        ];
        for m in machines {
            let mm = metrics(s, m);
            line.push(format!("{:.1}", mm.max_swing_rad.to_degrees()));
            line.push(format!("{:.4}", mm.peak_dw));
            line.push(fmt_opt(mm.settling_time_s, 2));
            line.push(format!("{:.3}", mm.time_at_field_limit_s));
            line.push(format!("{:.3}", mm.time_near_field_limit_s));
            line.push(format!("{:.3}", mm.vc_sq_integral));
        }
        if with_qp {
            match qp_stats(s) {
                Some((q, viol)) => {
                    line.push(q.solves.to_string());
                    line.push(format!("{:.1}", q.median_us));
                    line.push(format!("{:.1}", q.p99_us));
                    line.push(format!("{:.1}", q.max_us));
                    line.push(format!("{:.2}", q.iterations_mean));
                    line.push(q.fallbacks.to_string());
                    line.push(q.slack_activations.to_string());
                    line.push(format!("{viol:.3e}"));
                    line.push(
                        s.controller_diagnostics
                            .qp()
                            .and_then(|q| q.efd_prediction.as_ref())
                            .map_or("—".into(), |p| {
                                format!("{:.3e} / {:.3e}", p.all.rms_1, p.all.rms_5)
                            }),
                    );
                }
                None => line.extend(std::iter::repeat_n("".to_string(), 9)),
            }
        }
        line.push(s.steps.to_string());
        line.push(s.rhs_evals.to_string());
        if !markdown {
            line.push(format!("{:.2}", r.wall_median_s * 1e3));
        }
        body.push(line);
    }
    let mut out = String::new();
    if markdown {
        // The report's Markdown tables (escaping, alignment): one table writer.
        use excite_report::format::{Align, Table};
        let cols: Vec<(&str, Align)> = header
            .iter()
            .enumerate()
            .map(|(k, h)| (h.as_str(), if k < 3 { Align::Left } else { Align::Right }))
            .collect();
        let mut t = Table::new(&cols);
        for l in body {
            t.row(l);
        }
        out.push_str(&t.markdown());
    } else {
        let widths: Vec<usize> = (0..header.len())
            .map(|c| {
                body.iter()
                    .map(|l| l[c].chars().count())
                    .chain(std::iter::once(header[c].chars().count()))
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let fmt_line = |l: &[String]| {
            l.iter()
                .zip(&widths)
                .map(|(v, w)| format!("{v:<w$}", w = *w))
                .collect::<Vec<_>>()
                .join("  ")
        };
        let _ = writeln!(out, "{}", fmt_line(&header));
        for l in &body {
            let _ = writeln!(out, "{}", fmt_line(l));
        }
    }
    out
}

pub fn markdown_document(
    study: &Study,
    rows: &[Row],
    machines: &[String],
    command: &str,
) -> String {
    let spec = &study.file.spec;
    let sys = &study.system;
    let mut md = String::new();
    let _ = writeln!(md, "# Results\n");
    let _ = writeln!(
        md,
        "Generated by `{command}` — do not edit by hand: rerun the command.\n"
    );
    let _ = writeln!(md, "Design `{}`: {}.\n", spec.name, spec.description);
    let _ = writeln!(
        md,
        "System: `{}` ({} buses, {} machines), machine table `{}`, slack bus {}, \
         {} machines (x'_q := x'_d), field limits [{}, {}] pu, constant Pm (no governors), \
         f0 = {} Hz. Integrator: {}, output every {} s.\n",
        spec.system.network,
        sys.network.buses.len(),
        sys.machines.machines.len(),
        spec.system.machines,
        spec.system
            .slack_bus
            .map_or("from the case file".into(), |b| b.to_string()),
        sys.options.kind.as_str(),
        sys.options.efd_limits.0,
        sys.options.efd_limits.1,
        spec.system.frequency_hz,
        study.settings.integrator.describe(),
        study.settings.output_dt,
    );
    let _ = writeln!(md, "## Cases\n");
    let mut seen = Vec::new();
    for r in rows {
        if !seen.contains(&r.scenario.name) {
            seen.push(r.scenario.name.clone());
            let _ = writeln!(
                md,
                "- `{}`: {} (run to {} s).",
                r.scenario.name, r.scenario.description, r.scenario.t_end
            );
        }
    }
    let _ = writeln!(md, "\n## Runs\n");
    md.push_str(&table(rows, machines, true));
    let _ = writeln!(
        md,
        "\nColumns: verdict — a machine is out of step when |δ − δ_COI| reaches π (δ_COI the \
         inertia-weighted centre of inertia of the machines still in step); t_loss — first \
         such instant; max |δ−δ_COI| — over all machines and the whole run, COI of all machines; swing — largest \
         excursion of δ − δ_COI from its pre-disturbance value; peak |Δω| — largest |ω − ω0| \
         after the disturbance; settling — time after the disturbance onset until Δω stays \
         within 2 % of its peak deviation from its final value (the mean over the last second; \
         without governors and with D = 0 the system frequency settles at an offset, not at \
         ω0), `—` if not settled before the last second of the run; held — time the \
         exciter's limiter holds Efd at a field-voltage limit (exact); at limit — time with \
         Efd within 1e-3 pu of a limit, held or not.\n"
    );
    // Per-run details: who lost synchronism, limits.
    let _ = writeln!(md, "## Details\n");
    for r in rows {
        let s = &r.summary;
        let _ = write!(
            md,
            "- `{}` / `{}`: {}",
            r.scenario.name,
            r.label,
            verdict(s)
        );
        if !s.lost.is_empty() {
            let _ = write!(
                md,
                "; out of step: {}",
                s.lost
                    .iter()
                    .map(|l| format!("{} at {:.3} s", l.machine, l.t))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        let at_limit: Vec<String> = s
            .machines
            .iter()
            .filter(|m| m.time_near_field_limit_s > 0.0)
            .map(|m| {
                format!(
                    "{} {:.3} s (held {:.3} s)",
                    m.name, m.time_near_field_limit_s, m.time_at_field_limit_s
                )
            })
            .collect();
        if !at_limit.is_empty() {
            let _ = write!(md, "; at the field limit: {}", at_limit.join(", "));
        }
        let fbl = fbl_details(&s.controller_diagnostics);
        if !fbl.is_empty() {
            let _ = write!(md, "; {fbl}");
        }
        let _ = writeln!(md, ".");
    }
    md.push_str(FBL_NOTES);
    if rows
        .iter()
        .any(|r| r.variant.sampling.period().is_some() || qp_stats(&r.summary).is_some())
    {
        md.push_str(CMPC_NOTES);
    }
    md
}

/// How to read the sampled and constrained MPC rows.
const CMPC_NOTES: &str = "\n## Sampled and constrained MPC\n\n\
`mpc-…-10ms` is the analytic FBL-MPC evaluated every 10 ms: dṽ/dt = −K_mpc Z(tᵢ) is held \
between the instants (ṽ integrates it; Vc = D⁻¹(ṽ − a) stays continuous), and the \
integration restarts at each instant. `cmpc-…` (FBL-CMPC) replaces −K_mpc Z by the \
Laguerre QP solved every `[cmpc] sample_dt`, with the constraint sets named in its label \
over the `[cmpc] n_points` constraint points of the horizon (soft, exact ℓ∞ penalty): \
`field` bounds the field voltage Efd itself — the exciter's state, held in [−5, 5] pu by \
its limiter — through z̃₃ = α + β Efd (β = (TA/KA) D_ii, α, β frozen at tᵢ) on the \
predicted z̃₃(τ_j); forcing the field to its ceiling stays allowed. `command` bounds the \
exciter's command KA (Vref + Vc − Vt) instead (an interval on ṽ; with \
`limit_handling = \"saturate\"` the applied Vc is also clipped to it), which forbids \
forcing: a stricter limit than the physical one. `mpc-…-10ms` and `cmpc-…-10ms-…` share \
the period, so their difference is the constraints. ∫Vc² dt — control effort over the \
run. QP columns (cmpc): solves (all machines, with the instants where the unconstrained \
optimum already satisfied the limits and Clarabel was skipped), median/p99/max wall time \
per QP call, mean interior-point iterations, fallbacks to the clipped analytic law, slack \
activations (a predicted limit had to be violated), the largest violation of the \
constrained quantity at a control instant (the command for `command`, Efd for `field`), \
and the RMS error of the Efd the QP predicted one and five control periods ahead against \
the realised Efd (`field`).\n";

/// How to read the FBL rows (definitions; the numbers are in the tables above).
const FBL_NOTES: &str = "\n## FBL controllers\n\n\
Labels (`<controller>-<lie>[-<period>][-aw]`, the same in folders, tables, figures \
and recordings): `lqr-…` is FBL-LQR (ṽ = −K_lqr z̃), `mpc-…` the analytic Laguerre FBL-MPC \
(dṽ/dt = −K_mpc Z), `-aw` with conditional integration of ṽ (frozen while the exciter is \
at a field limit in the direction ṽ drives it, or while the guard holds Vc); `-paper` uses \
the published decentralized Lie derivatives (fed back as deviations from the pre-fault \
operating point), `-exact` the exact ones of the full model (automatic differentiation, \
MIMO decoupling of G3 and G4). Output Δω = ω − ω_ref per machine, z̃ = [Δω, L_f Δω, \
L_f² Δω]. In the details: max |Vc| — largest input applied at an accepted step; guard — \
entries into the singularity guard (the last Vc is held while |L_g L_f² Δω| (paper) or \
|det D| (exact) is below the `[control] singular_ratio` fraction of its pre-fault value) \
and the time held; aw — time the MPC state was frozen; paper vs exact — time-RMS of the \
difference between the paper's and the exact L_f² Δω, L_f³ Δω, L_g L_f² Δω along the run, \
relative to the RMS of the exact value. With the exact source and no active limit, z̃ of \
each controlled machine follows the designed linear loop exactly (tested to 1e-6; \
`crates/sim/tests/fbl_exactness.rs`): its Δω then obeys the slow designed chain, \
independently of the rest of the system, and the rotor angle — the integral of Δω, not \
part of z̃ — is left to the zero dynamics. Without governors and with D = 0 the system \
frequency does not return to ω0 after a disturbance, while the controllers regulate Δω of \
their machines to 0.\n";

/// One line of FBL diagnostics of a run (empty for the other controllers).
fn fbl_details(d: &ControllerDiagnostics) -> String {
    let Some(fbl) = d.fbl() else {
        return String::new();
    };
    let mut parts = Vec::new();
    for m in &fbl.machines {
        let mut p = format!(
            "{}: max |Vc| {:.3} pu, guard {}× ({:.3} s)",
            m.name, m.max_abs_vc, m.singular_guard_entries, m.time_in_guard_s
        );
        if m.time_anti_windup_s > 0.0 {
            let _ = write!(p, ", aw {:.3} s", m.time_anti_windup_s);
        }
        if let Some(pv) = fbl.paper_vs_exact.iter().find(|q| q.name == m.name) {
            let rel = |q: &excite_control::fbl::DiffStats| 100.0 * q.rms / q.rms_exact;
            let _ = write!(
                p,
                ", paper vs exact RMS {:.0} % / {:.0} % / {:.0} % (L_f², L_f³, L_g L_f²)",
                rel(&pv.lf2),
                rel(&pv.lf3),
                rel(&pv.lglf2)
            );
        }
        parts.push(p);
    }
    parts.join("; ")
}

/// A printed value without the sign of a rounding-level zero.
fn tidy(v: f64) -> f64 {
    if v.abs() < 5e-5 { 0.0 } else { v }
}

/// Small-signal modes of the pre-disturbance equilibrium (plant with AVR, Vc = 0).
pub fn modes_section(study: &Study, rows: &[Row]) -> Result<String, CliError> {
    let Some(first) = rows.first() else {
        return Ok(String::new());
    };
    let sim = study.simulation(&first.scenario)?;
    let jac = analysis::jacobian(sim.model(), sim.initial_state());
    let modes = analysis::modes(&jac);
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n## Small-signal stability of the initial equilibrium (AVR only)\n\n\
         Eigenvalues of the exact Jacobian (automatic differentiation of the plant model, \
         Vc = 0, limits inactive) at the power-flow equilibrium, least damped first. \
         The zero eigenvalues are the angle reference and the frequency drift of a \
         system without governors or damping.\n"
    );
    let _ = writeln!(
        md,
        "| σ [1/s] | ω [rad/s] | f [Hz] | ζ |\n|---|---|---|---|"
    );
    for m in modes.iter().take(8) {
        let zeta = if m.re.hypot(m.im) < 1e-6 {
            "—".to_string()
        } else {
            format!("{:.4}", m.zeta)
        };
        let _ = writeln!(
            md,
            "| {:.4} | {:.4} | {:.3} | {zeta} |",
            tidy(m.re),
            tidy(m.im),
            tidy(m.freq_hz)
        );
    }
    let unstable = modes.iter().filter(|m| m.re > 1e-6).count();
    let _ = writeln!(
        md,
        "\n{} mode(s) with σ > 0: {}.",
        unstable,
        if unstable > 0 {
            "the operating point is oscillatory unstable with the AVRs alone (no PSS), so \
             every disturbance, however small, ends in growing oscillations"
        } else {
            "the operating point is small-signal stable"
        }
    );
    Ok(md)
}

/// Small-signal modes of the closed loop of each FBL configuration at the initial
/// equilibrium (central-difference Jacobian of plant + controller, limits inactive).
pub fn fbl_modes_section(
    study: &Study,
    rows: &[Row],
    variants: &[Variant],
) -> Result<String, CliError> {
    let fbl: Vec<&Variant> = variants
        .iter()
        .filter(|v| matches!(v.kind, ControllerKind::Lqr | ControllerKind::Mpc))
        // Sampled-data laws have no continuous closed-loop Jacobian.
        .filter(|v| v.sampling.period().is_none())
        // The anti-windup is inactive at the equilibrium: same modes.
        .filter(|v| !v.anti_windup)
        .collect();
    let Some(first) = rows.first() else {
        return Ok(String::new());
    };
    if fbl.is_empty() {
        return Ok(String::new());
    }
    let sim = study.simulation(&first.scenario)?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n## Small-signal stability of the initial equilibrium with the FBL controllers\n\n\
         Least-damped eigenvalues σ ± jω of the closed loop (plant, FBL law on G3 and G4 and \
         the MPC state; central-difference Jacobian at the pre-fault equilibrium, limits \
         inactive), and the number of modes with σ > 0.\n"
    );
    let _ = writeln!(
        md,
        "| controller | least-damped modes σ ± jω [1/s] | σ > 0 |\n|---|---|---|"
    );
    for v in fbl {
        let mut c = study.controller(v, &sim)?;
        let lin = closed_loop_jacobian(&sim, c.as_mut()).map_err(|e| {
            crate::sim_error(&format!("{} / {}", first.scenario.name, v.label()), e)
        })?;
        let modes = analysis::modes(&lin.jacobian);
        let shown: Vec<String> = modes
            .iter()
            .filter(|m| m.im >= 0.0 && m.re.hypot(m.im) > 1e-6)
            .take(4)
            .map(|m| {
                if m.im > 0.0 {
                    format!("{:.4} ± j{:.3}", m.re, m.im)
                } else {
                    format!("{:.4}", m.re)
                }
            })
            .collect();
        let unstable = modes.iter().filter(|m| m.re > 1e-6).count();
        let _ = writeln!(md, "| {} | {} | {unstable} |", v.label(), shown.join(", "));
    }
    Ok(md)
}

/// The comparison as JSON (`excite compare --json`).
pub fn json_document(study: &Study, rows: &[Row], machines: &[String]) -> serde_json::Value {
    serde_json::json!({
        "design": study.file.spec.name,
        "machines": machines,
        "runs": rows.iter().map(|r| {
            let s = &r.summary;
            serde_json::json!({
                "case": r.scenario.name,
                "controller": s.controller,
                "label": r.label,
                "stable": s.stable,
                "t_loss": s.t_loss,
                "lost": s.lost,
                "max_rel_angle_rad": s.max_rel_angle_rad,
                "steps": s.steps,
                "rhs_evals": s.rhs_evals,
                "wall_s": r.wall_median_s,
                "machines": machines.iter().map(|m| (m.clone(), serde_json::to_value(metrics(s, m)).expect("metrics serialize"))).collect::<serde_json::Map<_, _>>(),
                "qp": qp_stats(s).map(|(q, _)| *q),
                "max_field_violation_pu": qp_stats(s).map(|(_, v)| v),
                "controller_diagnostics": s.controller_diagnostics,
            })
        }).collect::<Vec<_>>(),
    })
}

/// The variant axes of one controller: control periods, anti-windup settings and
/// constraint sets.
type Axes<'a> = (
    Vec<Option<f64>>,
    &'a [Option<bool>],
    &'a [Option<Vec<Constraint>>],
);

/// The axes of a comparison (`excite compare`'s flags); an empty axis takes its default.
#[derive(Debug, Clone, Default)]
pub struct CompareAxes {
    /// Controller families [default: every one, [`ControllerKind::all`]].
    pub controllers: Vec<ControllerKind>,
    /// Lie sources of the FBL laws [default: paper, exact].
    pub lie: Vec<LieSource>,
    /// Anti-windup settings of the MPC [default: the design's].
    pub anti_windup: Vec<bool>,
    /// Control periods of the analytic MPC [s], 0 = continuous [default: 0 and
    /// `[cmpc] sample_dt`].
    pub sample_dt: Vec<f64>,
    /// Constraint sets of `cmpc`, one run each [default: field; command].
    pub constraints: Vec<Vec<Constraint>>,
}

impl Study {
    /// The variants of a comparison: `avr`, `pss` and each registered family once,
    /// `lqr` per Lie source, `mpc` per Lie source, anti-windup setting and control
    /// period, `cmpc` per Lie source and constraint set.
    pub fn compare_variants(&self, axes: &CompareAxes) -> Result<Vec<Variant>, CliError> {
        let study = self;
        let controllers = if axes.controllers.is_empty() {
            ControllerKind::all()
        } else {
            axes.controllers.clone()
        };
        let (lies, anti_windup, sample_dts, sets) = (
            &axes.lie,
            &axes.anti_windup,
            &axes.sample_dt,
            &axes.constraints,
        );
        let sets: Vec<Option<Vec<Constraint>>> = if sets.is_empty() {
            vec![
                Some(vec![Constraint::Field]),
                Some(vec![Constraint::Command]),
            ]
        } else {
            sets.iter().cloned().map(Some).collect()
        };
        let mut out = Vec::new();
        let lies: Vec<Option<LieSource>> = if lies.is_empty() {
            vec![Some(LieSource::Paper), Some(LieSource::Exact)]
        } else {
            lies.iter().copied().map(Some).collect()
        };
        let aws: Vec<Option<bool>> = if anti_windup.is_empty() {
            vec![None]
        } else {
            anti_windup.iter().copied().map(Some).collect()
        };
        let mpc_dts: Vec<f64> = if sample_dts.is_empty() {
            vec![0.0, study.cmpc_settings().sample_dt]
        } else {
            sample_dts.to_vec()
        };
        for &kind in &controllers {
            let none: Vec<Option<Vec<Constraint>>> = vec![None];
            let (dts, aws, sets): Axes = match kind {
                ControllerKind::Avr => {
                    out.push(Variant::avr());
                    continue;
                }
                ControllerKind::Pss | ControllerKind::Custom(_) => {
                    out.push(study.variant(kind, &Default::default())?);
                    continue;
                }
                ControllerKind::Lqr => (vec![None], &[None], &none),
                ControllerKind::Mpc => (mpc_dts.iter().map(|&d| Some(d)).collect(), &aws, &none),
                ControllerKind::Cmpc => (vec![None], &[None], &sets),
            };
            for &sample_dt in &dts {
                for &anti_windup in aws {
                    for constraints in sets {
                        for &lie in &lies {
                            let ov = ControlOverrides {
                                lie,
                                anti_windup,
                                sample_dt,
                                constraints: constraints.clone(),
                                omega_ref: None,
                                output: None,
                            };
                            out.push(study.variant(kind, &ov)?);
                        }
                    }
                }
            }
        }
        Ok(out)
    }
}
