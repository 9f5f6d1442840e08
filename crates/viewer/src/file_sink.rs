//! The `.rrd` writer: encodes messages into the file (optionally forwarding them to a
//! live viewer too), LZ4-compressed or not, keeps the footer (the RRD manifest) itself and
//! reports write errors instead of only logging them.
//!
//! Messages come from two places: the SDK's sink thread ([`RrdWriter`], a Rerun
//! [`LogSink`]: store info, blueprint) and the threads that log data ([`FileHandle::append`]:
//! the sink's own chunks, encoded on the calling thread). All of a message's encoding —
//! its transport form (Sorbet batch, Arrow IPC, compression), its framing, and the chunk
//! batch the footer needs — is done before taking the file's lock, so several threads
//! encode at once; only the write and the footer bookkeeping are serial.
//!
//! The stream is laid out as the SDK's `Encoder` lays it out — the stream header, one
//! frame per message (message header and protobuf payload, framed by the SDK's
//! `Encodable`), the footer frames (an `End` message holding the `RrdFooter`, then the
//! `StreamFooter` that points at it) — but written here ([`RrdOut`]), so that framing
//! happens outside the lock and a store's manifest is serialised as soon as the store is
//! complete (the blueprint, when it is activated) rather than at the end. The tests read
//! every recording back with the SDK's decoder and check the footer with its own
//! consistency checks (`RrdFile::verify_footer`).
//!
//! Why not the SDK's `FileSink`: it hands every message to one more thread, encodes them
//! all on that one thread, and only logs its write errors (a full disk would go
//! unnoticed). The file always gets its footer: `rerun rrd verify` rejects a file without
//! one.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use re_protos::log_msg::v1alpha1 as proto;
use re_sorbet::ChunkBatch;
use re_span::Span;
use rerun::external::re_log_encoding::{
    Compression, CrateVersion, Decodable, Encodable, EncodingOptions, MessageHeader, MessageKind,
    RRD_FOURCC, RrdManifestBuilder, StreamFooter, StreamHeader, ToTransport,
};
use rerun::external::re_log_types::{LogMsg, StoreId};
use rerun::log::Chunk;
use rerun::log::ChunkBatcherConfig;
use rerun::sink::{GrpcSink, LogSink, SinkFlushError};

use crate::ViewerError;

/// The file, shared by the SDK's sink thread, the logging threads and the owner.
pub(crate) struct FileState {
    path: PathBuf,
    /// None once finished.
    out: Option<RrdOut>,
    /// The first write error, if any (later messages are dropped).
    error: Option<String>,
}

/// The RRD stream being written (see the module docs).
struct RrdOut {
    w: BufWriter<File>,
    /// Bytes written so far.
    written: u64,
}

impl RrdOut {
    /// Start the stream in `file` (written from its start) with its header.
    fn create(file: File, options: EncodingOptions) -> Result<Self, String> {
        let mut header = Vec::new();
        StreamHeader {
            fourcc: RRD_FOURCC,
            version: CrateVersion::LOCAL.to_bytes(),
            options,
        }
        .to_rrd_bytes(&mut header)
        .map_err(text)?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        w.write_all(&header).map_err(text)?;
        Ok(RrdOut {
            w,
            written: header.len() as u64,
        })
    }

    /// Append one framed message (`Encodable` of a transport message: its header and
    /// payload); the span of its payload in the stream, as the footer indexes it.
    fn append(&mut self, frame: &[u8]) -> Result<Span<u64>, String> {
        let header = MessageHeader::ENCODED_SIZE_BYTES as u64;
        let len = frame.len() as u64;
        if len < header {
            return Err(format!("a message of {len} bytes has no header"));
        }
        self.w.write_all(frame).map_err(text)?;
        let span = Span::from_start_len(self.written + header, len - header);
        self.written += len;
        Ok(span)
    }

    /// The footer frames (`End` message with `footer`, then the `StreamFooter` pointing
    /// at it), flushed; the file is cut at the end of the stream (a longer file written
    /// over keeps nothing of its own) — also when the footer could not be made or
    /// written: the file then ends with the last whole message, without a footer.
    fn finish(mut self, footer: Result<proto::RrdFooter, String>) -> Result<(), String> {
        let written = footer.and_then(|f| self.write_footer(&f));
        let flushed = self.w.flush().map_err(text);
        let file = self.w.get_ref();
        // Only a regular file has a length to cut (not /dev/null, a FIFO, …).
        let cut = match file.metadata() {
            Ok(m) if m.is_file() && m.len() > self.written => {
                file.set_len(self.written).map_err(text)
            }
            _ => Ok(()),
        };
        written.and(flushed).and(cut)
    }

    /// The footer frames, counted in `written` only once all are written.
    fn write_footer(&mut self, footer: &proto::RrdFooter) -> Result<(), String> {
        use re_protos::external::prost::Message as _;
        let mut header = Vec::new();
        MessageHeader {
            kind: MessageKind::End,
            len: footer.encoded_len() as u64,
        }
        .to_rrd_bytes(&mut header)
        .map_err(text)?;
        let mut body = Vec::new();
        footer.to_rrd_bytes(&mut body).map_err(text)?;
        let body_offset = self.written + header.len() as u64;
        let mut stream_footer = Vec::new();
        StreamFooter::from_rrd_footer_bytes(body_offset, &body)
            .to_rrd_bytes(&mut stream_footer)
            .map_err(text)?;
        let mut n = 0;
        for part in [&header, &body, &stream_footer] {
            self.w.write_all(part).map_err(text)?;
            n += part.len() as u64;
        }
        self.written += n;
        Ok(())
    }
}

