//! `excite run`: one scenario of a design with one controller.
//!
//! `excite run DESIGN [--case NAME] [--controller avr|lqr|mpc|cmpc] [--lie paper|exact]
//! [--anti-windup true|false] [--sample-dt SECONDS] [--out DIR]` with quick overrides
//! (`--fault bus:N`, `--fault line:A-B@F`, `--trip A-B`, `--t-fault T`, `--t-clear T`,
//! `--t-end T`, `--machine-model M`). Writes `DIR/trajectory.csv` and `DIR/summary.json`
//! (and the Rerun recording `DIR/recording.rrd`, see `view.rs`: `--rrd`, `--no-rrd`,
//! `--spawn`, `--connect`) and one line of summary to stderr; a run that takes longer
//! than 2 s shows its progress (`--progress auto|always|never`). `--bench N` repeats the
//! integration N times and prints the median and minimum wall time with the step and
//! evaluation counts.

use excite_study::control::FblDiagnosticsExt as _;
use std::path::{Path, PathBuf};

use excite_study::Error as CliError;
use excite_study::control::cmpc::Constraint;
use excite_study::control::fbl::{LieSource, SpeedReference};
use excite_study::sim::MachineKind;
use excite_study::streamed::{STREAM_WINDOW_ROWS, TrajectoryCsv, write_summary};
use excite_study::{
    ControlOverrides, ControllerKind, FaultArg, Job, Outcome, ScenarioOverrides, Study, parse_line,
};

/// A machine model by its registered name (`MachineKind::parse`: the registry lists the
/// models in its error).
pub fn parse_machine_model(s: &str) -> Result<MachineKind, String> {
    MachineKind::parse(s)
}

fn parse_fault(s: &str) -> Result<FaultArg, String> {
    s.parse()
}

fn parse_lie(s: &str) -> Result<LieSource, String> {
    s.parse()
}

fn parse_trip(s: &str) -> Result<(u32, u32), String> {
    parse_line(s).ok_or_else(|| format!("`{s}`: expected A-B (two bus numbers)"))
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Design file (TOML).
    pub design: PathBuf,
    /// Case of the design to run (without it, the overrides define the scenario).
    #[arg(long)]
    pub case: Option<String>,
    /// Controller: avr, lqr (FBL-LQR), mpc (analytic FBL-MPC) or cmpc (constrained
    /// FBL-MPC, a QP with the field limits every control period).
    #[arg(long, default_value = "avr")]
    pub controller: ControllerKind,
    /// Lie-derivative source of the FBL controllers: paper or exact (overrides
    /// [control] lie).
    #[arg(long, value_parser = parse_lie)]
    pub lie: Option<LieSource>,
    /// Anti-windup of the FBL-MPC state: true or false (overrides [control] anti_windup).
    #[arg(long)]
    pub anti_windup: Option<bool>,
    /// Speed reference of the FBL output Δω: nominal (ω0), coi (the centre-of-inertia
    /// speed) or a speed in rad/s (overrides [control] omega_ref).
    #[arg(long)]
    pub omega_ref: Option<SpeedReference>,
    /// Control period Δt [s] of the MPC laws: 0 = continuous (the default for mpc);
    /// cmpc needs Δt > 0 [default for cmpc: [cmpc] sample_dt, 0.01].
    #[arg(long)]
    pub sample_dt: Option<f64>,
    /// Constraint sets of cmpc, comma-separated: field (the field voltage itself),
    /// command (the exciter's command KA (Vref + Vc − Vt)), vc (|Vc| ≤ [cmpc] vc_max)
    /// [default: [cmpc] constraints, field].
    #[arg(long, value_delimiter = ',', value_parser = |s: &str| s.parse::<Constraint>())]
    pub constraints: Option<Vec<Constraint>>,
    /// Output folder [default: runs/<design>/<case>-<label>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Fault replacing the case's disturbances: bus:N or line:A-B@FRACTION (repeatable).
    #[arg(long, value_parser = parse_fault)]
    pub fault: Vec<FaultArg>,
    /// Branch A-B opened (repeatable), like --fault.
    #[arg(long, value_parser = parse_trip)]
    pub trip: Vec<(u32, u32)>,
    /// Time the disturbances are applied [s]; with --case, the case's events all move
    /// with its first onset (their spacing kept).
    #[arg(long)]
    pub t_fault: Option<f64>,
    /// Time the disturbances are removed [s]; with --case, the case's clearing (the
    /// first disturbance's end and every event at that instant, e.g. the opening of a
    /// faulted line) moves to it, and a permanent opening stays permanent.
    #[arg(long)]
    pub t_clear: Option<f64>,
    /// End of the run [s].
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Machine model of every machine (overrides [system] machine_model): a registered
    /// model, `two-axis`, `one-axis` or `classical`.
    #[arg(long, value_parser = parse_machine_model)]
    pub machine_model: Option<MachineKind>,
    /// Benchmark: repeat the integration N times (default 20, at most 10000) and print
    /// timings.
    #[arg(long, num_args = 0..=1, default_missing_value = "20", value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub bench: Option<u32>,
    /// Progress of the run on stderr (simulated time against t_end): auto shows it once
    /// the run has taken 2 s, always from the start, never not at all.
    #[arg(long, value_enum, default_value = "auto")]
    pub progress: super::progress::ProgressMode,
    /// Record the local stability along the run every DT seconds [default: 0.05]: the
    /// largest real part of the closed-loop Jacobian and its top 3 participating states
    /// (column `max_re_lambda` of trajectory.csv, `local_stability` of summary.json, the
    /// recording). Off by default (it linearizes the closed loop at each sample).
    #[arg(long, value_name = "DT", num_args = 0..=1, default_missing_value = "0.05")]
    pub local_stability: Option<f64>,
    /// Rerun recording (written to OUT/recording.rrd by default).
    #[command(flatten)]
    pub recording: super::view::RecordingArgs,
}

