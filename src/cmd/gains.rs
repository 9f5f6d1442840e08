//! `excite gains`.

use excite::CliError;

#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::Runtime("`excite gains` is not built yet".into()))
}
