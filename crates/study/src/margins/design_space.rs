//! Design-space sweeps: the same margins over a grid of controller parameters.
//!
//! A grid `mpc.p=0.5,1,1.5,3;mpc.tp=2,4,8;cmpc.n_points=5,10` names keys of the design
//! file (`section.key`) and their values; every combination is a design point (in the
//! order given, the last key fastest). A point's design file is the original one with
//! those keys replaced — a key holding a list (such as `mpc.p = [1.5]`) gets the value
//! in every entry — and goes through the same parser and validation as a file, so a
//! bad value is refused with its key. The gains are recomputed per point.
//!
//! Per point and controller: the CCT of every fault (and their mean and minimum over
//! the faults that have one), the control effort — ∫Vc² dt summed over the controlled
//! machines, averaged over the design's cases — and the QP time per run (constrained
//! MPC). A row is Pareto-optimal when no other row of the same controller has a CCT
//! at least as long and an effort at most as large, one of them strictly.
//!
//! [`design_sweep_into`] runs a grid into a folder the way a contingency sweep does
//! (`super::sweep`): the grid's size is checked against a point budget before any
//! point (the refusal states the simulations it would take and their time, one run
//! measured), each finished point is written at once to `DIR/points/<i>.json`, and a
//! rerun of the same grid (`DIR/design_spec.json`: the grid, the search and the content
//! [`Identity`] of the design and its data) skips the finished points; every point file
//! read back is validated.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use excite_control::FblDiagnosticsExt as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::identity::{self, Identity};
use super::sweep::{Layout, claim_folder};
use super::{CctSpec, fault_name};
use crate::design_file::DesignFile;
use crate::{ControllerKind, Error, FaultArg, Job, Outcome, ScenarioOverrides, Study};

/// One axis of the grid: a design-file key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// `section.key`, e.g. `mpc.p`.
    pub key: String,
    pub values: Vec<f64>,
}

