//! Stability margins: the critical clearing time (CCT) of a fault for a controller
//! variant ([`Study::cct`]), by the bracket-and-bisect search of [`bisect`].
//!
//! A fault `bus:N` is a bolted three-phase fault at bus N from `t_fault` for a duration
//! d, then removed (no line opened). A fault `line:A-B@f` is a bolted fault on line A–B
//! at fraction f from A, cleared after d by opening the line for good (both ends).
//! The run ends `horizon` after the onset. The pre-fault interval is the operating point
//! at rest, so a run is not integrated over it: it starts at the onset from the initial
//! equilibrium (its t = 0 is `t_fault`; a sampled controller takes its first sample on
//! the faulted network, as after a flat interval), and its results are those of a run
//! with the interval — to the integrator's tolerance, which moves a CCT by far less
//! than the bisection's (the report's CCTs are the same).
//!
//! A run is unstable when one of the search's criteria ([`CctSpec::criteria`],
//! `--criteria`; by default the design's enabled `[criteria]`, `excite_sim::criteria`)
//! is violated on the output rows after the fault onset. The angle criterion is the
//! search's own:
//! - [`Criterion::Pairwise`]: max over machine pairs of |δᵢ − δⱼ| ≥ limit;
//! - [`Criterion::Coi`]: max over machines of |δᵢ − δ_COI| ≥ limit (δ_COI of all
//!   machines, `excite_sim::metrics::coi_angle`);
//!
//! frequency, voltage and settling are the design's. Every variant runs on its own
//! system ([`Study::system_for`]: the `pss` variant's has its stabilizers).
//!
//! A run ends at the row where a criterion is violated (its verdict is decided; not with
//! `settling`, known only at the end), and at the simulator's own loss of synchronism
//! (|δᵢ − δ_COI| = π for the machines still in step) where that cannot change the
//! verdict: pairwise with a limit ≤ 180° (at that instant some pair is ≥ π apart). A run
//! whose integration fails before its verdict is decided is an error naming the fault,
//! the duration and the reason — never a verdict.

pub mod bisect;
pub mod design_space;
pub mod identity;
pub mod robust;
pub mod sweep;

use std::sync::Arc;

use excite_grid::{Complex64, Disturbance};
use excite_sim::criteria::AngleKind;
use excite_sim::{PowerSystem, Scenario, SimSettings, Simulation, TimedDisturbance};
use rayon::prelude::*;
use serde::Serialize;

use crate::{ControllerKind, Error, FaultArg, Job, Outcome, Study, Variant, sim_error};
pub use bisect::{BisectSettings, CctOutcome};

/// The instability criterion of a CCT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    Pairwise,
    Coi,
}

impl Criterion {
    pub fn as_str(self) -> &'static str {
        match self {
            Criterion::Pairwise => "pairwise",
            Criterion::Coi => "coi",
        }
    }
}

impl std::str::FromStr for Criterion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "pairwise" => Ok(Criterion::Pairwise),
            "coi" => Ok(Criterion::Coi),
            other => Err(format!("`{other}`: expected pairwise or coi")),
        }
    }
}

/// What a CCT search is of, and how it is judged.
#[derive(Debug, Clone, PartialEq)]
pub struct CctSpec {
    pub fault: FaultArg,
    /// Fault onset [s].
    pub t_fault: f64,
    /// Simulated time after the onset [s].
    pub horizon_s: f64,
    pub criterion: Criterion,
    /// Angle limit of the criterion [°].
    pub limit_deg: f64,
    /// The stability criteria judged (`--criteria`, names of
    /// [`excite_sim::criteria::NAMES`]): `angle` is `criterion` at `limit_deg`, the
    /// others are the design's `[criteria]` settings. None: the design's enabled ones.
    pub criteria: Option<Vec<&'static str>>,
    pub search: BisectSettings,
}

/// A `--criteria` list ([`parse_criteria`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CriteriaList(pub Vec<&'static str>);

impl std::str::FromStr for CriteriaList {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        parse_criteria(s).map(CriteriaList)
    }
}

