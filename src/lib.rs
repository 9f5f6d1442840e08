//! excite — a workbench for designing and verifying excitation controllers of
//! synchronous generators in multimachine power systems.
//!
//! The engines live in their own crates (`excite-design`, `excite-grid`,
//! `excite-sim`, …); this crate is the workbench layer: the design file, the
//! command-line interface and the studies that tie the engines together.

pub mod cli_error;
pub mod design_file;
pub mod gains;
pub mod study;

pub use cli_error::CliError;
