//! The Rerun implementation of [`Sink`]: a recording written to an `.rrd` file and/or
//! streamed to a live viewer (spawned, or already running at an address).
//!
//! Every series is sent column-wise (one chunk per entity and block, no per-sample
//! logging), styling (`SeriesLines` names, colours, widths) once per entity as static
//! data, the blueprint when runs are announced ([`Sink::announce`]) or at
//! [`Sink::finish`] (again if the data brought entities it did not cover).
//!
//! Everything goes through the SDK's own recording path: a [`RecordingStream`] whose
//! sink is the SDK's file sink (`rerun::sink::FileSink`, which encodes on its own
//! thread and writes the footer when it is closed), combined with a `GrpcSink` for a live
//! viewer. Chunks are handed to the stream at the end of each call (never held back in
//! the SDK's batcher). Write errors are what the SDK's flushes return, and the file is
//! checked once it is closed (it exists and its footer decodes: [`Sink::finish`]).

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::time::Duration;

use rerun::SerializedComponentColumn;
use rerun::blueprint::BlueprintActivation;
use rerun::log::{Chunk, ChunkId, RowId};
use rerun::sink::{FileSink, FileSinkError, GrpcSink};
use rerun::{
    AsComponents, BarChart, Color, LineStrips2D, Points2D, RecordingStream, RecordingStreamBuilder,
    Scalars, SeriesLines, Tensor, TensorBuffer, TensorData, TextDocument, TextLog, TimeColumn,
    TimePoint,
};

use crate::ViewerError;
use crate::blueprint::{self, BlueprintOptions, Layout};
use crate::inspect;
use crate::launch;
use crate::paths::{self, QpSignal, SIM_TIME, Signal, TAU};
use crate::record::{AngleReference, DesignRecord, Matrix, PolePoint, RunPlan, RunRecord};
use crate::sink::{LiveStatus, Notice, Sink, SinkReport};
use crate::style;

/// A live viewer to stream to, besides (or instead of) the file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum LiveViewer {
    /// File only.
    #[default]
    None,
    /// Start a viewer (`rerun` on PATH, or [`RerunSinkOptions::viewer_executable`]).
    Spawn,
    /// Stream to a running viewer at this address (`host:port` or a
    /// `rerun+http://host:port/proxy` URL).
    Connect(String),
}

/// Settings of a [`RerunSink`].
#[derive(Debug, Clone, PartialEq)]
pub struct RerunSinkOptions {
    /// The `.rrd` file to write (its directory must exist).
    pub file: Option<PathBuf>,
    /// Live viewer.
    pub live: LiveViewer,
    /// Rerun application id: 1–180 ASCII letters, digits, `_ - :`, spaces and `[ ]`.
    pub application_id: String,
    /// Recording name shown in the viewer.
    pub recording_name: Option<String>,
    /// Layout choices.
    pub blueprint: BlueprintOptions,
    /// Viewer executable for [`LiveViewer::Spawn`] (default: `rerun` on PATH).
    pub viewer_executable: Option<PathBuf>,
    /// Longest wait for a live viewer to take the data at [`Sink::finish`].
    pub live_flush_timeout: Duration,
    /// Kept for compatibility, without effect: the SDK's file sink always writes
    /// LZ4-compressed chunks (docs/performance.md, "Viewer").
    pub compress: bool,
}

impl Default for RerunSinkOptions {
    fn default() -> Self {
        RerunSinkOptions {
            file: None,
            live: LiveViewer::None,
            application_id: "excite".into(),
            recording_name: None,
            blueprint: BlueprintOptions::default(),
            viewer_executable: None,
            live_flush_timeout: Duration::from_secs(10),
            compress: false,
        }
    }
}

impl RerunSinkOptions {
    /// A recording written to `file`.
    pub fn file(file: impl Into<PathBuf>) -> Self {
        RerunSinkOptions {
            file: Some(file.into()),
            ..Self::default()
        }
    }