/// The footer being built, under its own lock: one thread writes its next message while
/// another indexes the one it just wrote.
#[derive(Default)]
struct FooterState {
    /// The manifest of each store, built as its chunks are written.
    manifests: HashMap<StoreId, RrdManifestBuilder>,
    /// Manifests of stores that are complete (a blueprint once it is activated), in
    /// their wire form.
    built: HashMap<StoreId, proto::RrdManifest>,
}

/// Handle on the file shared by its writers and its owner.
#[derive(Clone)]
pub(crate) struct FileHandle {
    state: Arc<Mutex<FileState>>,
    footer: Arc<Mutex<FooterState>>,
    compression: Compression,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock leaves consistent state behind (the stream and the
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

/// The manifest of store `id`, built and in its wire form (the SDK's checks included).
fn wire_manifest(m: RrdManifestBuilder, id: &StoreId) -> Result<proto::RrdManifest, String> {
    m.build(id.clone())
        .map_err(text)?
        .to_transport(())
        .map_err(text)
}

impl FileHandle {
    /// Append an encoded message to the file under its lock, then record `entry` in the
    /// footer under the footer's lock (both inputs computed before, outside the locks).
    fn write(&self, transport: Result<Transport, String>, entry: FooterEntry<'_>) {
        // The frame, and the uncompressed size the footer records, outside the lock.
        let frame = transport.and_then(|t| {
            let mut frame = Vec::new();
            t.to_rrd_bytes(&mut frame).map_err(text)?;
            Ok((frame, t.byte_size_uncompressed()))
        });
        let written = {
            let mut guard = lock(&self.state);
            let st = &mut *guard;
            match (frame, st.error.is_none(), st.out.as_mut()) {
                (Ok((frame, size)), true, Some(out)) => match out.append(&frame) {
                    Ok(span) => Some((span, size)),
                    Err(e) => {
                        st.error = Some(e);
                        None
                    }
                },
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
                Some(m) => wire_manifest(m, id).map(|m| {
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
        if let Some(out) = st.out.take() {
            let footer = (|| -> Result<proto::RrdFooter, String> {
                let mut manifests: Vec<proto::RrdManifest> =
                    fst.built.drain().map(|(_, m)| m).collect();
                for (id, m) in fst.manifests.drain() {
                    manifests.push(wire_manifest(m, &id)?);
                }
                Ok(proto::RrdFooter { manifests })
            })();
            // After a write error the footer would index a stream with a hole: none.
            let footer = match &st.error {
                Some(e) => Err(format!("no footer after an earlier error ({e})")),
                None => footer,
            };
            let closed = out.finish(footer);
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

/// Spoil an earlier recording in `file` (a regular file about to be written over in
/// place), then go back to its start: its `End` message header and its stream footer are
/// overwritten with 0xFF, which is no message kind. A recording that never reaches its own
/// footer (the process killed) then leaves a file that fails to decode where the old one
/// ended and has no footer for the viewer to jump to — not the old footer, pointing at
/// chunks written over, nor an old `End` that would make it look complete.
fn spoil_old_recording(file: &mut File) -> std::io::Result<()> {
    use std::io::{Read, Seek, SeekFrom};
    const SPOILED: u8 = 0xFF;
    let meta = file.metadata()?;
    let len = meta.len();
    if !meta.is_file() || len == 0 {
        return Ok(());
    }
    let k = len.min(StreamFooter::ENCODED_SIZE_BYTES as u64);
    let mut tail = vec![0; k as usize];
    file.seek(SeekFrom::Start(len - k))?;
    file.read_exact(&mut tail)?;
    if let Ok(old) = StreamFooter::from_rrd_bytes(&tail) {
        let header = MessageHeader::ENCODED_SIZE_BYTES as u64;
        for e in old.entries {
            let start = e.rrd_footer_byte_span_from_start_excluding_header.start;
            if let Some(h) = start.checked_sub(header).filter(|h| h + header <= len) {
                file.seek(SeekFrom::Start(h))?;
                file.write_all(&[SPOILED; MessageHeader::ENCODED_SIZE_BYTES])?;
            }
        }
    }
    file.seek(SeekFrom::Start(len - k))?;
    file.write_all(&vec![SPOILED; k as usize])?;
    file.seek(SeekFrom::Start(0))?;
    Ok(())
}

/// The SDK-side sink: the file, and optionally a live viewer fed the same messages.
pub(crate) struct RrdWriter {
    file: FileHandle,
    live: Option<GrpcSink>,
}

impl RrdWriter {
    /// Open `path` (created, or an earlier recording spoiled and written over in place)
    /// and write the stream header.
    pub fn create(
        path: &Path,
        live: Option<GrpcSink>,
        compress: bool,
    ) -> Result<(Self, FileHandle), ViewerError> {
        let err = |reason: String| ViewerError::CreateFile {
            path: path.to_path_buf(),
            reason,
        };
        // An existing file is written over in place (spoiled first) and cut to length at
        // the end (`RrdOut::finish`), not truncated first: freeing the blocks of an
        // earlier recording (5 MB for case 1) took 3.5–4.4 ms, ten times the rest of
        // opening the recording, and made `excite run` wait for it (bench_rrd: 2.1–2.2×
        // against 2.4–2.5× with `File::create`).
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| err(e.to_string()))?;
        spoil_old_recording(&mut file).map_err(|e| err(e.to_string()))?;
        let (options, compression) = if compress {
            (EncodingOptions::PROTOBUF_COMPRESSED, Compression::LZ4)
        } else {
            (EncodingOptions::PROTOBUF_UNCOMPRESSED, Compression::Off)
        };
        let out = RrdOut::create(file, options).map_err(err)?;
        let handle = FileHandle {
            state: Arc::new(Mutex::new(FileState {
                path: path.to_path_buf(),
                out: Some(out),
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
            if let Some(out) = st.out.as_mut()
                && let Err(e) = out.w.flush()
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
