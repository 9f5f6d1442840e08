//! Progress of a batch on stderr: an `indicatif` bar on a terminal, one line per
//! finished run otherwise (logs, CI).

use std::io::IsTerminal;
use std::time::Instant;

use excite_study::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The progress display of one batch.
pub struct Bar {
    bar: ProgressBar,
    tty: bool,
    start: Instant,
}

impl Bar {
    /// A bar for the batch of command `what`.
    pub fn new(what: &str) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = ProgressBar::with_draw_target(
            Some(0),
            if tty {
                ProgressDrawTarget::stderr()
            } else {
                ProgressDrawTarget::hidden()
            },
        );
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:24}] {pos}/{len} runs, {elapsed_precise}, ~{eta} left  {wide_msg}",
            )
            .expect("a valid template")
            .progress_chars("#>-"),
        );
        bar.set_prefix(what.to_string());
        Bar {
            bar,
            tty,
            start: Instant::now(),
        }
    }

    /// Show one event of the batch.
    pub fn update(&self, p: Progress<'_>) {
        match p {
            Progress::Started { job, .. } => self.bar.set_message(job.name()),
            Progress::Finished {
                done, total, line, ..
            } => {
                self.bar.set_length(total as u64);
                self.bar.set_position(done as u64);
                if !self.tty {
                    eprintln!(
                        "[{done}/{total}] {line} ({:.1} s)",
                        self.start.elapsed().as_secs_f64()
                    );
                }
            }
        }
    }

    /// Show that `done` of `total` cells are finished (`line`: the last one).
    pub fn count(&self, done: usize, total: usize, line: &str) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
        self.bar.set_message(line.to_string());
        if !self.tty {
            eprintln!(
                "[{done}/{total}] {line} ({:.1} s)",
                self.start.elapsed().as_secs_f64()
            );
        }
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