    /// The same, also streamed to `live`.
    pub fn with_live(mut self, live: LiveViewer) -> Self {
        self.live = live;
        self
    }

    /// The same, with `compress` set (without effect: see [`Self::compress`]).
    pub fn with_compression(mut self, compress: bool) -> Self {
        self.compress = compress;
        self
    }

    /// The same, with a recording name.
    pub fn with_recording_name(mut self, name: impl Into<String>) -> Self {
        self.recording_name = Some(name.into());
        self
    }

    /// Check the options.
    pub fn validate(&self) -> Result<(), ViewerError> {
        let id = &self.application_id;
        let ok = !id.is_empty()
            && id.len() <= 180
            && id.chars().all(|c| {
                c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | ':' | ' ' | '[' | ']')
            });
        if !ok {
            return Err(ViewerError::InvalidName {
                field: "application_id".into(),
                value: id.clone(),
                reason: "must be 1–180 ASCII letters, digits, `_ - :`, spaces and square brackets",
            });
        }
        if self.file.is_none() && self.live == LiveViewer::None {
            return Err(ViewerError::InvalidName {
                field: "RerunSinkOptions".into(),
                value: "file = None, live = None".into(),
                reason: "nothing to record to: give a file or a live viewer",
            });
        }
        if let LiveViewer::Connect(a) = &self.live {
            launch::parse_address(a)?;
        }
        Ok(())
    }
}

/// A Rerun recording fed through the [`Sink`] interface.
pub struct RerunSink {
    rec: Option<RecordingStream>,
    file: Option<PathBuf>,
    /// The first failed flush before [`Sink::finish`] (reported there).
    flush_error: Option<String>,
    /// Chunks built by the current call, not yet handed on.
    pending: Vec<Chunk>,
    live: LiveStatus,
    notices: Vec<Notice>,
    opts: RerunSinkOptions,
    layout: Layout,
    /// Entities whose static styling is logged.
    styled: HashSet<String>,
    /// End time of the last block of each run (`case/controller`).
    last_t: HashMap<String, f64>,
    /// Angle reference of each run (`case/controller`): it names the δ legends.
    angle_reference: HashMap<String, AngleReference>,
    /// The layout of the blueprint sent last, if any.
    blueprint_sent: Option<Layout>,
    /// Run labels (controllers) by order of appearance, for their colours.
    controllers: Vec<String>,
    design: Option<String>,
    blocks: usize,
    rows: usize,
}

impl std::fmt::Debug for RerunSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RerunSink")
            .field("file", &self.file)
            .field("live", &self.live)
            .field("blocks", &self.blocks)
            .finish_non_exhaustive()
    }
}

