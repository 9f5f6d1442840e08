//! The fuzzing corpus (fuzz/corpus/<target>/, minimised AFL++ queues; fuzz/README.md)
//! through each input parser: none may panic. Errors are the expected outcome for most
//! files. Runs in the normal test suite, without AFL.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

fn corpus(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{}: empty corpus", dir.display());
    files
}

/// Feed every corpus file of `target` to `parse` (as text, like the fuzz target: input
/// that is not UTF-8 is skipped) and name the files that panicked.
fn run(target: &str, parse: impl Fn(&str)) {
    let mut panicked = Vec::new();
    let mut n = 0;
    for file in corpus(target) {
        let bytes = std::fs::read(&file).unwrap();
        let Ok(text) = std::str::from_utf8(&bytes) else {
            continue;
        };
        n += 1;
        if catch_unwind(AssertUnwindSafe(|| parse(text))).is_err() {
            panicked.push(file.display().to_string());
        }
    }
    assert!(n > 0, "{target}: no UTF-8 input in the corpus");
    assert!(panicked.is_empty(), "{target}: panicked on {panicked:#?}");
}

#[test]
fn matpower_corpus_does_not_panic() {
    run("matpower", |text| {
        let _ = excite_grid::Network::from_matpower_str(text, "corpus.m");
    });
}

#[test]
fn machine_table_corpus_does_not_panic() {
    run("machine_table", |text| {
        let _ = excite_sim::MachineTable::from_csv_str(text, "corpus.csv");
    });
}

#[test]
fn controls_table_corpus_does_not_panic() {
    run("controls_table", |text| {
        let _ = excite_sim::ControlsTable::parse(text, "corpus.csv");
    });
}

#[test]
fn design_file_corpus_does_not_panic() {
    // The loader is path-based: each input is written to a scratch design.toml.
    let dir = std::env::temp_dir().join(format!("excite-fuzz-corpus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("design.toml");
    run("design_file", |text| {
        std::fs::write(&path, text).unwrap();
        let _ = excite_study::design_file::DesignFile::load(&path);
    });
    let _ = std::fs::remove_dir_all(&dir);
}
