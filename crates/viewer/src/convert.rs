//! Records from the workbench's own results: a finished `excite-sim` run and an
//! `excite-design` gain design. (The simulator does not depend on this crate or on
//! Rerun; this crate depends on theirs.)

use std::borrow::Cow;
use std::ops::Range;

use excite_control::diagnostics::QpLog;
use excite_design::{LinearModel, LqrGains, MpcGains, closed_loop_poles};
use excite_sim::{
    EventKind, EventMark, MachineModel, PlantModel, RunSummary, SimResult, Simulation, Trajectory,
};

use crate::ViewerError;
use crate::record::{
    AngleReference, DesignRecord, EventLevel, EventRecord, LaguerreSeries, LineSeries,
    MachineSeries, Matrix, PolePoint, QpStepSeries, RunPlan, RunRecord,
};

/// The record of a finished run of `model` (the plant the run was simulated on: it gives
/// the inertia constants for the centre of inertia and each exciter's field limits).
///
/// Every series is borrowed from the trajectory except `delta`, which is made relative
/// to the centre of inertia, δ_k − δ_COI with δ_COI = Σ H_j δ_j / Σ H_j. Network events
/// become `INFO` entries, losses of synchronism `ERROR` entries, a failed integration
/// an `ERROR` entry at the last time reached. The summary is the run's one-line verdict
/// with a table of the per-machine metrics.
pub fn run_record<'a>(
    model: &PlantModel,
    result: &'a SimResult,
) -> Result<RunRecord<'a>, ViewerError> {
    let s = &result.summary;
    final_block(model, result, &s.case, &s.controller, 0, 0)?.ok_or_else(|| ViewerError::Length {
        field: format!("run {}/{}: t", s.case, s.controller),
        against: "at least one row".into(),
        expected: 1,
        got: 0,
    })
}

/// The last block of a run whose rows before `rows_from` and events before `events_from`
/// were logged already ([`crate::stream`]): the remaining rows and events, the
/// integration-failure entry if any, and the summary, as `case`/`controller`. `None` if
/// no row is left (nothing to carry the summary).
pub(crate) fn final_block<'a>(
    model: &PlantModel,
    result: &'a SimResult,
    case: &str,
    controller: &str,
    rows_from: usize,
    events_from: usize,
) -> Result<Option<RunRecord<'a>>, ViewerError> {
    let traj = &result.trajectory;
    if rows_from >= traj.len() {
        return Ok(None);
    }
    let s = &result.summary;
    let mut r = rows_record(
        model,
        traj,
        rows_from..traj.len(),
        traj.events.get(events_from..).unwrap_or(&[]),
        case,
        controller,
    )?;
    if let Some((t, why)) = s.failure() {
        r.events.push(EventRecord {
            t,
            level: EventLevel::Error,
            text: format!("integration failed: {why}"),
        });
    }
    r.summary = Some(summary_markdown(s));
    Ok(Some(r))
}

/// Rows `rows` of `traj` (a trajectory of `model`, whole or a block) with `events`, as
/// the record of `case`/`controller`: series borrowed, δ relative to the centre of
/// inertia (row by row, so a block converts as the whole would), no summary.
pub(crate) fn rows_record<'a>(
    model: &PlantModel,
    traj: &'a Trajectory,
    rows: Range<usize>,
    events: &[EventMark],
    case: &str,
    controller: &str,
) -> Result<RunRecord<'a>, ViewerError> {
    let n_m = model.n_machines();
    if traj.machines.len() != n_m {
        return Err(ViewerError::Length {
            field: format!("run {case}/{controller}: machines"),
            against: "the plant model's machines".into(),
            expected: n_m,
            got: traj.machines.len(),
        });
    }
    let h: Vec<f64> = (0..n_m).map(|k| model.machine(k).data().h).collect();
    let coi = excite_sim::metrics::coi_series(traj, &h, rows.clone());
    let r = || rows.clone();
    let machines = traj
        .machines
        .iter()
        .map(|m| MachineSeries {
            name: m.name.clone(),
            delta: Cow::Owned(m.delta[r()].iter().zip(&coi).map(|(d, c)| d - c).collect()),
            dw: Cow::Borrowed(&m.dw[r()]),
            vt: Cow::Borrowed(&m.vt[r()]),
            efd: Cow::Borrowed(&m.efd[r()]),
            vc: Cow::Borrowed(&m.vc[r()]),
            pe: Cow::Borrowed(&m.pe[r()]),
        })
        .collect();
    let lines = traj
        .lines
        .iter()
        .map(|l| LineSeries {
            from: l.from,
            to: l.to,
            p_mw: Cow::Borrowed(&l.p_mw[r()]),
        })
        .collect();
    let events = events
        .iter()
        .map(|e| EventRecord {
            t: e.t,
            level: match e.kind {
                EventKind::Network => EventLevel::Info,
                EventKind::LossOfSynchronism => EventLevel::Error,
            },
            text: e.label.clone(),
        })
        .collect();
    let local_stability = local_stability(traj, &rows);
    Ok(RunRecord {
        case: case.into(),
        controller: controller.into(),
        t: Cow::Borrowed(&traj.t[rows]),
        angle_reference: AngleReference::CentreOfInertia,
        efd_limits: efd_limits(model, &traj.machines, case, controller)?,
        machines,
        lines,
        events,
        qp: Vec::new(),
        summary: None,
        local_stability,
    })
}

