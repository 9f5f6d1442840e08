//! `excite._native`: the excite workbench (`excite-study`) for Python.
//!
//! A thin layer: every method converts its arguments the way the command line's flags
//! are converted (the same `FromStr` parsers, the same `--set` overrides through
//! [`Setting::parse`] and [`DesignFile::load_with`]), makes one call into the workbench
//! with the GIL released, and hands the result back as plain data (JSON text, or the
//! trajectory's columns as little-endian `f64` bytes that numpy reads without a copy).
//! The Python package `excite` (`python/excite/__init__.py`) builds its API over it.
//!
//! Errors: a workbench [`Error::Input`] becomes `excite.InputError` (a `ValueError`), an
//! [`Error::Runtime`] `excite.ExciteError` (a `RuntimeError`), with the same messages.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use excite_study::control::FblDiagnosticsExt as _;
use excite_study::control::cmpc::Constraint;
use excite_study::control::fbl::{LieSource, SpeedReference};
use excite_study::design_file::{DesignFile, Setting};
use excite_study::margins::sweep::{self, Shard};
use excite_study::margins::{CctSpec, CriteriaList, Criterion};
use excite_study::sim::{
    Controller, ControllerDiagnostics, MachineKind, MachineModel as _, PlantView, Scenario,
    SimError, SimResult, Simulation,
};
use excite_study::viewer::Sink as _;
use excite_study::{
    ControlOverrides, ControllerKind, Error, FaultArg, Job, Outcome, ScenarioOverrides, parse_line,
};

pyo3::create_exception!(
    excite,
    ExciteError,
    PyRuntimeError,
    "A failure of a valid request (numerical or I/O): the command line's exit status 1."
);
pyo3::create_exception!(
    excite,
    InputError,
    PyValueError,
    "Bad input (a file, a key, a value, an argument), named in the message: the command \
     line's exit status 2."
);

/// The Python exception of a workbench error (same message).
fn py_err(e: Error) -> PyErr {
    match e {
        Error::Input(m) => InputError::new_err(m),
        Error::Runtime(m) => ExciteError::new_err(m),
    }
}

/// An argument refused, named like the command line's flag.
fn bad_arg(flag: &str, value: &str, why: impl std::fmt::Display) -> PyErr {
    InputError::new_err(format!("{flag} `{value}`: {why}"))
}

/// `value` parsed by its `FromStr`, the error naming the argument.
fn parse<T: std::str::FromStr>(flag: &str, value: &str) -> PyResult<T>
where
    T::Err: std::fmt::Display,
{
    value.parse().map_err(|e| bad_arg(flag, value, e))
}

/// A machine model by its registered name (`MachineKind::parse`, as `--machine-model`).
fn machine_kind(s: &str) -> PyResult<MachineKind> {
    MachineKind::parse(s.trim()).map_err(|e| bad_arg("machine_model", s, e))
}

/// A design loaded with its `--set` overrides, at its operating point.
#[pyclass(frozen, module = "excite._native")]
struct Study {
    study: excite_study::Study,
}

/// A finished run: what `excite run` writes, held in memory.
#[pyclass(frozen, module = "excite._native")]
struct Run {
    scenario: Scenario,
    result: SimResult,
    sim: Arc<Simulation>,
    /// δ_COI [rad] at every row (`excite_sim::metrics::coi_series`).
    coi: Vec<f64>,
}

/// What shapes a run's scenario: the case and `excite run`'s quick overrides, from the
/// dict the Python layer fills (`fault` and `trip` lists, the rest None when not given).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct ScenarioArgs {
    case: Option<String>,
    fault: Vec<String>,
    trip: Vec<String>,
    t_fault: Option<f64>,
    t_clear: Option<f64>,
    t_end: Option<f64>,
}

