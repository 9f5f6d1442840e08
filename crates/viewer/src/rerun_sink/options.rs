//! The settings of a [`RerunSink`](super::RerunSink): where the recording goes (a file,
//! a live viewer to spawn or connect to, or both), its names, the layout choices, and
//! their validation.

use std::path::PathBuf;
use std::time::Duration;

use crate::ViewerError;
use crate::blueprint::BlueprintOptions;
use crate::launch;

/// A live viewer to stream to, besides (or instead of) the file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum LiveViewer {
    /// File only.
    #[default]
    None,
    /// Start a viewer (`rerun` on PATH, or [`RerunSinkOptions::viewer_executable`]).
    Spawn,
    /// Stream to a running viewer at this address (`host:port` or a
    /// `rerun+http://host:port/proxy` URL).
    Connect(String),
}

/// Settings of a [`RerunSink`](super::RerunSink).
#[derive(Debug, Clone, PartialEq)]
pub struct RerunSinkOptions {
    /// The `.rrd` file to write (its directory must exist).
    pub file: Option<PathBuf>,
    /// The path to name in messages, when `file` is written first and then moved there
    /// (a hidden temporary file, a staging folder); `file` itself when None.
    pub shown_file: Option<PathBuf>,
    /// Live viewer.
    pub live: LiveViewer,
    /// Rerun application id: 1–180 ASCII letters, digits, `_ - :`, spaces and `[ ]`.
    pub application_id: String,
    /// Recording name shown in the viewer.
    pub recording_name: Option<String>,
    /// Layout choices.
    pub blueprint: BlueprintOptions,
    /// Viewer executable for [`LiveViewer::Spawn`] (default: `rerun` on PATH).
    pub viewer_executable: Option<PathBuf>,
    /// Longest wait for a live viewer to take the data at
    /// [`Sink::finish`](crate::Sink::finish).
    pub live_flush_timeout: Duration,
    /// Kept for compatibility, without effect: the SDK's file sink always writes
    /// LZ4-compressed chunks (docs/performance.md, "Viewer").
    pub compress: bool,
}

impl Default for RerunSinkOptions {
    fn default() -> Self {
        RerunSinkOptions {
            file: None,
            shown_file: None,
            live: LiveViewer::None,
            application_id: "excite".into(),
            recording_name: None,
            blueprint: BlueprintOptions::default(),
            viewer_executable: None,
            live_flush_timeout: Duration::from_secs(10),
            compress: false,
        }
    }
}

impl RerunSinkOptions {
    /// A recording written to `file`.
    pub fn file(file: impl Into<PathBuf>) -> Self {
        RerunSinkOptions {
            file: Some(file.into()),
            ..Self::default()
        }
    }

    /// The same, also streamed to `live`.
    pub fn with_live(mut self, live: LiveViewer) -> Self {
        self.live = live;
        self
    }

    /// The same, with `compress` set (without effect: see [`Self::compress`]).
    pub fn with_compression(mut self, compress: bool) -> Self {
        self.compress = compress;
        self
    }

    /// The same, with a recording name.
    pub fn with_recording_name(mut self, name: impl Into<String>) -> Self {
        self.recording_name = Some(name.into());
        self
    }

    /// Check the options.
    pub fn validate(&self) -> Result<(), ViewerError> {
        let id = &self.application_id;
        let ok = !id.is_empty()
            && id.len() <= 180
            && id.chars().all(|c| {
                c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | ':' | ' ' | '[' | ']')
            });
        if !ok {
            return Err(ViewerError::InvalidName {
                field: "application_id".into(),
                value: id.clone(),
                reason: "must be 1–180 ASCII letters, digits, `_ - :`, spaces and square brackets",
            });
        }
        if self.file.is_none() && self.live == LiveViewer::None {
            return Err(ViewerError::InvalidName {
                field: "RerunSinkOptions".into(),
                value: "file = None, live = None".into(),
                reason: "nothing to record to: give a file or a live viewer",
            });
        }
        if let LiveViewer::Connect(a) = &self.live {
            launch::parse_address(a)?;
        }
        Ok(())
    }
}
