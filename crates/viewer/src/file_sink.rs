//! The `.rrd` writer: encodes messages into the file (optionally forwarding them to a
//! live viewer too), LZ4-compressed or not, keeps the footer (the RRD manifest) itself and
//! reports write errors instead of only logging them.
//!
//! Messages come from two places: the SDK's sink thread ([`RrdWriter`], a Rerun
//! [`LogSink`]: store info, blueprint) and the threads that log data ([`FileHandle::append`]:
//! the sink's own chunks, encoded on the calling thread). The costly part of a message —
//! its transport form (Sorbet batch, Arrow IPC, compression) and the chunk batch the
//! footer needs — is computed before taking the file's lock, so several threads encode
//! at once; only the write and the footer bookkeeping are serial.
//!
//! Why not the SDK's `FileSink`: it hands every message to one more thread, encodes them
//! all on that one thread, and only logs its write errors (a full disk would go
//! unnoticed). The file always gets its footer: `rerun rrd verify` rejects a file without
//! one.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Seek};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use re_sorbet::ChunkBatch;
use rerun::external::re_log_encoding::{
    Compression, Encoder, EncodingOptions, RawRrdManifest, RrdFooter, RrdManifestBuilder,
    ToTransport,
};
use rerun::external::re_log_types::{LogMsg, StoreId};
use rerun::log::Chunk;
use rerun::log::ChunkBatcherConfig;
use rerun::sink::{GrpcSink, LogSink, SinkFlushError};

use crate::ViewerError;

/// The file, shared by the SDK's sink thread, the logging threads and the owner.
pub(crate) struct FileState {
    path: PathBuf,
    encoder: Option<Encoder<BufWriter<File>>>,
    /// A second handle on the file (same offset): cuts it at the end of the recording.
    end: File,
    /// The first write error, if any (later messages are dropped).
    error: Option<String>,
}

/// The footer being built, under its own lock: one thread writes its next message while
/// another indexes the one it just wrote.
#[derive(Default)]
struct FooterState {
    /// The manifest of each store, built as its chunks are written.
    manifests: HashMap<StoreId, RrdManifestBuilder>,
    /// Manifests of stores that are complete (a blueprint once it is activated).
    built: HashMap<StoreId, RawRrdManifest>,
}

