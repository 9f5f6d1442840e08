//! A run streamed by the simulator (`excite_viewer::stream`) is recorded exactly as the
//! finished run logged whole: same entities, rows, values, events and summary, read back
//! with the SDK's decoder — with the run cut into many blocks.

mod common;

use common::{case1, tmp};

use std::sync::mpsc::{Receiver, Sender, channel};

use excite_sim::{AvrOnly, RowObserver, Trajectory};
use excite_viewer::{
    DesignRecord, RerunSink, RowStream, RrdFile, RunPlan, RunRecord, Sink, SinkReport,
    StreamOptions, ViewerError, run_plan, run_record, stream,
};

/// A sink that says when it has logged a block.
struct Signalling {
    inner: RerunSink,
    logged: Sender<()>,
}

impl Sink for Signalling {
    fn announce(&mut self, runs: &[RunPlan]) -> Result<(), ViewerError> {
        self.inner.announce(runs)
    }
    fn run(&mut self, run: &RunRecord<'_>) -> Result<(), ViewerError> {
        self.inner.run(run)?;
        let _ = self.logged.send(());
        Ok(())
    }
    fn design(&mut self, design: &DesignRecord) -> Result<(), ViewerError> {
        self.inner.design(design)
    }
    fn finish(&mut self) -> Result<SinkReport, ViewerError> {
        self.inner.finish()
    }
}

/// The stream, made to wait whenever a block is due until the recording thread takes it,
/// and then until it has logged it: the run is cut every `min_rows` rows exactly,
/// whatever the speed of either thread.
struct Lockstep {
    rows: RowStream,
    min_rows: usize,
    logged: Receiver<()>,
}

impl RowObserver for Lockstep {
    fn recorded(&mut self, tr: &Trajectory) {
        if tr.len() - 1 < self.rows.rows_sent() + self.min_rows {
            return self.rows.recorded(tr);
        }
        let before = self.rows.blocks_sent();
        while self.rows.blocks_sent() == before {
            self.rows.recorded(tr);
            std::thread::yield_now();
        }
        self.logged.recv().unwrap();
    }
}

/// What a reader sees of a recording's run entities: rows and components per entity,
/// legend names, colours, scalar rows, text-log entries and documents.
fn content(rrd: &RrdFile) -> Vec<String> {
    rrd.entities()
        .iter()
        .filter(|(e, _)| e.starts_with("/case1/"))
        .map(|(e, summary)| {
            format!(
                "{e} {summary:?} {:?} {:?} {:?} {:?} {:?}",
                rrd.series_names(e),
                rrd.series_colors(e),
                rrd.scalars(e, "sim_time"),
                rrd.text_log(e, "sim_time"),
                rrd.text_document(e)
            )
        })
        .collect()
}

#[test]
fn a_streamed_run_is_recorded_as_the_whole_run() {
    let sim = case1(1.0, 3.0);
    let plan = run_plan(&sim, "case1", "avr");

    // Streamed: blocks of 40 rows to a recording thread, the rest after the run.
    let streamed_path = tmp("stream", "streamed.rrd");
    let opts = StreamOptions {
        min_rows: 40,
        in_time_only: false,
    };
    let (rows, feed) = stream(&sim, "case1", "avr", opts).unwrap();
    let (tx, rx) = channel();
    let mut lockstep = Lockstep {
        rows,
        min_rows: 40,
        logged: rx,
    };
    let (streamed, report) = std::thread::scope(|s| {
        let recording = s.spawn(|| {
            let mut sink = Signalling {
                inner: RerunSink::to_file(&streamed_path).unwrap(),
                logged: tx,
            };
            sink.announce(std::slice::from_ref(&plan)).unwrap();
            let blocks = feed.log_into(&mut sink).unwrap();
            (sink, blocks)
        });
        let r = sim.run_observed(&mut AvrOnly, &mut lockstep).unwrap();
        lockstep.rows.close();
        let (mut sink, blocks) = recording.join().unwrap();
        assert_eq!(blocks, lockstep.rows.blocks_sent());
        let rest = lockstep.rows.rest(sim.model(), &r).unwrap().unwrap();
        assert!(rest.summary.is_some());
        sink.run(&rest).unwrap();
        let report = sink.finish().unwrap();
        (r, report)
    });
    // Observing does not change the run.
    let result = sim.run(&mut AvrOnly).unwrap();
    assert_eq!(streamed.trajectory, result.trajectory);
    let n = result.trajectory.len();
    assert_eq!(
        n, 303,
        "rows: 301 on the grid, one more at each of the two events"
    );
    // Cut every 40 rows, the newest row held back: (n − 1) / 40 blocks, then the rest.
    let sent = lockstep.rows.blocks_sent();
    assert_eq!(sent, (n - 1) / 40, "blocks streamed");
    assert_eq!(lockstep.rows.rows_sent(), sent * 40);
    assert_eq!(report.blocks, sent + 1);
    assert_eq!(report.rows, n);

    // Reference: the same run (its summary has the same wall time) logged whole.
    let whole_path = tmp("stream", "whole.rrd");
    let mut sink = RerunSink::to_file(&whole_path).unwrap();
    sink.announce(std::slice::from_ref(&plan)).unwrap();
    let mut rec = run_record(sim.model(), &streamed).unwrap();
    rec.controller = "avr".into();
    sink.run(&rec).unwrap();
    assert_eq!(sink.finish().unwrap().blocks, 1);

    let whole = RrdFile::read(&whole_path).unwrap();
    let cut = RrdFile::read(&streamed_path).unwrap();
    cut.verify_footer().unwrap();
    let (a, b) = (content(&whole), content(&cut));
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 60, "{} run entities", a.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y);
    }
    // The events crossed blocks: both are there, once.
    let events = cut.text_log("/case1/avr/events", "sim_time");
    assert_eq!(events.len(), 2, "{events:?}");
    assert_eq!(
        cut.scalars("/case1/avr/G3/efd", "sim_time").len(),
        n,
        "every row once"
    );
}

#[test]
fn stream_options_and_names_are_checked() {
    let sim = case1(1.0, 3.0);
    let e = stream(
        &sim,
        "case1",
        "avr",
        StreamOptions {
            min_rows: 0,
            in_time_only: true,
        },
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("stream.min_rows = 0"), "{e}");
    let e = stream(&sim, "case 1", "avr", StreamOptions::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("case"), "{e}");
}

#[test]
fn a_stream_whose_recording_thread_is_gone_stops_sending() {
    let sim = case1(1.0, 3.0);
    let (mut rows, feed) = stream(
        &sim,
        "case1",
        "avr",
        StreamOptions {
            min_rows: 1,
            in_time_only: false,
        },
    )
    .unwrap();
    drop(feed);
    let r = sim.run_observed(&mut AvrOnly, &mut rows).unwrap();
    assert_eq!(rows.blocks_sent(), 0);
    // Everything is in the final block.
    let rest = rows.rest(sim.model(), &r).unwrap().unwrap();
    assert_eq!(rest.t.len(), r.trajectory.len());
    assert_eq!(rest.events.len(), 2);
}
