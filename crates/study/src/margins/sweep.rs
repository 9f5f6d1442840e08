//! Contingency sweeps: the CCT of every fault location × controller variant, on all
//! cores, resumable, shardable and mergeable.
//!
//! A sweep is a list of cells in a deterministic order (faults in the order given, each
//! with every variant in the order given); cell `k` is `faults[k / m] × variants[k % m]`.
//! Every finished cell is written at once to `DIR/cells/<k>.json` (written to a
//! temporary file and renamed, so a cell file is whole or absent): an interrupted sweep
//! keeps its finished cells, and a rerun into the same folder skips them. `DIR/spec.json`
//! holds what the sweep is (design, faults, variants, criterion, horizon, search); a
//! rerun or a merge with a different spec is refused. With a shard `i/n` only the cells
//! with `k mod n = i` are computed; [`merge`] joins the cells of several folders of the
//! same spec into one table. `sweep.csv` and `sweep.json` are (re)written, atomically,
//! from the cell files after every run and merge.
//!
//! A cell whose fault cannot be simulated (e.g. opening the line islands a generator) is
//! recorded with its reason, not dropped.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{CctResult, CctSpec, fault_name};
use crate::{Error, FaultArg, Study, Variant};

/// `i/n`: this process computes the cells k with k mod n = i.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: expected i/n with 0 ≤ i < n (e.g. 0/4)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    fn has(&self, k: usize) -> bool {
        k % self.count == self.index
    }
}

/// What a sweep is: stored as `spec.json`, compared on resume and merge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    pub design: String,
    pub machine_model: String,
    pub faults: Vec<String>,
    pub controllers: Vec<String>,
    pub criterion: String,
    pub limit_deg: f64,
    pub horizon_s: f64,
    pub t_fault_s: f64,
    pub d_min_s: f64,
    pub d_max_s: f64,
    pub tol_s: f64,
}

/// One finished cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub index: usize,
    pub fault: String,
    pub controller: String,
    /// `found`, `stable_up_to_max`, `unstable_from_min`, `non_monotone`, or `skipped`.
    pub outcome: String,
    pub cct_s: Option<f64>,
    pub stable_s: Option<f64>,
    pub unstable_s: Option<f64>,
    pub runs: usize,
    /// Why a cell was skipped.
    pub reason: Option<String>,
}

impl Cell {
    fn from_result(index: usize, r: &CctResult) -> Self {
        Cell {
            index,
            fault: r.fault.clone(),
            controller: r.controller.clone(),
            outcome: r.outcome.to_string(),
            cct_s: r.cct_s,
            stable_s: r.stable_s,
            unstable_s: r.unstable_s,
            runs: r.runs,
            reason: None,
        }
    }
}

/// Progress of a sweep: cells finished (of those this shard computes) and one line.
#[derive(Debug, Clone, Copy)]
pub struct SweepProgress<'a> {
    pub done: usize,
    pub total: usize,
    pub line: &'a str,
}

/// The faults `all-buses` (a bolted fault at every bus), `all-lines` (at the middle of
/// every in-service branch, cleared by opening it) or a comma-separated list.
pub fn faults(study: &Study, what: &str) -> Result<Vec<FaultArg>, Error> {
    let net = &study.system.network;
    match what.trim() {
        "all-buses" => Ok(net.buses.iter().map(|b| FaultArg::Bus(b.id)).collect()),
        "all-lines" => Ok(net
            .branches
            .iter()
            .filter(|b| b.in_service)
            .map(|b| FaultArg::Line(b.from, b.to, 0.5))
            .collect()),
        // Listed faults name buses and branches of the design's network (a cell that
        // cannot be simulated is a finding; one that names no element is a typo).
        list => list
            .split(',')
            .map(|f| {
                let fault = f
                    .trim()
                    .parse::<FaultArg>()
                    .map_err(|e| Error::Input(format!("--faults: {e}")))?;
                let bus = |n: u32| net.buses.iter().any(|b| b.id == n);
                let branch = |a: u32, b: u32| {
                    net.branches
                        .iter()
                        .any(|x| (x.from, x.to) == (a, b) || (x.from, x.to) == (b, a))
                };
                match fault {
                    FaultArg::Bus(n) if !bus(n) => Err(Error::Input(format!(
                        "--faults `{}`: the network has no bus {n}",
                        f.trim()
                    ))),
                    FaultArg::Line(a, b, _) if !branch(a, b) => Err(Error::Input(format!(
                        "--faults `{}`: the network has no branch {a}-{b}",
                        f.trim()
                    ))),
                    _ => Ok(fault),
                }
            })
            .collect(),
    }
}

fn io(path: &Path, e: std::io::Error) -> Error {
    Error::Runtime(format!("{}: {e}", path.display()))
}