impl RerunSink {
    /// Open the recording. A live viewer that cannot be started or reached is reported
    /// in [`Self::notices`] (the file is still written); a file that cannot be created
    /// is an error.
    pub fn new(opts: RerunSinkOptions) -> Result<Self, ViewerError> {
        opts.validate()?;
        // The file first: a file that cannot be written is an error before any viewer is
        // started.
        let file = match &opts.file {
            Some(path) => Some(FileSink::new(path).map_err(|e| ViewerError::CreateFile {
                path: path.clone(),
                reason: match e {
                    FileSinkError::CreateFile { source, .. } => source.to_string(),
                    FileSinkError::LogMsgEncode(e) => format!("writing failed: {e}"),
                    e => e.to_string(),
                },
            })?),
            None => None,
        };
        let mut notices = Vec::new();
        let (live_url, live) = match &opts.live {
            LiveViewer::None => (None, LiveStatus::NotRequested),
            LiveViewer::Spawn => {
                match launch::require_executable(opts.viewer_executable.as_deref()).and_then(
                    |exe| {
                        if let Some(w) = launch::version_warning(&exe) {
                            notices.push(Notice(w));
                        }
                        launch::spawn_viewer(&exe)
                    },
                ) {
                    Ok(addr) => (
                        Some(addr.url.clone()),
                        LiveStatus::Streaming { url: addr.url },
                    ),
                    Err(e) => {
                        notices.push(Notice(format!("--spawn: {e}")));
                        (None, LiveStatus::Unavailable)
                    }
                }
            }
            LiveViewer::Connect(a) => {
                let addr = launch::parse_address(a)?;
                if launch::probe(&addr.host_port) {
                    (
                        Some(addr.url.clone()),
                        LiveStatus::Streaming { url: addr.url },
                    )
                } else {
                    notices.push(Notice(format!(
                        "--connect: no Rerun viewer is listening at {} (start one with `rerun`, \
                         which listens on port {})",
                        addr.host_port,
                        launch::DEFAULT_VIEWER_PORT
                    )));
                    (None, LiveStatus::Unavailable)
                }
            }
        };
        if live == LiveStatus::Unavailable {
            if let Some(f) = &opts.file {
                notices.push(Notice(format!(
                    "the recording is still written to {}; open it later with `excite view {}`",
                    f.display(),
                    f.display()
                )));
            } else {
                notices.push(Notice(
                    "no recording file was requested, so nothing will be kept".into(),
                ));
            }
        }

        let app_id =
            rerun::external::re_log_types::ApplicationId::try_new(opts.application_id.as_str())
                .map_err(ViewerError::rerun)?;
        let mut builder = RecordingStreamBuilder::new(app_id).enabled(true);
        if let Some(n) = &opts.recording_name {
            builder = builder.recording_name(n.as_str());
        }
        let grpc = match &live_url {
            Some(url) => {
                let uri = url.parse().map_err(|e: rerun::external::re_uri::Error| {
                    ViewerError::InvalidAddress {
                        value: url.clone(),
                        reason: e.to_string(),
                    }
                })?;
                Some(GrpcSink::new(uri))
            }
            None => None,
        };
        let rec = match (file, grpc) {
            (Some(f), Some(g)) => builder.set_sinks((f, g)),
            (Some(f), None) => builder.set_sinks((f,)),
            (None, Some(g)) => builder.set_sinks((g,)),
            (None, None) => builder.buffered(),
        }
        .map_err(ViewerError::rerun)?;
        Ok(RerunSink {
            rec: Some(rec),
            file: opts.file.clone(),
            flush_error: None,
            pending: Vec::new(),
            live,
            notices,
            opts,
            layout: Layout::default(),
            styled: HashSet::new(),
            last_t: HashMap::new(),
            angle_reference: HashMap::new(),
            blueprint_sent: None,
            controllers: Vec::new(),
            design: None,
            blocks: 0,
            rows: 0,
        })
    }

    /// A sink writing only `file`.
    pub fn to_file(file: impl Into<PathBuf>) -> Result<Self, ViewerError> {
        Self::new(RerunSinkOptions::file(file))
    }

    /// Things the user should know so far (e.g. the live viewer is unavailable).
    pub fn notices(&self) -> &[Notice] {
        &self.notices
    }

    /// The live-viewer state.
    pub fn live_status(&self) -> &LiveStatus {
        &self.live
    }

    fn stream(&self) -> Result<&RecordingStream, ViewerError> {
        self.rec.as_ref().ok_or(ViewerError::Finished)
    }