impl ScenarioArgs {
    fn overrides(&self) -> PyResult<ScenarioOverrides> {
        let faults = self
            .fault
            .iter()
            .map(|f| parse::<FaultArg>("fault", f))
            .collect::<PyResult<_>>()?;
        let trips = self
            .trip
            .iter()
            .map(|s| {
                parse_line(s).ok_or_else(|| bad_arg("trip", s, "expected A-B (two bus numbers)"))
            })
            .collect::<PyResult<_>>()?;
        Ok(ScenarioOverrides {
            faults,
            trips,
            t_fault: self.t_fault,
            t_clear: self.t_clear,
            t_end: self.t_end,
        })
    }
}

/// The options of a CCT search (`excite cct` and `excite sweep`'s `SearchArgs`), from
/// the dict the Python layer fills with the same defaults.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct Search {
    /// Simulated time after the fault onset [s].
    horizon: f64,
    /// `pairwise` or `coi`.
    criterion: String,
    /// Angle limit of the criterion [°].
    limit_deg: f64,
    /// `--criteria`, comma-separated (None: the design's enabled criteria).
    criteria: Option<String>,
    /// Width of the final bracket [s].
    tol: f64,
    /// Shortest and longest fault duration searched [s].
    d_min: f64,
    d_max: f64,
    /// Fault onset [s].
    t_fault: f64,
}

impl Search {
    /// The search of `fault` (`SearchArgs::spec`).
    fn spec(&self, fault: FaultArg) -> PyResult<CctSpec> {
        let mut spec = CctSpec::new(fault);
        spec.t_fault = self.t_fault;
        spec.horizon_s = self.horizon;
        spec.criterion = parse::<Criterion>("criterion", &self.criterion)?;
        spec.limit_deg = self.limit_deg;
        spec.criteria = self
            .criteria
            .as_deref()
            .map(|c| parse::<CriteriaList>("criteria", c).map(|l| l.0))
            .transpose()?;
        spec.search.tol = self.tol;
        spec.search.d_min = self.d_min;
        spec.search.d_max = self.d_max;
        Ok(spec)
    }
}

fn kinds(controllers: &[String]) -> PyResult<Vec<ControllerKind>> {
    controllers
        .iter()
        .map(|c| parse::<ControllerKind>("controller", c))
        .collect()
}

fn json_text(v: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| ExciteError::new_err(format!("JSON output: {e}")))
}

