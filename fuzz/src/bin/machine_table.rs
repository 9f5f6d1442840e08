//! `excite_sim::MachineTable::from_csv_str` on arbitrary text.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = excite_sim::MachineTable::from_csv_str(text, "fuzz.csv");
        }
    });
}