/// Handle on the file shared by its writers and its owner.
#[derive(Clone)]
pub(crate) struct FileHandle {
    state: Arc<Mutex<FileState>>,
    footer: Arc<Mutex<FooterState>>,
    compression: Compression,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock leaves consistent state behind (the encoder and the
    // manifests are only ever appended to), so a poisoned lock is still usable.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn text<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The wire form of a message, as the encoder takes it.
type Transport = re_protos::log_msg::v1alpha1::log_msg::Msg;

/// What the footer records of a message written.
enum FooterEntry<'a> {
    /// A chunk of `store`: its row in the store's manifest.
    Chunk(&'a StoreId, Box<Result<ChunkBatch, String>>),
    /// A blueprint made active: it is complete, so its manifest is built at once.
    Activation(&'a StoreId),
    /// Nothing (store info).
    None,
}

/// The transport form of a chunk: its Arrow IPC stream (schema and the one batch),
/// optionally LZ4-compressed, in an `ArrowMsg` — what the SDK's `to_transport` produces,
/// with `is_static` taken from the chunk batch at hand (the SDK decodes the record batch
/// again to find it: a tenth of the cost of a recording).
fn arrow_transport(
    store: &StoreId,
    chunk_id: rerun::external::re_tuid::Tuid,
    batch: &ChunkBatch,
    compression: Compression,
) -> Result<Transport, String> {
    use re_protos::common::v1alpha1 as common;
    use re_protos::log_msg::v1alpha1 as log_msg;
    use rerun::external::arrow::ipc::writer::StreamWriter;
    let record: &rerun::external::arrow::array::RecordBatch = batch;
    let mut ipc = Vec::new();
    {
        let mut w = StreamWriter::try_new(&mut ipc, record.schema_ref()).map_err(text)?;
        w.write(record).map_err(text)?;
        w.finish().map_err(text)?;
    }
    let uncompressed_size = ipc.len() as u64;
    let (payload, compression) = match compression {
        Compression::Off => (ipc, common::Compression::None),
        Compression::LZ4 => (
            rerun::external::re_log_encoding::external::lz4_flex::block::compress(&ipc),
            common::Compression::Lz4,
        ),
    };
    Ok(Transport::ArrowMsg(log_msg::ArrowMsg {
        store_id: Some(store.clone().into()),
        chunk_id: Some(chunk_id.into()),
        compression: compression as i32,
        uncompressed_size,
        encoding: log_msg::Encoding::ArrowIpc as i32,
        payload: payload.into(),
        is_static: Some(batch.is_static()),
    }))
}

impl FileHandle {
    /// Append an encoded message to the file under its lock, then record `entry` in the
    /// footer under the footer's lock (both inputs computed before, outside the locks).
    fn write(&self, transport: Result<Transport, String>, entry: FooterEntry<'_>) {
        let written = {
            let mut guard = lock(&self.state);
            let st = &mut *guard;
            match (transport, st.error.is_none(), st.encoder.as_mut()) {
                (Ok(transport), true, Some(enc)) => {
                    // SAFETY: `transport` was encoded with the compression the encoder was
                    // created with (`RrdWriter::create`), as
                    // `append_transport_without_footer` requires; the footer is built
                    // here instead (`FooterState`, `finish`).
                    match unsafe { enc.append_transport_without_footer(&transport) } {
                        Ok(written) => Some(written),
                        Err(e) => {
                            st.error = Some(e.to_string());
                            None
                        }
                    }
                }
                (Err(e), true, Some(_)) => {
                    st.error = Some(e);
                    None
                }
                _ => None, // failed before, or finished: the owner closed the file
            }
        };
        let Some((span, size)) = written else {
            return;
        };
        let mut guard = lock(&self.footer);
        let footer = &mut *guard;
        let indexed = match entry {
            FooterEntry::Chunk(store, batch) => (*batch).and_then(|b| {
                footer
                    .manifests
                    .entry(store.clone())
                    .or_default()
                    .append(&b, span, size)
                    .map_err(text)
            }),
            FooterEntry::Activation(id) => match footer.manifests.remove(id) {
                Some(m) => m.build(id.clone()).map_err(text).map(|m| {
                    footer.built.insert(id.clone(), m);
                }),
                None => Ok(()),
            },
            FooterEntry::None => Ok(()),
        };
        drop(guard);
        if let Err(e) = indexed {
            let mut st = lock(&self.state);
            if st.error.is_none() {
                st.error = Some(format!("footer: {e}"));
            }
        }
    }

    /// Encode `msg` on the calling thread and append it to the file (with its footer
    /// entry). A failure is kept and reported by [`Self::finish`].
    pub fn append(&self, msg: &LogMsg) {
        // Outside the lock: the transport message and the footer's view of the chunk.
        let (transport, entry) = match msg {
            LogMsg::ArrowMsg(store, arrow) => {
                let batch = ChunkBatch::try_from(&arrow.batch).map_err(text);
                let transport = match &batch {
                    Ok(b) => arrow_transport(store, arrow.chunk_id, b, self.compression),
                    Err(e) => Err(e.clone()),
                };
                (transport, FooterEntry::Chunk(store, Box::new(batch)))
            }
            LogMsg::BlueprintActivationCommand(cmd) => (
                msg.to_transport(self.compression).map_err(text),
                FooterEntry::Activation(&cmd.blueprint_id),
            ),
            LogMsg::SetStoreInfo(_) => (
                msg.to_transport(self.compression).map_err(text),
                FooterEntry::None,
            ),
        };
        self.write(transport, entry);
    }

    /// Encode `chunk` of `store` on the calling thread and append it (as
    /// [`Self::append`]; the chunk's own batch serves the footer, so it is not decoded
    /// back from the Arrow message).
    pub fn append_chunk(&self, store: &StoreId, chunk: &Chunk) {
        let batch = match chunk.to_chunk_batch() {
            Ok(b) => b,
            Err(e) => {
                let mut st = lock(&self.state);
                if st.error.is_none() {
                    st.error = Some(e.to_string());
                }
                return;
            }
        };
        let transport = arrow_transport(store, chunk.id().as_tuid(), &batch, self.compression);
        self.write(transport, FooterEntry::Chunk(store, Box::new(Ok(batch))));
    }

    /// Write the footer and close the file; the first error of the whole write, if any.
    pub fn finish(&self) -> Result<(), ViewerError> {
        let mut fguard = lock(&self.footer);
        let fst = &mut *fguard;
        let mut guard = lock(&self.state);
        let st = &mut *guard;
        if let Some(mut enc) = st.encoder.take() {
            let closed = (|| -> Result<(), String> {
                let mut footer = RrdFooter::default();
                footer.manifests.extend(fst.built.drain());
                for (id, m) in fst.manifests.drain() {
                    let manifest = m.build(id.clone()).map_err(text)?;
                    footer.manifests.insert(id, manifest);
                }
                // SAFETY: the encoder was told not to build a footer of its own
                // (`create`), and `footer` indexes exactly the chunks written.
                unsafe { enc.finish_with_custom_footer(&footer) }.map_err(text)?;
                enc.flush_blocking().map_err(text)?;
                // What an earlier, longer recording left beyond this one goes.
                let len = st.end.stream_position().map_err(text)?;
                st.end.set_len(len).map_err(text)
            })();
            if let Err(e) = closed
                && st.error.is_none()
            {
                st.error = Some(e);
            }
        }
        match &st.error {
            None => Ok(()),
            Some(e) => Err(ViewerError::CreateFile {
                path: st.path.clone(),
                reason: format!("writing failed: {e}"),
            }),
        }
    }

    /// Whether a write error occurred.
    pub fn failed(&self) -> bool {
        lock(&self.state).error.is_some()
    }
}

/// The SDK-side sink: the file, and optionally a live viewer fed the same messages.
pub(crate) struct RrdWriter {
    file: FileHandle,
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
        // An existing file is written over in place and cut to length at the end
        // (`FileHandle::finish`), not truncated first: freeing the blocks of an earlier
        // recording (5 MB for case 1) took 3.5–4.4 ms, as long as the rest of opening
        // the recording.
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| err(e.to_string()))?;
        let end = file.try_clone().map_err(|e| err(e.to_string()))?;
        let (options, compression) = if compress {
            (EncodingOptions::PROTOBUF_COMPRESSED, Compression::LZ4)
        } else {
            (EncodingOptions::PROTOBUF_UNCOMPRESSED, Compression::Off)
        };
        let mut encoder = Encoder::new_eager(
            rerun::external::re_build_info::CrateVersion::LOCAL,
            options,
            BufWriter::with_capacity(1 << 20, file),
        )
        .map_err(|e| err(e.to_string()))?;
        encoder.do_not_emit_footer();
        let handle = FileHandle {
            state: Arc::new(Mutex::new(FileState {
                path: path.to_path_buf(),
                encoder: Some(encoder),
                end,
                error: None,
            })),
            footer: Arc::default(),
            compression,
        };
        Ok((
            RrdWriter {
                file: handle.clone(),
                live,
            },
            handle,
        ))
    }
}

impl LogSink for RrdWriter {
    fn send(&self, msg: LogMsg) {
        if let Some(live) = &self.live {
            live.send(msg.clone());
        }
        self.file.append(&msg);
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        {
            let mut st = lock(&self.file.state);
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