#[pymethods]
impl Study {
    /// Load `path` with the `--set` overrides `settings` (`section.key=value` each) and
    /// an optional machine model of every machine (`--machine-model`).
    #[new]
    #[pyo3(signature = (path, settings=Vec::new(), machine_model=None))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        settings: Vec<String>,
        machine_model: Option<&str>,
    ) -> PyResult<Self> {
        let settings = settings
            .iter()
            .map(|s| Setting::parse(s).map_err(InputError::new_err))
            .collect::<PyResult<Vec<_>>>()?;
        let model = machine_model.map(machine_kind).transpose()?;
        let study = py
            .detach(|| {
                DesignFile::load_with(&path, &settings)
                    .and_then(|f| excite_study::Study::load(f, model))
            })
            .map_err(py_err)?;
        Ok(Study { study })
    }

    /// The design's name (`[design] name`).
    #[getter]
    fn name(&self) -> String {
        self.study.file.spec.name.clone()
    }

    /// The names of the design's `[[case]]` entries.
    fn cases(&self) -> Vec<String> {
        self.study.case_names()
    }

    /// The labels of the design's controller variants (the report's runs).
    fn variants(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        let v = py.detach(|| self.study.study_variants()).map_err(py_err)?;
        Ok(v.iter().map(|v| v.label()).collect())
    }

    /// The controlled machines (`[control] machines`, G3 and G4 without one).
    fn controlled_machines(&self) -> Vec<String> {
        controlled(&self.study)
    }

    /// The gain design as `excite gains --json` prints it (JSON text).
    fn gains_json(&self, py: Python<'_>) -> PyResult<String> {
        let g = py.detach(|| self.study.gains()).map_err(py_err)?;
        let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
            m.row_iter().map(|r| r.iter().copied().collect()).collect()
        };
        let poles = |p: &[excite_study::design::Pole]| -> Vec<[f64; 2]> {
            p.iter().map(|p| [p.re, p.im]).collect()
        };
        let l0: Vec<f64> = g
            .mpc
            .bases
            .iter()
            .flat_map(|b| b.l0().iter().copied().collect::<Vec<_>>())
            .collect();
        json_text(&serde_json::json!({
            "mpc": {
                "p": g.mpc_design.p,
                "n": g.mpc_design.n,
                "tp": g.mpc_design.tp,
                "l0": l0,
                "omega": rows(&g.mpc.omega),
                "psi": rows(&g.mpc.psi),
                "k": rows(&g.mpc.k_mpc),
                "poles": poles(&g.mpc_cl.poles),
            },
            "lqr": {"k": rows(&g.lqr.k), "poles": poles(&g.lqr_cl.poles)},
        }))
    }

    /// One run of a built-in or registered controller (`excite run`).
    #[pyo3(signature = (scenario, controller="avr", lie=None, anti_windup=None,
        omega_ref=None, sample_dt=None, constraints=None))]
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        py: Python<'_>,
        scenario: ScenarioArgs,
        controller: &str,
        lie: Option<&str>,
        anti_windup: Option<bool>,
        omega_ref: Option<&str>,
        sample_dt: Option<f64>,
        constraints: Option<Vec<String>>,
    ) -> PyResult<Run> {
        let scenario_args = scenario;
        let ov = scenario_args.overrides()?;
        // A controller's key, or the label of one of the design's variants
        // (`Study.variants()`: `mpc-paper-10ms-aw`, …).
        let kind = controller.parse::<ControllerKind>();
        let control = ControlOverrides {
            lie: lie.map(|l| parse::<LieSource>("lie", l)).transpose()?,
            anti_windup,
            sample_dt,
            constraints: constraints
                .map(|c| {
                    c.iter()
                        .map(|s| parse::<Constraint>("constraints", s))
                        .collect::<PyResult<Vec<_>>>()
                })
                .transpose()?,
            omega_ref: omega_ref
                .map(|o| parse::<SpeedReference>("omega_ref", o))
                .transpose()?,
            // The rest as the design has it (as `excite run` does).
            ..ControlOverrides::default()
        };
        let study = &self.study;
        py.detach(|| {
            let scenario = study.scenario(scenario_args.case.as_deref(), &ov)?;
            let variant = match kind {
                Ok(kind) => {
                    control.check_applies(kind)?;
                    study.variant(kind, &control)?
                }
                Err(why) => {
                    let found = study
                        .study_variants()?
                        .into_iter()
                        .find(|v| v.label() == controller);
                    match found {
                        Some(v) if control == ControlOverrides::default() => v,
                        Some(_) => {
                            return Err(Error::Input(format!(
                                "controller `{controller}`: a variant's label fixes its \
                                 options; give the controller's key with lie, \
                                 anti_windup, sample_dt, constraints or omega_ref"
                            )));
                        }
                        None => {
                            return Err(Error::Input(format!(
                                "{why}; nor is it the label of one of the design's \
                                 variants (Study.variants())"
                            )));
                        }
                    }
                }
            };
            let job = Job { scenario, variant };
            let out = study.execute(&job, None)?;
            match out.outcome {
                Outcome::Done(run) => Ok(Run {
                    scenario: job.scenario,
                    result: run.result,
                    sim: run.sim,
                    coi: run.coi,
                }),
                Outcome::NotRun(m) => Err(Error::Runtime(m)),
            }
        })
        .map_err(py_err)
    }

    /// One run with a controller written in Python: `obj.step(t, measurements)` at each
    /// control instant t0 + k·`sample_dt`, its Vc held until the next (zero-order hold).
    #[pyo3(signature = (scenario, obj, label, sample_dt))]
    fn run_python(
        &self,
        py: Python<'_>,
        scenario: ScenarioArgs,
        obj: Py<PyAny>,
        label: String,
        sample_dt: Option<f64>,
    ) -> PyResult<Run> {
        if !obj.bind(py).hasattr("step")? {
            return Err(InputError::new_err(
                "controller: expected a controller name (str) or an object with a method \
                 step(t, measurements)",
            ));
        }
        let scenario_args = scenario;
        let ov = scenario_args.overrides()?;
        let period = sample_dt.unwrap_or(self.study.cmpc_settings().sample_dt);
        if !(period.is_finite() && period > 0.0) {
            return Err(bad_arg(
                "sample_dt",
                &period.to_string(),
                "a Python controller is sampled: the control period must be a finite \
                 number of seconds > 0",
            ));
        }
        let study = &self.study;
        let mut ctrl = PyController::new(obj, label.clone(), period);
        let out = py.detach(|| -> Result<_, Error> {
            let scenario = study.scenario(scenario_args.case.as_deref(), &ov)?;
            let names = controlled(study);
            study.check_machines(&names)?;
            let sim = study.simulation(&scenario)?;
            let model = sim.model();
            ctrl.machines = names
                .iter()
                .filter_map(|n| {
                    (0..model.n_machines()).find(|&k| model.machine(k).data().name == *n)
                })
                .collect();
            ctrl.names = names;
            ctrl.held = vec![0.0; ctrl.machines.len()];
            let result = sim.run(&mut ctrl);
            Ok((scenario, sim, result))
        });
        let (scenario, sim, result) = out.map_err(py_err)?;
        // The controller's own exception, raised as it was.
        if let Some(e) = ctrl.error.take() {
            return Err(e);
        }
        let mut result = result
            .map_err(|e| excite_study::sim_error(&format!("{}/{label}", scenario.name), e))
            .map_err(py_err)?;
        result.summary.controller = label;
        let model = sim.model();
        let h: Vec<f64> = (0..model.n_machines())
            .map(|k| model.machine(k).data().h)
            .collect();
        let coi = excite_study::sim::metrics::coi_series(
            &result.trajectory,
            &h,
            0..result.trajectory.len(),
        );
        Ok(Run {
            scenario,
            result,
            sim,
            coi,
        })
    }

    /// The CCT of `fault` for each controller (`excite cct --json`), JSON text of the
    /// array of records.
    fn cct_json(
        &self,
        py: Python<'_>,
        fault: &str,
        controllers: Vec<String>,
        search: Search,
    ) -> PyResult<String> {
        let spec = search.spec(parse::<FaultArg>("fault", fault)?)?;
        let kinds = kinds(&controllers)?;
        let study = &self.study;
        let results = py
            .detach(|| {
                spec.validate()?;
                let variants = kinds
                    .iter()
                    .map(|&k| study.variant(k, &Default::default()))
                    .collect::<Result<Vec<_>, _>>()?;
                variants
                    .iter()
                    .map(|v| study.cct(&spec, v, true))
                    .collect::<Result<Vec<_>, _>>()
            })
            .map_err(py_err)?;
        json_text(&results)
    }

    /// The sweep of `faults` × `controllers` into `out` (`excite sweep`: resumable,
    /// shardable); returns the path of its `sweep.csv`.
    #[pyo3(signature = (faults, controllers, out, search, shard=None, force=false, jobs=None))]
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        py: Python<'_>,
        faults: &str,
        controllers: Vec<String>,
        out: PathBuf,
        search: Search,
        shard: Option<(usize, usize)>,
        force: bool,
        jobs: Option<usize>,
    ) -> PyResult<String> {
        let base = search.spec(FaultArg::Bus(0))?;
        let shard = match shard {
            None => Shard::ALL,
            Some((i, n)) => parse::<Shard>("shard", &format!("{i}/{n}"))?,
        };
        if jobs == Some(0) {
            return Err(bad_arg("jobs", "0", "at least one worker thread"));
        }
        let kinds = kinds(&controllers)?;
        let study = &self.study;
        py.detach(|| {
            let faults = sweep::faults(study, faults)?;
            let variants = kinds
                .iter()
                .map(|&k| study.variant(k, &Default::default()))
                .collect::<Result<Vec<_>, _>>()?;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(jobs.unwrap_or(0))
                .build()
                .map_err(|e| Error::Runtime(format!("thread pool: {e}")))?;
            pool.install(|| {
                sweep::sweep(
                    study,
                    &base,
                    &faults,
                    &variants,
                    shard,
                    force,
                    &out,
                    &|_| {},
                )
            })
        })
        .map_err(py_err)?;
        Ok(out.join("sweep.csv").to_string_lossy().into_owned())
    }

    /// The small-signal modes (`excite modes --json`), JSON text.
    #[pyo3(signature = (controller="avr", lie=None, all=false))]
    fn modes_json(
        &self,
        py: Python<'_>,
        controller: &str,
        lie: Option<&str>,
        all: bool,
    ) -> PyResult<String> {
        let kind = parse::<ControllerKind>("controller", controller)?;
        let control = ControlOverrides {
            lie: lie.map(|l| parse::<LieSource>("lie", l)).transpose()?,
            ..ControlOverrides::default()
        };
        let study = &self.study;
        let report = py
            .detach(|| {
                control.check_applies(kind)?;
                let variant = study.variant(kind, &control)?;
                let options = if all {
                    excite_study::sim::analysis::ModalOptions { top: usize::MAX }
                } else {
                    excite_study::sim::analysis::ModalOptions::default()
                };
                let mut report = study.modes_with(&variant, &options)?;
                if !all {
                    report.modes.truncate(MODES_SHOWN);
                }
                Ok(report)
            })
            .map_err(py_err)?;
        json_text(&report)
    }

    /// Every case × controller variant on all cores (`excite compare --json`), JSON
    /// text.
    #[pyo3(signature = (cases=Vec::new(), controllers=Vec::new(), machines=Vec::new(),
        lie=Vec::new(), anti_windup=Vec::new(), sample_dt=Vec::new(), constraints=Vec::new()))]
    #[allow(clippy::too_many_arguments)]
    fn compare_json(
        &self,
        py: Python<'_>,
        cases: Vec<String>,
        controllers: Vec<String>,
        machines: Vec<String>,
        lie: Vec<String>,
        anti_windup: Vec<bool>,
        sample_dt: Vec<f64>,
        constraints: Vec<String>,
    ) -> PyResult<String> {
        let controllers = kinds(&controllers)?;
        let lie = lie
            .iter()
            .map(|l| parse::<LieSource>("lie", l))
            .collect::<PyResult<Vec<_>>>()?;
        let constraints = constraints
            .iter()
            .map(|set| {
                set.split('+')
                    .map(|s| parse::<Constraint>("constraints", s))
                    .collect::<PyResult<Vec<_>>>()
            })
            .collect::<PyResult<Vec<_>>>()?;
        for &dt in &sample_dt {
            if !(dt.is_finite() && dt >= 0.0) {
                return Err(InputError::new_err(format!(
                    "--sample-dt {dt}: must be a finite number of seconds ≥ 0 (0 = continuous)"
                )));
            }
        }
        let study = &self.study;
        let doc = py
            .detach(|| {
                let cases = if cases.is_empty() {
                    study.case_names()
                } else {
                    cases
                };
                if cases.is_empty() {
                    return Err(Error::Input(format!(
                        "{}: the design has no [[case]]",
                        study.file.path.display()
                    )));
                }
                let machines = if machines.is_empty() {
                    study.reported_machines()
                } else {
                    machines
                };
                study.check_machines(&machines)?;
                let scenarios = cases
                    .iter()
                    .map(|c| study.scenario(Some(c), &ScenarioOverrides::default()))
                    .collect::<Result<Vec<_>, _>>()?;
                let variants = study.compare_variants(&excite_study::compare::CompareAxes {
                    controllers: if controllers.is_empty() {
                        ControllerKind::all()
                    } else {
                        controllers
                    },
                    lie,
                    anti_windup,
                    sample_dt,
                    constraints,
                })?;
                let jobs: Vec<Job> = scenarios
                    .iter()
                    .flat_map(|sc| {
                        variants.iter().map(|v| Job {
                            scenario: sc.clone(),
                            variant: v.clone(),
                        })
                    })
                    .collect();
                let mut rows = Vec::with_capacity(jobs.len());
                for o in study.run_batch(&jobs, 0, &|_| {})? {
                    let run = match o.outcome {
                        Outcome::Done(run) => run,
                        Outcome::NotRun(m) => return Err(Error::Runtime(m)),
                    };
                    rows.push(excite_study::compare::Row {
                        label: o.job.variant.label(),
                        wall_median_s: run.result.summary.wall_s,
                        variant: o.job.variant,
                        scenario: o.job.scenario,
                        summary: run.result.summary,
                    });
                }
                Ok(excite_study::compare::json_document(
                    study, &rows, &machines,
                ))
            })
            .map_err(py_err)?;
        json_text(&doc)
    }
}