/// Parse `k1=v,v;k2=v,…`.
pub fn parse_grid(s: &str) -> Result<Vec<Axis>, String> {
    let mut axes: Vec<Axis> = Vec::new();
    for part in s.split(';').map(str::trim).filter(|p| !p.is_empty()) {
        let bad = || format!("`{part}`: expected section.key=v1,v2,…");
        let (key, values) = part.split_once('=').ok_or_else(bad)?;
        let key = key.trim();
        if key.split('.').count() != 2 || key.split('.').any(str::is_empty) {
            return Err(bad());
        }
        let values = values
            .split(',')
            .map(|v| {
                let v = v.trim();
                match v.parse::<f64>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    _ if key == "control.output" => Err(format!(
                        "`{part}`: value `{v}` of `{key}` is not a finite number — the grid's \
                         axes are numeric keys; sweep the output through control.angle_gain \
                         (0 = the speed output) with --set control.output=speed_angle \
                         --set control.lie=exact"
                    )),
                    _ => Err(format!(
                        "`{part}`: value `{v}` of `{key}` is not a finite number — the grid's \
                         axes are numeric keys (e.g. mpc.tp, lqr.r); other choices are set in \
                         the design file"
                    )),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        if axes.iter().any(|a| a.key == key) {
            return Err(format!("`{key}` appears twice in the grid"));
        }
        axes.push(Axis {
            key: key.into(),
            values,
        });
    }
    if axes.is_empty() {
        return Err("--design: no key given".into());
    }
    Ok(axes)
}

/// Every combination of the axes' values (the last axis fastest).
pub fn points(axes: &[Axis]) -> Vec<Vec<(String, f64)>> {
    let mut out = vec![Vec::new()];
    for a in axes {
        out = out
            .into_iter()
            .flat_map(|p: Vec<(String, f64)>| {
                a.values.iter().map(move |&v| {
                    let mut q = p.clone();
                    q.push((a.key.clone(), v));
                    q
                })
            })
            .collect();
    }
    out
}

/// The design file with the point's keys replaced (see the module documentation).
pub fn design_at(file: &DesignFile, point: &[(String, f64)]) -> Result<DesignFile, Error> {
    let mut doc = file.effective_table()?;
    for (key, v) in point {
        let (section, name) = key.split_once('.').expect("checked by parse_grid");
        let table = doc
            .get_mut(section)
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| {
                Error::Input(format!(
                    "--design {key}: the design has no [{section}] section"
                ))
            })?;
        let value = |old: Option<&toml::Value>| -> toml::Value {
            let int = matches!(old, Some(toml::Value::Integer(_)));
            if int && v.fract() == 0.0 {
                toml::Value::Integer(*v as i64)
            } else {
                toml::Value::Float(*v)
            }
        };
        let new = match table.get(name) {
            Some(toml::Value::Array(a)) => {
                toml::Value::Array(a.iter().map(|x| value(Some(x))).collect())
            }
            old => value(old),
        };
        table.insert(name.into(), new);
    }
    let spec = toml::Value::Table(doc)
        .try_into()
        .map_err(|e: toml::de::Error| Error::Input(format!("--design {}: {e}", describe(point))))?;
    let out = DesignFile {
        path: file.path.clone(),
        dir: file.dir.clone(),
        spec,
        origin: file.origin.clone(),
        settings: file.settings.clone(),
    };
    out.validate()
        .map_err(|e| Error::Input(format!("--design {}: {e}", describe(point))))?;
    Ok(out)
}

/// `mpc.p=1.5, mpc.tp=4`.
pub fn describe(point: &[(String, f64)]) -> String {
    point
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One controller at one design point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignRow {
    pub point: usize,
    pub design: String,
    pub controller: String,
    /// CCT per fault [s] (None: no CCT: stable or unstable throughout, non-monotone).
    pub cct_s: Vec<Option<f64>>,
    pub cct_mean_s: Option<f64>,
    pub cct_min_s: Option<f64>,
    /// ∫Vc² dt over the controlled machines, mean over the design's cases [pu²·s].
    pub effort: f64,
    /// Wall time in the QP per run, mean over the cases [ms] (constrained MPC).
    pub qp_ms: Option<f64>,
    pub pareto: bool,
}

/// The sweep's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignSweep {
    pub faults: Vec<String>,
    pub criterion: String,
    pub limit_deg: f64,
    pub horizon_s: f64,
    pub rows: Vec<DesignRow>,
}

/// The rows of design point `i` (`p`): per controller, the CCT of every fault, the
/// effort over the design's cases and the QP time.
fn point_rows(
    study: &Study,
    i: usize,
    p: &[(String, f64)],
    kinds: &[ControllerKind],
    faults: &[FaultArg],
    base: &CctSpec,
) -> Result<Vec<DesignRow>, Error> {
    let file = design_at(&study.file, p)?;
    let s = Study::load(file, Some(study.system.options.kind))?;
    let mut rows = Vec::new();
    for &k in kinds {
        let v = s.variant(k, &Default::default())?;
        let mut cct = Vec::new();
        for f in faults {
            let spec = CctSpec {
                fault: f.clone(),
                ..base.clone()
            };
            cct.push(s.cct(&spec, &v, false)?.cct_s);
        }
        let found: Vec<f64> = cct.iter().flatten().copied().collect();
        let (mut effort, mut qp, mut n) = (0.0, 0.0, 0usize);
        for case in s.case_names() {
            let job = Job {
                scenario: s.scenario(Some(&case), &ScenarioOverrides::default())?,
                variant: v.clone(),
            };
            if let Outcome::Done(run) = s.execute(&job, None)?.outcome {
                let sum = &run.result.summary;
                effort += sum.machines.iter().map(|m| m.vc_sq_integral).sum::<f64>();
                qp += sum
                    .controller_diagnostics
                    .qp()
                    .map_or(0.0, |q| q.qp_total_ms);
                n += 1;
            }
        }
        let n = n.max(1) as f64;
        rows.push(DesignRow {
            point: i,
            design: describe(p),
            controller: v.label(),
            cct_mean_s: mean(&found),
            cct_min_s: found.iter().copied().reduce(f64::min),
            cct_s: cct,
            effort: effort / n,
            qp_ms: (k == ControllerKind::Cmpc).then_some(qp / n),
            pareto: false,
        });
    }
    Ok(rows)
}

fn mean(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

/// Run the design-space sweep (points in parallel), in memory.
pub fn design_sweep(
    study: &Study,
    axes: &[Axis],
    kinds: &[ControllerKind],
    faults: &[FaultArg],
    base: &CctSpec,
) -> Result<DesignSweep, Error> {
    base.validate()?;
    let pts = points(axes);
    let per_point: Vec<Result<Vec<DesignRow>, Error>> = pts
        .par_iter()
        .enumerate()
        .map(|(i, p)| point_rows(study, i, p, kinds, faults, base))
        .collect();
    let mut rows = Vec::new();
    for r in per_point {
        rows.extend(r?);
    }
    Ok(finish(faults, base, rows))
}

fn finish(faults: &[FaultArg], base: &CctSpec, mut rows: Vec<DesignRow>) -> DesignSweep {
    mark_pareto(&mut rows);
    DesignSweep {
        faults: faults.iter().map(fault_name).collect(),
        criterion: base.criterion.as_str().into(),
        limit_deg: base.limit_deg,
        horizon_s: base.horizon_s,
        rows,
    }
}

/// The number of points of a grid (saturating: a grid too large to count is too large).
pub fn n_points(axes: &[Axis]) -> u64 {
    axes.iter()
        .fold(1u64, |n, a| n.saturating_mul(a.values.len() as u64))
}

/// What a grid costs: points, rows and simulations (each CCT search counted at the
/// runs of its scan and bisection, each case one run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPlan {
    pub points: u64,
    pub rows: u64,
    pub simulations: u64,
    /// Runs of one CCT search (scan and bisection).
    pub runs_per_cct: u64,
}

/// The plan of `axes` × `kinds` over `faults` and the design's cases.
pub fn plan(
    study: &Study,
    axes: &[Axis],
    kinds: &[ControllerKind],
    faults: &[FaultArg],
    base: &CctSpec,
) -> GridPlan {
    let s = &base.search;
    let step = (s.d_max - s.d_min) / (s.scan_points.max(2) - 1) as f64;
    let bisect = (step / s.tol).log2().ceil().max(0.0) as u64;
    let runs_per_cct = s.scan_points as u64 + bisect;
    let points = n_points(axes);
    let rows = points.saturating_mul(kinds.len() as u64);
    let per_row = (faults.len() as u64)
        .saturating_mul(runs_per_cct)
        .saturating_add(study.case_names().len() as u64);
    GridPlan {
        points,
        rows,
        simulations: rows.saturating_mul(per_row),
        runs_per_cct,
    }
}

/// What `design_sweep_into` options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridOptions {
    /// The most points accepted (`--max-points`).
    pub max_points: u64,
    /// Discard the folder's finished points first (`--force`).
    pub force: bool,
}

