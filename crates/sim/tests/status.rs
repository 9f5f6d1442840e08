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