/// Modes listed without `all` (`excite modes`).
const MODES_SHOWN: usize = 12;

/// The controlled machines of a study (`[control] machines`; G3, G4 by default, as the
/// FBL laws take them).
fn controlled(study: &excite_study::Study) -> Vec<String> {
    study
        .file
        .spec
        .control
        .as_ref()
        .map_or_else(|| vec!["G3".into(), "G4".into()], |c| c.machines.clone())
}

#[pymethods]
impl Run {
    /// The case's name.
    #[getter]
    fn case(&self) -> String {
        self.scenario.name.clone()
    }

    /// The controller's label (the run folder's and the table's name).
    #[getter]
    fn label(&self) -> String {
        self.result.summary.controller.clone()
    }

    /// The column names of `trajectory.csv`, in its order.
    fn columns(&self) -> Vec<String> {
        let mut header = Vec::new();
        self.result
            .trajectory
            .write_csv_header(&mut header)
            .expect("a Vec takes every write");
        String::from_utf8_lossy(&header)
            .trim_end()
            .split(',')
            .map(str::to_string)
            .collect()
    }

    /// The columns of `trajectory.csv` (same order), column after column, as the
    /// little-endian bytes of their `f64` values: `rows × columns` numbers.
    fn data<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let tr = &self.result.trajectory;
        let mut bytes =
            Vec::with_capacity(8 * tr.len() * (1 + 8 * tr.machines.len() + tr.lines.len()));
        let mut push = |v: &[f64]| {
            v.iter()
                .for_each(|x| bytes.extend_from_slice(&x.to_le_bytes()))
        };
        push(&tr.t);
        for m in &tr.machines {
            for s in [
                &m.delta, &m.omega, &m.dw, &m.vt, &m.efd, &m.vc, &m.pe, &m.qe,
            ] {
                push(s);
            }
        }
        for l in &tr.lines {
            push(&l.p_mw);
        }
        PyBytes::new(py, &bytes)
    }

    /// The centre-of-inertia angle δ_COI = Σ Hᵢ δᵢ / Σ Hᵢ [rad] at every row.
    fn coi(&self) -> Vec<f64> {
        self.coi.clone()
    }

    /// Number of rows.
    fn __len__(&self) -> usize {
        self.result.trajectory.len()
    }

    /// `summary.json` of the run, as text.
    fn summary_json(&self) -> PyResult<String> {
        json_text(&excite_study::summary_json(&self.scenario, &self.result))
    }

    /// The summary's one line (`excite run` prints it to stderr).
    fn one_line(&self) -> String {
        self.result.summary.one_line()
    }

    /// Why the integration failed, if it did: (t, reason).
    fn failure(&self) -> Option<(f64, String)> {
        self.result
            .summary
            .failure()
            .map(|(t, why)| (t, why.to_string()))
    }

    /// Write `DIR/trajectory.csv` and `DIR/summary.json` (the files of `excite run`).
    fn write(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        py.detach(|| excite_study::write_run(&dir, &self.scenario, &self.result))
            .map_err(py_err)
    }

    /// Write the run's Rerun recording to `path` (`/<case>/<label>/…`, the viewer's
    /// layout, with the design panel of `study` and the QP records of a sampled MPC).
    fn record(&self, py: Python<'_>, study: &Study, path: PathBuf) -> PyResult<()> {
        py.detach(|| record(&study.study, self, &path))
            .map_err(py_err)
    }
}

