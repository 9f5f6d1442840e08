//! `excite_grid::psse::RawCase::from_str` on arbitrary text, and the power flow of what it
//! accepts (bounded: at most 200 buses).
fn main() {
    afl::fuzz!(|data: &[u8]| {
        if let Ok(text) = std::str::from_utf8(data)
            && let Ok(case) = excite_grid::psse::RawCase::from_str(text, "fuzz.raw")
            && case.network.buses.len() <= 200
        {
            let _ = excite_grid::solve_power_flow(
                &case.network,
                &excite_grid::PowerFlowOptions::default(),
            );
        }
    });
}
