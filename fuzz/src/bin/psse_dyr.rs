//! `excite_grid::psse::parse_dyr` on arbitrary text, then `check_models` with a
//! substitution policy on what it accepts.
fn main() {
    let subs = excite_grid::psse::Substitutions::parse("ESST3A=SEXS,GENROE=GENROU,TOGGLE=none")
        .expect("valid policy");
    afl::fuzz!(|data: &[u8]| {
        if let Ok(text) = std::str::from_utf8(data)
            && let Ok(records) = excite_grid::psse::parse_dyr(text, "fuzz.dyr")
        {
            let _ = excite_grid::psse::check_models(
                &records,
                &["GENROU", "GENCLS", "SEXS", "TGOV1", "EXDC2"],
                &subs,
                "fuzz.dyr",
            );
        }
    });
}
