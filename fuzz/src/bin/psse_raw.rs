//! `excite_grid::psse::RawCase::from_str` on arbitrary text (the reader alone: the power
//! flow of what it accepts runs in the corpus replay, crates/grid/tests/fuzz_corpus.rs,
//! not here, where it cut the rate to ~250 executions/s).
fn main() {
    afl::fuzz!(|data: &[u8]| {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = excite_grid::psse::RawCase::from_str(text, "fuzz.raw");
        }
    });
}
