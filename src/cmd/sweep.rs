//! `excite sweep DESIGN --faults all-buses|all-lines|LIST [--controllers avr,lqr,…]
//! [--horizon T] [--criterion pairwise|coi] [--limit-deg X] [--tol S] [--shard i/n]
//! [--force] [--out DIR] [--design GRID [--max-points N]]`, and
//! `excite sweep --merge DIR… [--partial] --out DIR`: the
//! CCT of every fault × controller on all cores (`excite_study::margins::sweep`),
//! resumable (a rerun into the same folder of the same sweep skips finished cells) and
//! shardable.

use std::path::PathBuf;

use excite_study::Error as CliError;
use excite_study::margins::design_space;
use excite_study::margins::sweep::{self, Shard};
use excite_study::{ControllerKind, FaultArg, Study};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Design file (TOML); not with --merge.
    #[arg(required_unless_present = "merge")]
    pub design: Option<PathBuf>,
    /// Fault locations: all-buses, all-lines (line midpoints, cleared by opening the
    /// line) or a comma-separated list of bus:N and line:A-B@F.
    #[arg(long, required_unless_present = "merge")]
    pub faults: Option<String>,
    /// Controllers, comma-separated (each with the design's settings).
    #[arg(long, value_delimiter = ',', default_value = "avr,lqr,mpc,cmpc")]
    pub controllers: Vec<ControllerKind>,
    /// The CCT search: criterion, horizon, durations, model.
    #[command(flatten)]
    pub search: super::cct::SearchArgs,
    /// Compute only the cells k with k mod n = i (e.g. 0/4): one task of a job array.
    #[arg(long, value_parser = |s: &str| s.parse::<Shard>())]
    pub shard: Option<Shard>,
    /// Worker threads [default: the number of cores].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub jobs: Option<u32>,
    /// Output folder [default: runs/<design>/sweep].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Design-space sweep: a grid of design-file keys, e.g.
    /// 'mpc.p=0.5,1,1.5,3;mpc.tp=2,4,8;cmpc.n_points=5,10' — per point the gains are
    /// recomputed and the CCT of every fault, the control effort over the design's cases
    /// and the QP time are measured (design.csv, design.json, design_pareto.svg).
    #[arg(long = "design", value_name = "GRID", conflicts_with_all = ["shard", "merge"])]
    pub design_grid: Option<String>,
    /// Merge the cells of these sweep folders (shards of one sweep) into --out.
    #[arg(long, num_args = 1.., conflicts_with_all = ["design", "faults", "shard", "force"], requires = "out")]
    pub merge: Vec<PathBuf>,
    /// With --merge: write the merged tables even when cells are missing (a shard lost);
    /// without it an incomplete merge fails and writes nothing.
    #[arg(long, requires = "merge")]
    pub partial: bool,
    /// Discard the cells (or design points) already in --out and compute them all again
    /// (a folder of another sweep is otherwise refused, naming what differs).
    #[arg(long)]
    pub force: bool,
    /// Design-space sweep: the most grid points accepted (the grid's size is checked
    /// before any point, with an estimate of its time).
    #[arg(long, default_value_t = 1000, requires = "design_grid", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_points: u64,
}

