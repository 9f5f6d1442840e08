//! `excite cct DESIGN --fault bus:N | line:A-B@f [--controller avr,lqr,…] [--horizon T]
//! [--criterion pairwise|coi] [--limit-deg X] [--tol S] [--d-max S] [--json]`: the
//! critical clearing time of one fault per controller (`excite_study::margins`), with
//! the instability criterion and the horizon stated next to every number. With
//! `--perturb SPEC --samples N --seed S`, a Monte Carlo over the machine data and the
//! loading: per controller the share of samples stable at `--stable-at` and the CCT
//! distribution (median, 5–95 %).

use std::path::PathBuf;

use excite_study::Error as CliError;
use excite_study::margins::robust::{self, Perturbation};
use excite_study::margins::{CctSpec, CriteriaList, Criterion};
use excite_study::{ControllerKind, FaultArg, Study};

use super::run::parse_machine_model;
use excite_study::sim::MachineKind;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Design file (TOML).
    pub design: PathBuf,
    /// The fault: bus:N (bolted, removed after the duration) or line:A-B@FRACTION
    /// (bolted, cleared by opening the line).
    #[arg(long, value_parser = |s: &str| s.parse::<FaultArg>())]
    pub fault: FaultArg,
    /// Controllers, comma-separated (each with the design's settings).
    #[arg(long, value_delimiter = ',', default_value = "avr")]
    pub controller: Vec<ControllerKind>,
    /// The CCT search: criterion, horizon, durations, model.
    #[command(flatten)]
    pub search: super::cct::SearchArgs,
    /// Monte Carlo over the data: each machine's parameter and each load uniformly
    /// within ±the fraction, e.g. 'H=±20%,xd_p=±20%,load=±10%' (keys H, xd_p, xd, xq,
    /// Tdo_p, KA, TA, load); the power flow is solved again per sample.
    #[arg(long, value_parser = |s: &str| s.parse::<Perturbation>())]
    pub perturb: Option<Perturbation>,
    /// Monte Carlo samples (with --perturb; at most 10⁵, each a CCT search).
    #[arg(long, default_value_t = 20, requires = "perturb", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub samples: u32,
    /// Seed of the samples (sample k is stream k of a ChaCha8 generator seeded with it).
    #[arg(long, default_value_t = 1, requires = "perturb")]
    pub seed: u64,
    /// Clearing time [s] at which the share of stable samples is judged (with --perturb).
    #[arg(long, default_value_t = 0.12, requires = "perturb")]
    pub stable_at: f64,
    /// Print the results as JSON (one object per controller, in an array).
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<(), CliError> {
    let study = Study::load(super::load_design(&args.design)?, args.search.machine_model)?;
    let spec = args.search.spec(args.fault.clone());
    spec.validate()?;
    let variants = args
        .controller
        .iter()
        .map(|&k| study.variant(k, &Default::default()))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(p) = &args.perturb {
        let hb = super::progress::Heartbeat::new(&format!(
            "cct {} --perturb",
            excite_study::margins::fault_name(&args.fault)
        ));
        let r = robust::robustness_observed(
            &study,
            &spec,
            &variants,
            p,
            args.samples as usize,
            args.seed,
            args.stable_at,
            &|done, total| {
                hb.say(|| {
                    let left = hb.elapsed_s() * (total - done) as f64 / done as f64;
                    format!("{done}/{total} samples, about {left:.0} s left")
                })
            },
        )?;
        if args.json {
            let text = serde_json::to_string_pretty(&r)
                .map_err(|e| CliError::Runtime(format!("JSON output: {e}")))?;
            outln!("{text}");
        } else {
            for x in &r {
                outln!("{}", x.sentence());
            }
        }
        return Ok(());
    }
    let mut results = Vec::new();
    for v in &variants {
        let hb = super::progress::Heartbeat::new(&format!(
            "cct {} / {}",
            excite_study::margins::fault_name(&args.fault),
            v.label()
        ));
        let runs = std::sync::atomic::AtomicUsize::new(0);
        let r = study.cct_observed(&spec, v, true, &|d, stable| {
            let n = runs.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            hb.say(|| {
                format!(
                    "{n} simulations, the last a {:.4} s fault: {}",
                    d,
                    if stable { "stable" } else { "unstable" }
                )
            })
        })?;
        if !args.json {
            outln!("{}", r.sentence());
        }
        results.push(r);
    }
    if args.json {
        let text = if results.len() == 1 {
            serde_json::to_string_pretty(&results[0])
        } else {
            serde_json::to_string_pretty(&results)
        }
        .map_err(|e| CliError::Runtime(format!("JSON output: {e}")))?;
        outln!("{text}");
    }
    Ok(())
}

/// The options of a CCT search, shared by `excite cct` and `excite sweep`.
#[derive(Debug, clap::Args)]
pub struct SearchArgs {
    /// Simulated time after the fault onset [s].
    #[arg(long, default_value_t = 5.0)]
    pub horizon: f64,
    /// Instability criterion: pairwise (max |δi − δj|) or coi (max |δi − δ_COI|).
    #[arg(long, default_value = "pairwise", value_parser = |s: &str| s.parse::<Criterion>())]
    pub criterion: Criterion,
    /// Angle limit of the criterion [°].
    #[arg(long, default_value_t = 180.0)]
    pub limit_deg: f64,
    /// Stability criteria, comma-separated, of angle, frequency, voltage, settling: the
    /// angle is --criterion at --limit-deg, the others the design's [criteria] settings
    /// [default: the design's enabled criteria].
    #[arg(long, value_parser = |s: &str| s.parse::<CriteriaList>())]
    pub criteria: Option<CriteriaList>,
    /// Width of the final bracket [s].
    #[arg(long, default_value_t = 1e-3)]
    pub tol: f64,
    /// Shortest and longest fault duration searched [s].
    #[arg(long, default_value_t = 0.01)]
    pub d_min: f64,
    #[arg(long, default_value_t = 1.0)]
    pub d_max: f64,
    /// Fault onset [s].
    #[arg(long, default_value_t = 1.0)]
    pub t_fault: f64,
    /// Machine model of every machine (overrides [system] machine_model): a registered
    /// model, `two-axis`, `one-axis` or `classical`.
    #[arg(long, value_parser = parse_machine_model)]
    pub machine_model: Option<MachineKind>,
}

impl SearchArgs {
    /// The search of `fault` with these options.
    pub fn spec(&self, fault: FaultArg) -> CctSpec {
        let mut spec = CctSpec::new(fault);
        spec.t_fault = self.t_fault;
        spec.horizon_s = self.horizon;
        spec.criterion = self.criterion;
        spec.limit_deg = self.limit_deg;
        spec.criteria = self.criteria.as_ref().map(|c| c.0.clone());
        spec.search.tol = self.tol;
        spec.search.d_min = self.d_min;
        spec.search.d_max = self.d_max;
        spec
    }
}
