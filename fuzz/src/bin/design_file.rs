//! `excite_study::DesignFile::load` on arbitrary text, written to a scratch file per
//! input (the loader is path-based: `extends` is resolved relative to the file).
//!
//! The loader's source, crates/study/src/design_file.rs, is compiled here as a module
//! with the crate's error type: excite-study itself links the rerun SDK, which would
//! take half an hour to build instrumented. The regression test
//! crates/study/tests/fuzz_corpus.rs runs the corpus through the real crate.
#[allow(dead_code)]
#[path = "../../../crates/study/src/design_file.rs"]
mod design_file;
#[allow(dead_code)]
#[path = "../../../crates/study/src/error.rs"]
mod error;

use error::Error;

fn main() {
    let dir = std::env::temp_dir().join(format!("excite-fuzz-design-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let path = dir.join("design.toml");
    afl::fuzz!(|data: &[u8]| {
        std::fs::write(&path, data).expect("scratch file");
        let _: Result<design_file::DesignFile, Error> = design_file::DesignFile::load(&path);
    });
}
