//! A run streamed to its output folder: the simulator keeps a window of rows
//! ([`excite_sim::Simulation::run_streamed`]), and [`TrajectoryCsv`] writes every block
//! it drops to `trajectory.csv` as it goes, then the rows left at the end; the summary
//! is written after. Memory then holds the window, not the run (a 39-bus row with its
//! states is about 1.5 KB; what stays per row is the metrics' tape of t and Δω, 88 B).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use excite_sim::{RowObserver, Scenario, SimResult, Trajectory};

use crate::{Error, summary_json};

/// Rows a streamed `excite run` keeps in memory: it hands on the oldest half whenever it
/// holds twice this many.
pub const STREAM_WINDOW_ROWS: usize = 4096;

/// `trajectory.csv` written block by block while a streamed run goes on (a
/// [`RowObserver`]: the header with the first row, each block as the simulator drops
/// it), finished with the rows the run kept ([`TrajectoryCsv::finish`]). The file is
/// written where it is asked to be: the caller's folder is a staging folder.
pub struct TrajectoryCsv {
    path: PathBuf,
    w: Option<BufWriter<File>>,
    /// The run's index of the next row to write.
    next: usize,
    /// Whether the header line is written.
    header: bool,
    /// The first write error (the simulator cannot be told; [`Self::finish`] returns it).
    error: Option<std::io::Error>,
}

impl TrajectoryCsv {
    /// Create `path` (a new file).
    pub fn create(path: &Path) -> Result<Self, Error> {
        let f = File::create(path).map_err(|e| {
            Error::Runtime(format!(
                "{}: cannot write trajectory.csv: {e}",
                path.display()
            ))
        })?;
        Ok(TrajectoryCsv {
            path: path.to_path_buf(),
            w: Some(BufWriter::with_capacity(1 << 16, f)),
            next: 0,
            header: false,
            error: None,
        })
    }

    /// Write the rows of `tr` from the next one to `upto` (the run's indices).
    fn write_to(&mut self, tr: &Trajectory, upto: usize) {
        let Some(w) = &mut self.w else {
            return;
        };
        let result = (|| {
            if !self.header {
                tr.write_csv_header(w)?;
                self.header = true;
            }
            if upto > self.next {
                tr.write_csv_rows(w, self.next - tr.first_row..upto - tr.first_row)?;
            }
            Ok(())
        })();
        match result {
            Ok(()) => self.next = self.next.max(upto),
            Err(e) => {
                self.error = Some(e);
                self.w = None;
            }
        }
    }

    /// Write the rows the run kept (`result`'s trajectory, the tail of the run) and
    /// close the file; the first write error, if any, naming the file.
    pub fn finish(mut self, result: &SimResult) -> Result<(), Error> {
        let tr = &result.trajectory;
        if self.next < tr.first_row {
            self.error.get_or_insert_with(|| {
                std::io::Error::other(format!(
                    "rows {}..{} were dropped unwritten",
                    self.next, tr.first_row
                ))
            });
        } else {
            self.write_to(tr, tr.end_row());
        }
        if let Some(mut w) = self.w.take()
            && let Err(e) = w.flush()
        {
            self.error.get_or_insert(e);
        }
        match self.error {
            None => Ok(()),
            Some(e) => Err(Error::Runtime(format!(
                "{}: cannot write trajectory.csv: {e}",
                self.path.display()
            ))),
        }
    }
}

impl RowObserver for TrajectoryCsv {
    fn recorded(&mut self, tr: &Trajectory) {
        // The header goes out with the first row; the rows wait for their block.
        if !self.header {
            self.write_to(tr, 0);
        }
    }

    fn evicting(&mut self, tr: &Trajectory, upto: usize) {
        self.write_to(tr, upto);
    }
}

/// Write `DIR/summary.json` of a run whose `trajectory.csv` was streamed (beside its
/// target and renamed, as [`crate::write_run`] does).
pub fn write_summary(dir: &Path, scenario: &Scenario, result: &SimResult) -> Result<(), Error> {
    let io = |e: std::io::Error| {
        Error::Runtime(format!("{}: cannot write summary.json: {e}", dir.display()))
    };
    let tmp = dir.join(format!(".summary.json.tmp-{}", std::process::id()));
    let json = serde_json::to_string_pretty(&summary_json(scenario, result)).expect("json");
    let written = std::fs::write(&tmp, json + "\n")
        .and_then(|_| std::fs::rename(&tmp, dir.join("summary.json")))
        .map_err(io);
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
