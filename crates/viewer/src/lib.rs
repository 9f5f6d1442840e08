//! Streaming excite results to the [Rerun](https://rerun.io) viewer.
//!
//! Layers (as in the rest of the workbench):
//! - data: [`RunRecord`] (one run of one controller on one case, or one block of its
//!   rows) and [`DesignRecord`] (gain diagnostics), plain numbers with units, validated
//!   before anything is logged; [`run_record`] and [`design_record`] build them from
//!   `excite-sim` and `excite-design` results; [`RunPlan`] ([`run_plan`]) is what a run
//!   will hold, known before it is simulated;
//! - interface: the [`Sink`] trait — the simulator and the command-line tool only see
//!   this, never Rerun; [`NullSink`] discards; [`stream`] feeds a sink from the
//!   simulator while it runs ([`RowStream`] is an `excite_sim::RowObserver`; blocks of
//!   rows go to the thread that owns the sink whenever it is idle);
//! - implementation: [`RerunSink`] writes an `.rrd` file and/or streams to a viewer
//!   ([`LiveViewer::Spawn`], [`LiveViewer::Connect`]); a viewer that cannot be started
//!   or reached is a [`Notice`], never a failure of the run;
//! - read-back: [`RrdFile`] decodes a recording with the SDK's own decoder (tests,
//!   `excite view --list`); [`open_recording`] opens a file in the viewer.
//!
//! # Entity layout
//!
//! One recording per run or per comparison; time series on the `sim_time` timeline
//! (duration, seconds). Units: rad, rad/s, pu on 100 MVA, MW. `<controller>` is the run
//! label (a controller, or a variant such as `mpc-exact`; see [`paths::path_part`]).
//!
//! | entity | archetype | content |
//! |---|---|---|
//! | `/<case>/<controller>/G<k>/delta` | Scalars | δ_k − δ_COI \[rad\] (δ_COI = Σ H δ / Σ H) |
//! | `/<case>/<controller>/G<k>/dw` | Scalars | Δω = ω − ω0 \[rad/s\] |
//! | `/<case>/<controller>/G<k>/vt` | Scalars | terminal voltage \[pu\] |
//! | `/<case>/<controller>/G<k>/efd` | Scalars | field voltage \[pu\] |
//! | `/<case>/<controller>/G<k>/vc` | Scalars | supplementary input Vc \[pu\] |
//! | `/<case>/<controller>/G<k>/pe` | Scalars | electrical power \[pu\] |
//! | `/<case>/<controller>/efd_limits` | Scalars ×2 | [Efd_min, Efd_max] \[pu\] of the exciters at every row |
//! | `/<case>/<controller>/lines/<A>-<B>/p_mw` | Scalars | active power into the line at A \[MW\] |
//! | `/<case>/<controller>/events` | TextLog | fault on / cleared (INFO), loss of synchronism (ERROR) at their times |
//! | `/<case>/<controller>/summary` | TextDocument | verdict and per-machine metrics (static) |
//! | `/<case>/<controller>/qp/G<k>/solve_time_ms` | Scalars | QP solve time \[ms\] per control instant |
//! | `/<case>/<controller>/qp/G<k>/iterations` | Scalars | interior-point iterations |
//! | `/<case>/<controller>/qp/G<k>/active` | Scalars | active limit rows |
//! | `/<case>/<controller>/qp/G<k>/slack` | Scalars | max slack \[pu\] |
//! | `/<case>/<controller>/qp/G<k>/fallback` | Scalars | 1 when the clipped analytic law replaced the QP |
//! | `/<case>/<controller>/qp/G<k>/efd_pred` | Scalars | Efd(tᵢ) as the QP predicted it at tᵢ₋₁ \[pu\] (`field` set; NaN elsewhere) |
//! | `/design/k_mpc`, `/design/k_lqr` | BarChart | gain entries (row-major) |
//! | `/design/omega`, `/design/psi` | Tensor | Ω (ΣN × ΣN), Ψ (ΣN × (n+q)) |
//! | `/design/poles/mpc`, `/design/poles/lqr` | Points2D | closed-loop poles at (Re λ, −Im λ), labelled with λ and ζ |
//! | `/design/poles/axes` | LineStrips2D | real and imaginary axes |
//! | `/design/laguerre/u<k>/l<i>` | Scalars on `tau` | l_i(τ) of input k, τ ∈ [0, Tp] |
//! | `/design/summary` | TextDocument | gains and poles as tables |
//!
//! Every series entity carries a static `SeriesLines` with its legend name
//! (`<controller> G<k> <symbol> \[unit\]`), the controller's colour (avr grey, lqr blue,
//! mpc green, cmpc orange, palette colours for further labels; [`style`]) and width.
//! The pole plot uses −Im λ because Rerun's 2-D view has its y axis pointing down; the
//! labels carry the true λ and ζ (ωn in the design summary).
//!
//! # Layout (blueprint)
//!
//! Sent when the runs are announced ([`Sink::announce`], before their data: what the
//! command-line tool does, so that it is written while the simulator runs) or at
//! [`Sink::finish`]: one tab per case with G3 | G4 side by side for each signal,
//! every plot overlaying all controllers of the case (Efd with its limit lines), the line
//! flows, the event log and the summaries below; one tab per run with QP diagnostics; a
//! design tab with the bar charts, the Ω/Ψ heat maps, the pole plot, the Laguerre
//! functions (switch the time panel to the `tau` timeline) and the design summary.

pub mod blueprint;
pub mod convert;
pub mod error;
pub mod inspect;
pub mod launch;
pub mod paths;
pub mod record;
pub mod rerun_sink;
pub mod sink;
pub mod stream;
pub mod style;

pub use blueprint::BlueprintOptions;
pub use convert::{design_record, qp_series, run_plan, run_record, summary_markdown};
pub use error::ViewerError;
pub use inspect::{BlueprintViewInfo, EntitySummary, RrdFile};
pub use launch::{Launched, ViewerAddress, open_recording, parse_address};
pub use paths::{QpSignal, SIM_TIME, Signal, TAU};
pub use record::{
    AngleReference, DesignRecord, EventLevel, EventRecord, LaguerreSeries, LineSeries,
    LocalStabilityRecord, MachineSeries, Matrix, PolePoint, QpStepSeries, RunPlan, RunRecord,
    Series,
};
pub use rerun_sink::{LiveViewer, RerunSink, RerunSinkOptions};
pub use sink::{LiveStatus, Notice, NullSink, Sink, SinkReport};
pub use stream::{BlockFeed, RowStream, StreamOptions, stream};