/// The local-stability samples of rows `rows` (local indices) of `traj`.
fn local_stability(traj: &Trajectory, rows: &Range<usize>) -> Vec<crate::LocalStabilityRecord> {
    let run_rows = traj.first_row + rows.start..traj.first_row + rows.end;
    traj.local_stability
        .iter()
        .flatten()
        .filter(|s| run_rows.contains(&s.row))
        .map(|s| crate::LocalStabilityRecord {
            t: s.t,
            max_re: s.max_re,
            text: format!(
                "max Re λ = {:.4} ± {:.4}j 1/s; {}",
                s.max_re,
                s.im,
                s.participation
                    .iter()
                    .map(|(n, p)| format!("{n} {p:.2}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })
        .collect()
}

/// The field limits of every exciter of `model` (one pair: the simulator has one limit
/// setting; None without exciters).
fn efd_limits(
    model: &PlantModel,
    machines: &[excite_sim::MachineSeries],
    case: &str,
    controller: &str,
) -> Result<Option<(f64, f64)>, ViewerError> {
    let mut limits: Option<(f64, f64)> = None;
    for (k, m) in machines.iter().enumerate() {
        if let Some(e) = model.first_order_field(k) {
            let lim = (e.efd_min, e.efd_max);
            match limits {
                None => limits = Some(lim),
                Some(first) if first != lim => {
                    return Err(ViewerError::InvalidLimits {
                        field: format!(
                            "run {case}/{controller}: {} has field limits different from the \
                             other exciters' [{}, {}] (one pair of limit lines per run)",
                            m.name, first.0, first.1
                        ),
                        min: lim.0,
                        max: lim.1,
                    });
                }
                Some(_) => {}
            }
        }
    }
    Ok(limits)
}

/// The plan of a run of `sim` labelled `controller` (a path part) on the case `case`,
/// before it runs: what [`run_record`] will lay out for it — every machine (δ relative
/// to the centre of inertia), the field-limit lines if any machine has an exciter, the
/// monitored lines, events if the scenario switches the network, and a summary. QP
/// diagnostics depend on the run (see [`qp_series`]) and are not planned.
pub fn run_plan(sim: &Simulation, case: &str, controller: &str) -> RunPlan {
    let model = sim.model();
    RunPlan {
        case: case.into(),
        controller: controller.into(),
        angle_reference: AngleReference::CentreOfInertia,
        machines: model.machine_names(),
        efd_limits: (0..model.n_machines()).any(|k| model.first_order_field(k).is_some()),
        lines: model.phases()[0]
            .lines
            .iter()
            .map(|l| (l.from, l.to))
            .collect(),
        qp_machines: Vec::new(),
        events: !sim.switches().is_empty(),
        summary: true,
    }
}

/// The per-instant QP records of a sampled MPC (`Controller::qp_log`) as QP series:
/// solve time µs → s, `fallback` where the method is `fallback` (the clipped analytic
/// law replaced the QP). Iterations, active rows and slack as recorded (0 at instants
/// without a QP: guard). Machines whose every instant used the analytic law or the guard
/// (the sampled unconstrained MPC) have no QP diagnostics and are left out.
pub fn qp_series(logs: &[QpLog]) -> Vec<QpStepSeries<'_>> {
    logs.iter()
        .filter(|l| l.method.iter().any(|m| m.is_qp()))
        .map(|l| QpStepSeries {
            machine: l.name.clone(),
            t: Cow::Borrowed(&l.t),
            solve_time_s: Cow::Owned(l.solve_us.iter().map(|us| us * 1e-6).collect()),
            iterations: Cow::Borrowed(&l.iterations),
            active: Cow::Borrowed(&l.active),
            slack: Cow::Borrowed(&l.slack),
            fallback: Cow::Owned(
                l.method
                    .iter()
                    .map(|m| *m == excite_control::diagnostics::InstantMethod::Fallback)
                    .collect(),
            ),
            // The prediction made one instant earlier, at the instant it is for.
            efd_pred: Cow::Owned(
                std::iter::once(f64::NAN)
                    .chain(l.efd_pred[0].iter().copied())
                    .take(l.t.len())
                    .collect(),
            ),
        })
        .collect()
}

/// The run summary as markdown: the verdict line and the per-machine metrics.
pub fn summary_markdown(s: &RunSummary) -> String {
    let mut md = format!(
        "## {} / {}\n\n{}\n\nIntegrator: {}.\n\n",
        s.case,
        s.controller,
        s.one_line(),
        s.integrator
    );
    md.push_str(
        "| machine | max \\|δ−δ_COI\\| [°] | max swing [°] | peak \\|Δω\\| [rad/s] | settling [s] | min Vt [pu] | field held [s] | at field limit [s] | ∫Vc² dt [pu²·s] |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|",
    );
    for m in &s.machines {
        md.push_str(&format!(
            "\n| {} | {:.2} | {:.2} | {:.4} | {} | {:.4} | {:.3} | {:.3} | {:.4e} |",
            m.name,
            m.max_rel_angle_rad.to_degrees(),
            m.max_swing_rad.to_degrees(),
            m.peak_dw,
            m.settling_time_s
                .map_or("not settled".to_string(), |t| format!("{t:.2}")),
            m.min_vt,
            m.time_at_field_limit_s,
            m.time_near_field_limit_s,
            m.vc_sq_integral
        ));
    }
    md.push('\n');
    md
}

fn poles_of(
    design: &str,
    what: &str,
    a: &nalgebra::DMatrix<f64>,
    b: &nalgebra::DMatrix<f64>,
    k: &nalgebra::DMatrix<f64>,
) -> Result<Vec<PolePoint>, ViewerError> {
    closed_loop_poles(a, b, k)
        .map(|p| p.iter().map(|p| PolePoint { re: p.re, im: p.im }).collect())
        .map_err(|e| ViewerError::Design {
            design: design.into(),
            reason: format!("{what}: {e}"),
        })
}

/// The design record of a Laguerre CT-MPC and an LQR design of `model`: the gains, Ω, Ψ,
/// the closed-loop poles of A − B K_mpc (augmented model) and of Am − Bm K_lqr, and each
/// input's Laguerre functions l_i(τ) = (e^{Ap τ} L(0))_i at `n_tau` ≥ 2 evenly spaced
/// τ ∈ [0, Tp].
pub fn design_record(
    name: &str,
    model: &LinearModel,
    mpc: &MpcGains,
    lqr: &LqrGains,
    n_tau: usize,
) -> Result<DesignRecord, ViewerError> {
    let err = |reason: String| ViewerError::Design {
        design: name.into(),
        reason,
    };
    if n_tau < 2 {
        return Err(err(format!(
            "n_tau = {n_tau}: at least 2 samples of τ are needed"
        )));
    }
    let poles_mpc = poles_of(name, "MPC poles", &mpc.a, &mpc.b, &mpc.k_mpc)?;
    let poles_lqr = poles_of(name, "LQR poles", &model.am, &model.bm, &lqr.k)?;
    let tau: Vec<f64> = (0..n_tau)
        .map(|k| mpc.tp * k as f64 / (n_tau - 1) as f64)
        .collect();
    let mut laguerre = Vec::with_capacity(mpc.bases.len());
    for (input, basis) in mpc.bases.iter().enumerate() {
        let mut l = vec![Vec::with_capacity(n_tau); basis.n];
        for &t in &tau {
            let v = basis
                .l(t)
                .map_err(|e| err(format!("Laguerre functions of input {}: {e}", input + 1)))?;
            for (row, x) in l.iter_mut().zip(v.iter()) {
                row.push(*x);
            }
        }
        laguerre.push(LaguerreSeries {
            p: basis.p,
            tau: tau.clone(),
            l,
        });
    }
    Ok(DesignRecord {
        name: name.into(),
        k_mpc: Matrix::from_dmatrix(&mpc.k_mpc),
        k_lqr: Matrix::from_dmatrix(&lqr.k),
        omega: Matrix::from_dmatrix(&mpc.omega),
        psi: Matrix::from_dmatrix(&mpc.psi),
        poles_mpc,
        poles_lqr,
        laguerre,
        tp: mpc.tp,
        notes: None,
    })
}
