//! Errors of the command-line workbench and their exit codes.

use std::process::ExitCode;

/// A failure of an `excite` command.
///
/// `Input` is bad input (a file, a key, a value, a command-line flag): exit status 2.
/// `Runtime` is a numerical or I/O failure of a valid request: exit status 1.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    Runtime(String),
}

impl CliError {
    /// The process exit status for this error.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            CliError::Input(_) => ExitCode::from(2),
            CliError::Runtime(_) => ExitCode::from(1),
        }
    }
}
