//! `excite powerflow`: Newton–Raphson power flow of a MATPOWER case, a PSS/E RAW case or
//! of a design's system.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use excite_study::Error as CliError;
use excite_study::grid::psse::RawCase;
use excite_study::grid::{
    BusType, GridError, InitialGuess, Network, PowerFlowOptions, PowerFlowSolution, bus_types,
    solve_power_flow_from,
};
use serde::Serialize;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// MATPOWER case file (format version 2, `.m`), PSS/E RAW file (versions 32, 33,
    /// `.raw`) or design file (`.toml`, whose `[system] network` and `slack_bus` are used).
    pub case: PathBuf,
    /// Slack bus (external bus number); overrides the case file and the design file.
    #[arg(long, value_name = "BUS")]
    pub slack: Option<u32>,
    /// Start from a flat voltage profile instead of the case's stored voltages.
    #[arg(long)]
    pub flat_start: bool,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct JsonBus {
    id: u32,
    vm: f64,
    va_deg: f64,
}

#[derive(Serialize)]
struct JsonGen {
    bus: u32,
    pg_mw: f64,
    qg_mvar: f64,
}

#[derive(Serialize)]
struct JsonOut {
    converged: bool,
    iterations: usize,
    buses: Vec<JsonBus>,
    gens: Vec<JsonGen>,
    losses_mw: f64,
}

/// Bad data is an input error (exit 2); a failed iteration is a runtime error (exit 1).
fn grid_error(e: GridError) -> CliError {
    match e {
        GridError::Diverged { .. } | GridError::SingularJacobian { .. } => {
            CliError::Runtime(e.to_string())
        }
        _ => CliError::Input(e.to_string()),
    }
}

/// The network file and the slack bus a CASE argument stands for.
fn resolve_case(case: &Path, slack_flag: Option<u32>) -> Result<(PathBuf, Option<u32>), CliError> {
    let is_toml = case
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let is_m = case
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("m") || e.eq_ignore_ascii_case("raw"));
    if is_toml {
        let file = super::load_design(case)?;
        let network = file.resolve(&file.spec.system.network);
        Ok((network, slack_flag.or(file.spec.system.slack_bus)))
    } else if is_m {
        Ok((case.to_path_buf(), slack_flag))
    } else {
        // Another file (a machine table, a result) is not read as MATPOWER text: its
        // first quote or bracket would be the error, not what it is.
        Err(CliError::Input(format!(
            "{}: expected a MATPOWER case file (`.m`, format version 2), a PSS/E RAW file \
             (`.raw`) or a design file (`.toml`); {}",
            case.display(),
            match case.extension() {
                Some(e) => format!("this is a `.{}` file", e.to_string_lossy()),
                None if case.is_dir() => "this is a directory".into(),
                None => "the name has no extension".into(),
            }
        )))
    }
}

pub fn run(args: Args) -> Result<(), CliError> {
    let (path, slack) = resolve_case(&args.case, args.slack)?;
    let is_raw = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    let net = if is_raw {
        // How the stored solution's controls were represented, on stderr.
        let case = RawCase::from_file(&path).map_err(grid_error)?;
        for note in &case.notes {
            eprintln!("note: {note}");
        }
        case.network
    } else {
        Network::from_matpower_file(&path).map_err(grid_error)?
    };
    let opts = PowerFlowOptions {
        slack,
        ..PowerFlowOptions::default()
    };
    let start = if args.flat_start {
        InitialGuess::Flat
    } else {
        InitialGuess::Case
    };
    // A numerical failure names the case it failed on (a reading error names it already).
    // A bad slack bus names where it came from (the flag or the design's key).
    let slack_source = match (args.slack, slack) {
        (Some(_), _) => " (--slack)",
        (None, Some(_)) => " ([system] slack_bus)",
        _ => "",
    };
    let pf = solve_power_flow_from(&net, &opts, start).map_err(|e| match grid_error(e) {
        CliError::Runtime(m) => CliError::Runtime(format!("{}: {m}", path.display())),
        CliError::Input(m) if m.contains("slack") => {
            CliError::Input(format!("{}: {m}{slack_source}", path.display()))
        }
        other => other,
    })?;
    let text = if args.json {
        json(&net, &pf)?
    } else {
        let kinds = bus_types(&net, slack).map_err(grid_error)?;
        table(&net, &pf, &kinds, &path)
    };
    super::write_stdout(&text)
}

