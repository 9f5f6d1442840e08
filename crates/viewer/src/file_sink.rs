//! The `.rrd` writer: a Rerun [`LogSink`] that encodes every message into the file on
//! the SDK's sink thread (optionally forwarding it to a live viewer too), LZ4-compressed
//! or not, and reports write errors instead of only logging them.
//!
//! Why not the SDK's `FileSink`: it hands every message to one more thread and only logs
//! its write errors (a full disk would go unnoticed). The file always gets its footer
//! (the RRD manifest): `rerun rrd verify` rejects a file without one.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use rerun::external::re_log_encoding::{Encoder, EncodingOptions};
use rerun::external::re_log_types::LogMsg;
use rerun::log::ChunkBatcherConfig;
use rerun::sink::{GrpcSink, LogSink, SinkFlushError};

use crate::ViewerError;

/// State shared between the sink (on the SDK's thread) and its owner.
pub(crate) struct FileState {
    path: PathBuf,
    encoder: Option<Encoder<BufWriter<File>>>,
    /// The first write error, if any (later messages are dropped).
    error: Option<String>,
}

/// Handle of the owner on the file's state.
#[derive(Clone)]
pub(crate) struct FileHandle(Arc<Mutex<FileState>>);

fn lock(m: &Mutex<FileState>) -> MutexGuard<'_, FileState> {
    // A panic on the sink thread while holding the lock leaves consistent state behind
    // (the encoder is only ever appended to), so a poisoned lock is still usable.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl FileHandle {
    /// Write the footer and close the file; the first error of the whole write, if any.
    pub fn finish(&self) -> Result<(), ViewerError> {
        let mut st = lock(&self.0);
        let path = st.path.clone();
        if let Some(mut enc) = st.encoder.take()
            && let Err(e) = enc.finish()
            && st.error.is_none()
        {
            st.error = Some(e.to_string());
        }
        match &st.error {
            None => Ok(()),
            Some(e) => Err(ViewerError::CreateFile {
                path,
                reason: format!("writing failed: {e}"),
            }),
        }
    }

    /// Whether a write error occurred.
    pub fn failed(&self) -> bool {
        lock(&self.0).error.is_some()
    }
}

/// The sink: the file, and optionally a live viewer fed the same messages.
pub(crate) struct RrdWriter {
    state: Arc<Mutex<FileState>>,
    live: Option<GrpcSink>,
}

impl RrdWriter {
    /// Create (truncate) `path` and write the stream header.
    pub fn create(
        path: &Path,
        live: Option<GrpcSink>,
        compress: bool,
    ) -> Result<(Self, FileHandle), ViewerError> {
        let err = |reason: String| ViewerError::CreateFile {
            path: path.to_path_buf(),
            reason,
        };
        let file = File::create(path).map_err(|e| err(e.to_string()))?;
        let encoder = Encoder::new_eager(
            rerun::external::re_build_info::CrateVersion::LOCAL,
            if compress {
                EncodingOptions::PROTOBUF_COMPRESSED
            } else {
                EncodingOptions::PROTOBUF_UNCOMPRESSED
            },
            BufWriter::with_capacity(1 << 20, file),
        )
        .map_err(|e| err(e.to_string()))?;
        let state = Arc::new(Mutex::new(FileState {
            path: path.to_path_buf(),
            encoder: Some(encoder),
            error: None,
        }));
        Ok((
            RrdWriter {
                state: state.clone(),
                live,
            },
            FileHandle(state),
        ))
    }
}

impl LogSink for RrdWriter {
    fn send(&self, msg: LogMsg) {
        if let Some(live) = &self.live {
            live.send(msg.clone());
        }
        let mut st = lock(&self.state);
        if st.error.is_some() {
            return;
        }
        let result = match st.encoder.as_mut() {
            Some(enc) => enc.append(&msg).map(|_| ()),
            None => return, // finished: the owner closed the file
        };
        if let Err(e) = result {
            st.error = Some(e.to_string());
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        {
            let mut st = lock(&self.state);
            if let Some(enc) = st.encoder.as_mut()
                && let Err(e) = enc.flush_blocking()
                && st.error.is_none()
            {
                st.error = Some(e.to_string());
            }
            if let Some(e) = &st.error {
                return Err(SinkFlushError::failed(format!(
                    "{}: {e}",
                    st.path.display()
                )));
            }
        }
        match &self.live {
            Some(live) => live.flush_blocking(timeout),
            None => Ok(()),
        }
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        if self.live.is_some() {
            ChunkBatcherConfig::LOW_LATENCY
        } else {
            ChunkBatcherConfig::DEFAULT
        }
    }
}
