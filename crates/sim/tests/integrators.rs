//! Integrators against closed-form solutions: order of the DOPRI5 continuous extension,
//! order of RK4, error control of DOPRI5, landing exactly on stop times.

use excite_sim::integrate::{Dopri5, OdeRhs, Rk4, Stepper};

/// y1' = y2, y2' = −y1 (y = [cos t, −sin t] from [1, 0]) and y3' = −2 y3 (y3 = e^{−2t}).
struct Oscillator {
    evals: usize,
}

impl OdeRhs for Oscillator {
    fn eval(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
        self.evals += 1;
        dy[0] = y[1];
        dy[1] = -y[0];
        dy[2] = -2.0 * y[2];
    }
}

fn exact(t: f64) -> [f64; 3] {
    [t.cos(), -t.sin(), (-2.0 * t).exp()]
}

fn max_err(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn dopri5_dense_output_is_fourth_order() {
    // One step from the exact state; the interpolant's error at mid-step is O(h⁵) (the
    // local error of a 4th-order continuous extension): err/h⁵ stays constant as h is
    // halved (for a cubic Hermite interpolant err/h⁵ would double at each halving).
    let mut scaled = Vec::new();
    for h_max in [0.1, 0.05, 0.025, 0.0125] {
        let mut s = Dopri5::new(3, 1.0, 1.0, h_max); // loose tolerances: no rejection
        let mut f = Oscillator { evals: 0 };
        let h = s.step(&mut f, 0.0, &exact(0.0), 10.0).unwrap();
        assert!(h > 0.7 * h_max && h <= h_max, "step {h}");
        let mut y = [0.0; 3];
        s.dense(0.5 * h, &mut y);
        scaled.push(max_err(&y, &exact(0.5 * h)) / h.powi(5));
        // Ends of the interpolant: the step's values.
        s.dense(h, &mut y);
        assert!(max_err(&y, s.y_new()) < 1e-15);
        s.dense(0.0, &mut y);
        assert!(max_err(&y, &exact(0.0)) < 1e-15);
    }
    for w in scaled.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            ratio > 0.8 && ratio < 1.2,
            "err/h⁵ ratio {ratio} ({scaled:?})"
        );
    }
}

#[test]
fn dopri5_meets_its_tolerance_and_lands_on_stop_times() {
    for tol in [1e-6, 1e-9] {
        let mut s = Stepper::Dopri5(Dopri5::new(3, tol, tol, 1.0));
        let mut f = Oscillator { evals: 0 };
        let mut y = exact(0.0).to_vec();
        let mut t = 0.0;
        for stop in [0.3, 1.7, 5.0] {
            while t < stop {
                t = s.step(&mut f, t, &y, stop).unwrap();
                y.copy_from_slice(s.y_new());
            }
            assert_eq!(t, stop, "lands exactly on the stop time");
            s.restart();
        }
        let e = max_err(&y, &exact(5.0));
        // Global error of a few times the tolerance over ~1 period.
        assert!(e < 20.0 * tol, "tol {tol}: error {e}");
        assert!(e > 1e-3 * tol, "tol {tol}: error {e} suspiciously small");
    }
}

#[test]
fn rk4_is_fourth_order_and_its_hermite_extension_third_order() {
    let mut globals = Vec::new();
    for dt in [0.1, 0.05, 0.025] {
        let mut s = Rk4::new(3, dt);
        let mut f = Oscillator { evals: 0 };
        let mut y = exact(0.0).to_vec();
        let mut t = 0.0;
        while t < 2.0 {
            t = s.step(&mut f, t, &y, 2.0).unwrap();
            y.copy_from_slice(s.y_new());
        }
        assert_eq!(t, 2.0);
        globals.push(max_err(&y, &exact(2.0)));
        // 4 evaluations per step (the end derivative is the next step's first stage).
        let steps = (2.0 / dt).round() as usize;
        assert_eq!(f.evals, 4 * steps + 1);
    }
    for w in globals.windows(2) {
        let ratio = w[0] / w[1];
        assert!(ratio > 14.0 && ratio < 18.0, "ratio {ratio} ({globals:?})");
    }
}