/// What a design grid is: stored as `DIR/design_spec.json`, compared on a rerun.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridSpec {
    pub design: String,
    pub machine_model: String,
    /// `key=v1,v2,…` per axis, in order.
    pub grid: Vec<String>,
    pub controllers: Vec<String>,
    pub faults: Vec<String>,
    pub criterion: String,
    /// The stability criteria the searches judge (`--criteria`, or the design's).
    #[serde(default)]
    pub criteria: Vec<String>,
    pub limit_deg: f64,
    pub horizon_s: f64,
    pub t_fault_s: f64,
    pub d_min_s: f64,
    pub d_max_s: f64,
    pub tol_s: f64,
    pub scan_points: usize,
    pub identity: Identity,
}

/// One finished point (`DIR/points/<i>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointFile {
    pub point: usize,
    pub design: String,
    pub rows: Vec<DesignRow>,
}

const GRID: Layout = Layout {
    spec_file: "design_spec.json",
    items: "points",
    tables: &["design.csv", "design.json", "design_pareto.svg"],
    what: "design grid",
};

/// Largest point file read back [bytes].
pub const POINT_BYTES_MAX: u64 = 1 << 20;

/// Progress of a grid: points finished (of all), and the last one.
#[derive(Debug, Clone, Copy)]
pub struct GridProgress<'a> {
    pub done: usize,
    pub total: usize,
    /// Points computed by this call so far (the ETA's rate).
    pub computed: usize,
    pub line: &'a str,
}

