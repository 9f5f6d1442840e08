//! The classical fixed-step Runge–Kutta method of order 4 with a cubic Hermite continuous
//! extension (values and derivatives at both ends of the step, 3rd order).
//!
//! Steps have the fixed length `dt` except the one that lands on a stop time. The
//! derivative at the end of a step is the first stage of the next one, so a step costs
//! four evaluations of f.

use super::{OdeRhs, StepFailure, StepStats, reaches};

/// Fixed-step RK4 with its workspace.
#[derive(Debug, Clone)]
pub struct Rk4 {
    dt: f64,
    fsal: bool,
    k: [Vec<f64>; 4],
    f_new: Vec<f64>,
    y_stage: Vec<f64>,
    y_old: Vec<f64>,
    y_new: Vec<f64>,
    f_old: Vec<f64>,
    t_old: f64,
    h_old: f64,
    /// Counters.
    pub stats: StepStats,
}

impl Rk4 {
    /// An integrator for `n` states with step `dt` [s].
    pub fn new(n: usize, dt: f64) -> Self {
        let z = || vec![0.0; n];
        Rk4 {
            dt,
            fsal: false,
            k: [z(), z(), z(), z()],
            f_new: z(),
            y_stage: z(),
            y_old: z(),
            y_new: z(),
            f_old: z(),
            t_old: 0.0,
            h_old: 0.0,
            stats: StepStats::default(),
        }
    }

    /// Forget the derivative carried over from the last step.
    pub fn restart(&mut self) {
        self.fsal = false;
    }

    /// State at the end of the last step.
    pub fn y_new(&self) -> &[f64] {
        &self.y_new
    }

    /// One step from (t, y), of length dt or shorter to land on `t_stop`.
    pub fn step(
        &mut self,
        f: &mut dyn OdeRhs,
        t: f64,
        y: &[f64],
        t_stop: f64,
    ) -> Result<f64, StepFailure> {
        let n = y.len();
        if !self.fsal {
            f.eval(t, y, &mut self.f_new);
            self.fsal = true;
        }
        let (h, t_new) = if reaches(t + self.dt, t_stop) {
            (t_stop - t, t_stop)
        } else {
            (self.dt, t + self.dt)
        };
        let [k1, k2, k3, k4] = &mut self.k;
        k1.copy_from_slice(&self.f_new);
        let ys = &mut self.y_stage;
        for i in 0..n {
            ys[i] = y[i] + 0.5 * h * k1[i];
        }
        f.eval(t + 0.5 * h, ys, k2);
        for i in 0..n {
            ys[i] = y[i] + 0.5 * h * k2[i];
        }
        f.eval(t + 0.5 * h, ys, k3);
        for i in 0..n {
            ys[i] = y[i] + h * k3[i];
        }
        f.eval(t + h, ys, k4);
        for i in 0..n {
            self.y_new[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        f.eval(t_new, &self.y_new, &mut self.f_new);
        if self.y_new.iter().chain(&self.f_new).any(|v| !v.is_finite()) {
            return Err(StepFailure::NonFinite { t });
        }
        self.y_old.copy_from_slice(y);
        self.f_old.copy_from_slice(k1);
        self.t_old = t;
        self.h_old = h;
        self.stats.steps += 1;
        Ok(t_new)
    }

    /// Cubic Hermite interpolation on the last step at t in [t_old, t_old + h_old].
    pub fn dense(&self, t: f64, out: &mut [f64]) {
        let h = self.h_old;
        let s = if h > 0.0 { (t - self.t_old) / h } else { 1.0 };
        let h00 = (1.0 + 2.0 * s) * (1.0 - s) * (1.0 - s);
        let h10 = s * (1.0 - s) * (1.0 - s);
        let h01 = s * s * (3.0 - 2.0 * s);
        let h11 = s * s * (s - 1.0);
        for (i, o) in out.iter_mut().enumerate() {
            *o = h00 * self.y_old[i]
                + h10 * h * self.f_old[i]
                + h01 * self.y_new[i]
                + h11 * h * self.f_new[i];
        }
    }
}
