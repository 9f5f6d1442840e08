//! The Rerun implementation of [`Sink`]: a recording written to an `.rrd` file and/or
//! streamed to a live viewer (spawned, or already running at an address).
//!
//! Every series is sent column-wise (one chunk per entity and block, no per-sample
//! logging), styling (`SeriesLines` names, colours, widths) once per entity as static
//! data, the blueprint when runs are announced ([`Sink::announce`]) or at
//! [`Sink::finish`] (again if the data brought entities it did not cover).
//!
//! Everything goes through the SDK's own recording path: a [`RecordingStream`] whose
//! sink is the SDK's file sink (`rerun::sink::FileSink`, which encodes on its own
//! thread and writes the footer when it is closed), combined with a `GrpcSink` for a live
//! viewer. Chunks are handed to the stream at the end of each call (never held back in
//! the SDK's batcher). Write errors are what the SDK's flushes return, and the file is
//! checked once it is closed (it exists and its footer decodes: [`Sink::finish`]).
//!
//! The parts: `options` (the settings and their validation), `live` (spawning or
//! reaching a live viewer), `chunks` (building chunks and handing them to the stream),
//! `legend` (run colours, legend names and the run's place in the layout), `run` (a
//! run's series, events, QP diagnostics and summary) and `design` (the design panel);
//! this file owns the sink's lifecycle: opening the recording, announcing runs, the
//! blueprint, and finishing with the write checks.

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::time::Duration;

use rerun::blueprint::BlueprintActivation;
use rerun::log::Chunk;
use rerun::sink::{FileSink, FileSinkError};
use rerun::{RecordingStream, RecordingStreamBuilder};

use crate::ViewerError;
use crate::blueprint::{self, Layout};
use crate::inspect;
use crate::record::{AngleReference, DesignRecord, RunPlan, RunRecord};
use crate::sink::{LiveStatus, Notice, Sink, SinkReport};

mod chunks;
mod design;
mod legend;
mod live;
mod options;
mod run;

pub use options::{LiveViewer, RerunSinkOptions};

/// A Rerun recording fed through the [`Sink`] interface.
pub struct RerunSink {
    rec: Option<RecordingStream>,
    file: Option<PathBuf>,
    /// The first failed flush before [`Sink::finish`] (reported there).
    flush_error: Option<String>,
    /// Chunks built by the current call, not yet handed on.
    pending: Vec<Chunk>,
    live: LiveStatus,
    notices: Vec<Notice>,
    opts: RerunSinkOptions,
    layout: Layout,
    /// Entities whose static styling is logged.
    styled: HashSet<String>,
    /// End time of the last block of each run (`case/controller`).
    last_t: HashMap<String, f64>,
    /// Angle reference of each run (`case/controller`): it names the δ legends.
    angle_reference: HashMap<String, AngleReference>,
    /// The layout of the blueprint sent last, if any.
    blueprint_sent: Option<Layout>,
    /// Run labels (controllers) by order of appearance, for their colours.
    controllers: Vec<String>,
    design: Option<String>,
    blocks: usize,
    rows: usize,
}

impl std::fmt::Debug for RerunSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RerunSink")
            .field("file", &self.file)
            .field("live", &self.live)
            .field("blocks", &self.blocks)
            .finish_non_exhaustive()
    }
}

impl RerunSink {
    /// Open the recording. A live viewer that cannot be started or reached is reported
    /// in [`Self::notices`] (the file is still written); a file that cannot be created
    /// is an error.
    pub fn new(opts: RerunSinkOptions) -> Result<Self, ViewerError> {
        opts.validate()?;
        // The file first: a file that cannot be written is an error before any viewer is
        // started.
        let file = match &opts.file {
            Some(path) => Some(FileSink::new(path).map_err(|e| ViewerError::CreateFile {
                path: path.clone(),
                reason: match e {
                    FileSinkError::CreateFile { source, .. } => source.to_string(),
                    FileSinkError::LogMsgEncode(e) => format!("writing failed: {e}"),
                    e => e.to_string(),
                },
            })?),
            None => None,
        };
        let mut notices = Vec::new();
        let (live_url, live) = live::start(&opts, &mut notices)?;

        let app_id =
            rerun::external::re_log_types::ApplicationId::try_new(opts.application_id.as_str())
                .map_err(ViewerError::rerun)?;
        let mut builder = RecordingStreamBuilder::new(app_id).enabled(true);
        if let Some(n) = &opts.recording_name {
            builder = builder.recording_name(n.as_str());
        }
        let grpc = live_url.as_deref().map(live::grpc_sink).transpose()?;
        let rec = match (file, grpc) {
            (Some(f), Some(g)) => builder.set_sinks((f, g)),
            (Some(f), None) => builder.set_sinks((f,)),
            (None, Some(g)) => builder.set_sinks((g,)),
            (None, None) => builder.buffered(),
        }
        .map_err(ViewerError::rerun)?;
        Ok(RerunSink {
            rec: Some(rec),
            file: opts.file.clone(),
            flush_error: None,
            pending: Vec::new(),
            live,
            notices,
            opts,
            layout: Layout::default(),
            styled: HashSet::new(),
            last_t: HashMap::new(),
            angle_reference: HashMap::new(),
            blueprint_sent: None,
            controllers: Vec::new(),
            design: None,
            blocks: 0,
            rows: 0,
        })
    }

