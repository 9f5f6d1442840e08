//! A run streamed into a sink while the simulator runs.
//!
//! [`stream`] gives two ends. [`RowStream`] is an [`excite_sim::RowObserver`]: passed to
//! [`excite_sim::Simulation::run_observed`], it sees every row as it is recorded and,
//! when the recording thread waits for work and at least [`StreamOptions::min_rows`]
//! new rows are there, copies them (with the events since the last block) and hands
//! them over. [`BlockFeed::log_into`], on the thread that owns the sink, turns each block
//! into a [`RunRecord`] (δ − δ_COI row by row, as [`crate::run_record`] does for a whole
//! run) and logs it. When the run is over, [`RowStream::rest`] is the final block: the
//! rows and events not sent yet, the integration-failure entry if any, and the summary.
//!
//! Blocks are sent only to an idle recording thread, so the simulator never queues work
//! behind a busy one, and a recording that is still writing its static part (design
//! panel, styles, layout) when the run ends simply gets the whole run as its final
//! block. With [`StreamOptions::in_time_only`], a block is sent only if it should be
//! logged before the run ends — the run's pace so far (wall time per simulated second)
//! against the recording's (wall time per row, measured on the blocks logged) — so that
//! the end of a run does not wait for a block still being written (the final block is
//! written on every core). The prediction assumes the run goes to its planned end; a run
//! that stops early (a loss of synchronism with `stop_on_loss`) may still wait for one. The newest row is always kept back: the final
//! block is never empty.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};

use std::time::Instant;

use excite_sim::{PlantModel, RowObserver, SimResult, Simulation, Trajectory};

use crate::convert::{final_block, rows_record};
use crate::paths::check_part;
use crate::{RunRecord, Sink, ViewerError};

/// How a run is cut into blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamOptions {
    /// Fewest rows in a block sent during the run (≥ 1). Every block costs a chunk per
    /// entity (≈ 66 for the 39-bus system) whatever its length, so blocks of a few
    /// hundred rows keep that fixed part small.
    pub min_rows: usize,
    /// Send a block only if it is predicted to be logged before the run ends (see the
    /// module docs); otherwise whenever the recording thread is idle.
    pub in_time_only: bool,
}

impl Default for StreamOptions {
    fn default() -> Self {
        StreamOptions {
            min_rows: 500,
            in_time_only: true,
        }
    }
}

/// Recording cost assumed before a block has been timed \[s per row\]: 66 entities on
/// two cores, about 3.5 µs per row and 2.5 ms per block (docs/performance.md,
/// "Viewer"), for blocks of about a thousand rows.
const DEFAULT_ROW_COST_S: f64 = 6e-6;

impl StreamOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<(), ViewerError> {
        if self.min_rows == 0 {
            return Err(ViewerError::InvalidOption {
                field: "stream.min_rows".into(),
                value: "0".into(),
                reason: "a block needs at least one row".into(),
            });
        }
        Ok(())
    }
}

/// The two ends of a streamed run of `sim` logged as `case`/`controller` (entity-path
/// parts): the simulator's observer and the recording thread's feed.
pub fn stream(
    sim: &Simulation,
    case: &str,
    controller: &str,
    opts: StreamOptions,
) -> Result<(RowStream, BlockFeed), ViewerError> {
    opts.validate()?;
    check_part("case", case)?;
    check_part("controller", controller)?;
    let (tx, rx) = channel();
    let idle = Arc::new(AtomicBool::new(false));
    let row_cost = Arc::new(AtomicU64::new(DEFAULT_ROW_COST_S.to_bits()));
    let queued = Arc::new(AtomicUsize::new(0));
    let feed_alive = Arc::new(AtomicBool::new(true));
    Ok((
        RowStream {
            tx: Some(tx),
            idle: Arc::clone(&idle),
            row_cost: Arc::clone(&row_cost),
            queued: Arc::clone(&queued),
            feed_alive: Arc::clone(&feed_alive),
            started: None,
            t_end: sim.t_end(),
            rows_sent: 0,
            events_sent: 0,
            blocks_sent: 0,
            opts,
            case: case.into(),
            controller: controller.into(),
        },
        BlockFeed {
            rx,
            idle,
            row_cost,
            queued,
            feed_alive,
            model: sim.model().clone(),
            case: case.into(),
            controller: controller.into(),
        },
    ))
}

/// The simulator's end of a stream (see the module docs).
pub struct RowStream {
    /// None once closed, or once the feed is gone.
    tx: Option<Sender<Trajectory>>,
    /// Set by the feed while it waits for a block; taken by the block sent.
    idle: Arc<AtomicBool>,
    /// Wall time the feed took per row of its last block \[s\] (f64 bits).
    row_cost: Arc<AtomicU64>,
    /// Blocks sent and not yet logged.
    queued: Arc<AtomicUsize>,
    /// Cleared when the feed stops (logged all, or failed).
    feed_alive: Arc<AtomicBool>,
    /// When the first row was recorded.
    started: Option<Instant>,
    /// End of the run \[s\].
    t_end: f64,
    rows_sent: usize,
    events_sent: usize,
    blocks_sent: usize,
    opts: StreamOptions,
    case: String,
    controller: String,
}