/// A grid run into a folder: the result over all its points, and how many this call
/// computed.
#[derive(Debug, Clone, PartialEq)]
pub struct GridResult {
    pub sweep: DesignSweep,
    pub plan: GridPlan,
    pub computed: usize,
}

/// Check `f`, read back from `path` as point `i`, against the grid.
fn check_point(
    path: &Path,
    i: usize,
    f: &PointFile,
    pts: &[Vec<(String, f64)>],
    spec: &GridSpec,
) -> Result<(), Error> {
    let bad = |m: String| {
        Err(Error::Input(format!(
            "{}: {m}; the point is not a result of this grid (remove it to compute it again, \
             or use --force)",
            path.display()
        )))
    };
    if i >= pts.len() {
        return bad(format!(
            "point {i} is beyond the grid's {} points",
            pts.len()
        ));
    }
    let design = describe(&pts[i]);
    if f.point != i {
        return bad(format!("point {}: the file is point {i}", f.point));
    }
    if f.design != design {
        return bad(format!(
            "design `{}`: point {i} of the grid is `{design}`",
            f.design
        ));
    }
    if f.rows.len() != spec.controllers.len() {
        return bad(format!(
            "{} rows for the grid's {} controllers",
            f.rows.len(),
            spec.controllers.len()
        ));
    }
    for r in &f.rows {
        if r.point != i || r.design != design {
            return bad(format!("a row of point {} (`{}`)", r.point, r.design));
        }
        if r.cct_s.len() != spec.faults.len() {
            return bad(format!(
                "{} CCTs for the grid's {} faults",
                r.cct_s.len(),
                spec.faults.len()
            ));
        }
        for c in r.cct_s.iter().flatten() {
            if !(c.is_finite() && *c >= spec.d_min_s && *c <= spec.d_max_s) {
                return bad(format!(
                    "cct_s = {c} s: outside the searched durations [{}, {}] s",
                    spec.d_min_s, spec.d_max_s
                ));
            }
        }
        let found: Vec<f64> = r.cct_s.iter().flatten().copied().collect();
        if r.cct_mean_s != mean(&found) || r.cct_min_s != found.iter().copied().reduce(f64::min) {
            return bad("cct_mean_s or cct_min_s disagrees with the row's CCTs".into());
        }
        if !(r.effort.is_finite() && r.effort >= 0.0) {
            return bad(format!("effort = {}: not a finite number ≥ 0", r.effort));
        }
        if let Some(q) = r.qp_ms
            && !(q.is_finite() && q >= 0.0)
        {
            return bad(format!("qp_ms = {q}: not a finite number ≥ 0"));
        }
    }
    Ok(())
}

/// The finished points of `dir`, validated.
fn read_points(
    dir: &Path,
    pts: &[Vec<(String, f64)>],
    spec: &GridSpec,
) -> Result<Vec<PointFile>, Error> {
    let points = identity::read_numbered(
        &dir.join(GRID.items),
        pts.len(),
        ("point", "the grid", "a design-grid point"),
        POINT_BYTES_MAX,
        |p, i, f: &PointFile| check_point(p, i, f, pts, spec),
    )?;
    Ok(points.into_iter().map(|(_, f)| f).collect())
}

/// Refuse a grid beyond `max_points`, stating what it would take: its simulations and,
/// from one run of the first fault measured here (case runs scaled by their length),
/// their time on the current pool.
fn check_budget(
    study: &Study,
    plan: &GridPlan,
    kinds: &[ControllerKind],
    faults: &[FaultArg],
    base: &CctSpec,
    max_points: u64,
) -> Result<(), Error> {
    if plan.points <= max_points {
        return Ok(());
    }
    let measured = (|| {
        let v = study.variant(*kinds.first()?, &Default::default()).ok()?;
        let spec = CctSpec {
            fault: faults.first()?.clone(),
            ..base.clone()
        };
        let t0 = std::time::Instant::now();
        study.fault_is_stable(&spec, &v, base.search.d_min).ok()?;
        Some(t0.elapsed().as_secs_f64())
    })();
    let threads = rayon::current_num_threads().max(1) as f64;
    // A case run lasts t_end, a fault run t_fault + horizon: weighted by that ratio.
    let case_weight = study.t_end / (base.t_fault + base.horizon_s);
    let per_row = (faults.len() as u64 * plan.runs_per_cct) as f64
        + study.case_names().len() as f64 * case_weight;
    let time = match measured {
        Some(t) => {
            let total = t * plan.rows as f64 * per_row / threads;
            format!(
                ", about {} on {threads} threads at the {:.1} ms one fault run takes here",
                human_time(total),
                t * 1e3
            )
        }
        None => String::new(),
    };
    Err(Error::Input(format!(
        "--design: the grid has {} points × {} controller(s) = {} rows, about {} simulations \
         ({} fault(s) × ~{} runs per CCT search + {} case run(s) per row){time}; the budget \
         is --max-points {max_points}: narrow the grid, split it over several folders, or \
         raise --max-points",
        plan.points,
        kinds.len(),
        plan.rows,
        plan.simulations,
        faults.len(),
        plan.runs_per_cct,
        study.case_names().len(),
    )))
}