/// Samples of the Laguerre functions in the design panel (`excite run`'s recording).
const LAGUERRE_SAMPLES: usize = 201;

fn record(study: &excite_study::Study, run: &Run, path: &Path) -> Result<(), Error> {
    use excite_study::viewer::{RerunSink, RerunSinkOptions, design_record, qp_series, run_record};
    let viewer = |e: excite_study::viewer::ViewerError| Error::Runtime(format!("viewer: {e}"));
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| {
            Error::Runtime(format!("{}: cannot create the folder: {e}", dir.display()))
        })?;
    }
    let mut sink = RerunSink::new(RerunSinkOptions {
        file: Some(path.to_path_buf()),
        recording_name: Some(format!(
            "excite run {} / {}",
            run.scenario.name, run.result.summary.controller
        )),
        ..RerunSinkOptions::default()
    })
    .map_err(viewer)?;
    if let Ok(g) = study.gains()
        && let Ok(d) = design_record(
            &study.file.spec.name,
            &g.model,
            &g.mpc,
            &g.lqr,
            LAGUERRE_SAMPLES,
        )
    {
        sink.design(&d).map_err(viewer)?;
    }
    let mut rec = run_record(run.sim.model(), &run.result).map_err(viewer)?;
    rec.qp = qp_series(run.result.summary.controller_diagnostics.qp_log());
    sink.run(&rec).map_err(viewer)?;
    sink.finish().map_err(viewer)?;
    Ok(())
}