/// Write `text` to `path` whole or not at all ([`excite_report::write_atomic`]).
fn write_atomic(path: &Path, text: &str) -> Result<(), Error> {
    excite_report::write_atomic(path, text.as_bytes()).map_err(|e| io(path, e))
}

/// Check `DIR/spec.json` against `spec` (writing it for a new folder).
fn claim(dir: &Path, spec: &SweepSpec) -> Result<(), Error> {
    let path = dir.join("spec.json");
    // An unusable location is the choice of --out (bad input, as in `run` and `report`).
    let out_err = |e: std::io::Error| {
        Error::Input(format!(
            "--out {}: cannot write the sweep there: {e}",
            dir.display()
        ))
    };
    if dir.exists() && !dir.is_dir() {
        return Err(out_err(std::io::Error::other("exists and is not a folder")));
    }
    // A folder is a sweep's when it holds spec.json; any other must be new or empty, so
    // that `--out` never writes into (or later past) somebody else's files.
    if !path.exists() && dir.exists() {
        let mut entries = fs::read_dir(dir).map_err(|e| io(dir, e))?;
        if let Some(entry) = entries.next() {
            let name = entry.map_err(|e| io(dir, e))?.file_name();
            return Err(Error::Input(format!(
                "--out {}: the folder is not a sweep's (no spec.json) and not empty (it holds \
                 {}); use a new or empty folder",
                dir.display(),
                name.to_string_lossy()
            )));
        }
    }
    fs::create_dir_all(dir.join("cells")).map_err(out_err)?;
    match fs::read_to_string(&path) {
        Ok(text) => {
            let old: SweepSpec = serde_json::from_str(&text)
                .map_err(|e| Error::Input(format!("{}: not a sweep spec: {e}", path.display())))?;
            if &old != spec {
                return Err(Error::Input(format!(
                    "{}: the folder holds another sweep (its spec.json differs); use another --out",
                    dir.display()
                )));
            }
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => excite_report::write_atomic(
            &path,
            serde_json::to_string_pretty(spec)
                .expect("spec serializes")
                .as_bytes(),
        )
        .map_err(out_err),
        Err(e) => Err(io(&path, e)),
    }
}

/// The finished cells of a folder, by index.
fn read_cells(dir: &Path) -> Result<Vec<Cell>, Error> {
    let cells = dir.join("cells");
    let mut out = Vec::new();
    let entries = match fs::read_dir(&cells) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(io(&cells, e)),
    };
    for entry in entries {
        let p = entry.map_err(|e| io(&cells, e))?.path();
        if p.extension().and_then(|e| e.to_str()) != Some("json") {
            continue; // temporary files of an interrupted write
        }
        let text = fs::read_to_string(&p).map_err(|e| io(&p, e))?;
        let cell: Cell = serde_json::from_str(&text)
            .map_err(|e| Error::Input(format!("{}: not a sweep cell: {e}", p.display())))?;
        out.push(cell);
    }
    out.sort_by_key(|c| c.index);
    Ok(out)
}

/// Write `sweep.csv` and `sweep.json` from `cells`.
fn write_tables(dir: &Path, spec: &SweepSpec, cells: &[Cell]) -> Result<(), Error> {
    let mut csv = String::from(
        "index,fault,controller,outcome,cct_s,stable_s,unstable_s,runs,criterion,limit_deg,horizon_s,reason\n",
    );
    let num = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
    for c in cells {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            c.index,
            c.fault,
            c.controller,
            c.outcome,
            num(c.cct_s),
            num(c.stable_s),
            num(c.unstable_s),
            c.runs,
            spec.criterion,
            spec.limit_deg,
            spec.horizon_s,
            c.reason.as_deref().unwrap_or("").replace([',', '\n'], ";")
        ));
    }
    write_atomic(&dir.join("sweep.csv"), &csv)?;
    let doc = serde_json::json!({ "spec": spec, "cells": cells });
    write_atomic(
        &dir.join("sweep.json"),
        &serde_json::to_string_pretty(&doc).expect("json"),
    )
}

/// A sweep's result: its spec and cells (those of its shard, or all after a merge).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepResult {
    pub spec: SweepSpec,
    pub cells: Vec<Cell>,
    /// Cells computed by this call (the rest were found finished).
    pub computed: usize,
}

