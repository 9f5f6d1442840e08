//! Design reports of excite: Markdown tables and SVG figures from plain data.
//!
//! The workbench runs a design (gains, every case × controller) and hands this crate a
//! [`Report`] — plain numbers with units, no dependence on the engines. This crate
//! validates it and writes the report folder ([`layout`]):
//! - [`tables`]: every table (design parameters, L(0), Ω, Ψ, K_mpc, K_lqr, poles with ζ,
//!   ωn and f, per-case metrics, QP statistics, the Lie-derivative table, versions);
//! - [`figures`]: one module per figure kind (time series, pole map, Laguerre functions),
//!   drawn with plotters' SVG backend;
//! - [`document`]: the `README.md` that puts them together, with findings derived from
//!   the data (which controller is stable, which fails, which is best on each metric);
//! - [`csv`]: the compact trajectory CSV of each run;
//! - [`staging`]: atomic writing (a temporary folder next to the target, renamed in).
//!
//! Equal input gives byte-equal tables and figures; only the timing columns depend on
//! the machine.
//!
//! ```no_run
//! # fn demo(report: &excite_report::Report) -> Result<(), excite_report::ReportError> {
//! let staging = excite_report::Staging::new(std::path::Path::new("reports/paper"))?;
//! // … the workbench writes data/<case>/<controller>/summary.json and the recording …
//! excite_report::write_report(report, staging.path())?;
//! staging.commit()?;
//! # Ok(()) }
//! ```

pub mod csv;
pub mod data;
pub mod document;
pub mod error;
pub mod figures;
pub mod format;
pub mod layout;
pub mod staging;
pub mod tables;

use std::path::Path;

pub use data::{
    CaseData, ControllerInfo, DesignData, EventSpan, LaguerreCurves, LieQuantity, LieRow,
    LineTrace, LoadSensitivity, LoadSensitivityRow, LocalStabilityData, MachineMetrics,
    MachineTrace, MarginCell, MarginSummary, MarginTable, Matrix, Meta, ModeRow, ModeSet, Outcome,
    Parameter, Pole, PssData, PssRow, QpStats, Report, RobustRow, RunData, TestbedCell,
    TestbedInfo, TestbedTable, Traces, off_nominal,
};
pub use document::DataFiles;
pub use error::ReportError;
pub use figures::Figure;
pub use staging::{Staging, remove_stale_temporaries, write_atomic};

/// What [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// Paths relative to the report folder, in writing order.
    pub files: Vec<String>,
    /// Total size of the files written by this crate [bytes].
    pub bytes: u64,
}

fn write(root: &Path, rel: &str, text: &str, out: &mut Written) -> Result<(), ReportError> {
    let path = root.join(rel);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| ReportError::io(dir, "cannot create the folder", e))?;
    }
    std::fs::write(&path, text).map_err(|e| ReportError::io(&path, "cannot write", e))?;
    out.files.push(rel.to_string());
    out.bytes += text.len() as u64;
    Ok(())
}

/// Write the report into the folder `root` (normally [`Staging::path`]): every run's
/// `trajectory.csv`, the figures, then `README.md`, which links the CSVs, the figures and
/// any `summary.json` / `recording.rrd` the workbench has already put there.
pub fn write_report(report: &Report, root: &Path) -> Result<Written, ReportError> {
    report.validate()?;
    let mut out = Written {
        files: Vec::new(),
        bytes: 0,
    };
    let mut files = DataFiles::default();
    for case in &report.cases {
        for run in report.runs_of(&case.name) {
            let key = run.controller.key.clone();
            let dir = layout::run_dir_rel(&case.name, &key);
            if let Some(tr) = &run.traces {
                let text = csv::trajectory_csv(tr, &report.machines);
                write(root, &format!("{dir}/{}", layout::CSV), &text, &mut out)?;
                files.csv.push((case.name.clone(), key.clone()));
            }
            if layout::run_dir(root, &case.name, &key)
                .join(layout::SUMMARY)
                .is_file()
            {
                files.summary.push((case.name.clone(), key));
            }
        }
    }
    files.recording = root.join(layout::RECORDING).is_file();
    let figures = figures::all(report)?;
    for f in &figures {
        write(
            root,
            &format!("{}/{}", layout::FIGURES, f.file),
            &f.svg,
            &mut out,
        )?;
    }
    let md = document::markdown(report, &figures, &files);
    write(root, layout::README, &md, &mut out)?;
    Ok(out)
}