/// Parse `--criteria angle,frequency,voltage` (each of [`excite_sim::criteria::NAMES`],
/// at least one, none twice).
pub fn parse_criteria(s: &str) -> Result<Vec<&'static str>, String> {
    let mut out: Vec<&'static str> = Vec::new();
    for part in s.split(',').map(str::trim) {
        let name = excite_sim::criteria::NAMES
            .iter()
            .find(|n| **n == part)
            .ok_or_else(|| {
                format!(
                    "`{part}`: expected a comma-separated list of {}",
                    excite_sim::criteria::NAMES.join(", ")
                )
            })?;
        if out.contains(name) {
            return Err(format!("`{part}` is named twice"));
        }
        out.push(name);
    }
    Ok(out)
}

impl CctSpec {
    /// The paper's criterion defaults: pairwise 180°, a 5-s horizon, 1-ms tolerance,
    /// fault at 1 s.
    pub fn new(fault: FaultArg) -> Self {
        CctSpec {
            fault,
            t_fault: 1.0,
            horizon_s: 5.0,
            criterion: Criterion::Pairwise,
            limit_deg: 180.0,
            criteria: None,
            search: BisectSettings::default(),
        }
    }

    /// Check every setting (messages name the command-line flag).
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::Input(m));
        let v = excite_sim::error::readable_value;
        // The durations first: the horizon is judged against --d-max.
        self.search.validate().map_err(Error::Input)?;
        if !(self.t_fault.is_finite() && self.t_fault >= 0.0) {
            return bad(format!("--t-fault {}: must be ≥ 0 s", v(self.t_fault)));
        }
        // The shortest fault must be a distinct instant after the onset.
        let d_min = self.search.d_min;
        if (self.t_fault + d_min) - self.t_fault < 0.5 * d_min {
            return bad(format!(
                "--d-min {}: not resolvable at --t-fault {} s (t_fault + d_min rounds to \
                 t_fault)",
                v(d_min),
                v(self.t_fault)
            ));
        }
        if !(self.horizon_s.is_finite() && self.horizon_s > self.search.d_max) {
            return bad(format!(
                "--horizon {}: the simulated time after the onset must exceed --d-max, the \
                 longest fault duration searched ({} s)",
                v(self.horizon_s),
                v(self.search.d_max)
            ));
        }
        if !(self.limit_deg > 0.0 && self.limit_deg <= 3600.0) {
            return bad(format!(
                "--limit-deg {}: the angle limit must be in (0, 3600]°",
                v(self.limit_deg)
            ));
        }
        if let FaultArg::Line(_, _, f) = self.fault
            && !(f > 0.0 && f < 1.0)
        {
            return bad(format!(
                "--fault line fraction {f}: must lie strictly between 0 and 1"
            ));
        }
        Ok(())
    }

    /// Check, before a search of `variant` starts, what it needs on `settings`: each of
    /// its runs (over [0, --t-fault + --horizon], `row_bytes` per output row) within the
    /// run budget
    /// ([`SimSettings::check_budget`]), and the scan's runs together — the fewest a
    /// search makes — within the same step budget `max_steps`, so that a setting that
    /// makes every run long (`h_max = 1e-6`) is refused instead of running for hours.
    /// The error names the key and the flags.
    pub fn check_budget(
        &self,
        settings: &SimSettings,
        variant: &Variant,
        row_bytes: usize,
    ) -> Result<(), Error> {
        let t_end = self.t_fault + self.horizon_s;
        let scan = self.search.scan_points as f64;
        let period = variant.sampling.period();
        let what = |n: f64, e: excite_sim::SimError| {
            Error::Input(format!(
                "{e} (a CCT search runs {n} simulation{} of --t-fault + --horizon = {} s{})",
                if n == 1.0 { "" } else { "s" },
                excite_sim::error::readable_value(t_end),
                if n == 1.0 {
                    ""
                } else {
                    " at least, and the step budget applies to the whole search"
                }
            ))
        };
        settings
            .check_budget(t_end, row_bytes, period)
            .map_err(|e| what(1.0, e))?;
        settings
            .check_budget(scan * t_end, 0, period)
            .map_err(|e| what(scan, e))
    }
}

/// The CCT of one fault for one variant (`cct_s` etc. in s; JSON of `excite cct`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CctResult {
    pub fault: String,
    pub controller: String,
    /// The CCT (midpoint of the final bracket), None unless found.
    pub cct_s: Option<f64>,
    /// Longest duration found stable and shortest found unstable (None where none was).
    pub stable_s: Option<f64>,
    pub unstable_s: Option<f64>,
    /// `found`, `stable_up_to_max`, `unstable_from_min` or `non_monotone`.
    pub outcome: &'static str,
    pub criterion: Criterion,
    pub limit_deg: f64,
    /// The stability criteria judged (`angle` by `criterion` at `limit_deg`; the others
    /// by the design's `[criteria]`).
    pub criteria: Vec<&'static str>,
    pub horizon_s: f64,
    /// Durations searched [s].
    pub d_min_s: f64,
    pub d_max_s: f64,
    pub tol_s: f64,
    /// Simulations made.
    pub runs: usize,
}