/// Merge the sweep folders `dirs` (shards of one sweep) into `out` (`excite sweep
/// --merge`); returns the path of the merged `sweep.csv`.
#[pyfunction]
#[pyo3(signature = (dirs, out, partial=false))]
fn merge(py: Python<'_>, dirs: Vec<PathBuf>, out: PathBuf, partial: bool) -> PyResult<String> {
    py.detach(|| sweep::merge(&dirs, &out, partial))
        .map_err(py_err)?;
    Ok(out.join("sweep.csv").to_string_lossy().into_owned())
}

/// The field names of a measurement (`excite_sim::Measurement`), as the Python dict of
/// each machine has them.
const MEASUREMENT_KEYS: [&str; 11] = [
    "delta",
    "omega",
    "dw",
    "e_q_prime",
    "e_d_prime",
    "efd",
    "i_d",
    "i_q",
    "p_e",
    "q_e",
    "v_t",
];

/// A controller written in Python, run as a sampled law: at each control instant the
/// simulator stops, [`Controller::sample`] takes the GIL and calls
/// `obj.step(t, measurements)` with `measurements = {machine: {quantity: value}}` of the
/// controlled machines (pu on the system base, δ in rad, ω and Δω in rad/s), and holds
/// the Vc it returns (a sequence in the machines' order, or a dict keyed by machine
/// name; pu) until the next instant. Between instants [`Controller::evaluate`] only
/// writes the held values. The first Python exception stops the run and is raised by
/// [`Study::run_python`].
struct PyController {
    obj: Py<PyAny>,
    label: String,
    period: f64,
    /// Controlled machines, G-order indices and names.
    machines: Vec<usize>,
    names: Vec<String>,
    /// Vc held since the last instant [pu].
    held: Vec<f64>,
    error: Option<PyErr>,
    /// Calls of `step` and the wall time spent in them, GIL and conversions included [s].
    calls: u64,
    call_s: f64,
}

