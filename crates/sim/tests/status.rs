//! A failed integration says when and why; completing or stopping at a loss of
//! synchronism is not a failure.

use excite_sim::SimStatus;

#[test]
fn failures_are_described_and_results_are_not_failures() {
    let (t, why) = SimStatus::StepSizeTooSmall { t: 1.25, h: 1e-14 }
        .failure()
        .unwrap();
    assert_eq!(t, 1.25);
    assert!(
        why.contains("step size collapsed") && why.contains("1e-14"),
        "{why}"
    );
    let (t, why) = SimStatus::NonFinite { t: 3.0 }.failure().unwrap();
    assert_eq!(t, 3.0);
    assert!(why.contains("non-finite"), "{why}");
    assert!(
        SimStatus::MaxSteps { t: 9.0 }
            .failure()
            .unwrap()
            .1
            .contains("budget")
    );
    assert_eq!(SimStatus::Completed.failure(), None);
    assert_eq!(SimStatus::StoppedAtLoss { t: 2.0 }.failure(), None);
    for s in [
        SimStatus::StepSizeTooSmall { t: 0.0, h: 0.0 },
        SimStatus::NonFinite { t: 0.0 },
        SimStatus::MaxSteps { t: 0.0 },
    ] {
        assert!(s.failed() && s.failure().is_some());
    }
}

/// A UTF-8 byte-order mark at the start of a machine table is skipped.
#[test]
fn a_byte_order_mark_in_a_machine_table_is_skipped() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../designs/wscc9/machines.csv");
    let text = std::fs::read_to_string(path).unwrap();
    let plain = excite_sim::MachineTable::from_csv_str(&text, "m.csv").unwrap();
    let bom = excite_sim::MachineTable::from_csv_str(&format!("\u{feff}{text}"), "m.csv").unwrap();
    assert_eq!(plain.machines, bom.machines);
}

/// A quoted value is refused with the file, line and column, not kept with its quotes
/// (the machine would have been named `"G2"`).
#[test]
fn a_quoted_value_in_a_machine_table_is_refused() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../designs/wscc9/machines.csv");
    let text = std::fs::read_to_string(path).unwrap();
    let quoted = text.replacen("\nG2,", "\n\"G2\",", 1);
    assert_ne!(quoted, text, "the table has a row starting with G2");
    let line = quoted
        .lines()
        .position(|l| l.starts_with("\"G2\""))
        .unwrap()
        + 1;
    let e = excite_sim::MachineTable::from_csv_str(&quoted, "m.csv")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("m.csv:{line}: column `gen`")) && e.contains("quoted"),
        "{e}"
    );
}