impl CctResult {
    fn new(spec: &CctSpec, v: &Variant, out: &CctOutcome, criteria: Vec<&'static str>) -> Self {
        let (stable_s, unstable_s, outcome) = match *out {
            CctOutcome::Found {
                stable_s,
                unstable_s,
                ..
            } => (Some(stable_s), Some(unstable_s), "found"),
            CctOutcome::StableUpTo { d_max, .. } => (Some(d_max), None, "stable_up_to_max"),
            CctOutcome::UnstableFrom { d_min, .. } => (None, Some(d_min), "unstable_from_min"),
            CctOutcome::NonMonotone {
                unstable_s,
                stable_s,
                ..
            } => (Some(stable_s), Some(unstable_s), "non_monotone"),
        };
        CctResult {
            fault: fault_name(&spec.fault),
            controller: v.label(),
            cct_s: out.cct_s(),
            stable_s,
            unstable_s,
            outcome,
            criterion: spec.criterion,
            limit_deg: spec.limit_deg,
            criteria,
            horizon_s: spec.horizon_s,
            d_min_s: spec.search.d_min,
            d_max_s: spec.search.d_max,
            tol_s: spec.search.tol,
            runs: out.runs(),
        }
    }

    /// One line for humans, with the criterion and horizon next to the number.
    pub fn sentence(&self) -> String {
        let others: Vec<&str> = self
            .criteria
            .iter()
            .copied()
            .filter(|c| *c != "angle")
            .collect();
        let angle = self.criteria.contains(&"angle").then(|| {
            format!(
                "{} ≥ {}°",
                match self.criterion {
                    Criterion::Pairwise => "max |δᵢ − δⱼ|",
                    Criterion::Coi => "max |δᵢ − δ_COI|",
                },
                self.limit_deg
            )
        });
        let how = format!(
            "{}, {} s after the fault onset",
            angle
                .into_iter()
                .chain(others.iter().map(|c| format!("the {c} criterion fails")))
                .collect::<Vec<_>>()
                .join(" or "),
            self.horizon_s
        );
        // One digit below the bracket's width.
        let p = (1.0 - self.tol_s.log10()).ceil().max(4.0) as usize;
        let what = match self.outcome {
            "found" => format!(
                "CCT {:.p$} s (stable at {:.p$} s, unstable at {:.p$} s)",
                self.cct_s.unwrap_or(f64::NAN),
                self.stable_s.unwrap_or(f64::NAN),
                self.unstable_s.unwrap_or(f64::NAN)
            ),
            "stable_up_to_max" => {
                format!(
                    "stable at every duration up to {} s: no CCT below it",
                    self.d_max_s
                )
            }
            "unstable_from_min" => format!(
                "unstable at every duration down to {} s: no CCT above it",
                self.d_min_s
            ),
            _ => format!(
                "NON-MONOTONE: unstable at {:.4} s but stable at the longer {:.4} s; no single CCT",
                self.unstable_s.unwrap_or(f64::NAN),
                self.stable_s.unwrap_or(f64::NAN)
            ),
        };
        format!(
            "{} / {}: {what} [unstable when {how}; {} runs]",
            self.fault, self.controller, self.runs
        )
    }
}

/// The plant of a fault scenario, kept for the other durations of one search: the
/// scenario's phase plan (which disturbances act in each phase) with the initialised
/// model and its x0. A scenario with the same plan reuses them with its own switching
/// times, which is exactly what [`Simulation::from_scenario`] would build.
#[derive(Default)]
struct PlantMemo(std::cell::RefCell<Option<MemoEntry>>);

/// A phase plan's active sets, the initialised plant and its x0.
type MemoEntry = (Vec<Vec<usize>>, excite_sim::PlantModel, Vec<f64>);

