//! `excite_grid::Network::from_matpower_str` on arbitrary text.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = excite_grid::Network::from_matpower_str(text, "fuzz.m");
        }
    });
}