fn json(net: &Network, pf: &PowerFlowSolution) -> Result<String, CliError> {
    let out = JsonOut {
        converged: pf.converged,
        iterations: pf.iterations,
        buses: net
            .buses
            .iter()
            .enumerate()
            .map(|(i, b)| JsonBus {
                id: b.id,
                vm: pf.vm[i],
                va_deg: pf.va[i].to_degrees(),
            })
            .collect(),
        gens: net
            .gens
            .iter()
            .enumerate()
            .filter(|(_, g)| g.in_service)
            .map(|(k, g)| JsonGen {
                bus: g.bus,
                pg_mw: pf.pg[k] * net.base_mva,
                qg_mvar: pf.qg[k] * net.base_mva,
            })
            .collect(),
        losses_mw: pf.losses_mw,
    };
    let mut text = serde_json::to_string_pretty(&out)
        .map_err(|e| CliError::Runtime(format!("cannot write JSON: {e}")))?;
    text.push('\n');
    Ok(text)
}

fn table(net: &Network, pf: &PowerFlowSolution, kinds: &[BusType], path: &Path) -> String {
    let mut o = String::new();
    let slack = kinds
        .iter()
        .position(|&k| k == BusType::Slack)
        .map_or(0, |i| net.buses[i].id);
    let _ = writeln!(
        o,
        "Power flow of `{}` ({}): converged in {} Newton iteration(s), max mismatch {:.2e} pu",
        net.name,
        path.display(),
        pf.iterations,
        pf.max_mismatch
    );
    let _ = writeln!(
        o,
        "slack bus {slack} (reference angle = its stored angle), base {} MVA; generator \
         reactive limits are not enforced",
        net.base_mva
    );
    let _ = writeln!(o);
    let _ = writeln!(o, "Buses");
    let _ = writeln!(
        o,
        "{:>6} {:>5} {:>10} {:>11} {:>10} {:>10}",
        "bus", "type", "Vm [pu]", "Va [deg]", "Pd [MW]", "Qd [MVAr]"
    );
    for (i, b) in net.buses.iter().enumerate() {
        let kind = match kinds[i] {
            BusType::Pq => "PQ",
            BusType::Pv => "PV",
            BusType::Slack => "slack",
        };
        let _ = writeln!(
            o,
            "{:>6} {:>5} {:>10.6} {:>11.6} {:>10.2} {:>10.2}",
            b.id,
            kind,
            pf.vm[i],
            pf.va[i].to_degrees(),
            b.pd + b.pi * pf.vm[i],
            b.qd + b.qi * pf.vm[i]
        );
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "Generators");
    let _ = writeln!(o, "{:>6} {:>11} {:>11}", "bus", "Pg [MW]", "Qg [MVAr]");
    let (mut pg_sum, mut qg_sum) = (0.0, 0.0);
    for (k, g) in net.gens.iter().enumerate().filter(|(_, g)| g.in_service) {
        let (p, q) = (pf.pg[k] * net.base_mva, pf.qg[k] * net.base_mva);
        pg_sum += p;
        qg_sum += q;
        let _ = writeln!(o, "{:>6} {:>11.3} {:>11.3}", g.bus, p, q);
    }
    let _ = writeln!(o, "{:>6} {:>11.3} {:>11.3}", "total", pg_sum, qg_sum);
    let _ = writeln!(o);
    // Constant-power plus constant-current load at the solved voltages (the
    // constant-admittance part is a shunt of the Y-bus, as MATPOWER's GS, BS).
    let pd: f64 = net
        .buses
        .iter()
        .zip(&pf.vm)
        .map(|(b, v)| b.pd + b.pi * v)
        .sum();
    let qd: f64 = net
        .buses
        .iter()
        .zip(&pf.vm)
        .map(|(b, v)| b.qd + b.qi * v)
        .sum();
    let _ = writeln!(o, "Load: {pd:.3} MW, {qd:.3} MVAr");
    let _ = writeln!(o, "Losses: {:.4} MW", pf.losses_mw);
    o
}