impl PyController {
    fn new(obj: Py<PyAny>, label: String, period: f64) -> Self {
        PyController {
            obj,
            label,
            period,
            machines: Vec::new(),
            names: Vec::new(),
            held: Vec::new(),
            error: None,
            calls: 0,
            call_s: 0.0,
        }
    }

    /// One call of `step`: Vc per controlled machine.
    fn step(&self, py: Python<'_>, plant: &PlantView) -> PyResult<Vec<f64>> {
        // Ctrl-C (a pending KeyboardInterrupt) stops the run at the next instant.
        py.check_signals()?;
        let meas = PyDict::new(py);
        for (&k, name) in self.machines.iter().zip(&self.names) {
            let m = &plant.meas[k];
            let d = PyDict::new(py);
            let values = [
                m.delta,
                m.omega,
                m.dw,
                m.e_q_prime,
                m.e_d_prime,
                m.efd,
                m.i_d,
                m.i_q,
                m.p_e,
                m.q_e,
                m.v_t,
            ];
            for (key, v) in MEASUREMENT_KEYS.iter().zip(values) {
                d.set_item(key, v)?;
            }
            meas.set_item(name, d)?;
        }
        let vc = self.obj.bind(py).call_method1("step", (plant.t, meas))?;
        let n = self.machines.len();
        let values: Vec<f64> = if let Ok(d) = vc.cast::<PyDict>() {
            if let Some(k) = d
                .keys()
                .iter()
                .find(|k| !self.names.iter().any(|n| k.eq(n).unwrap_or(false)))
            {
                return Err(InputError::new_err(format!(
                    "{}.step at t = {} s: Vc for `{k}`, which is not a controlled machine \
                     ({})",
                    self.label,
                    plant.t,
                    self.names.join(", ")
                )));
            }
            self.names
                .iter()
                .map(|name| match d.get_item(name)? {
                    Some(v) => v.extract::<f64>(),
                    None => Ok(0.0),
                })
                .collect::<PyResult<_>>()?
        } else {
            let list = py.get_type::<PyList>().call1((vc,)).map_err(|_| {
                InputError::new_err(format!(
                    "{}.step at t = {} s: returned neither a sequence of Vc values nor a \
                     dict keyed by machine name",
                    self.label, plant.t
                ))
            })?;
            let v: Vec<f64> = list.extract()?;
            if v.len() != n {
                return Err(InputError::new_err(format!(
                    "{}.step at t = {} s: returned {} values of Vc; expected {n}, one per \
                     controlled machine ({})",
                    self.label,
                    plant.t,
                    v.len(),
                    self.names.join(", ")
                )));
            }
            v
        };
        if let Some((name, v)) = self.names.iter().zip(&values).find(|(_, v)| !v.is_finite()) {
            return Err(InputError::new_err(format!(
                "{}.step at t = {} s: Vc of {name} = {v}: not a finite number",
                self.label, plant.t
            )));
        }
        Ok(values)
    }
}

