//! What each kind of message of a recording costs to encode, on one thread:
//! `cargo run --release -p excite-viewer --example rrd_encode_cost -- FILE.rrd [REPS]`
//! (e.g. a recording of `excite run`, or one kept by `BENCH_KEEP=1 … --example
//! bench_rrd`).
//!
//! The file is decoded with the SDK's decoder; its messages are then encoded again with
//! the SDK's own `Encoder` (which also builds the footer), uncompressed and LZ4, REPS
//! times (default 20, the first not counted). Printed per kind of message (store;
//! static or temporal; columns): count, mean encoding time per message and total [ms],
//! then the footer. This is the evidence for the per-chunk costs in docs/performance.md,
//! "Viewer".

use std::collections::BTreeMap;
use std::io::BufReader;
use std::time::Instant;

use rerun::external::re_log_encoding::{DecoderApp, Encoder, EncodingOptions};
use rerun::external::re_log_types::{LogMsg, StoreKind};
use rerun::log::Chunk;

/// The kind of a message: store, static or temporal, number of component columns.
fn kind(m: &LogMsg) -> String {
    match m {
        LogMsg::ArrowMsg(store, arrow) => {
            let c = Chunk::from_arrow_msg(arrow).expect("chunk");
            let store = match store.kind() {
                StoreKind::Blueprint => "blueprint",
                StoreKind::Recording => "recording",
            };
            let time = if c.is_static() { "static" } else { "temporal" };
            format!("{store:9} {time:8} {} column(s)", c.num_components())
        }
        LogMsg::SetStoreInfo(_) | LogMsg::BlueprintActivationCommand(_) => "other".into(),
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().expect("usage: rrd_encode_cost FILE.rrd [REPS]");
    let reps: usize = args
        .next()
        .and_then(|a| a.parse().ok())
        .unwrap_or(20)
        .max(1);
    let file = std::fs::File::open(&path).expect("open the recording");
    let msgs: Vec<LogMsg> = DecoderApp::decode_lazy(BufReader::new(file))
        .map(|m| m.expect("decode"))
        .collect();
    let kinds: Vec<String> = msgs.iter().map(kind).collect();
    println!("{path}: {} messages, {reps} repetitions", msgs.len());
    for (name, options) in [
        ("uncompressed", EncodingOptions::PROTOBUF_UNCOMPRESSED),
        ("LZ4", EncodingOptions::PROTOBUF_COMPRESSED),
    ] {
        // kind → (messages, total time [ms]) over the counted repetitions.
        let mut per_kind: BTreeMap<&str, (usize, f64)> = BTreeMap::new();
        let mut footer = Vec::new();
        for rep in 0..=reps {
            let mut enc = Encoder::new_eager(
                rerun::external::re_build_info::CrateVersion::LOCAL,
                options,
                Vec::with_capacity(8 << 20),
            )
            .expect("encoder");
            for (m, k) in msgs.iter().zip(&kinds) {
                let t = Instant::now();
                enc.append(m).expect("append");
                if rep > 0 {
                    let e = per_kind.entry(k.as_str()).or_default();
                    e.0 += 1;
                    e.1 += t.elapsed().as_secs_f64() * 1e3;
                }
            }
            let t = Instant::now();
            enc.finish().expect("footer");
            if rep > 0 {
                footer.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        footer.sort_by(f64::total_cmp);
        let r = reps as f64;
        println!("{name}:");
        let mut total = 0.0;
        for (k, (n, ms)) in &per_kind {
            println!(
                "  {k:40} {:4} × {:.3} ms = {:.2} ms",
                *n as f64 / r,
                ms / *n as f64,
                ms / r
            );
            total += ms / r;
        }
        println!(
            "  footer (manifests built and written): median {:.2} ms, min {:.2} ms; \
             messages {total:.2} ms",
            footer[footer.len() / 2],
            footer[0]
        );
    }
}