    /// Colour of a run label: the family colour (the leading letters: `mpc` for
    /// `mpc-exact` and `mpc_10ms-paper`) for the first label of a well-known family,
    /// palette colours for every other label.
    fn controller_color(&mut self, controller: &str) -> Color {
        let k = match self.controllers.iter().position(|c| c == controller) {
            Some(k) => k,
            None => {
                self.controllers.push(controller.to_string());
                self.controllers.len() - 1
            }
        };
        let family = |c: &str| {
            c.chars()
                .take_while(char::is_ascii_alphabetic)
                .collect::<String>()
        };
        let fam = family(controller);
        let first_of_family = self.controllers[..k].iter().all(|c| family(c) != fam);
        let rgb = match style::known_controller_color(&fam) {
            Some(c) if first_of_family => c,
            _ => {
                let others = self.controllers[..k]
                    .iter()
                    .enumerate()
                    .filter(|(j, c)| {
                        let f = family(c);
                        style::known_controller_color(&f).is_none()
                            || self.controllers[..*j].iter().any(|d| family(d) == f)
                    })
                    .count();
                style::palette(others)
            }
        };
        Color::from_rgb(rgb[0], rgb[1], rgb[2])
    }

    /// Log `lines` as the static style of `path`, once per entity.
    fn style_once(
        &mut self,
        path: &str,
        lines: impl FnOnce() -> SeriesLines,
    ) -> Result<(), ViewerError> {
        if self.styled.contains(path) {
            return Ok(());
        }
        self.send_static(path, &lines())?;
        self.styled.insert(path.to_string());
        Ok(())
    }

    /// Send `data` as the static (timeless) content of `path`, as one chunk handed to the
    /// sink at once (`log_static` would hold the row in the SDK's batcher until the next
    /// flush, so nothing of it could be encoded while the caller goes on).
    fn send_static(&mut self, path: &str, data: &dyn AsComponents) -> Result<(), ViewerError> {
        let chunk = Chunk::builder(path)
            .with_archetype(RowId::new(), TimePoint::default(), data)
            .build()
            .map_err(ViewerError::rerun)?;
        self.pending.push(chunk);
        Ok(())
    }

    /// Send `columns` on `time` as one chunk ([`columns_chunk`]).
    fn send_chunk(
        &mut self,
        path: &str,
        time: &TimeColumn,
        columns: impl IntoIterator<Item = SerializedComponentColumn>,
    ) -> Result<(), ViewerError> {
        let chunk = columns_chunk(path, time, columns)?;
        self.pending.push(chunk);
        Ok(())
    }

    /// Hand the chunks built so far to the SDK's stream.
    fn send_pending(&mut self) -> Result<(), ViewerError> {
        let chunks = std::mem::take(&mut self.pending);
        let rec = self.stream()?;
        for c in chunks {
            rec.send_chunk(c);
        }
        Ok(())
    }

    /// A series: `values` per row (`per_row` scalars each), styled by `lines` (static,
    /// logged with the entity's first block unless logged already).
    fn send_series(
        &mut self,
        path: &str,
        time: &TimeColumn,
        per_row: usize,
        values: impl IntoIterator<Item = f64>,
        lines: impl FnOnce() -> SeriesLines,
    ) -> Result<(), ViewerError> {
        self.style_once(path, lines)?;
        self.send_values(path, time, per_row, values)
    }

    /// The data of a series entity: `values` per row (`per_row` scalars each).
    fn send_values(
        &mut self,
        path: &str,
        time: &TimeColumn,
        per_row: usize,
        values: impl IntoIterator<Item = f64>,
    ) -> Result<(), ViewerError> {
        let chunk = series_chunk(path, time, per_row, values)?;
        self.pending.push(chunk);
        Ok(())
    }

    /// The data of many series entities, one scalar per row each: each chunk handed to
    /// the SDK's stream as soon as it is built (its file writer encodes while the next is
    /// built).
    fn send_series_all(&self, series: &[(String, &TimeColumn, &[f64])]) -> Result<(), ViewerError> {
        let rec = self.stream()?;
        for (path, time, values) in series {
            rec.send_chunk(series_chunk(path, time, 1, values.iter().copied())?);
        }
        Ok(())
    }