pub fn run(args: Args) -> Result<(), CliError> {
    if !args.merge.is_empty() {
        let out = args.out.as_deref().expect("clap: --merge requires --out");
        let r = sweep::merge(&args.merge, out, args.partial)?;
        let total = r.spec.n_cells();
        errln!(
            "merged {} of the sweep's {total} cells from {} folder(s) into {}",
            r.cells.len(),
            args.merge.len(),
            out.display()
        );
        if r.cells.len() < total {
            let missing: Vec<usize> = (0..total)
                .filter(|k| !r.cells.iter().any(|c| c.index == *k))
                .collect();
            errln!(
                "warning (--partial): {} cells are missing ({}): a shard not run to its end \
                 or not given; the merged tables are incomplete",
                total - r.cells.len(),
                sweep::index_list(&missing)
            );
        }
        return Ok(());
    }
    let design = args
        .design
        .as_deref()
        .expect("clap: required without --merge");
    let study = Study::load(super::load_design(design)?, args.search.machine_model)?;
    let faults = sweep::faults(&study, args.faults.as_deref().expect("clap: required"))?;
    let base = args.search.spec(FaultArg::Bus(0));
    let variants = args
        .controllers
        .iter()
        .map(|&k| study.variant(k, &Default::default()))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(grid) = &args.design_grid {
        let axes = design_space::parse_grid(grid).map_err(CliError::Input)?;
        let out = args.out.clone().unwrap_or_else(|| {
            PathBuf::from("runs")
                .join(&study.file.spec.name)
                .join("design-sweep")
        });
        let t0 = std::time::Instant::now();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(args.jobs.map_or(0, |j| j as usize))
            .build()
            .map_err(|e| CliError::Runtime(format!("thread pool: {e}")))?;
        let bar = super::progress::Bar::new("design grid");
        let res = pool.install(|| {
            let plan = design_space::plan(&study, &axes, &args.controllers, &faults, &base);
            errln!(
                "design grid: {} points × {} controller(s) = {} rows, about {} simulations \
                 (at most {} points: --max-points)",
                plan.points,
                args.controllers.len(),
                plan.rows,
                plan.simulations,
                args.max_points
            );
            design_space::design_sweep_into(
                &study,
                &axes,
                &args.controllers,
                &faults,
                &base,
                &out,
                design_space::GridOptions {
                    max_points: args.max_points,
                    force: args.force,
                },
                &|p| {
                    // The rate of the points computed now (finished ones are free).
                    let left =
                        t0.elapsed().as_secs_f64() / p.computed as f64 * (p.total - p.done) as f64;
                    bar.count(
                        p.done,
                        p.total,
                        &format!("{}, about {} left", p.line, design_space::human_time(left)),
                    )
                },
            )
        });
        bar.finish();
        let res = res?;
        let r = &res.sweep;
        let write = |name: &str, text: &str| {
            let path = out.join(name);
            excite_study::report_writer::write_atomic(&path, text.as_bytes())
                .map_err(|e| CliError::Runtime(format!("{}: {e}", path.display())))
        };
        write("design.csv", &design_space::csv(r))?;
        write(
            "design.json",
            &serde_json::to_string_pretty(r).expect("the sweep serializes"),
        )?;
        let points: Vec<excite_study::report_writer::figures::pareto::ParetoPoint> = r
            .rows
            .iter()
            .filter_map(|row| {
                Some(excite_study::report_writer::figures::pareto::ParetoPoint {
                    controller: row.controller.clone(),
                    effort: row.effort,
                    cct_s: row.cct_mean_s?,
                    pareto: row.pareto,
                })
            })
            .collect();
        let svg = excite_study::report_writer::figures::pareto::pareto_svg(
            &points,
            &format!("{} ≥ {}°, {} s", r.criterion, r.limit_deg, r.horizon_s),
        )
        .map_err(|e| CliError::Runtime(e.to_string()))?;
        write(excite_study::report_writer::figures::pareto::FILE, &svg)?;
        for row in &r.rows {
            outln!(
                "{} [{}] {}: mean CCT {} ms, min {} ms, effort {:.4} pu²·s{}{}",
                row.point,
                row.design,
                row.controller,
                row.cct_mean_s
                    .map_or("—".into(), |c| format!("{:.1}", c * 1e3)),
                row.cct_min_s
                    .map_or("—".into(), |c| format!("{:.1}", c * 1e3)),
                row.effort,
                row.qp_ms
                    .map_or(String::new(), |q| format!(", QP {q:.1} ms/run")),
                if row.pareto { "  (Pareto)" } else { "" }
            );
        }
        errln!(
            "{} rows of {} points ({} computed now) in {:.1} s → {}",
            r.rows.len(),
            res.plan.points,
            res.computed,
            t0.elapsed().as_secs_f64(),
            out.join("design.csv").display()
        );
        return Ok(());
    }
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs")
            .join(&study.file.spec.name)
            .join("sweep")
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.map_or(0, |j| j as usize))
        .build()
        .map_err(|e| CliError::Runtime(format!("thread pool: {e}")))?;
    let bar = super::progress::Bar::new("sweep");
    let t0 = std::time::Instant::now();
    let r = pool.install(|| {
        sweep::sweep(
            &study,
            &base,
            &faults,
            &variants,
            args.shard.unwrap_or(Shard::ALL),
            args.force,
            &out,
            &|p| bar.count(p.done, p.total, p.line),
        )
    })?;
    bar.finish();
    let runs: usize = r.cells.iter().map(|c| c.runs).sum();
    errln!(
        "{} cells ({} computed now, {} simulations) in {:.1} s → {}",
        r.cells.len(),
        r.computed,
        runs,
        t0.elapsed().as_secs_f64(),
        out.join("sweep.csv").display()
    );
    Ok(())
}
