//! The PSS/E readers' fuzzing corpora (fuzz/corpus/psse_raw/, psse_dyr/: minimised AFL++
//! queues, fuzz/README.md) through the readers as the fuzz targets drive them, and the
//! power flow of every RAW case accepted (up to 200 buses): none may panic. Errors are
//! the expected outcome for most files. Runs without AFL.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use excite_grid::psse::{RawCase, Substitutions, check_models, parse_dyr};
use excite_grid::{PowerFlowOptions, solve_power_flow};

/// Feed every file of `fuzz/corpus/<target>` that is UTF-8 to `parse`; name the panics.
fn replay(target: &str, parse: impl Fn(&str)) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    let mut n = 0;
    let mut panicked = Vec::new();
    for file in &files {
        let bytes = std::fs::read(file).unwrap();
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
fn psse_raw_corpus_does_not_panic() {
    replay("psse_raw", |text| {
        if let Ok(case) = RawCase::from_str(text, "corpus.raw")
            && case.network.buses.len() <= 200
        {
            let _ = solve_power_flow(&case.network, &PowerFlowOptions::default());
        }
    });
}

#[test]
fn psse_dyr_corpus_does_not_panic() {
    let subs = Substitutions::parse("ESST3A=SEXS,GENROE=GENROU,TOGGLE=none").unwrap();
    replay("psse_dyr", |text| {
        if let Ok(records) = parse_dyr(text, "corpus.dyr") {
            let _ = check_models(
                &records,
                &["GENROU", "GENCLS", "SEXS", "TGOV1", "EXDC2"],
                &subs,
                "corpus.dyr",
            );
        }
    });
}

/// The seeds parse: the fuzzers start from valid inputs of every record kind.
#[test]
fn psse_seeds_parse() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    let text = std::fs::read_to_string(dir.join("psse_raw/three_winding.raw")).unwrap();
    let case = RawCase::from_str(&text, "three_winding.raw").unwrap();
    assert_eq!((case.network.buses.len(), case.star_buses.len()), (4, 1));
    assert_eq!(case.star_buses[0].id, 10);
    // Isolated bus 9 and its load, the out-of-service load, and the area: listed.
    assert_eq!(case.skipped.len(), 4, "{:#?}", case.skipped);
    let pf = solve_power_flow(&case.network, &PowerFlowOptions::default()).unwrap();
    assert!(pf.max_mismatch < 1e-10);
    let text = std::fs::read_to_string(dir.join("psse_dyr/small.dyr")).unwrap();
    assert_eq!(parse_dyr(&text, "small.dyr").unwrap().len(), 5);
}