impl RowObserver for RowStream {
    fn recorded(&mut self, tr: &Trajectory) {
        if self.tx.is_none() {
            return;
        }
        let started = *self.started.get_or_insert_with(Instant::now);
        // The newest row stays back for the final block (indices: the run's).
        let end = tr.end_row() - 1;
        if end < self.rows_sent + self.opts.min_rows || !self.idle.load(Ordering::Acquire) {
            return;
        }
        if self.opts.in_time_only {
            // Wall time left at the pace so far, against the time to log the block.
            let t = tr.t[end - tr.first_row];
            let left = started.elapsed().as_secs_f64() * (self.t_end - t) / t;
            let cost = f64::from_bits(self.row_cost.load(Ordering::Relaxed));
            if !(t > 0.0 && left > cost * (end - self.rows_sent) as f64) {
                return;
            }
        }
        if !self.idle.swap(false, Ordering::AcqRel) {
            return;
        }
        self.send(tr, end);
    }

    /// Rows before `upto` are about to be dropped (a streamed run): those not sent yet
    /// are sent now, busy or not — after the feed has caught up to at most one block in
    /// hand, so that a slow recording slows the run instead of queueing its rows.
    fn evicting(&mut self, tr: &Trajectory, upto: usize) {
        if self.tx.is_none() || upto <= self.rows_sent {
            return;
        }
        while self.queued.load(Ordering::Acquire) > 1 && self.feed_alive.load(Ordering::Acquire) {
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        self.idle.store(false, Ordering::Release);
        self.send(tr, upto);
    }
}

impl RowStream {
    /// Send the rows `rows_sent..end` (the run's indices, held by `tr`) with the events
    /// since the last block.
    fn send(&mut self, tr: &Trajectory, end: usize) {
        let Some(tx) = &self.tx else {
            return;
        };
        let local = self.rows_sent - tr.first_row..end - tr.first_row;
        let mut block = tr.rows(local);
        block.events = tr.events[self.events_sent..].to_vec();
        self.queued.fetch_add(1, Ordering::AcqRel);
        if tx.send(block).is_err() {
            // The recording thread stopped (its error is reported there): the rest of
            // the run is not streamed.
            self.tx = None;
            return;
        }
        self.rows_sent = end;
        self.events_sent = tr.events.len();
        self.blocks_sent += 1;
    }

    /// Send no more blocks: [`BlockFeed::log_into`] returns once it has logged those
    /// sent. Dropping the stream does the same.
    pub fn close(&mut self) {
        self.tx = None;
    }

    /// Blocks sent so far.
    pub fn blocks_sent(&self) -> usize {
        self.blocks_sent
    }

    /// Rows sent so far.
    pub fn rows_sent(&self) -> usize {
        self.rows_sent
    }

    /// The final block of the run `result` (simulated with this stream as its observer,
    /// on `model`): the rows and events not sent, with the summary. To be logged after
    /// [`BlockFeed::log_into`] has returned (blocks go in order). None if the run
    /// recorded no row; an error if `result` is not the run streamed (fewer rows).
    pub fn rest<'a>(
        &self,
        model: &PlantModel,
        result: &'a SimResult,
    ) -> Result<Option<RunRecord<'a>>, ViewerError> {
        let n = result.trajectory.end_row();
        let first = result.trajectory.first_row;
        if self.rows_sent > 0 && self.rows_sent >= n || self.rows_sent < first {
            return Err(ViewerError::Length {
                field: format!("run {}/{}: trajectory", self.case, self.controller),
                against: "the rows streamed, and the last one kept back".into(),
                expected: self.rows_sent + 1,
                got: n,
            });
        }
        final_block(
            model,
            result,
            &self.case,
            &self.controller,
            self.rows_sent - first,
            self.events_sent,
        )
    }
}

/// The recording thread's end of a stream (see the module docs).
pub struct BlockFeed {
    rx: Receiver<Trajectory>,
    idle: Arc<AtomicBool>,
    row_cost: Arc<AtomicU64>,
    queued: Arc<AtomicUsize>,
    feed_alive: Arc<AtomicBool>,
    model: PlantModel,
    case: String,
    controller: String,
}

impl BlockFeed {
    /// Log every block the stream sends into `sink`, in order, until the stream is
    /// closed or dropped; the number of blocks logged. After an error the stream sends
    /// nothing more (its blocks would have nowhere to go).
    pub fn log_into(self, sink: &mut dyn Sink) -> Result<usize, ViewerError> {
        // However this ends, a stream waiting for the feed to catch up stops waiting.
        struct Alive(Arc<AtomicBool>);
        impl Drop for Alive {
            fn drop(&mut self) {
                self.0.store(false, Ordering::Release);
            }
        }
        let _alive = Alive(Arc::clone(&self.feed_alive));
        let mut logged = 0;
        loop {
            self.idle.store(true, Ordering::Release);
            let Ok(block) = self.rx.recv() else {
                break;
            };
            let took = Instant::now();
            let record = rows_record(
                &self.model,
                &block,
                0..block.len(),
                &block.events,
                &self.case,
                &self.controller,
            )?;
            sink.run(&record)?;
            self.queued.fetch_sub(1, Ordering::AcqRel);
            let per_row = took.elapsed().as_secs_f64() / block.len() as f64;
            self.row_cost.store(per_row.to_bits(), Ordering::Relaxed);
            logged += 1;
        }
        self.idle.store(false, Ordering::Release);
        Ok(logged)
    }
}
