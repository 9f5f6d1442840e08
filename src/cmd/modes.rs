//! `excite modes DESIGN [--controller C] [--lie paper|exact] [--json] [--all]`: the
//! small-signal modes of the design's pre-disturbance operating point (first case).
//!
//! `--controller avr` (the default) uses the exact plant Jacobian (automatic
//! differentiation); a continuous FBL law (`lqr`, `mpc`) the closed-loop Jacobian by
//! central differences, with each mode marked as one of the designed loop's poles or
//! as zero dynamics / other. The table shows the 12 least-damped modes (σ, ω, f, ζ, the
//! kind — electromechanical modes marked — and the top 3 participations); `--json`
//! prints the [`ModeReport`]: `{"design", "case", "controller", "jacobian", "n_states",
//! "normalisation_residual", "condition", "reference"?, "modes": [{"re", "im",
//! "freq_hz", "zeta", "kind", "participation": [{"state", "p"}, …], "shape"?:
//! [{"machine", "magnitude", "angle_deg"}, …], "origin"?, "designed_pole"?}, …],
//! "fbl"?: {"designed", "tolerance", "matched", "max_distance"}}` with the 12
//! least-damped modes and their top 5 participations. `--all`: every mode, and in JSON
//! every state's participation.

use std::path::PathBuf;

use excite_study::Error as CliError;
use excite_study::control::fbl::LieSource;
use excite_study::modes::ModeReport;
use excite_study::sim::analysis::{ModalOptions, ModeKind, Origin};
use excite_study::{ControlOverrides, ControllerKind, Study};

/// Modes shown without `--all`.
const SHOWN: usize = 12;
/// Participations per mode in the table.
const TABLE_TOP: usize = 3;

fn parse_lie(s: &str) -> Result<LieSource, String> {
    s.parse()
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Design file (TOML).
    pub design: PathBuf,
    /// Controller: avr (exact plant Jacobian), or a continuous FBL law, lqr or mpc
    /// (closed-loop Jacobian by central differences).
    #[arg(long, default_value = "avr")]
    pub controller: ControllerKind,
    /// Lie-derivative source of the FBL controllers: paper or exact (overrides
    /// [control] lie).
    #[arg(long, value_parser = parse_lie)]
    pub lie: Option<LieSource>,
    /// Print the modes as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Every mode (default: the 12 least damped), and in JSON every participation.
    #[arg(long)]
    pub all: bool,
    /// The zero dynamics of the FBL output instead (the Δω of the controlled machines,
    /// relative degree 3): the dynamics an FBL law leaves free, with the states that
    /// take part (lqr, mpc, cmpc).
    #[arg(long)]
    pub zero_dynamics: bool,
}

pub fn run(args: Args) -> Result<(), CliError> {
    let file = super::load_design(&args.design)?;
    let study = Study::load(file, None)?;
    let control = ControlOverrides {
        lie: args.lie,
        ..ControlOverrides::default()
    };
    control.check_applies(args.controller)?;
    let variant = study.variant(args.controller, &control)?;
    if args.zero_dynamics {
        let top = if args.all { usize::MAX } else { TABLE_TOP };
        let z = study.zero_dynamics(&variant, top)?;
        if args.json {
            let text = serde_json::to_string(&z)
                .map_err(|e| CliError::Runtime(format!("JSON output: {e}")))?;
            outln!("{text}");
            return Ok(());
        }
        outln!(
            "Zero dynamics of the {} outputs of {} (`{}`, {}, at the equilibrium of `{}`): {} modes",
            z.output,
            z.machines.join(", "),
            z.design,
            z.controller,
            z.case,
            z.zero_dynamics.len()
        );
        outln!(
            "{:>12} {:>12}  states (participation factors)",
            "Re [1/s]",
            "Im [rad/s]"
        );
        for m in &z.zero_dynamics {
            let states: Vec<String> = m
                .participation
                .iter()
                .map(|p| format!("{} {:.2}", p.state, p.share))
                .collect();
            outln!("{:>12.5} {:>12.5}  {}", m.re, m.im, states.join(", "));
        }
        return Ok(());
    }
    let options = if args.all {
        ModalOptions { top: usize::MAX }
    } else {
        ModalOptions::default()
    };
    let mut report = study.modes_with(&variant, &options)?;
    let unstable = report
        .modes
        .iter()
        .filter(|m| m.re > 1e-6 && m.kind != ModeKind::Reference)
        .count();
    // The designed modes, listed whether or not they are among the modes shown.
    let designed: Vec<String> = report
        .modes
        .iter()
        .filter(|m| m.origin == Some(Origin::Designed))
        .map(|m| {
            if m.im > 0.0 {
                format!("{:.5} ± {:.5}j", m.re, m.im)
            } else {
                format!("{:.5}", m.re)
            }
        })
        .collect();
    if !args.all {
        report.modes.truncate(SHOWN);
    }
    if args.json {
        let text = serde_json::to_string(&report)
            .map_err(|e| CliError::Runtime(format!("JSON output: {e}")))?;
        outln!("{text}");
    } else {
        print_table(&report, args.all, unstable, &designed)?;
    }
    Ok(())
}