impl PlantMemo {
    fn simulation(
        &self,
        system: &PowerSystem,
        scenario: &Scenario,
        settings: &SimSettings,
    ) -> Result<Simulation, excite_sim::SimError> {
        let plan = scenario.phases();
        if let Some((active, model, x0)) = &*self.0.borrow()
            && *active == plan.active
        {
            return Simulation::new(
                model.clone(),
                x0.clone(),
                plan.switches,
                settings,
                scenario.t_end,
                &scenario.name,
            );
        }
        let (model, x0, switches) = system.plant(scenario)?;
        *self.0.borrow_mut() = Some((plan.active, model.clone(), x0.clone()));
        Simulation::new(
            model,
            x0,
            switches,
            settings,
            scenario.t_end,
            &scenario.name,
        )
    }
}

/// What one run of a fault duration showed ([`Study::fault_run`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultRun {
    /// The run's verdict (every criterion ok).
    pub stable: bool,
    /// The run's end, the horizon after the fault onset [s] (a run that is decided
    /// ends earlier).
    pub t_end: f64,
    /// The first row at which a criterion judged on the rows was violated, after the
    /// fault onset [s].
    pub t_violation: Option<f64>,
    /// Whether every criterion was judged on the rows (not `settling`): then the
    /// verdict over any shorter horizon follows from `t_violation`.
    pub row_judged: bool,
}

impl FaultRun {
    /// The verdict of the same run ended at `t` ≤ `t_end` [s] after the onset: no
    /// criterion violated
    /// at a row up to t (the rows are the same: the grid of the output interval; a row
    /// at t itself counts, up to rounding of the accumulated times).
    pub fn stable_at(&self, t: f64) -> bool {
        debug_assert!(self.row_judged && t <= self.t_end);
        self.t_violation
            .is_none_or(|tv| tv > t + 1e-9 * t.abs().max(1.0))
    }
}

/// `bus:16`, `line:16-19@0.5`.
pub fn fault_name(f: &FaultArg) -> String {
    match *f {
        FaultArg::Bus(b) => format!("bus:{b}"),
        FaultArg::Line(a, b, x) => format!("line:{a}-{b}@{x}"),
    }
}

impl Study {
    /// The scenario of a fault of duration `d` [s] (see the module documentation).
    pub fn fault_scenario(&self, spec: &CctSpec, d: f64) -> Result<Scenario, Error> {
        let zero = Complex64::new(0.0, 0.0);
        let (t_on, t_off) = (spec.t_fault, spec.t_fault + d);
        let mut disturbances = Vec::new();
        match spec.fault {
            FaultArg::Bus(bus) => disturbances.push(TimedDisturbance {
                disturbance: Disturbance::BusFault { bus, z: zero }.into(),
                t_on,
                t_off: Some(t_off),
            }),
            FaultArg::Line(from, to, fraction) => {
                disturbances.push(TimedDisturbance {
                    disturbance: Disturbance::LineFault {
                        from,
                        to,
                        fraction,
                        z: zero,
                    }
                    .into(),
                    t_on,
                    t_off: Some(t_off),
                });
                disturbances.push(TimedDisturbance {
                    disturbance: Disturbance::BranchOpen { from, to }.into(),
                    t_on: t_off,
                    t_off: None,
                });
            }
        }
        let sc = Scenario {
            name: fault_name(&spec.fault).replace([':', '@'], "_"),
            description: format!("{} for {d} s", fault_name(&spec.fault)),
            disturbances,
            monitored_lines: Vec::new(),
            t_end: spec.t_fault + spec.horizon_s,
        };
        sc.validate(&self.system.network)
            .map_err(|e| sim_error(&fault_name(&spec.fault), e))?;
        Ok(sc)
    }

    /// Check a CCT search of `variant` before it starts: its settings
    /// ([`CctSpec::validate`]) and what it needs ([`CctSpec::check_budget`]). Bad input
    /// here is the request's, not a finding of one fault: a sweep checks it before its
    /// first cell.
    pub fn check_search(&self, spec: &CctSpec, variant: &Variant) -> Result<(), Error> {
        spec.validate()?;
        if self.cct_criteria(spec).is_empty() {
            return Err(Error::Input(format!(
                "{}: [criteria] enables no criterion: name some with --criteria",
                self.file.path.display()
            )));
        }
        // Output rows: t + 11 series per machine (the search monitors no line).
        let row_bytes = 8 * (1 + 11 * self.system.machines.machines.len());
        spec.check_budget(&self.settings, variant, row_bytes)
            .map_err(|e| match e {
                // The settings are the design file's.
                Error::Input(m) => Error::Input(format!("{}: {m}", self.file.path.display())),
                e => e,
            })
    }

