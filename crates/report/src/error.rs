//! Errors of report writing.

use std::path::PathBuf;

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The input data are inconsistent (a shape, a name, a non-finite value).
    #[error("report data: {what}: {reason}")]
    Invalid { what: String, reason: String },
    /// The output folder cannot be used (not a folder, not a previous report, no name).
    #[error("{}: {reason}", path.display())]
    Output { path: PathBuf, reason: String },
    /// A file or folder could not be written.
    #[error("{}: {message}: {source}", path.display())]
    Io {
        path: PathBuf,
        message: String,
        #[source]
        source: std::io::Error,
    },
    /// plotters failed to draw a figure.
    #[error("figure `{figure}`: {message}")]
    Plot { figure: String, message: String },
}

impl ReportError {
    /// Invalid input data.
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        ReportError::Invalid {
            what: what.into(),
            reason: reason.into(),
        }
    }

    /// An I/O failure at `path`.
    pub fn io(
        path: impl Into<PathBuf>,
        message: impl Into<String>,
        source: std::io::Error,
    ) -> Self {
        ReportError::Io {
            path: path.into(),
            message: message.into(),
            source,
        }
    }
}