impl Controller for PyController {
    fn name(&self) -> &str {
        &self.label
    }
    fn n_states(&self) -> usize {
        0
    }
    fn initialize(&mut self, _plant: &PlantView, _xc: &mut [f64]) -> Result<(), SimError> {
        self.held.iter_mut().for_each(|v| *v = 0.0);
        Ok(())
    }
    fn sample_period(&self) -> Option<f64> {
        Some(self.period)
    }
    fn sample(&mut self, plant: &PlantView, _xc: &mut [f64]) -> Result<(), SimError> {
        let t0 = Instant::now();
        let r = Python::attach(|py| self.step(py, plant));
        self.call_s += t0.elapsed().as_secs_f64();
        self.calls += 1;
        match r {
            Ok(v) => {
                self.held = v;
                Ok(())
            }
            Err(e) => {
                let message = Python::attach(|py| {
                    format!("step at t = {} s raised {}", plant.t, e.value(py))
                });
                self.error = Some(e);
                Err(SimError::Controller {
                    controller: self.label.clone(),
                    message,
                })
            }
        }
    }
    fn evaluate(&self, _plant: &PlantView, _xc: &[f64], vc: &mut [f64], _dxc: &mut [f64]) {
        for (&k, &v) in self.machines.iter().zip(&self.held) {
            vc[k] = v;
        }
    }
    fn diagnostics(&self) -> ControllerDiagnostics {
        ControllerDiagnostics::Custom(serde_json::json!({
            "python_calls": self.calls,
            "python_call_s": self.call_s,
            "sample_dt": self.period,
        }))
    }
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ExciteError", py.get_type::<ExciteError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add_class::<Study>()?;
    m.add_class::<Run>()?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    Ok(())
}
