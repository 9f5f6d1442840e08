//! A streamed run under real thread timing (no lockstep): whatever blocks the timing
//! gives, every row arrives once and in order, and every event once.

mod common;

use common::case1;

use excite_sim::AvrOnly;
use excite_viewer::{
    DesignRecord, RunPlan, RunRecord, Sink, SinkReport, StreamOptions, ViewerError, stream,
};

/// Keeps the times and event texts of every block.
#[derive(Default)]
struct Capture {
    t: Vec<f64>,
    events: Vec<(f64, String)>,
    blocks: usize,
}

impl Sink for Capture {
    fn announce(&mut self, _: &[RunPlan]) -> Result<(), ViewerError> {
        Ok(())
    }
    fn run(&mut self, r: &RunRecord<'_>) -> Result<(), ViewerError> {
        r.validate()?;
        self.t.extend_from_slice(&r.t);
        self.events
            .extend(r.events.iter().map(|e| (e.t, e.text.clone())));
        self.blocks += 1;
        Ok(())
    }
    fn design(&mut self, _: &DesignRecord) -> Result<(), ViewerError> {
        Ok(())
    }
    fn finish(&mut self) -> Result<SinkReport, ViewerError> {
        Ok(SinkReport::default())
    }
}

/// Free-running threads (no lockstep), a block due at every row, a fault at t = 0 (two
/// rows at t = 0 and two at 0.12 s): every row once, in order, every event once.
#[test]
fn free_running_blocks_cover_the_run_once() {
    let sim = case1(0.0, 2.0);
    for min_rows in [1, 2, 7] {
        for in_time_only in [false, true] {
            let opts = StreamOptions {
                min_rows,
                in_time_only,
            };
            let (mut rows, feed) = stream(&sim, "case1", "avr", opts).unwrap();
            let (r, mut cap) = std::thread::scope(|s| {
                let h = s.spawn(move || {
                    let mut cap = Capture::default();
                    feed.log_into(&mut cap).unwrap();
                    cap
                });
                let r = sim.run_observed(&mut AvrOnly, &mut rows).unwrap();
                rows.close();
                (r, h.join().unwrap())
            });
            let rest = rows.rest(sim.model(), &r).unwrap().unwrap();
            cap.run(&rest).unwrap();
            let tr = &r.trajectory;
            assert_eq!(cap.t, tr.t, "rows (min_rows {min_rows}, {in_time_only})");
            let mut want: Vec<_> = tr.events.iter().map(|e| (e.t, e.label.clone())).collect();
            let mut got = cap.events.clone();
            want.sort_by(|a, b| a.0.total_cmp(&b.0));
            got.sort_by(|a, b| a.0.total_cmp(&b.0));
            assert_eq!(got, want);
            eprintln!(
                "min_rows {min_rows}, in_time_only {in_time_only}: {} rows, t[0..2] = {:?}, {} blocks ({} streamed)",
                tr.len(),
                &tr.t[..2],
                cap.blocks,
                rows.blocks_sent()
            );
        }
    }
}
