//! One module per subcommand (arguments, a call into the workbench, printing).

pub mod cct;
pub mod compare;
pub mod gains;
pub mod modes;
pub mod powerflow;
pub mod progress;
pub mod report;
pub mod run;
pub mod sweep;
pub mod tune_pss;
pub mod view;

/// The command line as a reader retypes it (printed in reports).
pub fn command_line() -> String {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .map(|a| {
            if a.chars().any(|c| c.is_whitespace() || "\"'$\\".contains(c)) {
                format!("'{}'", a.replace('\'', "'\\''"))
            } else {
                a
            }
        })
        .collect();
    format!("cargo run --release -- {}", args.join(" "))
}