/// Swap the finished run folder in.
fn commit(stage: excite_study::report_writer::Staging) -> Result<(), CliError> {
    stage
        .commit()
        .map(|_| ())
        .map_err(|e| CliError::Runtime(format!("--out: {e}")))
}

pub fn run(args: Args) -> Result<(), CliError> {
    let file = super::load_design(&args.design)?;
    let design_name = file.spec.name.clone();
    let mut study = Study::load(file, args.machine_model)?;
    if let Some(dt) = args.local_stability {
        study.settings.local_stability_dt = Some(dt);
        study
            .settings
            .validate()
            .map_err(|e| CliError::Input(format!("--local-stability {dt}: {e}")))?;
    }
    let overrides = ScenarioOverrides {
        faults: args.fault.clone(),
        trips: args.trip.clone(),
        t_fault: args.t_fault,
        t_clear: args.t_clear,
        t_end: args.t_end,
    };
    let scenario = study.scenario(args.case.as_deref(), &overrides)?;
    let control = ControlOverrides {
        lie: args.lie,
        anti_windup: args.anti_windup,
        sample_dt: args.sample_dt,
        constraints: args.constraints.clone(),
        omega_ref: args.omega_ref,
        output: None,
    };
    control.check_applies(args.controller)?;
    let variant = study.variant(args.controller, &control)?;
    let label = variant.label();
    let sim = study.simulation(&scenario)?;
    let job = Job {
        scenario: scenario.clone(),
        variant: variant.clone(),
    };
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs")
            .join(&design_name)
            .join(format!("{}-{label}", scenario.name))
    });
    // The output folder is checked before any work, and everything is written into a
    // staging folder beside it that replaces it at the end: an interrupted or failed run
    // leaves an earlier result as it was, byte for byte.
    args.recording.check_target()?;
    let stage =
        excite_study::report_writer::Staging::new_for(&out, "a run's output folder", |dir| {
            dir.join("summary.json").is_file()
        })
        .map_err(|e| CliError::Input(format!("--out: {e}")))?;
    let dir = stage.path().to_path_buf();
    // The Rerun recording is opened, and everything of it that does not depend on the
    // trajectory (design panel, styles, layout) written, on a second thread while the
    // simulator runs; that thread then takes blocks of rows as the simulator streams them
    // (`excite_study::viewer::stream`, whenever it is idle). The rest of the run is written
    // alongside trajectory.csv and summary.json.
    let run_label = label.clone();
    let mut plan = excite_study::viewer::run_plan(&sim, &scenario.name, &run_label);
    if variant.kind == ControllerKind::Cmpc {
        plan.qp_machines = study.fbl_settings(&variant)?.machines;
    }
    // No recording, no stream (and no check of the names as entity-path parts).
    let stream = match args.recording.records() {
        true => Some(
            excite_study::viewer::stream(
                &sim,
                &scenario.name,
                &run_label,
                excite_study::viewer::StreamOptions::default(),
            )
            .map_err(|e| CliError::Runtime(format!("viewer: {e}")))?,
        ),
        false => None,
    };
    let (rows, feed) = stream.unzip();
    let (result, rows, recorded) = std::thread::scope(|s| {
        // (the recording, or its error and the file it had created)
        let prepared = s.spawn(
            || -> Result<super::view::Recorder, (CliError, Option<PathBuf>)> {
                let mut r = super::view::Recorder::open(
                    &args.recording,
                    &dir.join("recording.rrd"),
                    Some(&out.join("recording.rrd")),
                    &format!("excite run {} / {label}", scenario.name),
                )
                .map_err(|e| (e, None))?;
                let prepared = (|| {
                    r.design(&study)?;
                    r.announce(plan)?;
                    match feed {
                        Some(f) => r.feed(f),
                        None => Ok(()),
                    }
                })();
                match prepared {
                    Ok(()) => Ok(r),
                    Err(e) => Err((e, r.file().map(Path::to_path_buf))),
                }
            },
        );
        // The stream lives in this scope: if the run panics, it is dropped while
        // unwinding, which ends the recording thread's wait for blocks.
        let mut rows = rows;
        // The rows go to trajectory.csv (and the recording) block by block as the
        // simulator drops them: memory holds a window, not the run.
        let result = TrajectoryCsv::create(&dir.join("trajectory.csv")).and_then(|mut csv| {
            let mut observers: Vec<&mut dyn excite_study::sim::RowObserver> = vec![&mut csv];
            if let Some(r) = rows.as_mut() {
                observers.push(r);
            }
            let mut tee = excite_study::sim::Tee(observers);
            let mut progress = super::progress::RunProgress::new(
                &format!("{} / {label}", scenario.name),
                scenario.t_end,
                args.progress,
                Some(&mut tee),
            );
            let result = study.execute_streamed(&job, &mut progress, STREAM_WINDOW_ROWS);
            progress.finish();
            drop(progress);
            drop(tee);
            result.map(|r| (r, csv))
        });
        let result = result.and_then(|(o, csv)| match o.outcome {
            Outcome::Done(run) => Ok((run, csv)),
            Outcome::NotRun(m) => Err(CliError::Runtime(m)),
        });
        if let Some(r) = &mut rows {
            r.close();
        }
        let recorded = prepared.join().unwrap_or_else(|_| {
            Err((
                CliError::Runtime("the recording thread panicked".into()),
                None,
            ))
        });
        (result, rows, recorded)
    });
    // A recording that failed, or whose run failed, is not left behind half-written.
    let remove = super::view::remove_recording;
    let (result, csv) = match result {
        Ok(r) => r,
        Err(e) => {
            match recorded {
                Ok(r) => {
                    let file = r.file().map(Path::to_path_buf);
                    drop(r);
                    remove(file.as_deref());
                }
                Err((_, file)) => remove(file.as_deref()),
            }
            return Err(e);
        }
    };
    errln!("{}  → {}", result.result.summary.one_line(), out.display());
    let recorder = match recorded {
        Ok(r) => r,
        Err((e, file)) => {
            // The run's own outputs are still written; then the recording's error.
            csv.finish(&result.result)?;
            write_summary(&dir, &scenario, &result.result)?;
            remove(file.as_deref());
            commit(stage)?;
            return Err(e);
        }
    };
    let rest = match (&rows, recorder.is_recording()) {
        (Some(rows), true) => rows
            .rest(sim.model(), &result.result)
            .map_err(|e| CliError::Runtime(format!("viewer: {e}")))?,
        _ => None,
    };
    super::view::record_alongside(recorder, rest, result.qp_log(), || {
        csv.finish(&result.result)?;
        write_summary(&dir, &scenario, &result.result)
    })?;
    commit(stage)?;
    // A failed integration is not a result: the outputs up to the failure are kept (to
    // look at), and the command fails with the reason.
    if let Some((t, why)) = result.result.summary.failure() {
        return Err(CliError::Runtime(format!(
            "{} / {label}: the integration failed at t = {t} s: {why}; the outputs up to \
             then are in {}",
            scenario.name,
            out.display()
        )));
    }
    let d = &result.result.summary.controller_diagnostics;
    if let (Some(q), Some(s)) = (d.qp(), d.sampled()) {
        let q = &q.qp;
        errln!(
            "  qp: {} solves, median {:.1} µs, p99 {:.1} µs, {} fallbacks, {} slack activations; \
             max field violation {:.3e} pu",
            q.solves,
            q.median_us,
            q.p99_us,
            q.fallbacks,
            q.slack_activations,
            s.max_field_violation_pu
        );
    }
    if let Some(reps) = args.bench {
        let reps = reps as usize;
        let mut walls = Vec::with_capacity(reps);
        let mut last = result.result.summary;
        for _ in 0..reps {
            let r = match study.execute(&job, None)?.outcome {
                Outcome::Done(run) => run.result,
                Outcome::NotRun(m) => return Err(CliError::Runtime(m)),
            };
            walls.push(r.summary.wall_s);
            last = r.summary;
        }
        walls.sort_by(f64::total_cmp);
        outln!(
            "bench {} / {}: {} runs of {} s simulated: median {:.3} ms, min {:.3} ms, max {:.3} ms; \
             {} steps ({} rejected), {} rhs evaluations (+{} for output and events); {}",
            scenario.name,
            label,
            reps,
            scenario.t_end,
            walls[reps / 2] * 1e3,
            walls[0] * 1e3,
            walls[reps - 1] * 1e3,
            last.steps,
            last.rejected_steps,
            last.rhs_evals,
            last.aux_evals,
            last.integrator
        );
    }
    Ok(())
}