/// Run (or resume) the sweep of `faults` × `variants` into `dir` (see the module
/// documentation).
pub fn sweep(
    study: &Study,
    base: &CctSpec,
    faults: &[FaultArg],
    variants: &[Variant],
    shard: Shard,
    dir: &Path,
    progress: &(dyn Fn(SweepProgress<'_>) + Sync),
) -> Result<SweepResult, Error> {
    // The request's own errors (settings, budgets) before any cell: only what one
    // fault cannot do is a skipped cell.
    for v in variants {
        study.check_search(base, v)?;
    }
    if faults.is_empty() || variants.is_empty() {
        return Err(Error::Input(
            "the sweep has no cell (no fault or no controller)".into(),
        ));
    }
    let spec = SweepSpec {
        design: study.file.spec.name.clone(),
        machine_model: study.system.options.kind.as_str().to_string(),
        faults: faults.iter().map(fault_name).collect(),
        controllers: variants.iter().map(Variant::label).collect(),
        criterion: base.criterion.as_str().into(),
        limit_deg: base.limit_deg,
        horizon_s: base.horizon_s,
        t_fault_s: base.t_fault,
        d_min_s: base.search.d_min,
        d_max_s: base.search.d_max,
        tol_s: base.search.tol,
    };
    claim(dir, &spec)?;
    let finished = read_cells(dir)?;
    let m = variants.len();
    let todo: Vec<usize> = (0..faults.len() * m)
        .filter(|&k| shard.has(k) && !finished.iter().any(|c| c.index == k))
        .collect();
    let total = (0..faults.len() * m).filter(|&k| shard.has(k)).count();
    let done = AtomicUsize::new(total - todo.len());
    let results: Vec<Result<Cell, Error>> = todo
        .par_iter()
        .map(|&k| {
            let (fault, variant) = (&faults[k / m], &variants[k % m]);
            let spec = CctSpec {
                fault: fault.clone(),
                ..base.clone()
            };
            let cell = match study.cct(&spec, variant, false) {
                Ok(r) => Cell::from_result(k, &r),
                // A fault that cannot be simulated is a finding of the sweep.
                Err(e) => Cell {
                    index: k,
                    fault: fault_name(fault),
                    controller: variant.label(),
                    outcome: "skipped".into(),
                    cct_s: None,
                    stable_s: None,
                    unstable_s: None,
                    runs: 0,
                    reason: Some(e.to_string()),
                },
            };
            let path = dir.join("cells").join(format!("{k}.json"));
            write_atomic(&path, &serde_json::to_string_pretty(&cell).expect("json"))?;
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            let line = match cell.cct_s {
                Some(t) => format!("{} / {}: CCT {t:.4} s", cell.fault, cell.controller),
                None => format!("{} / {}: {}", cell.fault, cell.controller, cell.outcome),
            };
            progress(SweepProgress {
                done: n,
                total,
                line: &line,
            });
            Ok(cell)
        })
        .collect();
    let computed = results.len();
    for r in results {
        r?;
    }
    let cells: Vec<Cell> = read_cells(dir)?
        .into_iter()
        .filter(|c| shard.has(c.index))
        .collect();
    write_tables(dir, &spec, &cells)?;
    Ok(SweepResult {
        spec,
        cells,
        computed,
    })
}

/// Merge the cells of the sweep folders `dirs` (shards of one sweep: the same
/// spec.json) into `out`; a cell found twice must agree.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<SweepResult, Error> {
    // The merged folder is not one of its inputs (that would rewrite a shard in place).
    let same = |a: &Path, b: &Path| match (fs::canonicalize(a), fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if let Some(d) = dirs.iter().find(|d| same(d, out)) {
        return Err(Error::Input(format!(
            "--out {}: is one of the folders merged ({}); merge into a new folder",
            out.display(),
            d.display()
        )));
    }
    let mut spec: Option<SweepSpec> = None;
    let mut cells: Vec<Cell> = Vec::new();
    for d in dirs {
        let path = d.join("spec.json");
        let text = fs::read_to_string(&path)
            .map_err(|e| Error::Input(format!("{}: {e}", path.display())))?;
        let s: SweepSpec = serde_json::from_str(&text)
            .map_err(|e| Error::Input(format!("{}: not a sweep spec: {e}", path.display())))?;
        match &spec {
            Some(first) if first != &s => {
                return Err(Error::Input(format!(
                    "{}: another sweep than {} (spec.json differs)",
                    d.display(),
                    dirs[0].display()
                )));
            }
            _ => spec = Some(s),
        }
        for c in read_cells(d)? {
            match cells.iter().find(|x| x.index == c.index) {
                Some(x) if x != &c => {
                    return Err(Error::Input(format!(
                        "cell {} ({} / {}) differs between the folders",
                        c.index, c.fault, c.controller
                    )));
                }
                Some(_) => {}
                None => cells.push(c),
            }
        }
    }
    let spec = spec.ok_or_else(|| Error::Input("--merge: no folder".into()))?;
    cells.sort_by_key(|c| c.index);
    claim(out, &spec)?;
    for c in &cells {
        let path = out.join("cells").join(format!("{}.json", c.index));
        write_atomic(&path, &serde_json::to_string_pretty(c).expect("json"))?;
    }
    write_tables(out, &spec, &cells)?;
    Ok(SweepResult {
        spec,
        cells,
        computed: 0,
    })
}
