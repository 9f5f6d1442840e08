//! The file sink builds its Arrow messages itself (`file_sink::arrow_transport`): every
//! message of a recording, LZ4 or not, equals what the SDK's own `to_transport` makes of
//! the record batch it carries, field by field and byte for byte.

mod common;

use common::{case1, tmp};

use std::io::{BufReader, Cursor};
use std::path::PathBuf;

use excite_sim::AvrOnly;
use excite_viewer::{RerunSink, RerunSinkOptions, Sink, run_plan, run_record};
use rerun::external::arrow::ipc::reader::StreamReader;
use rerun::external::re_log_encoding::external::lz4_flex;
use rerun::external::re_log_encoding::{Compression, DecoderApp, DecoderTransport, ToTransport};
use rerun::external::re_log_types::{ArrowMsg, LogMsg};

type Msg = re_protos::log_msg::v1alpha1::log_msg::Msg;

/// A whole run of `t_end` seconds written to `path`.
fn write_run(path: &PathBuf, t_end: f64, compress: bool) {
    let sim = case1(1.0, t_end);
    let plan = run_plan(&sim, "case1", "avr");
    let r = sim.run(&mut AvrOnly).unwrap();
    let mut rec = run_record(sim.model(), &r).unwrap();
    rec.controller = "avr".into();
    let opts = RerunSinkOptions::file(path).with_compression(compress);
    let mut sink = RerunSink::new(opts).unwrap();
    sink.announce(std::slice::from_ref(&plan)).unwrap();
    sink.run(&rec).unwrap();
    sink.finish().unwrap();
}

/// Every Arrow message of the file equals, field by field, what the SDK's `to_transport`
/// makes of the record batch it carries (decoded from its own IPC payload, unmigrated).
#[test]
fn the_files_messages_are_the_sdks_encoding() {
    for compress in [false, true] {
        let path = tmp("wire", &format!("transport-{compress}.rrd"));
        write_run(&path, 1.5, compress);
        let compression = if compress {
            Compression::LZ4
        } else {
            Compression::Off
        };
        let file = || BufReader::new(std::fs::File::open(&path).unwrap());
        let apps: Vec<LogMsg> = DecoderApp::decode_lazy(file())
            .map(|m| m.unwrap())
            .collect();
        let wires: Vec<Msg> = DecoderTransport::decode_lazy(file())
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(apps.len(), wires.len());
        let (mut arrow, mut static_, mut same_bytes) = (0, 0, 0);
        for (app, wire) in apps.iter().zip(&wires) {
            let (LogMsg::ArrowMsg(store, a), Msg::ArrowMsg(w)) = (app, wire) else {
                continue;
            };
            arrow += 1;
            let ipc = if compress {
                lz4_flex::block::decompress(&w.payload, w.uncompressed_size as usize).unwrap()
            } else {
                w.payload.to_vec()
            };
            assert_eq!(ipc.len() as u64, w.uncompressed_size, "uncompressed_size");
            let mut reader = StreamReader::try_new(Cursor::new(ipc), None).unwrap();
            let batch = reader.next().unwrap().unwrap();
            assert!(reader.next().is_none(), "one batch per message");
            let sdk = LogMsg::ArrowMsg(
                store.clone(),
                ArrowMsg {
                    chunk_id: a.chunk_id,
                    batch,
                    on_release: None,
                },
            )
            .to_transport(compression)
            .unwrap();
            let Msg::ArrowMsg(s) = sdk else { panic!() };
            assert_eq!(s.store_id, w.store_id);
            assert_eq!(s.chunk_id, w.chunk_id);
            assert_eq!(s.compression, w.compression, "compression enum");
            assert_eq!(s.encoding, w.encoding);
            assert_eq!(s.is_static, w.is_static, "is_static");
            assert_eq!(
                s.uncompressed_size, w.uncompressed_size,
                "uncompressed_size"
            );
            if w.is_static == Some(true) {
                static_ += 1;
            }
            if s.payload == w.payload {
                same_bytes += 1;
            }
        }
        eprintln!(
            "compress={compress}: {arrow} Arrow messages ({static_} static), {same_bytes} byte-identical payloads"
        );
        assert!(arrow > 60 && static_ > 0);
        assert_eq!(same_bytes, arrow, "payloads byte-identical to the SDK's");
    }
}

/// `RrdFile::verify_footer` (which also checks every chunk's frame where the footer says
/// it is) accepts a file written entirely by the SDK's own encoder: the check is the
/// SDK's layout, not ours.
#[test]
fn the_footer_check_accepts_the_sdks_own_files() {
    let path = tmp("wire", "sdk.rrd");
    let rec = rerun::RecordingStreamBuilder::new("excite_wire_test")
        .save(&path)
        .unwrap();
    for k in 0..50 {
        rec.set_duration_secs("sim_time", k as f64 * 0.01);
        rec.log("a/b", &rerun::Scalars::single(k as f64)).unwrap();
        rec.log("a/c", &rerun::Scalars::single(-(k as f64)))
            .unwrap();
    }
    rec.flush_blocking().unwrap();
    drop(rec);
    let r = excite_viewer::RrdFile::read(&path).unwrap();
    assert_eq!(r.scalars("/a/b", "sim_time").len(), 50);
    assert!(r.verify_footer().unwrap() >= 2);
}

/// A footer that does not match its file is caught: a changed checksum in the stream
/// footer, and a chunk moved from where the footer says it is.
#[test]
fn the_footer_check_catches_a_wrong_checksum_or_offset() {
    let path = tmp("wire", "bad-footer.rrd");
    write_run(&path, 1.5, false);
    let good = std::fs::read(&path).unwrap();
    excite_viewer::RrdFile::read(&path)
        .unwrap()
        .verify_footer()
        .unwrap();
    // The stream footer ends with FourCC, identifier and entry count (12 bytes), after
    // its one entry's span (16) and checksum (4).
    let mut bad = good.clone();
    let crc = bad.len() - 12 - 4;
    bad[crc] ^= 1;
    std::fs::write(&path, &bad).unwrap();
    let e = excite_viewer::RrdFile::read(&path)
        .unwrap()
        .verify_footer()
        .unwrap_err();
    assert!(e.contains("checksum"), "{e}");
    // The first message (the store info, after the 12-byte stream header) repeated:
    // every message still decodes in order, but no chunk is where the footer says.
    let len = u64::from_le_bytes(good[12 + 8..12 + 16].try_into().unwrap()) as usize;
    let first = &good[12..12 + 16 + len];
    let mut shifted = good[..12].to_vec();
    shifted.extend_from_slice(first);
    shifted.extend_from_slice(&good[12..]);
    // … with a stream footer that points at the moved footer correctly, so that only
    // the chunk offsets inside the footer are wrong.
    {
        use rerun::external::re_log_encoding::{Decodable, Encodable, StreamFooter};
        let old = StreamFooter::from_rrd_bytes(&good).unwrap();
        let span = old.entries[0].rrd_footer_byte_span_from_start_excluding_header;
        let body = &good[span.start as usize..(span.start + span.len) as usize];
        let mut sf = Vec::new();
        StreamFooter::from_rrd_footer_bytes(span.start + first.len() as u64, body)
            .to_rrd_bytes(&mut sf)
            .unwrap();
        let n = shifted.len();
        shifted[n - sf.len()..].copy_from_slice(&sf);
    }
    std::fs::write(&path, &shifted).unwrap();
    let verdict = excite_viewer::RrdFile::read(&path)
        .map_err(|e| e.to_string())
        .and_then(|r| r.verify_footer());
    let e = verdict.unwrap_err();
    assert!(e.contains("chunk"), "{e}");
}
