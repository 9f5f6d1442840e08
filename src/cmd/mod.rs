//! One module per subcommand.

pub mod gains;
pub mod powerflow;
