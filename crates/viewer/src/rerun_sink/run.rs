//! Logging a run (or one block of its rows): the machine and line series, the field
//! limits, the event log, the QP diagnostics and the summary, after the run's styles and
//! layout; blocks of a run must come in time order.

use rerun::{SeriesLines, TextDocument, TextLog, TimeColumn};

use super::RerunSink;
use crate::ViewerError;
use crate::paths::{self, QpSignal, SIM_TIME, Signal};
use crate::record::RunRecord;

impl RerunSink {
    pub(super) fn log_run(&mut self, r: &RunRecord<'_>) -> Result<(), ViewerError> {
        self.stream()?;
        r.validate()?;
        let (case, ctrl) = (r.case.as_str(), r.controller.as_str());
        let label = r.label();
        if let Some(&prev) = self.last_t.get(&label)
            && r.t[0] < prev
        {
            return Err(ViewerError::BlockOrder {
                run: label,
                start: r.t[0],
                previous_end: prev,
            });
        }
        // Styles and layout (nothing new if the run was announced).
        self.pending.clear();
        self.lay_out_run(&r.plan())?;
        let n = r.t.len();
        let time = TimeColumn::new_duration_secs(SIM_TIME, r.t.iter().copied());
        // The series of the machines and lines: the bulk of the data.
        let mut series: Vec<(String, &TimeColumn, &[f64])> = Vec::new();
        for m in &r.machines {
            for s in Signal::ALL {
                series.push((paths::signal(case, ctrl, &m.name, s), &time, m.signal(s)));
            }
        }
        for l in &r.lines {
            series.push((paths::line_flow(case, ctrl, l.from, l.to), &time, &l.p_mw));
        }
        if let Some((lo, hi)) = r.efd_limits {
            let values = std::iter::repeat_n([lo, hi], n).flatten();
            self.send_values(&paths::efd_limits(case, ctrl), &time, 2, values)?;
        }
        if !r.events.is_empty() {
            let mut ev: Vec<_> = r.events.iter().collect();
            ev.sort_by(|a, b| a.t.total_cmp(&b.t));
            let times = TimeColumn::new_duration_secs(SIM_TIME, ev.iter().map(|e| e.t));
            let cols = TextLog::update_fields()
                .with_many_text(ev.iter().map(|e| e.text.as_str()))
                .with_many_level(ev.iter().map(|e| e.level.as_rerun()))
                .columns_of_unit_batches()
                .map_err(ViewerError::rerun)?;
            self.send_chunk(&paths::events(case, ctrl), &times, cols)?;
        }
        for q in &r.qp {
            let qt = TimeColumn::new_duration_secs(SIM_TIME, q.t.iter().copied());
            for s in QpSignal::ALL {
                let path = paths::qp(case, ctrl, &q.machine, s);
                let values: Vec<f64> = match s {
                    QpSignal::SolveTime => q.solve_time_s.iter().map(|x| x * 1e3).collect(),
                    QpSignal::Iterations => q.iterations.iter().map(|&x| f64::from(x)).collect(),
                    QpSignal::Active => q.active.iter().map(|&x| x as f64).collect(),
                    QpSignal::Slack => q.slack.to_vec(),
                    QpSignal::Fallback => q
                        .fallback
                        .iter()
                        .map(|&b| if b { 1.0 } else { 0.0 })
                        .collect(),
                    QpSignal::EfdPred => q.efd_pred.to_vec(),
                };
                self.send_values(&path, &qt, 1, values)?;
            }
        }
        if !r.local_stability.is_empty() {
            let ls = &r.local_stability;
            let times = TimeColumn::new_duration_secs(SIM_TIME, ls.iter().map(|s| s.t));
            self.send_series(
                &paths::local_stability(case, ctrl, "max_re_lambda"),
                &times,
                1,
                ls.iter().map(|s| s.max_re),
                || SeriesLines::new().with_names(["max Re λ [1/s]"]),
            )?;
            let cols = TextLog::update_fields()
                .with_many_text(ls.iter().map(|s| s.text.as_str()))
                .columns_of_unit_batches()
                .map_err(ViewerError::rerun)?;
            self.send_chunk(
                &paths::local_stability(case, ctrl, "participation"),
                &times,
                cols,
            )?;
        }
        if let Some(md) = &r.summary {
            self.send_static(
                &paths::run_summary(case, ctrl),
                &TextDocument::from_markdown(md.as_str()),
            )?;
        }
        // Styles, limits, events and summary first, then the bulk of the data.
        self.send_pending()?;
        self.send_series_all(&series)?;
        self.last_t.insert(label, r.t[n - 1]);
        self.blocks += 1;
        self.rows += n;
        Ok(())
    }
}