    /// Everything of a run that does not depend on its data: the static style of each
    /// series entity (legend name with unit, the run's colour, width; once per entity)
    /// and the run's place in the layout.
    fn lay_out_run(&mut self, plan: &RunPlan) -> Result<(), ViewerError> {
        self.stream()?;
        let (case, ctrl) = (plan.case.as_str(), plan.controller.as_str());
        let label = plan.label();
        match self.angle_reference.get(&label) {
            Some(&a) if a != plan.angle_reference => {
                return Err(ViewerError::PlanMismatch {
                    run: label,
                    what: "angle_reference",
                    announced: format!("{a:?}"),
                    got: format!("{:?}", plan.angle_reference),
                });
            }
            Some(_) => {}
            None => {
                self.angle_reference
                    .insert(label.clone(), plan.angle_reference);
            }
        }
        let color = self.controller_color(ctrl);
        let line_style = |name: String| {
            move || {
                SeriesLines::new()
                    .with_names([name])
                    .with_colors([color])
                    .with_widths([style::SIGNAL_WIDTH])
            }
        };
        for m in &plan.machines {
            for s in Signal::ALL {
                let symbol = if s == Signal::Delta {
                    plan.angle_reference.symbol()
                } else {
                    s.symbol()
                };
                let name = format!("{ctrl} {m} {symbol} [{}]", s.unit());
                self.style_once(&paths::signal(case, ctrl, m, s), line_style(name))?;
            }
        }
        if plan.efd_limits {
            let c = style::LIMIT_COLOR;
            let limit = Color::from_rgb(c[0], c[1], c[2]);
            let names = [
                format!("{ctrl} Efd_min [pu]"),
                format!("{ctrl} Efd_max [pu]"),
            ];
            self.style_once(&paths::efd_limits(case, ctrl), || {
                SeriesLines::new()
                    .with_names(names)
                    .with_colors([limit, limit])
                    .with_widths([style::LIMIT_WIDTH, style::LIMIT_WIDTH])
            })?;
        }
        for &(a, b) in &plan.lines {
            let name = format!("{ctrl} line {a}-{b} P [MW]");
            self.style_once(&paths::line_flow(case, ctrl, a, b), line_style(name))?;
        }
        for m in &plan.qp_machines {
            for s in QpSignal::ALL {
                let name = format!("{ctrl} {m} {}", s.label());
                self.style_once(&paths::qp(case, ctrl, m, s), line_style(name))?;
            }
        }

        let lay = self.layout.run_mut(case, ctrl);
        for m in &plan.machines {
            lay.add_machine(m);
        }
        lay.limits |= plan.efd_limits;
        for &(a, b) in &plan.lines {
            lay.add_line(a, b);
        }
        for m in &plan.qp_machines {
            lay.add_qp(m);
        }
        lay.events |= plan.events;
        lay.summary |= plan.summary;
        Ok(())
    }

    fn announce_runs(&mut self, runs: &[RunPlan]) -> Result<(), ViewerError> {
        self.stream()?;
        for p in runs {
            p.validate()?;
        }
        self.pending.clear();
        for p in runs {
            self.lay_out_run(p)?;
        }
        self.send_pending()?;
        self.send_blueprint()?;
        if !matches!(self.live, LiveStatus::Streaming { .. }) {
            // The file alone: let the SDK's file writer encode the static part now, while
            // the caller's run goes on, rather than at `finish`. A failure is reported by
            // `finish`.
            if let Err(e) = self.stream()?.flush_blocking()
                && self.flush_error.is_none()
            {
                self.flush_error = Some(e.to_string());
            }
        }
        Ok(())
    }

