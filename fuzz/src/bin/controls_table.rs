//! `excite_sim::ControlsTable::parse` on arbitrary text.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = excite_sim::ControlsTable::parse(text, "fuzz.csv");
        }
    });
}
