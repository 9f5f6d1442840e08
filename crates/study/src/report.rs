//! The design report of a study: the design computation and every case × variant,
//! converted to plain report data ([`excite_report::Report`]) and written as a report
//! folder ([`generate`]).
//!
//! Steps: compute the gains (once, [`Study::gains`]); run every case with every variant
//! through the batch API ([`Study::run_batch`], progress through the caller's callback);
//! convert the results; write everything into a staging folder next to the target (per
//! run `summary.json`, then the Rerun recording `data/recording.rrd` unless disabled,
//! then the report crate's CSVs, figures and `README.md`) and swap it in. An interrupted
//! run leaves the previous report untouched.
//!
//! A run that cannot start for a numerical reason (e.g. a controller refusing the
//! operating point) is reported as "not run" with its reason; bad input (the design file,
//! the options) stops before anything is written.
//!
//! `quick` ends every run 2 s after the last disturbance event: the same code path in a
//! fraction of the time (CI), with a remark at the top of the report that its numbers
//! are not the study's.

use excite_control::FblDiagnosticsExt as _;
use std::path::{Path, PathBuf};

use excite_control::fbl::SpeedReference;
use excite_design::spec::WeightSpec;
use excite_report as rep;
use excite_sim::ControllerDiagnostics;
use excite_sim::{MachineKind, Scenario, SimResult, SimStatus};
use nalgebra::DMatrix;

use crate::Error as CliError;
use crate::gains::GainDesign as Gains;
use crate::{ControllerKind, Job, Outcome, Progress, RunOutput, ScenarioOverrides, Study, Variant};

/// Seconds after the last disturbance event at which `--quick` runs end.
pub const QUICK_TAIL_S: f64 = 2.0;
/// τ samples of the Laguerre figure.
const N_TAU: usize = 201;

fn matrix(m: &DMatrix<f64>) -> rep::Matrix {
    rep::Matrix {
        rows: m.nrows(),
        cols: m.ncols(),
        data: (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
            .collect(),
    }
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| rep::format::num(*x, 6))
        .collect::<Vec<_>>()
        .join(", ")
}

fn weight_text(q: &WeightSpec, q_scale: Option<f64>, c: &str) -> String {
    match q {
        WeightSpec::Output => match q_scale {
            Some(s) => format!("{}·{c}ᵀ{c}", rep::format::num(s, 6)),
            None => format!("{c}ᵀ{c}"),
        },
        WeightSpec::Matrix(_) => "full matrix".into(),
    }
}