    fn log_run(&mut self, r: &RunRecord<'_>) -> Result<(), ViewerError> {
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

    fn log_design(&mut self, d: &DesignRecord) -> Result<(), ViewerError> {
        self.stream()?;
        if let Some(existing) = &self.design {
            return Err(ViewerError::DuplicateDesign {
                existing: existing.clone(),
            });
        }
        d.validate()?;
        self.pending.clear();
        let rgb = |c: style::Rgb| Color::from_rgb(c[0], c[1], c[2]);

        self.send_static(
            paths::K_MPC,
            &BarChart::new(d.k_mpc.data.clone()).with_color(rgb(style::MPC_COLOR)),
        )?;
        self.send_static(
            paths::K_LQR,
            &BarChart::new(d.k_lqr.data.clone()).with_color(rgb(style::LQR_COLOR)),
        )?;
        self.send_static(paths::OMEGA, &tensor(&d.omega, ["eta_i", "eta_j"]))?;
        self.send_static(paths::PSI, &tensor(&d.psi, ["eta", "X"]))?;

        for (path, poles, c, tag) in [
            (paths::POLES_MPC, &d.poles_mpc, style::MPC_COLOR, "MPC"),
            (paths::POLES_LQR, &d.poles_lqr, style::LQR_COLOR, "LQR"),
        ] {
            // Rerun's 2-D view has its y axis pointing down (rerun issue #1387): plot
            // (Re λ, −Im λ) so that positive imaginary parts appear above the real axis.
            let positions: Vec<[f32; 2]> =
                poles.iter().map(|p| [p.re as f32, -p.im as f32]).collect();
            let labels: Vec<String> = poles.iter().map(|p| pole_label(tag, p)).collect();
            self.send_static(
                path,
                &Points2D::new(positions)
                    .with_labels(labels)
                    .with_colors([rgb(c)])
                    .with_radii([rerun::components::Radius::new_ui_points(5.0)]),
            )?;
        }
        let (re_min, re_max, im_max) = pole_extent(d.poles_mpc.iter().chain(&d.poles_lqr));
        self.send_static(
            paths::POLES_AXES,
            &LineStrips2D::new([
                vec![[re_min as f32, 0.0], [re_max as f32, 0.0]],
                vec![[0.0, -im_max as f32], [0.0, im_max as f32]],
            ])
            .with_colors([rgb(style::AXES_COLOR)]),
        )?;

        let mut counts = Vec::new();
        for (k, lag) in d.laguerre.iter().enumerate() {
            let tau = TimeColumn::new_duration_secs(TAU, lag.tau.iter().copied());
            for (i, row) in lag.l.iter().enumerate() {
                let path = paths::laguerre(k + 1, i + 1);
                let c = style::LAGUERRE[i % style::LAGUERRE.len()];
                let name = format!("u{} l{}(τ), p = {} 1/s", k + 1, i + 1, lag.p);
                self.send_series(&path, &tau, 1, row.iter().copied(), || {
                    SeriesLines::new()
                        .with_names([name])
                        .with_colors([Color::from_rgb(c[0], c[1], c[2])])
                        .with_widths([style::SIGNAL_WIDTH])
                })?;
            }
            counts.push(lag.l.len());
        }
        self.send_static(
            paths::DESIGN_SUMMARY,
            &TextDocument::from_markdown(design_markdown(d)),
        )?;
        self.send_pending()?;
        self.layout.design = Some(counts);
        self.design = Some(d.name.clone());
        Ok(())
    }

    /// Send the layout of everything announced or logged so far (as the active and
    /// default blueprint).
    fn send_blueprint(&mut self) -> Result<(), ViewerError> {
        let bp = blueprint::build(&self.layout, &self.opts.blueprint);
        bp.send(
            self.stream()?,
            BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        )
        .map_err(ViewerError::rerun)?;
        self.blueprint_sent = Some(self.layout.clone());
        Ok(())
    }

    fn finish_inner(&mut self) -> Result<SinkReport, ViewerError> {
        if self.blueprint_sent.as_ref() != Some(&self.layout) {
            self.send_blueprint()?;
        }
        let rec = self.rec.take().ok_or(ViewerError::Finished)?;
        let live = matches!(self.live, LiveStatus::Streaming { .. });
        let timeout = if live {
            self.opts.live_flush_timeout
        } else {
            Duration::MAX
        };
        let flushed = rec.flush_with_timeout(timeout).map_err(|e| e.to_string());
        let flush_error = self.flush_error.take().or(flushed.err());
        // The last handle: dropping it closes the sinks, and the SDK's file writer writes the
        // footer before it is joined. Only then can the file be checked.
        drop(rec);
        let file_bytes = match &self.file {
            Some(path) => check_written(path).map_err(|e| ViewerError::CreateFile {
                path: path.clone(),
                reason: match &flush_error {
                    Some(f) => format!("writing failed: {f}; {e}"),
                    None => format!("writing failed: {e}"),
                },
            })?,
            None => 0,
        };
        // The file is whole: a failed flush was the live viewer's (or, writing the file
        // alone, an error all the same).
        if let Some(e) = flush_error {
            match (&self.file, live) {
                (_, true) => self.notices.push(Notice(format!(
                    "the live viewer did not take all data within {:?}: {e}",
                    self.opts.live_flush_timeout
                ))),
                (Some(path), false) => {
                    return Err(ViewerError::CreateFile {
                        path: path.clone(),
                        reason: format!("writing failed: {e}"),
                    });
                }
                (None, false) => {}
            }
        }
        Ok(SinkReport {
            file: self.file.clone(),
            file_bytes,
            live: self.live.clone(),
            blocks: self.blocks,
            rows: self.rows,
            notices: self.notices.clone(),
        })
    }
}

impl Sink for RerunSink {
    fn announce(&mut self, runs: &[RunPlan]) -> Result<(), ViewerError> {
        self.announce_runs(runs)
    }
    fn run(&mut self, run: &RunRecord<'_>) -> Result<(), ViewerError> {
        self.log_run(run)
    }
    fn design(&mut self, design: &DesignRecord) -> Result<(), ViewerError> {
        self.log_design(design)
    }
    fn finish(&mut self) -> Result<SinkReport, ViewerError> {
        self.finish_inner()
    }
}

impl Drop for RerunSink {
    /// An unfinished sink still gets its layout and footer.
    fn drop(&mut self) {
        if self.rec.is_some() {
            let _ = self.finish_inner();
        }
    }
}

/// The size of the recording at `path` once its sinks are closed, checked: it exists and,
/// if it is a regular file (not a device such as /dev/null), is not empty and ends with a
/// footer that the SDK's footer reader decodes.
fn check_written(path: &std::path::Path) -> Result<u64, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("the recording is missing: {e}"))?;
    if !meta.is_file() {
        return Ok(meta.len());
    }
    if meta.len() == 0 {
        return Err("the recording is empty".into());
    }
    inspect::read_footer(path)?;
    Ok(meta.len())
}

