//! The sink interface the workbench logs into, and what a sink reports when finished.

use std::fmt;
use std::path::PathBuf;

use crate::ViewerError;
use crate::record::{DesignRecord, RunPlan, RunRecord};

/// Where runs and designs go. The simulator and the command-line tool talk to this trait
/// only; [`crate::RerunSink`] implements it for Rerun, [`NullSink`] discards everything.
///
/// A run can be delivered whole (from a finished trajectory) or in consecutive blocks of
/// rows while the simulator runs; every call appends. Runs may be announced first
/// ([`Sink::announce`]), so that what does not depend on the trajectory is written while
/// the simulator runs. Calls after [`Sink::finish`] fail with [`ViewerError::Finished`].
pub trait Sink {
    /// Announce runs before their data: their series styles are logged and the layout of
    /// everything announced or logged so far is sent at once. Announcing is optional; a
    /// run whose data brings entities the layout did not have is laid out again at
    /// [`Sink::finish`].
    fn announce(&mut self, runs: &[RunPlan]) -> Result<(), ViewerError>;
    /// Log one run, or the next block of rows of a run.
    fn run(&mut self, run: &RunRecord<'_>) -> Result<(), ViewerError>;
    /// Log the gain diagnostics of a design (once per recording).
    fn design(&mut self, design: &DesignRecord) -> Result<(), ViewerError>;
    /// Complete the recording (layout, flush, file footer) and report where it went.
    fn finish(&mut self) -> Result<SinkReport, ViewerError>;
}

/// A sink that checks and discards everything (no recording).
#[derive(Debug, Default)]
pub struct NullSink {
    finished: bool,
    runs: usize,
    rows: usize,
}

impl Sink for NullSink {
    fn announce(&mut self, runs: &[RunPlan]) -> Result<(), ViewerError> {
        if self.finished {
            return Err(ViewerError::Finished);
        }
        runs.iter().try_for_each(RunPlan::validate)
    }
    fn run(&mut self, run: &RunRecord<'_>) -> Result<(), ViewerError> {
        if self.finished {
            return Err(ViewerError::Finished);
        }
        run.validate()?;
        self.runs += 1;
        self.rows += run.t.len();
        Ok(())
    }
    fn design(&mut self, design: &DesignRecord) -> Result<(), ViewerError> {
        if self.finished {
            return Err(ViewerError::Finished);
        }
        design.validate()
    }
    fn finish(&mut self) -> Result<SinkReport, ViewerError> {
        if self.finished {
            return Err(ViewerError::Finished);
        }
        self.finished = true;
        Ok(SinkReport {
            blocks: self.runs,
            rows: self.rows,
            ..SinkReport::default()
        })
    }
}

/// Something the user should know that did not stop the recording (e.g. no viewer could
/// be started: the file is still written).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Notice(pub String);

impl fmt::Display for Notice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// State of the live-viewer connection of a sink.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum LiveStatus {
    /// No live viewer was requested.
    #[default]
    NotRequested,
    /// Data was streamed to the viewer at this URL.
    Streaming { url: String },
    /// A live viewer was requested but could not be used (see the notices).
    Unavailable,
}

/// What a finished sink wrote.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SinkReport {
    /// The recording file, if one was written.
    pub file: Option<PathBuf>,
    /// Its size \[bytes\].
    pub file_bytes: u64,
    /// The live viewer.
    pub live: LiveStatus,
    /// Run blocks logged.
    pub blocks: usize,
    /// Time rows logged (over all blocks).
    pub rows: usize,
    /// Things the user should know (viewer not found, version mismatch, …).
    pub notices: Vec<Notice>,
}

impl fmt::Display for SinkReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if let Some(p) = &self.file {
            parts.push(format!(
                "recording written to {} ({:.1} KiB)",
                p.display(),
                self.file_bytes as f64 / 1024.0
            ));
        }
        match &self.live {
            LiveStatus::NotRequested => {}
            LiveStatus::Streaming { url } => parts.push(format!("streamed to the viewer at {url}")),
            LiveStatus::Unavailable => parts.push("no live viewer".into()),
        }
        if parts.is_empty() {
            parts.push("nothing recorded".into());
        }
        write!(f, "{}", parts.join("; "))?;
        for n in &self.notices {
            write!(f, "\nnote: {n}")?;
        }
        Ok(())
    }
}
