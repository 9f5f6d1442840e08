//! The workbench's error: bad input, or a failure of a valid request.

/// A failure of a workbench request.
///
/// `Input` is bad input (a file, a key, a value, a command-line flag) and names it;
/// `Runtime` is a numerical or I/O failure of a valid request. The command-line tool maps
/// them to exit statuses 2 and 1.
#[derive(Debug, Clone, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    Runtime(String),
}

impl Error {
    /// Whether the error is bad input (the user's to fix) rather than a failure.
    pub fn is_input(&self) -> bool {
        matches!(self, Error::Input(_))
    }
}