/// `columns` of `path` on `time` as one chunk. The rows are in time order already
/// (validated), so the chunk is built directly with sequential row ids (`send_columns`
/// would sort a permutation of the rows first).
fn columns_chunk(
    path: &str,
    time: &TimeColumn,
    columns: impl IntoIterator<Item = SerializedComponentColumn>,
) -> Result<Chunk, ViewerError> {
    let n = time.num_rows();
    let row_ids: Vec<RowId> = std::iter::successors(Some(RowId::new()), |r| Some(r.next()))
        .take(n)
        .collect();
    let timelines = std::iter::once((*time.timeline().name(), time.clone())).collect();
    let components = columns.into_iter().collect();
    Chunk::from_native_row_ids(
        ChunkId::new(),
        path.into(),
        Some(true),
        &row_ids,
        timelines,
        components,
    )
    .map_err(ViewerError::rerun)
}

/// The chunk of a series entity: `values` per row of `time` (`per_row` scalars each).
fn series_chunk(
    path: &str,
    time: &TimeColumn,
    per_row: usize,
    values: impl IntoIterator<Item = f64>,
) -> Result<Chunk, ViewerError> {
    let n = time.num_rows();
    let cols = Scalars::new(values)
        .columns(std::iter::repeat_n(per_row, n))
        .map_err(ViewerError::rerun)?;
    columns_chunk(path, time, cols)
}