    /// The power system `variant` runs on: for `pss` the study's system with a tuned
    /// PSS1A on each controlled machine ([`Study::pss`]), for every other variant the
    /// study's own — the same choice as [`Study::simulation_for`]. A study made on
    /// other data (a Monte Carlo sample, a design point) tunes its stabilizers on that
    /// data.
    pub fn system_for(&self, variant: &Variant) -> Result<&PowerSystem, Error> {
        match variant.kind {
            ControllerKind::Pss => Ok(&self.pss()?.study.system),
            _ => Ok(&self.system),
        }
    }

    /// Whether `variant` stays stable after the fault of duration `d` [s].
    pub fn fault_is_stable(
        &self,
        spec: &CctSpec,
        variant: &Variant,
        d: f64,
    ) -> Result<bool, Error> {
        Ok(self.fault_run(spec, variant, d)?.stable)
    }

    /// One run of the fault of duration `d` [s] for `variant`, over the horizon after
    /// its onset (or up to the row that decides it): its verdict and the first instant a
    /// criterion judged on the rows was violated ([`FaultRun`]).
    pub fn fault_run(&self, spec: &CctSpec, variant: &Variant, d: f64) -> Result<FaultRun, Error> {
        self.fault_run_with(spec, variant, d, &PlantMemo::default())
    }

    /// [`Self::fault_run`] with the plant of an earlier duration of the same search
    /// (`memo`): a fault of another duration has the same network phases, only switched
    /// at other times, so the reductions and the initialisation are made once per search.
    fn fault_run_with(
        &self,
        spec: &CctSpec,
        variant: &Variant,
        d: f64,
        memo: &PlantMemo,
    ) -> Result<FaultRun, Error> {
        // Before the fault the plant rests at its operating point: the run starts at the
        // onset, from the initial equilibrium (its t = 0 is the spec's t_fault; the
        // controller is initialised there and samples after the fault is applied, as it
        // would at t_fault after a flat interval).
        let at_onset = CctSpec {
            t_fault: 0.0,
            ..spec.clone()
        };
        let scenario = self.fault_scenario(&at_onset, d)?;
        let names = self.cct_criteria(spec);
        let mut criteria = self.settings.criteria.clone();
        criteria.set_enabled(&names);
        criteria.angle.kind = match spec.criterion {
            Criterion::Pairwise => AngleKind::Pairwise,
            Criterion::Coi => AngleKind::Coi,
        };
        criteria.angle.limit_deg = spec.limit_deg;
        let angle = names.contains(&"angle");
        // Settling is known only at the end; every other criterion decides a run at the
        // row it is violated, and a search needs no more of the run.
        let settling = names.contains(&"settling");
        let settings = SimSettings {
            stop_on_loss: angle && spec.criterion == Criterion::Pairwise && spec.limit_deg <= 180.0,
            stop_on_violation: !settling,
            verdict_only: true,
            criteria,
            ..self.settings.clone()
        };
        // The variant's own plant: the `pss` variant's carries its stabilizers
        // ([`Study::simulation_for`]); judging it on the study's system gave the AVR's CCT.
        let sim = memo
            .simulation(self.system_for(variant)?, &scenario, &settings)
            .map_err(|e| sim_error(&scenario.description, e))?;
        let job = Job {
            scenario,
            variant: variant.clone(),
        };
        let out = self.execute_on(&job, Arc::new(sim), None)?;
        let run = match out.outcome {
            Outcome::Done(run) => run,
            Outcome::NotRun(m) => return Err(Error::Runtime(m)),
        };
        let s = &run.result.summary;
        if s.status.failed() {
            return Err(Error::Runtime(format!(
                "{} / {}: the integration failed ({:?}); no verdict",
                job.scenario.description,
                variant.label(),
                s.status
            )));
        }
        // The verdict of the criteria, judged row by row as the run was recorded
        // (`excite_sim::criteria`; the angle over the rows from the fault onset).
        Ok(FaultRun {
            stable: s.stable,
            t_end: job.scenario.t_end,
            t_violation: s
                .criteria
                .iter()
                .filter(|c| !c.ok)
                .filter_map(|c| c.t_violation)
                .reduce(f64::min),
            row_judged: !settling,
        })
    }

