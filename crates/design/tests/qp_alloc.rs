//! The control loop is allocation-free after set-up, except for one allocation per
//! Clarabel solve that Clarabel 0.11.1 makes itself: `DefaultInfo::reset` calls
//! `timers.reset_timer("solve")`, which drops the nested sub-timer map of
//! "IP iteration", and the first `timeit!` of the next solve re-creates it (one small
//! hash-table allocation, `clarabel/src/timers/timers.rs`). A counting global allocator
//! checks that there is exactly that one per Clarabel call — nothing from this crate
//! (data update, short-cut, polishing, fallback) — and none on a path without a solve.
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use excite_design::{ConstrainedMpc, LinearModel, MpcDesign, QpSettings, QpStatus, design_mpc};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn solve_does_not_allocate() {
    let model = LinearModel::triple_integrator();
    let d = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    let g = design_mpc(&model, &d).unwrap();
    for (settings, label) in [
        (QpSettings::default(), "default"),
        (
            QpSettings {
                rate_bounds: Some((-1.0, 1.0)),
                ..QpSettings::default()
            },
            "rate bounds",
        ),
        (
            QpSettings {
                max_iter: 2,
                ..QpSettings::default()
            },
            "fallback",
        ),
    ] {
        let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
        let mut solved = 0usize;
        // Warm-up (the first solve may initialise lazily).
        let _ = qp.solve(&[0.1, 0.0, 0.0, 0.0], 0.0, -0.01, 0.01);
        let skipped_before = qp.stats().unconstrained;
        let before = ALLOCS.load(Ordering::Relaxed);
        for i in 0..200 {
            let x = (i as f64 * 0.37).sin();
            let z = [x, 0.5 * x, -0.2 * x, 0.3];
            // Alternate wide, tight and crossed limits.
            let (lo, hi) = match i % 3 {
                0 => (-1e3, 1e3),
                1 => (-0.05, 0.05),
                _ => (0.1, -0.1),
            };
            let out = qp.solve(&z, 0.0, lo, hi);
            solved += usize::from(out.status == QpStatus::Solved);
        }
        let allocs = ALLOCS.load(Ordering::Relaxed) - before;
        let clarabel_calls = 200 - (qp.stats().unconstrained - skipped_before) as usize;
        assert_eq!(
            allocs, clarabel_calls,
            "{label}: {allocs} allocations in 200 solves with {clarabel_calls} Clarabel calls"
        );
        assert!(clarabel_calls >= 130, "{label}: {clarabel_calls}");
        if label == "fallback" {
            assert_eq!(solved, 200 - clarabel_calls, "only the short-cut solves");
            assert_eq!(qp.stats().fallbacks as usize, clarabel_calls + 1);
        } else {
            assert_eq!(solved, 200, "{label}");
            assert!(
                qp.stats().polished > 0 && qp.stats().slack_used > 0,
                "{label}"
            );
        }
        // A call rejected before Clarabel runs allocates nothing.
        let before = ALLOCS.load(Ordering::Relaxed);
        for _ in 0..10 {
            let _ = qp.solve(&[f64::NAN, 0.0, 0.0, 0.0], 0.0, -1.0, 1.0);
        }
        assert_eq!(
            ALLOCS.load(Ordering::Relaxed) - before,
            0,
            "{label}: invalid input path"
        );
    }
}