fn tensor(m: &Matrix, dims: [&str; 2]) -> Tensor {
    let data = TensorData::new(
        vec![m.rows as u64, m.cols as u64],
        TensorBuffer::F64(m.data.clone().into()),
    );
    Tensor::new(data).with_dim_names(dims)
}

/// `MPC −0.172 + j0.919 (ζ 0.18)`: short, so neighbouring labels do not overlap.
fn pole_label(tag: &str, p: &PolePoint) -> String {
    format!(
        "{tag} {} {} j{} (ζ {:.2})",
        num(p.re),
        if p.im < 0.0 { "−" } else { "+" },
        num(p.im.abs()),
        p.zeta()
    )
}

/// A number for tables and labels: fixed point when readable, else scientific.
fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-3..1e5).contains(&a) {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" { "0".into() } else { s.to_string() }
    } else {
        format!("{x:.4e}")
    }
}

/// Axis extents of the pole plot: [re_min, re_max] and ±im_max, with a margin.
fn pole_extent<'a>(poles: impl Iterator<Item = &'a PolePoint>) -> (f64, f64, f64) {
    let (mut lo, mut hi, mut im) = (0.0f64, 0.0f64, 0.0f64);
    for p in poles {
        lo = lo.min(p.re);
        hi = hi.max(p.re);
        im = im.max(p.im.abs());
    }
    let span = (hi - lo).max(2.0 * im).max(1e-3);
    (lo - 0.1 * span, hi + 0.1 * span, im + 0.1 * span)
}

fn matrix_markdown(title: &str, m: &Matrix, col: &str) -> String {
    let mut s = format!("**{title}** ({}×{})\n\n|", m.rows, m.cols);
    for j in 0..m.cols {
        s.push_str(&format!(" {col}{} |", j + 1));
    }
    s.push_str("\n|");
    for _ in 0..m.cols {
        s.push_str("---:|");
    }
    for i in 0..m.rows {
        s.push_str("\n|");
        for j in 0..m.cols {
            s.push_str(&format!(" {} |", num(m.get(i, j))));
        }
    }
    s.push_str("\n\n");
    s
}

fn poles_markdown(title: &str, poles: &[PolePoint]) -> String {
    let mut s =
        format!("**{title}**\n\n| Re [1/s] | Im [rad/s] | ζ | ωn [rad/s] |\n|---:|---:|---:|---:|");
    for p in poles {
        s.push_str(&format!(
            "\n| {} | {} | {:.4} | {} |",
            num(p.re),
            num(p.im),
            p.zeta(),
            num(p.omega_n())
        ));
    }
    s.push_str("\n\n");
    s
}

/// The design summary shown in the design tab.
fn design_markdown(d: &DesignRecord) -> String {
    let mut s = format!(
        "## Design `{}`\n\nPrediction horizon Tp = {} s",
        d.name, d.tp
    );
    for (k, l) in d.laguerre.iter().enumerate() {
        s.push_str(&format!(
            "; input {}: p = {} 1/s, N = {}",
            k + 1,
            l.p,
            l.l.len()
        ));
    }
    s.push_str(".\n\n");
    s.push_str(&matrix_markdown(
        "K_mpc (u̇ = −K_mpc X, X = [ẋm; y])",
        &d.k_mpc,
        "X",
    ));
    s.push_str(&matrix_markdown("K_lqr (u = −K_lqr xm)", &d.k_lqr, "x"));
    s.push_str(&poles_markdown(
        "Closed-loop poles, MPC (A − B K_mpc)",
        &d.poles_mpc,
    ));
    s.push_str(&poles_markdown(
        "Closed-loop poles, LQR (Am − Bm K_lqr)",
        &d.poles_lqr,
    ));
    if let Some(n) = &d.notes {
        s.push_str(n);
        s.push('\n');
    }
    s
}