/// `42 s`, `12 min`, `3.5 h`, `2.1 days`.
pub fn human_time(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86_400.0)
    }
}

/// Run (or resume) the grid into `dir` (see the module documentation): the budget
/// first, then the points not yet in `DIR/points` on the current pool, each written as
/// it finishes; the result holds every point of the folder.
#[allow(clippy::too_many_arguments)]
pub fn design_sweep_into(
    study: &Study,
    axes: &[Axis],
    kinds: &[ControllerKind],
    faults: &[FaultArg],
    base: &CctSpec,
    dir: &Path,
    opts: GridOptions,
    progress: &(dyn Fn(GridProgress<'_>) + Sync),
) -> Result<GridResult, Error> {
    base.validate()?;
    if faults.is_empty() || kinds.is_empty() {
        return Err(Error::Input(
            "the grid has no row (no fault or no controller)".into(),
        ));
    }
    let plan = plan(study, axes, kinds, faults, base);
    check_budget(study, &plan, kinds, faults, base, opts.max_points)?;
    let pts = points(axes);
    let variants = kinds
        .iter()
        .map(|&k| study.variant(k, &Default::default()))
        .collect::<Result<Vec<_>, _>>()?;
    let spec = GridSpec {
        design: study.file.spec.name.clone(),
        machine_model: study.system.options.kind.as_str().to_string(),
        grid: axes
            .iter()
            .map(|a| {
                format!(
                    "{}={}",
                    a.key,
                    a.values
                        .iter()
                        .map(f64::to_string)
                        .collect::<Vec<_>>()
                        .join(",")
                )
            })
            .collect(),
        controllers: variants.iter().map(crate::Variant::label).collect(),
        faults: faults.iter().map(fault_name).collect(),
        criterion: base.criterion.as_str().into(),
        criteria: study
            .cct_criteria(base)
            .into_iter()
            .map(String::from)
            .collect(),
        limit_deg: base.limit_deg,
        horizon_s: base.horizon_s,
        t_fault_s: base.t_fault,
        d_min_s: base.search.d_min,
        d_max_s: base.search.d_max,
        tol_s: base.search.tol,
        scan_points: base.search.scan_points,
        identity: Identity::of(study, &variants)?,
    };
    let json = serde_json::to_value(&spec).expect("the spec serializes");
    claim_folder(dir, &GRID, &json, Some(study), opts.force)?;
    let finished = read_points(dir, &pts, &spec)?;
    let todo: Vec<usize> = (0..pts.len())
        .filter(|i| !finished.iter().any(|f| f.point == *i))
        .collect();
    let done = AtomicUsize::new(pts.len() - todo.len());
    let computed = AtomicUsize::new(0);
    let results: Vec<Result<(), Error>> = todo
        .par_iter()
        .map(|&i| {
            let rows = point_rows(study, i, &pts[i], kinds, faults, base)?;
            let f = PointFile {
                point: i,
                design: describe(&pts[i]),
                rows,
            };
            let path = dir.join(GRID.items).join(format!("{i}.json"));
            excite_report::write_atomic(
                &path,
                serde_json::to_string_pretty(&f)
                    .expect("a point serializes")
                    .as_bytes(),
            )
            .map_err(|e| Error::Runtime(format!("{}: {e}", path.display())))?;
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            let c = computed.fetch_add(1, Ordering::Relaxed) + 1;
            let line = f
                .rows
                .iter()
                .map(|r| {
                    format!(
                        "{}: mean CCT {}",
                        r.controller,
                        r.cct_mean_s
                            .map_or("—".into(), |c| format!("{:.1} ms", c * 1e3))
                    )
                })
                .collect::<Vec<_>>()
                .join(", ");
            progress(GridProgress {
                done: n,
                total: pts.len(),
                computed: c,
                line: &format!("[{}] {line}", f.design),
            });
            Ok(())
        })
        .collect();
    let computed = results.len();
    for r in results {
        r?;
    }
    let rows = read_points(dir, &pts, &spec)?
        .into_iter()
        .flat_map(|f| f.rows)
        .collect();
    Ok(GridResult {
        sweep: finish(faults, base, rows),
        plan,
        computed,
    })
}

/// Mark the rows no other row of the same controller dominates (longer or equal mean
/// CCT with less or equal effort, one strictly).
pub fn mark_pareto(rows: &mut [DesignRow]) {
    let key = |r: &DesignRow| r.cct_mean_s.map(|c| (c, r.effort));
    let flags: Vec<bool> = rows
        .iter()
        .map(|r| {
            let Some((c, e)) = key(r) else { return false };
            !rows.iter().any(|o| {
                o.controller == r.controller
                    && key(o).is_some_and(|(oc, oe)| oc >= c && oe <= e && (oc > c || oe < e))
            })
        })
        .collect();
    for (r, f) in rows.iter_mut().zip(flags) {
        r.pareto = f;
    }
}

/// The rows as CSV.
pub fn csv(s: &DesignSweep) -> String {
    let mut out = String::from(
        "point,design,controller,cct_mean_s,cct_min_s,effort_pu2s,qp_ms,pareto,criterion,limit_deg,horizon_s\n",
    );
    let o = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
    for r in &s.rows {
        out.push_str(&format!(
            "{},\"{}\",{},{},{},{},{},{},{},{},{}\n",
            r.point,
            r.design,
            r.controller,
            o(r.cct_mean_s),
            o(r.cct_min_s),
            r.effort,
            o(r.qp_ms),
            r.pareto,
            s.criterion,
            s.limit_deg,
            s.horizon_s
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(c: &str, cct: Option<f64>, effort: f64) -> DesignRow {
        DesignRow {
            point: 0,
            design: String::new(),
            controller: c.into(),
            cct_s: vec![],
            cct_mean_s: cct,
            cct_min_s: cct,
            effort,
            qp_ms: None,
            pareto: false,
        }
    }

    #[test]
    fn grids_parse_and_expand_and_pareto_rows_are_marked() {
        let g = parse_grid("mpc.p=0.5,1; cmpc.n_points=5,10,20").unwrap();
        let p = points(&g);
        assert_eq!(p.len(), 6);
        assert_eq!(describe(&p[0]), "mpc.p=0.5, cmpc.n_points=5");
        assert_eq!(describe(&p[5]), "mpc.p=1, cmpc.n_points=20");
        for bad in ["", "p=1", "mpc.p", "mpc.p=a", "mpc.p=1;mpc.p=2", ".p=1"] {
            assert!(parse_grid(bad).is_err(), "{bad}");
        }
        // A string value is named as such, not answered with the syntax the argument has.
        let e = parse_grid("control.output=speed,speed_angle").unwrap_err();
        assert!(
            e.contains("control.angle_gain") && e.contains("0 = the speed output"),
            "{e}"
        );
        let e = parse_grid("control.lie=paper,exact").unwrap_err();
        assert!(
            e.contains("value `paper` of `control.lie` is not a finite number")
                && !e.contains("expected section.key"),
            "{e}"
        );
        let mut rows = vec![
            row("mpc", Some(0.15), 1.0),
            row("mpc", Some(0.14), 2.0), // dominated by the first
            row("mpc", Some(0.16), 3.0),
            row("lqr", Some(0.10), 9.0), // alone in its controller
            row("mpc", None, 0.5),
        ];
        mark_pareto(&mut rows);
        let flags: Vec<bool> = rows.iter().map(|r| r.pareto).collect();
        assert_eq!(flags, [true, false, true, true, false]);
    }
}