    /// The CCT of `spec` for `variant` at each of `horizons` [s] (in that order), the
    /// searches sharing their runs: they run from the longest horizon down, and a
    /// duration already run to a longer horizon is not run again — its verdict at the
    /// shorter one is whether a criterion was violated by then ([`FaultRun::stable_at`]).
    /// Every criterion judged on the rows is causal (a violation at a row stays one,
    /// whatever follows), so the verdict is the shorter run's; with `settling` (known
    /// only at the end of a run) nothing is shared. The scans of all horizons are the
    /// same durations, and bisections of the same bracket the same midpoints, so the
    /// shorter horizons cost little more than the runs that end before them.
    pub fn cct_horizons(
        &self,
        spec: &CctSpec,
        horizons: &[f64],
        variant: &Variant,
    ) -> Vec<Result<CctResult, Error>> {
        let mut order: Vec<usize> = (0..horizons.len()).collect();
        order.sort_by(|&a, &b| horizons[b].total_cmp(&horizons[a]));
        let memo: std::cell::RefCell<Vec<(f64, FaultRun)>> = Default::default();
        let plant = PlantMemo::default();
        let mut out: Vec<Option<Result<CctResult, Error>>> = vec![None; horizons.len()];
        for i in order {
            let spec = CctSpec {
                horizon_s: horizons[i],
                ..spec.clone()
            };
            if let Err(e) = self.check_search(&spec, variant) {
                out[i] = Some(Err(e));
                continue;
            }
            let t_end = spec.horizon_s;
            let judge = |d: f64| -> Result<bool, Error> {
                let known = memo
                    .borrow()
                    .iter()
                    .find(|(dk, r)| *dk == d && r.row_judged && r.t_end >= t_end)
                    .map(|(_, r)| r.stable_at(t_end));
                if let Some(stable) = known {
                    return Ok(stable);
                }
                let r = self.fault_run_with(&spec, variant, d, &plant)?;
                memo.borrow_mut().push((d, r));
                Ok(r.stable)
            };
            let found = bisect::critical_clearing_time(
                &spec.search,
                |ds| ds.iter().map(|&d| judge(d)).collect(),
                judge,
            );
            out[i] = Some(
                found.map(|found| CctResult::new(&spec, variant, &found, self.cct_criteria(&spec))),
            );
        }
        out.into_iter()
            .map(|r| r.expect("every horizon searched"))
            .collect()
    }

    /// The criteria a CCT search of `spec` judges: `--criteria`, else the design's
    /// enabled ones (`[criteria]`).
    pub fn cct_criteria(&self, spec: &CctSpec) -> Vec<&'static str> {
        match &spec.criteria {
            Some(c) => c.clone(),
            None => excite_sim::criteria::NAMES
                .iter()
                .copied()
                .filter(|n| self.settings.criteria.enabled(n))
                .collect(),
        }
    }

    /// The CCT of `spec` for `variant`. With `parallel`, the scan's runs are spread over
    /// the current rayon pool (a single CCT on all cores); a sweep runs cells in parallel
    /// instead.
    pub fn cct(
        &self,
        spec: &CctSpec,
        variant: &Variant,
        parallel: bool,
    ) -> Result<CctResult, Error> {
        self.cct_observed(spec, variant, parallel, &|_, _| {})
    }

    /// [`Self::cct`], calling `on_run(d, stable)` after each simulation of a fault
    /// duration `d` [s] (from the scan's threads too): the progress of a long search.
    pub fn cct_observed(
        &self,
        spec: &CctSpec,
        variant: &Variant,
        parallel: bool,
        on_run: &(dyn Fn(f64, bool) + Sync),
    ) -> Result<CctResult, Error> {
        self.check_search(spec, variant)?;
        let judge = |d: f64| {
            let r = self.fault_is_stable(spec, variant, d);
            if let Ok(stable) = r {
                on_run(d, stable);
            }
            r
        };
        let out = bisect::critical_clearing_time(
            &spec.search,
            |ds| {
                if parallel {
                    ds.par_iter().map(|&d| judge(d)).collect()
                } else {
                    ds.iter().map(|&d| judge(d)).collect()
                }
            },
            judge,
        )?;
        Ok(CctResult::new(spec, variant, &out, self.cct_criteria(spec)))
    }
}