fn print_table(
    r: &ModeReport,
    all: bool,
    unstable: usize,
    designed: &[String],
) -> Result<(), CliError> {
    outln!(
        "Modes of `{}` at the pre-disturbance equilibrium of `{}` with {}: {} states",
        r.design,
        r.case,
        r.controller,
        r.n_states
    );
    outln!(
        "Jacobian: {}; eigenvectors: κ(R) = {:.1e}, max |L·R − I| = {:.1e}",
        r.jacobian.describe(),
        r.condition,
        r.normalisation_residual
    );
    if let Some(f) = &r.fbl {
        outln!(
            "Designed loop poles found among the closed-loop modes: {} of {} (tolerance \
             {:.0e} relative, largest distance {:.1e}); the other modes are the zero \
             dynamics of the linearized outputs and the rest of the system",
            f.matched,
            f.designed.len(),
            f.tolerance,
            f.max_distance
        );
    }
    outln!(
        "{} modes, least damped first (* = electromechanical: 0.1–2.5 Hz, largest \
         participation in a δ or Δω):",
        if all { "All" } else { "The least-damped" }
    );
    outln!();
    let fbl = r.fbl.is_some();
    out!(
        "  {:>11} {:>11} {:>8} {:>9}  {:<18}",
        "σ [1/s]",
        "ω [rad/s]",
        "f [Hz]",
        "ζ",
        "kind"
    );
    if fbl {
        out!(" {:<10}", "origin");
    }
    outln!(" top participations");
    for m in &r.modes {
        let mark = if m.kind == ModeKind::Electromechanical {
            "*"
        } else {
            " "
        };
        let top: Vec<String> = m
            .participation
            .iter()
            .take(TABLE_TOP)
            .map(|p| format!("{} {:.2}", p.state, p.p))
            .collect();
        let zeta = if m.kind == ModeKind::Reference {
            "—".to_string()
        } else {
            format!("{:.4}", m.zeta)
        };
        out!(
            "{mark} {:>11.5} {:>11.5} {:>8.4} {zeta:>9}  {:<18}",
            m.re,
            m.im,
            m.freq_hz,
            m.kind.as_str()
        );
        if fbl {
            let origin = match m.origin {
                Some(Origin::Designed) => "designed",
                _ => "zero/other",
            };
            out!(" {origin:<10}");
        }
        outln!(" {}", top.join(", "));
    }
    outln!();
    if !designed.is_empty() {
        outln!(
            "designed modes (closed-loop eigenvalues at the designed poles): {}",
            designed.join(", ")
        );
    }
    if r.modes.iter().any(|m| m.kind == ModeKind::Reference) {
        match &r.reference {
            Some(e) => outln!(
                "reference: |λ| < 1e-4 — the angle reference (a uniform shift of every δ) and, \
                 without damping or governors, the frequency drift: a Jordan block (the \
                 Jacobian is defective), so the modes were found in angles relative to {}'s \
                 and lifted to the full state; the two zero modes have no participation \
                 factors of their own (listed: the reference's right eigenvector, the \
                 drift's relative-angle participations).",
                e.machine
            ),
            None => outln!(
                "reference: |λ| < 1e-4 — the angle reference (a uniform shift of every δ), \
                 and any other zero eigenvalue."
            ),
        }
    }
    outln!(
        "{unstable} mode(s) with σ > 0{}",
        if unstable > 0 {
            ": the operating point is small-signal unstable"
        } else {
            ""
        }
    );
    Ok(())
}
