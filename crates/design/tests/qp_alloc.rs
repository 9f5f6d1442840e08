//! The control loop is allocation-free after set-up, except for one allocation per
//! Clarabel solve that Clarabel 0.11.1 makes itself: `DefaultInfo::reset` calls
//! `timers.reset_timer("solve")`, which drops the nested sub-timer map of
//! "IP iteration", and the first `timeit!` of the next solve re-creates it (one small
//! hash-table allocation, `clarabel/src/timers/timers.rs`). A counting global allocator
//! checks that there is exactly that one per Clarabel call — nothing from this crate
//! (data update, short-cut, polishing, fallback) — and none on a path without a solve.
//! The count is per thread (a `const`-initialised thread-local, which itself never
//! allocates), so the test harness's own threads cannot disturb it.
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use excite_design::{ConstrainedMpc, LinearModel, MpcDesign, QpSettings, QpStatus, design_mpc};

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: during thread teardown the slot may be gone; nothing to count then.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

/// Allocations (and reallocations) made so far by the calling thread.
fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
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
                warm_start: false,
                ..QpSettings::default()
            },
            "fallback",
        ),
    ] {
        let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
        let mut solved = 0usize;
        // Warm-up (the first solve may initialise lazily).
        let _ = qp.solve(&[0.1, 0.0, 0.0, 0.0], 0.0, -0.01, 0.01);
        let (clarabel_before, warm_before) = (qp.stats().clarabel, qp.stats().warm);
        let before = allocs();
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
        let n_allocs = allocs() - before;
        let clarabel_calls = (qp.stats().clarabel - clarabel_before) as usize;
        assert_eq!(
            n_allocs, clarabel_calls,
            "{label}: {n_allocs} allocations in 200 solves with {clarabel_calls} Clarabel calls"
        );
        let warm_calls = (qp.stats().warm - warm_before) as usize;
        println!("{label}: {clarabel_calls} Clarabel calls, {warm_calls} warm starts");
        assert!(
            clarabel_calls + warm_calls >= 130,
            "{label}: {clarabel_calls} + {warm_calls}"
        );
        assert!(clarabel_calls > 0, "{label}: Clarabel must run");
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
        let before = allocs();
        for _ in 0..10 {
            let _ = qp.solve(&[f64::NAN, 0.0, 0.0, 0.0], 0.0, -1.0, 1.0);
        }
        assert_eq!(allocs() - before, 0, "{label}: invalid input path");
    }
}