fn matrix_text(m: &DMatrix<f64>) -> String {
    let rows: Vec<String> = m
        .row_iter()
        .map(|r| {
            format!(
                "[{}]",
                r.iter()
                    .map(|x| rep::format::num(*x, 6))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

fn design_data(study: &Study, g: &Gains) -> Result<rep::DesignData, CliError> {
    let spec = &study.file.spec;
    let d = &g.mpc_design;
    let p = |name: &str, value: String, unit: &str, meaning: &str| rep::Parameter {
        name: name.into(),
        value,
        unit: unit.into(),
        meaning: meaning.into(),
    };
    let mut parameters = vec![
        p(
            "Am",
            matrix_text(&g.model.am),
            "",
            "linearized subsystem ż = Am z + Bm v",
        ),
        p("Bm", matrix_text(&g.model.bm), "", ""),
        p(
            "Cm",
            matrix_text(&g.model.cm),
            "",
            "output y = Cm z (Δω, rad/s)",
        ),
        p("p", list(&d.p), "1/s", "Laguerre pole per input"),
        p(
            "N",
            d.n.iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            "",
            "Laguerre terms per input",
        ),
        p("Tp", rep::format::num(d.tp, 6), "s", "prediction horizon"),
        p(
            "Q (MPC)",
            format!(
                "{} = {}",
                weight_text(&spec.mpc.q, spec.mpc.q_scale, "C"),
                matrix_text(&d.q)
            ),
            "",
            "state weight on the augmented X",
        ),
        p("r (MPC)", list(&d.r), "", "input-rate weight per input"),
        p(
            "Q (LQR)",
            format!(
                "{} = {}",
                weight_text(&spec.lqr.q, spec.lqr.q_scale, "Cm"),
                matrix_text(&g.lqr_q)
            ),
            "",
            "state weight on z",
        ),
        p("R (LQR)", matrix_text(&g.lqr_r), "", "input weight"),
    ];
    if let Some(c) = &spec.control {
        parameters.push(p(
            "controlled machines",
            c.machines.join(", "),
            "",
            "feedback-linearized machines (output Δω)",
        ));
        parameters.push(p(
            "Lie derivatives",
            c.lie.as_str().into(),
            "",
            "source of L_f Δω … (paper: decentralized; exact: full model)",
        ));
        parameters.push(p(
            "ω_ref",
            match c.omega_ref {
                SpeedReference::Fixed(w) => rep::format::num(w, 12),
                other => other.as_string(),
            },
            match c.omega_ref {
                SpeedReference::Fixed(_) => "rad/s",
                _ => "",
            },
            "speed reference of the output Δω (nominal: ω0; coi: the centre-of-inertia speed)",
        ));
        parameters.push(p(
            "singular_ratio",
            rep::format::num(c.singular_ratio, 6),
            "",
            "guard: hold Vc while the decoupling term is below this fraction of its value at x0",
        ));
        parameters.push(p(
            "anti_windup",
            c.anti_windup.to_string(),
            "",
            "conditional integration of the MPC state at a field limit",
        ));
    }
    let n = g.model.n_states();
    let q = g.model.n_outputs();
    let mut mpc_states: Vec<String> = (1..=n).map(|i| format!("ẋ{i}")).collect();
    if q == 1 {
        mpc_states.push("y".into());
    } else {
        mpc_states.extend((1..=q).map(|i| format!("y{i}")));
    }
    let lqr_states: Vec<String> = (1..=n).map(|i| format!("x{i}")).collect();
    let pole = |p: &excite_design::Pole| rep::Pole { re: p.re, im: p.im };
    let tau: Vec<f64> = (0..N_TAU)
        .map(|k| g.mpc.tp * k as f64 / (N_TAU - 1) as f64)
        .collect();
    let mut laguerre = Vec::new();
    let m = g.mpc.bases.len();
    for (k, basis) in g.mpc.bases.iter().enumerate() {
        let mut l = vec![Vec::with_capacity(N_TAU); basis.n];
        for &t in &tau {
            let v = basis
                .l(t)
                .map_err(|e| CliError::Runtime(format!("Laguerre functions: {e}")))?;
            for (i, li) in l.iter_mut().enumerate() {
                li.push(v[i]);
            }
        }
        laguerre.push(rep::LaguerreCurves {
            label: if m == 1 {
                "input".into()
            } else {
                format!("input {}", k + 1)
            },
            p: basis.p,
            tau: tau.clone(),
            l,
        });
    }
    Ok(rep::DesignData {
        parameters,
        l0: g
            .mpc
            .bases
            .iter()
            .enumerate()
            .map(|(k, b)| {
                (
                    if m == 1 {
                        "L(0)".to_string()
                    } else {
                        format!("input {}", k + 1)
                    },
                    b.l0().iter().copied().collect(),
                )
            })
            .collect(),
        omega: matrix(&g.mpc.omega),
        psi: matrix(&g.mpc.psi),
        k_mpc: matrix(&g.mpc.k_mpc),
        mpc_states,
        k_lqr: matrix(&g.lqr.k),
        lqr_states,
        mpc_poles: g.mpc_cl.poles.iter().map(pole).collect(),
        lqr_poles: g.lqr_cl.poles.iter().map(pole).collect(),
        laguerre,
        notes: vec![
            (
                "Ω, Ψ".into(),
                "exact integrals (Van Loan block exponential)".into(),
            ),
            (
                "Riccati residual (relative)".into(),
                rep::format::sig(g.lqr.riccati_residual_rel, 3),
            ),
            ("MPC closed loop".into(), g.mpc_cl.stability.to_string()),
            ("LQR closed loop".into(), g.lqr_cl.stability.to_string()),
        ],
    })
}

// ---------------------------------------------------------------------------------------
// Conversion to report data

fn outcome(r: &SimResult) -> rep::Outcome {
    let s = &r.summary;
    // A failed integration (the step size collapsed, the solution diverged) is said as
    // such first: what it computed before is not a verdict on the controller.
    if let SimStatus::VoltageCollapse { t, bus, v } = s.status {
        // A network without a solution is a named outcome of the system, not a failure
        // of the integrator.
        rep::Outcome::Violated {
            criterion: "voltage_collapse".into(),
            text: if v.is_finite() {
                format!("voltage collapse at bus {bus} at {t:.2} s (|V| = {v:.3} pu)")
            } else {
                format!("voltage collapse at bus {bus} at {t:.2} s")
            },
            t,
        }
    } else if let Some((t, reason)) = s.failure() {
        rep::Outcome::IntegrationFailed { t, reason }
    } else if s.stable {
        rep::Outcome::Stable
    } else if let Some(c) = excite_sim::criteria::first_violation(&s.criteria)
        && (c.name != "angle" || s.lost.is_empty())
    {
        // A criterion other than the loss of synchronism was violated first.
        rep::Outcome::Violated {
            criterion: c.name.to_string(),
            text: c.text.clone(),
            t: c.t_violation.unwrap_or(s.t_final),
        }
    } else if !s.lost.is_empty() {
        rep::Outcome::LostSynchronism {
            lost: s.lost.iter().map(|l| (l.machine.clone(), l.t)).collect(),
        }
    } else {
        let (t, reason) = s.failure().unwrap_or_else(|| match s.status {
            SimStatus::StoppedAtLoss { t } => (t, "stopped at a loss of synchronism".into()),
            _ => (s.t_final, "not stable".into()),
        });
        rep::Outcome::IntegrationFailed { t, reason }
    }
}

fn traces(run: &crate::Run, machines: &[String]) -> rep::Traces {
    let traj = &run.result.trajectory;
    rep::Traces {
        t: traj.t.clone(),
        machines: traj
            .machines
            .iter()
            .filter(|m| machines.contains(&m.name))
            .map(|m| rep::MachineTrace {
                name: m.name.clone(),
                delta_coi: m.delta.iter().zip(&run.coi).map(|(d, c)| d - c).collect(),
                dw: m.dw.clone(),
                vt: m.vt.clone(),
                efd: m.efd.clone(),
                vc: m.vc.clone(),
                pe: m.pe.clone(),
            })
            .collect(),
        lines: traj
            .lines
            .iter()
            .map(|l| rep::LineTrace {
                from: l.from,
                to: l.to,
                p_mw: l.p_mw.clone(),
            })
            .collect(),
    }
}

/// QP statistics of a constrained-MPC run (none for the other controllers).
fn qp_stats(diag: &ControllerDiagnostics) -> Vec<rep::QpStats> {
    let (Some(fbl), Some(sampled), Some(qp)) = (diag.fbl(), diag.sampled(), diag.qp()) else {
        return Vec::new();
    };
    let s = &qp.qp;
    vec![rep::QpStats {
        machines: fbl
            .machines
            .iter()
            .map(|m| m.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        solves: s.solves as u64,
        solver_calls: Some(qp.qp_clarabel_calls as u64),
        warm_starts: Some(qp.qp_warm_starts as u64),
        fallbacks: s.fallbacks as u64,
        slack_used: s.slack_activations as u64,
        iterations_mean: Some(s.iterations_mean),
        solve_median_s: Some(s.median_us * 1e-6),
        solve_p99_s: Some(s.p99_us * 1e-6),
        solve_max_s: Some(s.max_us * 1e-6),
        total_s: Some(qp.qp_total_ms * 1e-3),
        clipped: Some(sampled.clipped_instants as u64),
        max_field_violation_pu: Some(sampled.max_field_violation_pu),
        constraints: Some(
            qp.constraints
                .iter()
                .map(|c| c.as_str())
                .collect::<Vec<_>>()
                .join(" + "),
        ),
        efd_pred_rms: qp
            .efd_prediction
            .as_ref()
            .map(|p| (p.all.rms_1, p.all.rms_5)),
    }]
}

/// Rows of the paper-versus-exact table from an FBL run's diagnostics.
fn lie_rows(case: &str, label: &str, diag: &ControllerDiagnostics) -> Vec<rep::LieRow> {
    let Some(fbl) = diag.fbl() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for m in &fbl.paper_vs_exact {
        for (s, q) in [
            (&m.lf2, rep::LieQuantity::Lf2),
            (&m.lf3, rep::LieQuantity::Lf3),
            (&m.lglf2, rep::LieQuantity::LgLf2),
        ] {
            out.push(rep::LieRow {
                case: case.into(),
                controller: label.into(),
                machine: m.name.clone(),
                quantity: q,
                rms_diff: s.rms,
                max_diff: s.max,
                rms_exact: s.rms_exact,
            });
        }
    }
    out
}

/// The report's name of a variant (its label, also the key of colours and folders).
fn controller_info(v: &Variant) -> rep::ControllerInfo {
    rep::ControllerInfo {
        key: v.label(),
        label: v.label(),
    }
}

fn run_data(study: &Study, o: &RunOutput, machines: &[String]) -> rep::RunData {
    let controller = controller_info(&o.job.variant);
    let case = &o.job.scenario.name;
    match &o.outcome {
        Outcome::NotRun(reason) => rep::RunData::not_run(case, controller, reason.clone()),
        Outcome::Done(run) => {
            let s = &run.result.summary;
            let qp = qp_stats(&s.controller_diagnostics);
            rep::RunData {
                case: case.clone(),
                controller,
                outcome: outcome(&run.result),
                final_offset_hz: Some(s.final_frequency_offset_hz),
                max_rel_angle_rad: Some(s.max_rel_angle_rad),
                metrics: s
                    .machines
                    .iter()
                    .filter(|m| machines.contains(&m.name))
                    .map(|m| rep::MachineMetrics {
                        name: m.name.clone(),
                        max_swing_rad: m.max_swing_rad,
                        peak_dw: m.peak_dw,
                        settling_time_s: m.settling_time_s,
                        min_vt: m.min_vt,
                        time_at_field_limit_s: m.time_at_field_limit_s,
                        time_near_field_limit_s: m.time_near_field_limit_s,
                        vc_sq_integral: m.vc_sq_integral,
                    })
                    .collect(),
                cpu_s: Some(run.cpu_s),
                steps: s.steps,
                rhs_evals: s.rhs_evals,
                traces: Some(rep::csv::decimate(
                    &traces(run, machines),
                    study.settings.output_dt,
                )),
                qp,
            }
        }
    }
}

/// Eigenvalues of the plant's Jacobian at the pre-disturbance equilibrium (AVRs alone),
/// least damped (largest real part) first.
fn small_signal_modes(study: &Study, sc: &Scenario) -> Result<Vec<rep::Pole>, CliError> {
    let sim = study.simulation(sc)?;
    let jac = excite_sim::analysis::jacobian(sim.model(), sim.initial_state());
    let mut modes: Vec<rep::Pole> = excite_sim::analysis::modes(&jac)
        .iter()
        .map(|m| rep::Pole { re: m.re, im: m.im })
        .collect();
    modes.sort_by(|a, b| b.re.total_cmp(&a.re).then(b.im.total_cmp(&a.im)));
    Ok(modes)
}

/// The scenarios of `cases` (with `quick`: ending 2 s after the last event).
fn report_scenarios(
    study: &Study,
    cases: &[String],
    quick: bool,
) -> Result<Vec<Scenario>, CliError> {
    let mut scenarios = Vec::new();
    for c in cases {
        let full = study.scenario(Some(c), &ScenarioOverrides::default())?;
        let sc = if quick {
            let last = full
                .disturbances
                .iter()
                .flat_map(|d| [Some(d.t_on), d.t_off])
                .flatten()
                .fold(0.0f64, f64::max);
            let ov = ScenarioOverrides {
                t_end: Some((last + QUICK_TAIL_S).min(full.t_end)),
                ..ScenarioOverrides::default()
            };
            study.scenario(Some(c), &ov)?
        } else {
            full
        };
        scenarios.push(sc);
    }
    Ok(scenarios)
}

fn case_data(sc: &Scenario) -> rep::CaseData {
    rep::CaseData {
        name: sc.name.clone(),
        description: sc.description.clone(),
        t_end: sc.t_end,
        events: sc
            .disturbances
            .iter()
            .map(|d| rep::EventSpan {
                t_on: d.t_on,
                t_off: d.t_off,
                label: excite_sim::scenario::describe(&d.disturbance),
            })
            .collect(),
    }
}

fn system_rows(study: &Study, machines: &[String]) -> Vec<(String, String)> {
    let spec = &study.file.spec;
    let sys = &study.system;
    let num = |x: f64| rep::format::num(x, 6);
    vec![
        (
            "network".into(),
            format!(
                "`{}` ({} buses, {} branches, {} machines)",
                spec.system.network,
                sys.network.buses.len(),
                sys.network.branches.len(),
                sys.machines.machines.len()
            ),
        ),
        (
            "machine table".into(),
            format!("`{}`", spec.system.machines),
        ),
        (
            "slack bus".into(),
            spec.system
                .slack_bus
                .map_or("from the case file".into(), |b| b.to_string()),
        ),
        (
            "machine model".into(),
            format!(
                "{} (x'_q := x'_d), constant Pm (no governors)",
                match spec.system.machine_model {
                    MachineKind::TwoAxis => "two-axis (machines with T'_qo = 0: one-axis)",
                    other => other.as_str(),
                }
            ),
        ),
        (
            "exciters".into(),
            format!(
                "first-order IEEE Type-II, field voltage limited to [{}, {}] pu",
                num(sys.options.efd_limits.0),
                num(sys.options.efd_limits.1)
            ),
        ),
        (
            "nominal frequency".into(),
            format!("{} Hz", num(spec.system.frequency_hz)),
        ),
        ("integrator".into(), study.settings.integrator.describe()),
        (
            "output interval".into(),
            format!("{} s", num(study.settings.output_dt)),
        ),
        ("reported machines".into(), machines.join(", ")),
    ]
}

/// Versions of the workspace and of the numerical dependencies, read from the Cargo.lock
/// this binary was built with.
fn versions() -> Vec<(String, String)> {
    const LOCK: &str = include_str!("../../../Cargo.lock");
    let mut out = vec![("excite".to_string(), env!("CARGO_PKG_VERSION").to_string())];
    let wanted = [
        "nalgebra", "faer", "clarabel", "num-dual", "plotters", "rerun",
    ];
    let mut name: Option<&str> = None;
    for line in LOCK.lines() {
        if let Some(n) = line.strip_prefix("name = ") {
            name = Some(n.trim_matches('"'));
        } else if let (Some(n), Some(v)) = (name, line.strip_prefix("version = "))
            && wanted.contains(&n)
            && !out.iter().any(|(k, _)| k == n)
        {
            out.push((n.to_string(), v.trim_matches('"').to_string()));
        }
    }
    let rustc = std::process::Command::new("rustc")
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    out.push((
        "rustc (on PATH when the report was made)".into(),
        rustc.unwrap_or_else(|| "unknown".into()),
    ));
    out
}

// ---------------------------------------------------------------------------------------
// PSS baseline, modes per controller, testbeds side by side

fn pss_rows(tunings: &[excite_control::tuning::PssTuning]) -> Vec<rep::PssRow> {
    tunings
        .iter()
        .map(|t| rep::PssRow {
            machine: t.machine.clone(),
            mode_before: rep::Pole {
                re: t.mode_before.0,
                im: t.mode_before.1,
            },
            participation: t.participation,
            gep_phase_deg: t.gep_phase_deg,
            gep_gain: t.gep_gain,
            compensation_deg: t.compensation_deg,
            k: t.params.k,
            t_w: t.params.t_w,
            t1: t.params.t1,
            t2: t.params.t2,
            t3: t.params.t3,
            t4: t.params.t4,
            vs_min: t.params.vs_min,
            vs_max: t.params.vs_max,
            mode_after: rep::Pole {
                re: t.mode_after.0,
                im: t.mode_after.1,
            },
            target_reached: t.target_reached,
            phase_curve: t.phase_curve.clone(),
        })
        .collect()
}

fn pss_data(p: &crate::PssStudy) -> rep::PssData {
    rep::PssData {
        rows: pss_rows(&p.tunings),
        zeta_target: p.settings.zeta_target,
        t_w: p.settings.t_w,
        limits: p.settings.limits,
        k_max: p.settings.k_max,
    }
}

fn mode_set(r: &crate::modes::ModeReport, controller: String, method: &str) -> rep::ModeSet {
    rep::ModeSet {
        controller,
        method: method.to_string(),
        n_states: r.n_states,
        modes: r
            .modes
            .iter()
            .map(|m| rep::ModeRow {
                pole: rep::Pole { re: m.re, im: m.im },
                kind: m.kind.as_str().to_string(),
                participation: m
                    .participation
                    .iter()
                    .map(|p| (p.state.clone(), p.p))
                    .collect(),
                origin: m.origin.map(|o| match o {
                    excite_sim::analysis::Origin::Designed => "designed".to_string(),
                    excite_sim::analysis::Origin::ZeroDynamicsOrOther => {
                        "zero dynamics or other".to_string()
                    }
                }),
            })
            .collect(),
    }
}

/// The modes of one variant: the AVR alone and the PSS by the exact plant Jacobian (the
/// PSS on the study's system with the stabilizers), a continuous FBL law by its closed
/// loop ([`Study::modes`]).
fn variant_modes(study: &Study, v: &Variant) -> Result<rep::ModeSet, CliError> {
    use crate::modes::JacobianMethod;
    match v.kind {
        ControllerKind::Pss => {
            let r = study.modes(v)?;
            Ok(mode_set(
                &r,
                v.label(),
                "Exact plant Jacobian of the system with the stabilizers (automatic \
                 differentiation)",
            ))
        }
        _ => {
            let r = study.modes(v)?;
            let mut method = match r.jacobian {
                JacobianMethod::Exact => {
                    "Exact plant Jacobian (automatic differentiation)".to_string()
                }
                JacobianMethod::CentralDifferences => {
                    "Closed-loop Jacobian [x; xc] by central differences (the controller is \
                     f64 only)"
                        .to_string()
                }
            };
            if let Some(m) = &r.fbl {
                method.push_str(&format!(
                    "; {} of {} designed poles found among the closed-loop modes (relative \
                     tolerance {})",
                    m.matched,
                    m.designed.len(),
                    m.tolerance
                ));
            }
            Ok(mode_set(&r, v.label(), &method))
        }
    }
}

/// The mode sets of the report's continuous variants (AVR, PSS, continuous FBL laws),
/// and a note for each one that could not be analysed.
fn mode_sets(study: &Study, variants: &[Variant]) -> (Vec<rep::ModeSet>, Vec<String>) {
    let mut sets: Vec<rep::ModeSet> = Vec::new();
    let mut notes = Vec::new();
    for v in variants {
        if v.kind == ControllerKind::Cmpc || v.sampling.period().is_some() {
            continue;
        }
        if sets.iter().any(|s| s.controller == v.label()) {
            continue;
        }
        match variant_modes(study, v) {
            Ok(s) => sets.push(s),
            Err(e) => notes.push(format!(
                "The modes with `{}` are not available: {e}",
                v.label()
            )),
        }
    }
    let sampled: Vec<String> = variants
        .iter()
        .filter(|v| v.kind == ControllerKind::Cmpc || v.sampling.period().is_some())
        .map(Variant::label)
        .collect();
    if !sampled.is_empty() {
        notes.push(format!(
            "Sampled-data laws ({}) have no continuous-time Jacobian and are not analysed.",
            sampled.join(", ")
        ));
    }
    (sets, notes)
}

/// A cell of the testbed table from a run output.
fn testbed_cell(o: &RunOutput, machines: &[String]) -> rep::TestbedCell {
    match &o.outcome {
        Outcome::NotRun(reason) => rep::TestbedCell::Run {
            outcome: rep::Outcome::NotRun {
                reason: reason.clone(),
            },
            max_rel_angle_rad: None,
            settling_time_s: None,
        },
        Outcome::Done(run) => {
            let s = &run.result.summary;
            let settling = s
                .machines
                .iter()
                .filter(|m| machines.contains(&m.name))
                .map(|m| m.settling_time_s)
                .try_fold(0.0f64, |acc, t| t.map(|t| acc.max(t)));
            rep::TestbedCell::Run {
                outcome: outcome(&run.result),
                max_rel_angle_rad: Some(s.max_rel_angle_rad),
                settling_time_s: settling,
            }
        }
    }
}

/// The least damped mode with the AVRs alone of a study.
fn avr_least_damped(study: &Study) -> Result<Option<rep::ModeRow>, CliError> {
    let set = variant_modes(study, &Variant::avr())?;
    Ok(rep::data::least_damped(&set.modes).cloned())
}

/// The controllers run on an extra testbed: the study's variants (quick: the AVR, the
/// PSS and the continuous FBL laws); each one the testbed cannot build is a reason.
fn testbed_variants(tb: &Study, quick: bool) -> Vec<Result<Variant, (String, String)>> {
    let kinds = [
        ControllerKind::Avr,
        ControllerKind::Pss,
        ControllerKind::Lqr,
        ControllerKind::Mpc,
    ];
    if !quick
        && tb.file.spec.control.is_some()
        && let Ok(vs) = tb.study_variants()
    {
        return vs.into_iter().map(Ok).collect();
    }
    kinds
        .iter()
        .map(|&k| {
            tb.variant(k, &Default::default())
                .map_err(|e| (k.key().to_string(), e.to_string()))
        })
        .collect()
}

fn testbed_table(
    study: &Study,
    opts: &ReportOptions,
    report: &rep::Report,
    variants: &[Variant],
    outputs: &[RunOutput],
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<rep::TestbedTable, CliError> {
    // Per testbed: info, machines, (case names), outputs by (label, case) or a reason.
    type Cells = Vec<((String, String), rep::TestbedCell)>;
    let mut infos = Vec::new();
    let mut per_testbed: Vec<(Vec<String>, Cells)> = Vec::new();
    let mut labels: Vec<String> = variants.iter().map(Variant::label).collect();

    // The report's own testbed.
    let mut notes = Vec::new();
    let least = report
        .mode_sets
        .iter()
        .find(|s| s.controller == "avr")
        .and_then(|s| rep::data::least_damped(&s.modes).cloned());
    let least = match least {
        Some(m) => Some(m),
        None => avr_least_damped(study).unwrap_or_else(|e| {
            notes.push(format!("modes: {e}"));
            None
        }),
    };
    infos.push(rep::TestbedInfo {
        name: study.file.spec.name.clone(),
        design_file: opts.design_file.clone(),
        least_damped: least,
        pss: report.pss.as_ref().map_or(Vec::new(), |p| p.rows.clone()),
        notes,
    });
    let machines = study.reported_machines();
    per_testbed.push((
        study.case_names(),
        outputs
            .iter()
            .map(|o| {
                (
                    (o.job.variant.label(), o.job.scenario.name.clone()),
                    testbed_cell(o, &machines),
                )
            })
            .collect(),
    ));

    for path in &opts.testbeds {
        let tb = Study::load(crate::design_file::DesignFile::load(path)?, None)?;
        let mut notes = Vec::new();
        let cases = tb.case_names();
        let scenarios = report_scenarios(&tb, &cases, opts.quick)?;
        let machines = tb.reported_machines();
        let mut cells: Cells = Vec::new();
        let pss = match tb.pss() {
            Ok(p) => Ok(pss_rows(&p.tunings)),
            Err(e) => Err(e.to_string()),
        };
        for v in testbed_variants(&tb, opts.quick) {
            let v = match v {
                Ok(v) => v,
                Err((key, reason)) => {
                    if !labels.contains(&key) {
                        labels.push(key.clone());
                    }
                    for c in &cases {
                        cells.push((
                            (key.clone(), c.clone()),
                            rep::TestbedCell::Absent(format!(
                                "`{key}` refuses this testbed: {reason}"
                            )),
                        ));
                    }
                    continue;
                }
            };
            let label = v.label();
            if !labels.contains(&label) {
                labels.push(label.clone());
            }
            if let (ControllerKind::Pss, Err(e)) = (v.kind, &pss) {
                for c in &cases {
                    cells.push((
                        (label.clone(), c.clone()),
                        rep::TestbedCell::Absent(format!("the PSS could not be tuned: {e}")),
                    ));
                }
                continue;
            }
            let jobs: Vec<Job> = scenarios
                .iter()
                .map(|sc| Job {
                    scenario: sc.clone(),
                    variant: v.clone(),
                })
                .collect();
            // One batch per controller: a controller that refuses the testbed at set-up
            // becomes its row's cells, not the report's failure.
            match tb.run_batch(&jobs, opts.threads, progress) {
                Ok(outs) => {
                    for o in &outs {
                        cells.push((
                            (label.clone(), o.job.scenario.name.clone()),
                            testbed_cell(o, &machines),
                        ));
                    }
                }
                Err(e) => {
                    for c in &cases {
                        cells.push((
                            (label.clone(), c.clone()),
                            rep::TestbedCell::Absent(format!(
                                "`{label}` refuses this testbed: {e}"
                            )),
                        ));
                    }
                }
            }
        }
        let least = avr_least_damped(&tb).unwrap_or_else(|e| {
            notes.push(format!("modes: {e}"));
            None
        });
        if let Err(e) = &pss {
            notes.push(format!("PSS tuning: {e}"));
        }
        infos.push(rep::TestbedInfo {
            name: tb.file.spec.name.clone(),
            design_file: path.display().to_string(),
            least_damped: least,
            pss: pss.unwrap_or_default(),
            notes,
        });
        per_testbed.push((cases, cells));
    }

    let columns: Vec<(usize, String)> = per_testbed
        .iter()
        .enumerate()
        .flat_map(|(i, (cases, _))| cases.iter().map(move |c| (i, c.clone())))
        .collect();
    let rows = labels
        .iter()
        .map(|label| {
            let cells = columns
                .iter()
                .map(|(i, case)| {
                    per_testbed[*i]
                        .1
                        .iter()
                        .find(|((l, c), _)| l == label && c == case)
                        .map_or_else(
                            || {
                                rep::TestbedCell::Absent(if opts.quick {
                                    "not among this testbed's controllers in quick mode".into()
                                } else {
                                    "not among this testbed's controllers".into()
                                })
                            },
                            |(_, cell)| cell.clone(),
                        )
                })
                .collect();
            (label.clone(), cells)
        })
        .collect();
    Ok(rep::TestbedTable {
        testbeds: infos,
        columns,
        rows,
    })
}

// ---------------------------------------------------------------------------------------
// The recording

fn viewer_err(e: excite_viewer::ViewerError) -> CliError {
    CliError::Runtime(format!("recording: {e}"))
}

/// `data/recording.rrd` in the report folder `root`: the design panel and every run with
/// the signals of the reported machines and the monitored lines (entity layout: the
/// `excite-viewer` crate).
fn write_recording(
    study: &Study,
    g: &Gains,
    outputs: &[RunOutput],
    machines: &[String],
    root: &Path,
) -> Result<(), CliError> {
    use excite_viewer::Sink as _;
    let path = root.join(rep::layout::RECORDING);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| {
            CliError::Runtime(format!("{}: cannot create the folder: {e}", dir.display()))
        })?;
    }
    let opts = excite_viewer::RerunSinkOptions::file(&path)
        .with_recording_name(format!("report {}", study.file.spec.name));
    let mut sink = excite_viewer::RerunSink::new(opts).map_err(viewer_err)?;
    let record =
        excite_viewer::design_record(&study.file.spec.name, &g.model, &g.mpc, &g.lqr, N_TAU)
            .map_err(viewer_err)?;
    sink.design(&record).map_err(viewer_err)?;
    for run in outputs.iter().filter_map(RunOutput::run) {
        let mut rec =
            excite_viewer::run_record(run.sim.model(), &run.result).map_err(viewer_err)?;
        // The reported machines only (angles stay relative to the centre of inertia of
        // all machines): the recording of all ten machines is five times larger.
        rec.machines.retain(|m| machines.contains(&m.name));
        sink.run(&rec).map_err(viewer_err)?;
    }
    sink.finish().map_err(viewer_err)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------

fn report_err(e: rep::ReportError) -> CliError {
    match e {
        rep::ReportError::Invalid { .. } => CliError::Runtime(format!("report: {e}")),
        _ => CliError::Runtime(e.to_string()),
    }
}

/// What to report and where.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The report folder (replaced atomically).
    pub out: PathBuf,
    /// End every run 2 s after its last disturbance event (same code path, for CI).
    pub quick: bool,
    /// Worker threads (0: one per core).
    pub threads: usize,
    /// Controllers (None: every kind the design supports, each with the design's
    /// settings).
    pub controllers: Option<Vec<ControllerKind>>,
    /// Write the Rerun recording `data/recording.rrd`.
    pub recording: bool,
    /// Compute the "Stability margins" section (CCT sweeps and robustness).
    pub margins: bool,
    /// Further testbeds (design files) run side by side with this one: the same
    /// controllers on each testbed's cases ("Testbeds side by side").
    pub testbeds: Vec<PathBuf>,
    /// The design file as the user named it, and the command line that made the report
    /// (both printed in the report).
    pub design_file: String,
    pub command: String,
}

/// What [`generate`] wrote.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// The report folder.
    pub folder: PathBuf,
    /// Number of runs and of SVG figures.
    pub runs: usize,
    pub figures: usize,
}

/// Run the study's cases with its variants and write the report folder (see the module
/// documentation). `progress` sees every job start and finish.
pub fn generate(
    study: &Study,
    opts: &ReportOptions,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<ReportSummary, CliError> {
    let spec = &study.file.spec;
    let variants = match &opts.controllers {
        Some(kinds) => kinds
            .iter()
            .map(|&k| study.variant(k, &Default::default()))
            .collect::<Result<Vec<_>, _>>()?,
        // The FBL controllers need a [control] section; without one, the AVR alone.
        None if spec.control.is_none() => vec![Variant::avr()],
        None => study.study_variants()?,
    };
    let machines = study.reported_machines();
    study.check_machines(&machines)?;
    let cases = study.case_names();
    if cases.is_empty() {
        return Err(CliError::Input(format!(
            "{}: the design has no [[case]]",
            study.file.path.display()
        )));
    }
    let scenarios = report_scenarios(study, &cases, opts.quick)?;
    // The output folder is checked (and the staging folder created) before any run.
    // Whatever makes the location unusable (not a report, unwritable) is the choice of
    // --out, as in `run`: bad input.
    let staging =
        rep::Staging::new(&opts.out).map_err(|e| CliError::Input(format!("--out: {e}")))?;
    let g = study.gains()?;
    let design = design_data(study, g)?;
    // A PSS that cannot be tuned makes the `pss` runs "not run" (the tuning uses the
    // default settings: nothing of it is the user's input).
    let pss_failure = match variants.iter().any(|v| v.kind == ControllerKind::Pss) {
        true => study.pss().err().map(|e| e.to_string()),
        false => None,
    };
    let jobs: Vec<Job> = scenarios
        .iter()
        .flat_map(|sc| {
            variants
                .iter()
                .filter(|v| !(v.kind == ControllerKind::Pss && pss_failure.is_some()))
                .map(move |v| Job {
                    scenario: sc.clone(),
                    variant: v.clone(),
                })
        })
        .collect();
    let outputs = study.run_batch(&jobs, opts.threads, progress)?;

    // Report data.
    let mut runs = Vec::new();
    let mut lie = Vec::new();
    if let Some(m) = &pss_failure {
        for sc in &scenarios {
            for v in variants.iter().filter(|v| v.kind == ControllerKind::Pss) {
                runs.push(rep::RunData::not_run(
                    &sc.name,
                    controller_info(v),
                    format!("the PSS could not be tuned: {m}"),
                ));
            }
        }
    }
    for o in &outputs {
        let rd = run_data(study, o, &machines);
        if let Some(run) = o.run() {
            lie.extend(lie_rows(
                &o.job.scenario.name,
                &rd.controller.label,
                &run.result.summary.controller_diagnostics,
            ));
        }
        runs.push(rd);
    }
    let mut lines: Vec<(u32, u32)> = Vec::new();
    for sc in &scenarios {
        for l in &sc.monitored_lines {
            if !lines.contains(l) {
                lines.push(*l);
            }
        }
    }
    let mut remarks = Vec::new();
    if spec.control.is_none() && opts.controllers.is_none() {
        remarks.push(
            "The design has no [control] section: only the AVR is run (the feedback-linearizing \
             controllers need the controlled machines and the Lie-derivative source)."
                .to_string(),
        );
    }
    if opts.quick {
        remarks.push(format!(
            "Quick mode (`--quick`): every run ends {QUICK_TAIL_S} s after its last disturbance \
             event. This checks the code path; the numbers are not the study's results \
             (settling times in particular)."
        ));
    }
    let mut report = rep::Report {
        meta: rep::Meta {
            design: spec.name.clone(),
            description: spec.description.clone(),
            design_file: opts.design_file.clone(),
            command: opts.command.clone(),
            versions: versions(),
            remarks,
        },
        system: system_rows(study, &machines),
        design,
        cases: scenarios.iter().map(case_data).collect(),
        controllers: variants.iter().map(controller_info).collect(),
        machines: machines.clone(),
        efd_limits: study.system.options.efd_limits,
        lines,
        runs,
        lie,
        modes: small_signal_modes(study, &scenarios[0])?,
        margins: Vec::new(),
        robustness: Vec::new(),
        pss: None,
        mode_sets: Vec::new(),
        mode_notes: Vec::new(),
        testbeds: None,
        local_stability: Vec::new(),
        load_sensitivity: None,
        main_controllers: match (&spec.control, margin_variants(study)) {
            (Some(_), Ok(vs)) => vs
                .iter()
                .filter(|v| v.output == excite_control::fbl::FblOutput::Speed)
                .map(Variant::label)
                .collect(),
            _ => Vec::new(),
        },
    };
    if spec.control.is_some() && !opts.quick {
        report.local_stability = local_stability_data(study, &outputs)?;
    }
    if variants.iter().any(|v| v.kind == ControllerKind::Pss) {
        match study.pss() {
            Ok(p) => report.pss = Some(pss_data(p)),
            Err(e) => report.meta.remarks.push(format!(
                "The PSS baseline is missing: the stabilizers could not be tuned ({e})."
            )),
        }
    }
    let (sets, notes) = mode_sets(study, &variants);
    report.mode_sets = sets;
    report.mode_notes.extend(notes);
    if !opts.testbeds.is_empty() {
        report.testbeds = Some(testbed_table(
            study, opts, &report, &variants, &outputs, progress,
        )?);
    }
    if opts.margins && spec.control.is_some() {
        // The margins of the design and of every further testbed (the same controllers
        // and criteria), all computed in one parallel pass.
        let mut testbeds = Vec::new();
        for path in &opts.testbeds {
            let tb = Study::load(crate::design_file::DesignFile::load(path)?, None)?;
            if tb.file.spec.control.is_some() {
                testbeds.push(tb);
            }
        }
        let mut studies: Vec<(&Study, Option<String>)> = vec![(study, None)];
        studies.extend(
            testbeds
                .iter()
                .map(|tb| (tb, Some(tb.file.spec.name.clone()))),
        );
        let margins = margin_tables(&studies, opts.quick)?;
        report.robustness = robustness_data(study, &margins[0], opts.quick)?;
        report.margins = margins;
        report.load_sensitivity = Some(load_sensitivity_data(study, opts.quick)?);
    }
    report.validate().map_err(report_err)?;

    // Write: staging folder, per-run summaries, the report, swap.
    for o in &outputs {
        if let Some(run) = o.run() {
            let dir =
                rep::layout::run_dir(staging.path(), &o.job.scenario.name, &o.job.variant.label());
            std::fs::create_dir_all(&dir).map_err(|e| {
                CliError::Runtime(format!("{}: cannot create the folder: {e}", dir.display()))
            })?;
            let json =
                serde_json::to_string_pretty(&crate::summary_json(&o.job.scenario, &run.result))
                    .map_err(|e| CliError::Runtime(format!("summary.json: {e}")))?;
            let path = dir.join(rep::layout::SUMMARY);
            std::fs::write(&path, json + "\n")
                .map_err(|e| CliError::Runtime(format!("{}: cannot write: {e}", path.display())))?;
        }
    }
    if opts.recording {
        write_recording(study, g, &outputs, &machines, staging.path())?;
    }
    let written = rep::write_report(&report, staging.path()).map_err(report_err)?;
    let folder = staging.commit().map_err(report_err)?;
    Ok(ReportSummary {
        folder,
        runs: report.runs.len(),
        figures: written.files.iter().filter(|f| f.ends_with(".svg")).count(),
    })
}

/// The criteria a CCT search of `spec` judges on `study`, in words (the margins tables'
/// headings).
fn criteria_words(study: &Study, spec: &crate::margins::CctSpec) -> String {
    let c = &study.settings.criteria;
    study
        .cct_criteria(spec)
        .iter()
        .map(|name| match *name {
            "angle" => format!(
                "{} ≥ {}°",
                match spec.criterion {
                    crate::margins::Criterion::Pairwise => "max |δᵢ − δⱼ|",
                    crate::margins::Criterion::Coi => "max |δᵢ − δ_COI|",
                },
                spec.limit_deg
            ),
            "frequency" => format!(
                "a frequency outside [{}, {}] Hz",
                c.frequency.f_min_hz, c.frequency.f_max_hz
            ),
            "voltage" => format!(
                "a terminal voltage below {} pu {} s after the clearing",
                c.voltage.v_min_pu, c.voltage.t_recover_s
            ),
            other => format!("{other} fails"),
        })
        .collect::<Vec<_>>()
        .join(" or ")
}

/// The Monte Carlo of the margins section (8 samples; quick: 2) at the first location of
/// `table` (the design's first margins table) with a CCT for every controller.
fn robustness_data(
    study: &Study,
    table: &rep::MarginTable,
    quick: bool,
) -> Result<Vec<rep::RobustRow>, CliError> {
    use crate::margins::{CctSpec, robust, sweep};
    let faults = sweep::faults(study, "all-lines")?;
    // The robustness of the study's main controllers (the alternative output's column
    // is in the tables only), at the first location with a CCT for every one of them.
    let variants: Vec<Variant> = margin_variants(study)?
        .into_iter()
        .filter(|v| v.output == excite_control::fbl::FblOutput::Speed)
        .collect();
    let first = table.cells.iter().position(|row| {
        row.iter()
            .zip(&table.controllers)
            .filter(|(_, c)| variants.iter().any(|v| v.label() == **c))
            .all(|(c, _)| matches!(c, rep::MarginCell::Cct(_)))
    });
    let mut rows = Vec::new();
    if let Some(i) = first {
        let spec = CctSpec::new(faults[i].clone());
        let p: robust::Perturbation = "H=±20%,xd_p=±20%,load=±10%"
            .parse()
            .map_err(CliError::Input)?;
        let (n, seed) = (if quick { 2 } else { 8 }, 1);
        for r in robust::robustness(study, &spec, &variants, &p, n, seed, 0.12)? {
            rows.push(rep::RobustRow {
                fault: r.fault,
                controller: r.controller,
                perturbation: format!("H=±20%, xd_p=±20%, load=±10%; {n} samples, seed {seed}"),
                samples: r.samples,
                skipped: r.skipped,
                stable_at_s: r.stable_at_s,
                stable_share: r.stable_share,
                cct_median_s: r.cct_median_s,
                cct_p5_s: r.cct_p5_s,
                cct_p95_s: r.cct_p95_s,
                criterion: format!("{} {}°", r.criterion, r.limit_deg),
                horizon_s: r.horizon_s,
            });
        }
    }
    Ok(rows)
}

/// A margins cell from a CCT search's result.
fn margin_cell(r: &crate::margins::CctResult) -> rep::MarginCell {
    match (r.outcome, r.cct_s) {
        ("found", Some(c)) => rep::MarginCell::Cct(c),
        ("stable_up_to_max", _) => rep::MarginCell::StableUpTo(r.d_max_s),
        ("unstable_from_min", _) => rep::MarginCell::UnstableFrom(r.d_min_s),
        _ => rep::MarginCell::NonMonotone,
    }
}

/// The load models of the load-model section: name and the exponent k of P ∝ |V|^k,
/// Q ∝ |V|^k (the paper's eq. 2 with kp = kq = k).
const LOAD_MODELS: [(&str, f64); 3] = [
    ("constant impedance (Z)", 2.0),
    ("constant current (I)", 1.0),
    ("constant power (P)", 0.0),
];

/// The design's cases and the CCTs at their fault locations (5-s horizon, the design's
/// criteria) for the main controllers, with every load as each of [`LOAD_MODELS`] on the
/// algebraic network (constant impedance: the study's own network when its loads are
/// impedances), all in one parallel pass. The `pss` variant keeps the stabilizers
/// tuned on the study's loads ([`Study::with_network_model`]). Quick: the verdicts only.
fn load_sensitivity_data(study: &Study, quick: bool) -> Result<rep::LoadSensitivity, CliError> {
    use crate::margins::CctSpec;
    use excite_grid::Disturbance as Net;
    use rayon::prelude::*;
    let base = &study.system.network_model;
    let variants: Vec<Variant> = margin_variants(study)?
        .into_iter()
        .filter(|v| v.output == excite_control::fbl::FblOutput::Speed)
        .collect();
    let cases = study.case_names();
    let scenarios = report_scenarios(study, &cases, quick)?;
    let mut faults: Vec<crate::FaultArg> = Vec::new();
    for d in scenarios.iter().flat_map(|s| &s.disturbances) {
        let f = match d.disturbance.network() {
            Some(Net::BusFault { bus, .. }) => crate::FaultArg::Bus(*bus),
            Some(Net::LineFault {
                from, to, fraction, ..
            }) => crate::FaultArg::Line(*from, *to, *fraction),
            _ => continue,
        };
        if !faults.contains(&f) {
            faults.push(f);
        }
    }
    // Per model: the study on its loads.
    let mut owned: Vec<Study> = Vec::new();
    let mut models = Vec::new();
    for &(name, k) in &LOAD_MODELS {
        let loads = excite_sim::LoadModel {
            p: excite_sim::LoadCharacteristic::Exponential(k),
            q: excite_sim::LoadCharacteristic::Exponential(k),
            ..base.loads
        };
        let network = if loads.is_impedance() && base.is_impedance() {
            let how = match base.formulation {
                excite_sim::NetworkFormulation::Reduced => "the reduced network",
                excite_sim::NetworkFormulation::Algebraic => "the algebraic network",
            };
            models.push(format!("{name} ({how})"));
            base.clone()
        } else {
            models.push(format!("{name} (the algebraic network, kp = kq = {k})"));
            excite_sim::NetworkModel {
                formulation: excite_sim::NetworkFormulation::Algebraic,
                loads,
                buses: Default::default(),
            }
        };
        // The verdict is the first criterion violated: a run ends there.
        let mut s = study.with_network_model(network)?;
        s.settings.stop_on_violation = true;
        owned.push(s);
    }
    let studies: Vec<&Study> = owned.iter().collect();
    // One task per (model, variant, case or fault): the runs first, then the CCTs.
    enum Task {
        Run(usize),
        Cct(usize),
    }
    enum Done {
        Run((rep::Outcome, Option<f64>)),
        Cct(rep::MarginCell),
    }
    let per: Vec<Task> = (0..scenarios.len())
        .map(Task::Run)
        .chain((0..faults.len()).map(Task::Cct))
        .collect();
    let tasks: Vec<(usize, usize, &Task)> = (0..studies.len())
        .flat_map(|m| {
            let per = &per;
            (0..variants.len()).flat_map(move |v| per.iter().map(move |t| (m, v, t)))
        })
        .collect();
    let done: Vec<Done> = tasks
        .par_iter()
        .map(|&(m, v, t)| -> Result<Done, CliError> {
            let (s, variant) = (studies[m], &variants[v]);
            Ok(match *t {
                Task::Run(c) => {
                    let job = Job {
                        scenario: scenarios[c].clone(),
                        variant: variant.clone(),
                    };
                    let o = s.execute(&job, None)?;
                    Done::Run(match &o.outcome {
                        Outcome::Done(run) => (outcome(&run.result), None),
                        Outcome::NotRun(reason) => (
                            rep::Outcome::NotRun {
                                reason: reason.clone(),
                            },
                            None,
                        ),
                    })
                }
                Task::Cct(f) if quick => {
                    let _ = f;
                    Done::Cct(rep::MarginCell::Skipped("--quick".into()))
                }
                Task::Cct(f) => Done::Cct(
                    match s.cct(&CctSpec::new(faults[f].clone()), variant, false) {
                        Ok(r) => margin_cell(&r),
                        Err(e) => rep::MarginCell::Skipped(e.to_string()),
                    },
                ),
            })
        })
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    for (chunk, k) in done.chunks(per.len()).zip(0..) {
        let (m, v) = (k / variants.len(), k % variants.len());
        let mut verdicts = Vec::new();
        let mut ccts = Vec::new();
        for d in chunk {
            match d {
                Done::Run(x) => verdicts.push(x.clone()),
                Done::Cct(c) => ccts.push(c.clone()),
            }
        }
        rows.push(rep::LoadSensitivityRow {
            model: m,
            controller: variants[v].label(),
            verdicts,
            ccts,
        });
    }
    let below = |v: f64| {
        if v > 0.0 {
            format!("below {v} pu")
        } else {
            "never".to_string()
        }
    };
    // Why a CCT is missing, once per reason.
    let mut skipped: Vec<String> = Vec::new();
    for r in &rows {
        for (c, f) in r.ccts.iter().zip(&faults) {
            if let rep::MarginCell::Skipped(why) = c {
                let note = format!("{}: no CCT: {why}", crate::margins::fault_name(f));
                if !skipped.contains(&note) {
                    skipped.push(note);
                }
            }
        }
    }
    // A fault location without any CCT (e.g. its line's opening islands the network)
    // leaves the table; its reason is a note.
    let keep: Vec<bool> = (0..faults.len())
        .map(|f| {
            rows.iter()
                .any(|r| !matches!(r.ccts[f], rep::MarginCell::Skipped(_)))
        })
        .collect();
    for r in &mut rows {
        r.ccts = r
            .ccts
            .drain(..)
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(c, _)| c)
            .collect();
    }
    let criterion = match faults.first() {
        Some(f) => criteria_words(study, &CctSpec::new(f.clone())),
        None => String::new(),
    };
    Ok(rep::LoadSensitivity {
        models,
        cases,
        faults: faults
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(f, _)| crate::margins::fault_name(f))
            .collect(),
        horizon_s: CctSpec::new(crate::FaultArg::Bus(0)).horizon_s,
        criterion,
        rows,
        notes: skipped
            .into_iter()
            .chain([
                format!(
                    "Low-voltage conversion (`[loads]`): a constant-power part becomes a \
                 constant impedance {}, a constant-current part {} (matched at the \
                 threshold, so that a fault leaves the network solvable); a network that \
                 still has no solution ends the run as a voltage collapse.",
                    below(base.loads.power_to_impedance_below),
                    below(base.loads.current_to_impedance_below)
                ),
                "`pss`: the stabilizers tuned on constant-impedance loads, the same under every \
             load model (a stabilizer is tuned once, on the planning model)."
                    .to_string(),
                "The FBL laws use the paper's Lie derivatives from measured Pe, Qe, Id, Iq, \
             which need no network model; the exact Lie source refuses voltage-dependent \
             loads."
                    .to_string(),
                "A run ends at the first criterion it violates (its verdict).".to_string(),
            ])
            .collect(),
    })
}

/// Interval of the local-stability samples of the report's losing FBL runs [s].
const LOCAL_STABILITY_DT: f64 = 0.1;

/// The local stability along every run of the main comparison's continuous FBL laws
/// (FBL-LQR, FBL-MPC) that loses: the run again with local-stability samples every
/// [`LOCAL_STABILITY_DT`] from the first disturbance to 0.5 s after the verdict was
/// decided (the first criterion violated), in parallel.
fn local_stability_data(
    study: &Study,
    outputs: &[RunOutput],
) -> Result<Vec<rep::LocalStabilityData>, CliError> {
    use rayon::prelude::*;
    use std::sync::Arc;
    let fbl: Vec<String> = margin_variants(study)?
        .iter()
        .filter(|v| matches!(v.kind, ControllerKind::Lqr | ControllerKind::Mpc))
        .map(Variant::label)
        .collect();
    let losing: Vec<(&RunOutput, &crate::Run)> = outputs
        .iter()
        .filter(|o| fbl.contains(&o.job.variant.label()))
        .filter_map(|o| o.run().map(|r| (o, r)))
        .filter(|(_, r)| !r.result.summary.stable && !r.result.summary.status.failed())
        .collect();
    losing
        .par_iter()
        .map(|(o, r)| {
            let s = &r.result.summary;
            let t_violation = s
                .criteria
                .iter()
                .filter(|c| !c.ok)
                .filter_map(|c| c.t_violation)
                .reduce(f64::min)
                .or(s.t_loss);
            let mut scenario = o.job.scenario.clone();
            let t_on = scenario
                .disturbances
                .iter()
                .map(|d| d.t_on)
                .reduce(f64::min)
                .unwrap_or(0.0);
            if let Some(tv) = t_violation {
                scenario.t_end = scenario.t_end.min(tv + 0.5);
            }
            let settings = excite_sim::SimSettings {
                local_stability_dt: Some(LOCAL_STABILITY_DT),
                local_stability_from: t_on,
                ..study.settings.clone()
            };
            let sim = excite_sim::Simulation::from_scenario(
                study.system_for(&o.job.variant)?,
                &scenario,
                &settings,
            )
            .map_err(|e| crate::sim_error(&scenario.description, e))?;
            let job = Job {
                scenario,
                variant: o.job.variant.clone(),
            };
            let again = study.execute_on(&job, Arc::new(sim), None)?;
            let run = again.run().ok_or_else(|| {
                CliError::Runtime(format!(
                    "{} / {}: the local-stability run was not made",
                    job.scenario.name,
                    job.variant.label()
                ))
            })?;
            let ls = run
                .result
                .trajectory
                .local_stability
                .clone()
                .unwrap_or_default();
            Ok(rep::LocalStabilityData {
                case: job.scenario.name.clone(),
                controller: job.variant.label(),
                verdict: match excite_sim::criteria::first_violation(&s.criteria) {
                    Some(c) => format!("unstable: {}", c.text),
                    None => format!("unstable at {:.2} s", t_violation.unwrap_or(f64::NAN)),
                },
                t_violation,
                dt: LOCAL_STABILITY_DT,
                t: ls.iter().map(|x| x.t).collect(),
                max_re: ls.iter().map(|x| x.max_re).collect(),
                im: ls.iter().map(|x| x.im).collect(),
                participation: ls.into_iter().map(|x| x.participation).collect(),
            })
        })
        .collect()
}

/// c [1/s] of the margins' alternative FBL output y = Δω + c·Δδ (`speed_angle`) and the
/// MPC state weight of its column (`[mpc] q_scale`): the best point of the design-space
/// sweep on the benchmark-controls testbed (docs/fbl-output.md; with the design's own
/// weights the same output loses to the AVR at 29 of 30 faults there).
pub const MARGIN_ANGLE_GAIN: f64 = 32.0;
pub const MARGIN_ANGLE_Q_SCALE: f64 = 1000.0;

/// The controllers of the margins: the AVR, the PSS, FBL-LQR, FBL-MPC and CMPC, and
/// FBL-MPC with the alternative output `speed_angle` (exact Lie derivatives, c =
/// [`MARGIN_ANGLE_GAIN`]) beside the paper's — its column runs on the design with
/// `[mpc] q_scale` = [`MARGIN_ANGLE_Q_SCALE`] ([`margin_tables`]).
fn margin_variants(study: &Study) -> Result<Vec<Variant>, CliError> {
    let angle = crate::ControlOverrides {
        lie: Some(excite_control::fbl::LieSource::Exact),
        output: Some((
            excite_control::fbl::FblOutput::SpeedAngle,
            MARGIN_ANGLE_GAIN,
        )),
        ..Default::default()
    };
    [
        (ControllerKind::Avr, Default::default()),
        (ControllerKind::Pss, Default::default()),
        (ControllerKind::Lqr, Default::default()),
        (ControllerKind::Mpc, Default::default()),
        (ControllerKind::Cmpc, Default::default()),
        (ControllerKind::Mpc, angle),
    ]
    .iter()
    .map(|(k, ov)| study.variant(*k, ov))
    .collect()
}

/// The CCT tables of every line midpoint of each study at 5 and 10 s (quick: three
/// locations at 5 s), per study in `studies` order (with the design's name where it is
/// not the report's own). Every (study, fault, controller) is one task of one parallel
/// pass, its horizons searched together ([`Study::cct_horizons`]: they share their
/// runs).
fn margin_tables(
    studies: &[(&Study, Option<String>)],
    quick: bool,
) -> Result<Vec<rep::MarginTable>, CliError> {
    use crate::margins::{CctSpec, sweep};
    use rayon::prelude::*;
    let horizons: &[f64] = if quick { &[5.0] } else { &[5.0, 10.0] };
    // Per study: its faults, its variants and the study each variant runs on. The
    // alternative output's column has its gains from the design with the sweep's MPC
    // weight (one study per testbed, gains computed once), named with it (`…-q1000`);
    // a design that cannot take the weight (a full [mpc] q matrix) skips that column,
    // saying why.
    struct Plan<'a> {
        study: &'a Study,
        tuned: Result<Study, CliError>,
        faults: Vec<crate::FaultArg>,
        variants: Vec<Variant>,
    }
    let mut plans = Vec::new();
    for (study, _) in studies {
        let mut faults = sweep::faults(study, "all-lines")?;
        if quick {
            faults.truncate(3);
        }
        let tuned = crate::margins::design_space::design_at(
            &study.file,
            &[("mpc.q_scale".to_string(), MARGIN_ANGLE_Q_SCALE)],
        )
        .and_then(|f| Study::load(f, Some(study.system.options.kind)));
        plans.push(Plan {
            study,
            tuned,
            faults,
            variants: margin_variants(study)?,
        });
    }
    fn on<'a>(p: &'a Plan<'_>, v: &Variant) -> Result<&'a Study, CliError> {
        match v.output {
            excite_control::fbl::FblOutput::Speed => Ok(p.study),
            excite_control::fbl::FblOutput::SpeedAngle => p.tuned.as_ref().map_err(Clone::clone),
        }
    }
    let column = |v: &Variant| match v.output {
        excite_control::fbl::FblOutput::Speed => v.label(),
        excite_control::fbl::FblOutput::SpeedAngle => {
            format!("{}-q{MARGIN_ANGLE_Q_SCALE}", v.label())
        }
    };
    let tasks: Vec<(usize, usize, usize)> = plans
        .iter()
        .enumerate()
        .flat_map(|(s, p)| {
            (0..p.faults.len()).flat_map(move |f| (0..p.variants.len()).map(move |v| (s, f, v)))
        })
        .collect();
    // Per task, one cell per horizon.
    let cells: Vec<Vec<rep::MarginCell>> = tasks
        .par_iter()
        .map(|&(s, f, v)| {
            let p = &plans[s];
            let spec = CctSpec::new(p.faults[f].clone());
            match on(p, &p.variants[v]) {
                Ok(study) => study
                    .cct_horizons(&spec, horizons, &p.variants[v])
                    .iter()
                    .map(|r| match r {
                        Ok(r) => margin_cell(r),
                        Err(e) => rep::MarginCell::Skipped(e.to_string()),
                    })
                    .collect(),
                Err(e) => vec![rep::MarginCell::Skipped(e.to_string()); horizons.len()],
            }
        })
        .collect();
    let mut tables = Vec::new();
    let mut next = 0;
    for ((study, testbed), p) in studies.iter().zip(&plans) {
        let mine = &cells[next..next + p.faults.len() * p.variants.len()];
        next += mine.len();
        for (h, &horizon_s) in horizons.iter().enumerate() {
            let column_cells: Vec<rep::MarginCell> = mine.iter().map(|c| c[h].clone()).collect();
            tables.push(rep::MarginTable {
                testbed: testbed.clone(),
                criterion: criteria_words(study, &CctSpec::new(p.faults[0].clone())),
                horizon_s,
                locations: p.faults.iter().map(crate::margins::fault_name).collect(),
                controllers: p.variants.iter().map(column).collect(),
                cells: column_cells
                    .chunks(p.variants.len())
                    .map(<[_]>::to_vec)
                    .collect(),
            });
        }
    }
    Ok(tables)
}
