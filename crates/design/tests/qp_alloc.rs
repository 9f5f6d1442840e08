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

use excite_design::{
    ConstrainedMpc, LinearModel, MpcDesign, QpSettings, QpStatus, StateRow, design_mpc,
};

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
                warm_start: false,
                ..QpSettings::default()
            },
            "warm start off",
        ),
        (
            QpSettings {
                rate_bounds: Some((-1.0, 1.0)),
                warm_start: false,
                ..QpSettings::default()
            },
            "rate bounds, warm start off",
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
        let mut before = 0;
        let (mut clarabel_before, mut warm_before, mut fallbacks_before) = (0, 0, 0);
        // The sequence twice, the second pass counted (the first Clarabel solve may
        // initialise lazily).
        for pass in 0..2 {
            if pass == 1 {
                let st = qp.stats();
                (clarabel_before, warm_before, fallbacks_before) =
                    (st.clarabel, st.warm, st.fallbacks);
                before = allocs();
            }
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
                solved += usize::from(pass == 1 && out.status == QpStatus::Solved);
            }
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
        if !settings.warm_start {
            assert!(clarabel_calls > 0, "{label}: Clarabel must run");
        }
        if label == "fallback" {
            assert_eq!(solved, 200 - clarabel_calls, "only the short-cut solves");
            assert_eq!(
                (qp.stats().fallbacks - fallbacks_before) as usize,
                clarabel_calls
            );
        } else {
            assert_eq!(solved, 200, "{label}");
            assert!(qp.stats().slack_used > 0, "{label}");
            if !settings.warm_start {
                assert!(qp.stats().polished > 0, "{label}");
            }
        }
        // A call rejected before Clarabel runs allocates nothing.
        let before = allocs();
        for _ in 0..10 {
            let _ = qp.solve(&[f64::NAN, 0.0, 0.0, 0.0], 0.0, -1.0, 1.0);
        }
        assert_eq!(allocs() - before, 0, "{label}: invalid input path");
    }
}

/// The same with state rows (a two-sided and a one-sided row, bounds switching between
/// finite and infinite so that Clarabel's G is updated in place): one allocation per
/// Clarabel call, none otherwise; rejected bounds allocate nothing.
#[test]
fn solve_with_state_rows_does_not_allocate() {
    let model = LinearModel::triple_integrator();
    let d = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    let g = design_mpc(&model, &d).unwrap();
    for warm_start in [true, false] {
        let settings = QpSettings {
            state_rows: vec![StateRow::unit(4, 0), StateRow::unit(4, 3)],
            warm_start,
            ..QpSettings::default()
        };
        let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
        let bounds = |i: usize| match i % 4 {
            0 => [(-1e3, 1e3), (f64::NEG_INFINITY, f64::INFINITY)],
            1 => [(-0.05, 0.05), (f64::NEG_INFINITY, 0.2)],
            2 => [(f64::NEG_INFINITY, 0.03), (-0.2, 0.2)],
            _ => [(-0.04, f64::INFINITY), (-0.01, 0.01)],
        };
        let mut before = 0;
        let (mut clarabel_before, mut warm_before) = (0, 0);
        let mut solved = 0usize;
        let mut predicted = 0.0;
        // Two passes, the second counted (as above).
        for pass in 0..2 {
            if pass == 1 {
                (clarabel_before, warm_before) = (qp.stats().clarabel, qp.stats().warm);
                before = allocs();
            }
            for i in 0..200 {
                let x = (i as f64 * 0.37).sin();
                let z = [x * 0.1, 0.5 * x, -0.2 * x, 0.3 * x];
                let (lo, hi) = if i % 5 == 0 { (-1e3, 1e3) } else { (-0.1, 0.1) };
                let out = qp.solve_with_states(&z, &[0.0], &[lo], &[hi], &bounds(i));
                solved += usize::from(pass == 1 && out.status == QpStatus::Solved);
                predicted += qp.predicted_state_row(0, 1).unwrap_or(0.0);
            }
        }
        let n_allocs = allocs() - before;
        let clarabel_calls = (qp.stats().clarabel - clarabel_before) as usize;
        let warm_calls = (qp.stats().warm - warm_before) as usize;
        println!(
            "state rows, warm start {warm_start}: {clarabel_calls} Clarabel calls, {warm_calls} \
             warm starts; σ_x in use at {} of both passes (Σ prediction {predicted:.3})",
            qp.stats().state_slack_used
        );
        assert_eq!(
            n_allocs, clarabel_calls,
            "{n_allocs} allocations in 200 solves with {clarabel_calls} Clarabel calls"
        );
        assert_eq!(solved, 200);
        if warm_start {
            assert!(warm_calls > 0);
        } else {
            assert!(clarabel_calls > 0);
        }
        let before = allocs();
        for _ in 0..10 {
            let _ = qp.solve_with_states(&[0.0; 4], &[0.0], &[-1.0], &[1.0], &[(1.0, -1.0); 2]);
            let _ = qp.solve_multi(&[0.0; 4], &[0.0], &[-1.0], &[1.0]);
        }
        assert_eq!(allocs() - before, 0, "invalid input path");
    }
}