    /// A sink writing only `file`.
    pub fn to_file(file: impl Into<PathBuf>) -> Result<Self, ViewerError> {
        Self::new(RerunSinkOptions::file(file))
    }

    /// Things the user should know so far (e.g. the live viewer is unavailable).
    pub fn notices(&self) -> &[Notice] {
        &self.notices
    }

    /// The live-viewer state.
    pub fn live_status(&self) -> &LiveStatus {
        &self.live
    }

    fn stream(&self) -> Result<&RecordingStream, ViewerError> {
        self.rec.as_ref().ok_or(ViewerError::Finished)
    }

    fn announce_runs(&mut self, runs: &[RunPlan]) -> Result<(), ViewerError> {
        self.stream()?;
        for p in runs {
            p.validate()?;
        }
        self.pending.clear();
        for p in runs {
            self.lay_out_run(p)?;
        }
        self.send_pending()?;
        self.send_blueprint()?;
        if !matches!(self.live, LiveStatus::Streaming { .. }) {
            // The file alone: let the SDK's file writer encode the static part now, while
            // the caller's run goes on, rather than at `finish`. A failure is reported by
            // `finish`.
            if let Err(e) = self.stream()?.flush_blocking()
                && self.flush_error.is_none()
            {
                self.flush_error = Some(e.to_string());
            }
        }
        Ok(())
    }

    /// Send the layout of everything announced or logged so far (as the active and
    /// default blueprint).
    fn send_blueprint(&mut self) -> Result<(), ViewerError> {
        let bp = blueprint::build(&self.layout, &self.opts.blueprint);
        bp.send(
            self.stream()?,
            BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        )
        .map_err(ViewerError::rerun)?;
        self.blueprint_sent = Some(self.layout.clone());
        Ok(())
    }

    fn finish_inner(&mut self) -> Result<SinkReport, ViewerError> {
        if self.blueprint_sent.as_ref() != Some(&self.layout) {
            self.send_blueprint()?;
        }
        let rec = self.rec.take().ok_or(ViewerError::Finished)?;
        let live = matches!(self.live, LiveStatus::Streaming { .. });
        let timeout = if live {
            self.opts.live_flush_timeout
        } else {
            Duration::MAX
        };
        let flushed = rec.flush_with_timeout(timeout).map_err(|e| e.to_string());
        let flush_error = self.flush_error.take().or(flushed.err());
        // The last handle: dropping it closes the sinks, and the SDK's file writer writes the
        // footer before it is joined. Only then can the file be checked.
        drop(rec);
        let file_bytes = match &self.file {
            Some(path) => check_written(path).map_err(|e| ViewerError::CreateFile {
                path: path.clone(),
                reason: match &flush_error {
                    Some(f) => format!("writing failed: {f}; {e}"),
                    None => format!("writing failed: {e}"),
                },
            })?,
            None => 0,
        };
        // The file is whole: a failed flush was the live viewer's (or, writing the file
        // alone, an error all the same).
        if let Some(e) = flush_error {
            match (&self.file, live) {
                (_, true) => self.notices.push(Notice(format!(
                    "the live viewer did not take all data within {:?}: {e}",
                    self.opts.live_flush_timeout
                ))),
                (Some(path), false) => {
                    return Err(ViewerError::CreateFile {
                        path: path.clone(),
                        reason: format!("writing failed: {e}"),
                    });
                }
                (None, false) => {}
            }
        }
        Ok(SinkReport {
            file: self.file.clone(),
            file_bytes,
            live: self.live.clone(),
            blocks: self.blocks,
            rows: self.rows,
            notices: self.notices.clone(),
        })
    }
}

impl Sink for RerunSink {
    fn announce(&mut self, runs: &[RunPlan]) -> Result<(), ViewerError> {
        self.announce_runs(runs)
    }
    fn run(&mut self, run: &RunRecord<'_>) -> Result<(), ViewerError> {
        self.log_run(run)
    }
    fn design(&mut self, design: &DesignRecord) -> Result<(), ViewerError> {
        self.log_design(design)
    }
    fn finish(&mut self) -> Result<SinkReport, ViewerError> {
        self.finish_inner()
    }
}

impl Drop for RerunSink {
    /// An unfinished sink still gets its layout and footer.
    fn drop(&mut self) {
        if self.rec.is_some() {
            let _ = self.finish_inner();
        }
    }
}

/// The size of the recording at `path` once its sinks are closed, checked: it exists and,
/// if it is a regular file (not a device such as /dev/null), is not empty and ends with a
/// footer that the SDK's footer reader decodes.
fn check_written(path: &std::path::Path) -> Result<u64, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("the recording is missing: {e}"))?;
    if !meta.is_file() {
        return Ok(meta.len());
    }
    if meta.len() == 0 {
        return Err("the recording is empty".into());
    }
    inspect::read_footer(path)?;
    Ok(meta.len())
}
