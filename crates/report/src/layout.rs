//! The report folder:
//!
//! ```text
//! README.md                                 the report
//! figures/*.svg                             the figures
//! data/<case>/<controller>/trajectory.csv   signals of one run (see crate::csv)
//! data/<case>/<controller>/summary.json     the run summary (written by the workbench)
//! data/recording.rrd                        the Rerun recording (written by the workbench)
//! ```

use std::path::{Path, PathBuf};

/// The report document.
pub const README: &str = "README.md";
/// Folder of the figures.
pub const FIGURES: &str = "figures";
/// Folder of the data.
pub const DATA: &str = "data";
/// A run's trajectory file.
pub const CSV: &str = "trajectory.csv";
/// A run's summary file.
pub const SUMMARY: &str = "summary.json";
/// The recording, relative to the report folder.
pub const RECORDING: &str = "data/recording.rrd";

/// A run's data folder relative to the report folder (`/`-separated, for links).
pub fn run_dir_rel(case: &str, controller: &str) -> String {
    format!("{DATA}/{case}/{controller}")
}

/// A run's data folder inside the report folder `root`.
pub fn run_dir(root: &Path, case: &str, controller: &str) -> PathBuf {
    root.join(DATA).join(case).join(controller)
}
