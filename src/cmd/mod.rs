//! One module per subcommand.

pub mod compare;
pub mod gains;
pub mod powerflow;
pub mod report;
pub mod run;
pub mod view;
