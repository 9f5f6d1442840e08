//! TEMPORARY experiment: cost of the file sink variants.
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use excite_grid::{Complex64, Disturbance, Network};
use excite_sim::{
    AvrOnly, MachineTable, ModelOptions, PowerSystem, Scenario, SimSettings, Simulation,
    TimedDisturbance,
};
use excite_viewer::{RerunSink, Signal, Sink, run_record};
use rerun::external::re_log_encoding::{Encoder, EncodingOptions};
use rerun::external::re_log_types::LogMsg;
use rerun::sink::{LogSink, SinkFlushError};
use rerun::{RecordingStreamBuilder, Scalars, TimeColumn};

struct EncSink {
    enc: Mutex<Option<Encoder<BufWriter<File>>>>,
}
impl LogSink for EncSink {
    fn send(&self, msg: LogMsg) {
        self.enc
            .lock()
            .unwrap()
            .as_mut()
            .unwrap()
            .append(&msg)
            .unwrap();
    }
    fn flush_blocking(&self, _t: Duration) -> Result<(), SinkFlushError> {
        self.enc
            .lock()
            .unwrap()
            .as_mut()
            .unwrap()
            .flush_blocking()
            .unwrap();
        Ok(())
    }
}
impl Drop for EncSink {
    fn drop(&mut self) {
        if let Some(mut e) = self.enc.lock().unwrap().take() {
            e.finish().unwrap();
        }
    }
}

fn cpu_ms() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap();
    let rest = &s[s.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // fields 14, 15 (1-based) = utime, stime; rest starts at field 3
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    ticks * 10.0
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39");
    let net = Network::from_matpower_file(&dir.join("case39.m")).unwrap();
    let table = MachineTable::from_csv_file(&dir.join("machines.csv")).unwrap();
    let sys = PowerSystem::new(net, table, Some(39), ModelOptions::default()).unwrap();
    let case1 = Scenario {
        name: "case1".into(),
        description: "".into(),
        disturbances: vec![TimedDisturbance {
            disturbance: Disturbance::BusFault {
                bus: 32,
                z: Complex64::new(0.0, 0.0),
            },
            t_on: 10.0,
            t_off: Some(10.12),
        }],
        monitored_lines: vec![(15, 16)],
        t_end: 20.0,
    };
    let sim = Simulation::from_scenario(&sys, &case1, &SimSettings::default()).unwrap();
    let result = sim.run(&mut AvrOnly).unwrap();
    let rec = run_record(sim.model(), &result).unwrap();
    let out = std::env::temp_dir();
    let variants: Vec<String> = std::env::args().skip(1).collect();
    for variant in variants.iter().map(String::as_str) {
        let mut times = vec![];
        let c0 = cpu_ms();
        for _ in 0..40 {
            let t0 = Instant::now();
            if variant.starts_with("filesink") {
                let mut s = RerunSink::new(
                    excite_viewer::RerunSinkOptions::file(out.join("exp.rrd"))
                        .with_compression(variant.ends_with("lz4")),
                )
                .unwrap();
                s.run(&rec).unwrap();
                s.finish().unwrap();
            } else {
                let opts = if variant.starts_with("enc-off") {
                    EncodingOptions::PROTOBUF_UNCOMPRESSED
                } else {
                    EncodingOptions::PROTOBUF_COMPRESSED
                };
                let f = BufWriter::new(File::create(out.join("exp2.rrd")).unwrap());
                let mut enc = Encoder::new_eager(
                    rerun::external::re_build_info::CrateVersion::LOCAL,
                    opts,
                    f,
                )
                .unwrap();
                if variant.contains("nofooter") {
                    enc.do_not_emit_footer();
                }
                let stream = if variant.starts_with("raw-filesink") {
                    RecordingStreamBuilder::new("excite")
                        .save(out.join("exp2.rrd"))
                        .unwrap()
                } else {
                    let stream = RecordingStreamBuilder::new("excite").buffered().unwrap();
                    stream.set_sink(Box::new(EncSink {
                        enc: Mutex::new(Some(enc)),
                    }));
                    stream
                };
                if variant.ends_with("style") {
                    for m in &rec.machines {
                        for s in Signal::ALL {
                            stream
                                .log_static(
                                    format!("/case1/avr/{}/{}", m.name, s.name()),
                                    &rerun::SeriesLines::new()
                                        .with_names(["x"])
                                        .with_colors([rerun::Color::from_rgb(1, 2, 3)])
                                        .with_widths([1.5]),
                                )
                                .unwrap();
                        }
                    }
                }
                let time = TimeColumn::new_duration_secs("sim_time", rec.t.iter().copied());
                for m in &rec.machines {
                    for s in Signal::ALL {
                        let cols = Scalars::new(m.signal(s).iter().copied())
                            .columns_of_unit_batches()
                            .unwrap();
                        stream
                            .send_columns(
                                format!("/case1/avr/{}/{}", m.name, s.name()),
                                [time.clone()],
                                cols,
                            )
                            .unwrap();
                    }
                }
                stream.flush_blocking().unwrap();
                drop(stream);
            }
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let cpu = (cpu_ms() - c0) / 40.0;
        times.sort_by(f64::total_cmp);
        let size = std::fs::metadata(out.join(if variant == "filesink" {
            "exp.rrd"
        } else {
            "exp2.rrd"
        }))
        .unwrap()
        .len();
        println!(
            "{variant:>18}: median {:.2} ms, min {:.2} ms, cpu {cpu:.2} ms, {} KiB",
            times[20],
            times[0],
            size / 1024
        );
    }
}
