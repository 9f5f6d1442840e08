//! Errors of the viewer crate.

use std::path::PathBuf;

/// A failure of the viewer crate: bad record data, an unusable address or file, or a
/// failure of the Rerun SDK.
///
/// A live viewer that cannot be reached is *not* an error of the sink (the recording
/// file is still written): it is reported as a [`crate::Notice`].
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// A name used as an entity-path part is not usable.
    #[error("{field} = {value:?}: {reason}")]
    InvalidName {
        field: String,
        value: String,
        reason: &'static str,
    },
    /// A series does not have one value per time row.
    #[error("{field}: expected {expected} values (one per row of {against}), got {got}")]
    Length {
        field: String,
        against: String,
        expected: usize,
        got: usize,
    },
    /// A non-finite value in a series.
    #[error("{field}[{index}] = {value}: values must be finite")]
    NonFinite {
        field: String,
        index: usize,
        value: f64,
    },
    /// Time going backwards.
    #[error("{field}[{index}] = {next} s follows {prev} s: times must be non-decreasing")]
    TimeOrder {
        field: String,
        index: usize,
        prev: f64,
        next: f64,
    },
    /// A required series is empty.
    #[error("{field} = {value}: {reason}")]
    InvalidOption {
        field: String,
        value: String,
        reason: String,
    },

    #[error("{field} is empty")]
    Empty { field: String },
    /// The same name twice where names must be unique.
    #[error("{field}: {value:?} appears twice")]
    Duplicate { field: String, value: String },
    /// Field-voltage limits that are not two finite numbers with min < max.
    #[error("{field} = [{min}, {max}]: limits must be finite with min < max")]
    InvalidLimits { field: String, min: f64, max: f64 },
    /// A matrix whose data does not match its shape.
    #[error("{field}: {rows}×{cols} matrix needs {} values, got {got}", rows * cols)]
    MatrixShape {
        field: String,
        rows: usize,
        cols: usize,
        got: usize,
    },
    /// A streamed block of a run that starts before the previous block ended.
    #[error(
        "run {run}: block starts at t = {start} s, before the end of the previous block (t = {previous_end} s)"
    )]
    BlockOrder {
        run: String,
        start: f64,
        previous_end: f64,
    },
    /// A run's data contradicts what was announced for it and already logged.
    #[error("run {run}: {what} is {got}, but {announced} was announced (its legends are logged)")]
    PlanMismatch {
        run: String,
        what: &'static str,
        announced: String,
        got: String,
    },
    /// `design` was called twice on one recording.
    #[error(
        "a design is already logged to this recording (`{existing}`); one design per recording"
    )]
    DuplicateDesign { existing: String },
    /// A viewer address that cannot be parsed.
    #[error("viewer address {value:?}: {reason}")]
    InvalidAddress { value: String, reason: String },
    /// The recording file cannot be created.
    #[error("cannot create the recording {}: {reason}", path.display())]
    CreateFile { path: PathBuf, reason: String },
    /// A recording file cannot be read or decoded.
    #[error("cannot read the recording {}: {reason}", path.display())]
    ReadFile { path: PathBuf, reason: String },
    /// No Rerun viewer executable.
    #[error("no Rerun viewer executable `{executable}` found{where_}. {hint}")]
    ViewerNotFound {
        executable: String,
        where_: String,
        hint: String,
    },
    /// The viewer executable exists but could not be started.
    #[error("cannot start the Rerun viewer `{}`: {reason}", executable.display())]
    ViewerLaunch { executable: PathBuf, reason: String },
    /// The sink was used after [`crate::Sink::finish`].
    #[error("the recording is already finished")]
    Finished,
    /// The design data could not be derived from the gains.
    #[error("design `{design}`: {reason}")]
    Design { design: String, reason: String },
    /// A failure reported by the Rerun SDK while logging.
    #[error("Rerun SDK: {0}")]
    Rerun(String),
}

impl ViewerError {
    pub(crate) fn rerun(e: impl std::fmt::Display) -> Self {
        ViewerError::Rerun(e.to_string())
    }
}
