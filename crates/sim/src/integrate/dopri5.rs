//! Dormand–Prince 5(4) (Dormand & Prince 1980) with local extrapolation, the PI step-size
//! controller and the 4th-order continuous extension of Hairer, Nørsett & Wanner,
//! "Solving Ordinary Differential Equations I", §II.4–II.6 (code DOPRI5).
//!
//! Error norm: err = sqrt(mean_i (e_i / (atol + rtol·max(|y0_i|, |y1_i|)))²), a step is
//! accepted when err ≤ 1. New step: h·min(10, max(0.2, 0.9·err^{−(1/5 − 0.75β)}·err_old^β))
//! with β = 0.04, never growing right after a rejection.

use super::{OdeRhs, StepFailure, StepStats, h_floor, reaches};

// Nodes and coefficients (Butcher tableau); the 7th stage is FSAL (a7j = b_j).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error coefficients b_j − b̂_j.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Continuous extension (Hairer's DOPRI5 dense output).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;

/// The adaptive Dormand–Prince 5(4) integrator with its workspace.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    rtol: f64,
    atol: f64,
    h_max: f64,
    /// Proposed next step (0: choose one).
    h: f64,
    err_old: f64,
    fsal: bool,
    k: [Vec<f64>; 7],
    y_stage: Vec<f64>,
    y_new: Vec<f64>,
    r: [Vec<f64>; 5],
    t_old: f64,
    h_old: f64,
    /// Counters.
    pub stats: StepStats,
}

impl Dopri5 {
    /// An integrator for `n` states with relative and absolute tolerances and a largest
    /// step `h_max` [s] (settings are validated by the caller).
    pub fn new(n: usize, rtol: f64, atol: f64, h_max: f64) -> Self {
        let z = || vec![0.0; n];
        Dopri5 {
            rtol,
            atol,
            h_max,
            h: 0.0,
            err_old: 1e-4,
            fsal: false,
            k: [z(), z(), z(), z(), z(), z(), z()],
            y_stage: z(),
            y_new: z(),
            r: [z(), z(), z(), z(), z()],
            t_old: 0.0,
            h_old: 0.0,
            stats: StepStats::default(),
        }
    }

    /// Forget the FSAL stage (after a discontinuity); the proposed step size is kept.
    pub fn restart(&mut self) {
        self.fsal = false;
    }

    /// State at the end of the last accepted step.
    pub fn y_new(&self) -> &[f64] {
        &self.y_new
    }

    fn scale(&self, y0: f64, y1: f64) -> f64 {
        self.atol + self.rtol * y0.abs().max(y1.abs())
    }

    /// Initial step (Hairer's HINIT): balances the size of f and an estimate of f'.
    fn initial_step(&mut self, f: &mut dyn OdeRhs, t: f64, y: &[f64]) -> f64 {
        let n = y.len() as f64;
        let (mut dnf, mut dny) = (0.0, 0.0);
        for (yi, fi) in y.iter().zip(&self.k[0]) {
            let sk = self.scale(*yi, *yi);
            dnf += (fi / sk).powi(2);
            dny += (yi / sk).powi(2);
        }
        let (dnf, dny) = ((dnf / n).sqrt(), (dny / n).sqrt());
        let mut h = if dnf <= 1e-5 || dny <= 1e-5 {
            1e-6
        } else {
            0.01 * dny / dnf
        };
        h = h.min(self.h_max);
        for ((ys, yi), ki) in self.y_stage.iter_mut().zip(y).zip(&self.k[0]) {
            *ys = yi + h * ki;
        }
        let (k1, rest) = self.k.split_at_mut(1);
        f.eval(t + h, &self.y_stage, &mut rest[0]);
        let mut der2 = 0.0;
        for ((yi, f1), f0) in y.iter().zip(&rest[0]).zip(&k1[0]) {
            let sk = self.atol + self.rtol * yi.abs();
            der2 += ((f1 - f0) / sk).powi(2);
        }
        let der2 = (der2 / n).sqrt() / h;
        let der12 = der2.max(dnf);
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(0.2)
        };
        (100.0 * h).min(h1).min(self.h_max)
    }

    /// One accepted step from (t, y), ending at or before `t_stop`.
    pub fn step(
        &mut self,
        f: &mut dyn OdeRhs,
        t: f64,
        y: &[f64],
        t_stop: f64,
    ) -> Result<f64, StepFailure> {
        let n = y.len();
        if !self.fsal {
            f.eval(t, y, &mut self.k[0]);
            if self.k[0].iter().any(|v| !v.is_finite()) {
                return Err(StepFailure::NonFinite { t });
            }
            self.fsal = true;
            // The first step is chosen by HINIT; after a restart the last proposal is kept
            // (the error control rejects it if the new phase needs smaller steps — cheaper
            // than HINIT at every sample instant of a sampled-data controller).
            if self.h == 0.0 {
                self.h = self.initial_step(f, t, y);
            }
        }
        let mut rejected_last = false;
        loop {
            let h_full = self.h.min(self.h_max);
            let (h, last) = if reaches(t + h_full, t_stop) {
                (t_stop - t, true)
            } else {
                (h_full, false)
            };
            if h < h_floor(t) && !last {
                return Err(StepFailure::StepSizeTooSmall { t, h });
            }
            let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
            let ys = &mut self.y_stage;
            for i in 0..n {
                ys[i] = y[i] + h * A21 * k1[i];
            }
            f.eval(t + C2 * h, ys, k2);
            for i in 0..n {
                ys[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
            }
            f.eval(t + C3 * h, ys, k3);
            for i in 0..n {
                ys[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
            }
            f.eval(t + C4 * h, ys, k4);
            for i in 0..n {
                ys[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
            }
            f.eval(t + C5 * h, ys, k5);
            for i in 0..n {
                ys[i] = y[i]
                    + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
            }
            f.eval(t + h, ys, k6);
            let yn = &mut self.y_new;
            for i in 0..n {
                yn[i] = y[i]
                    + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
            }
            let t_new = if last { t_stop } else { t + h };
            f.eval(t_new, yn, k7);
            let mut err = 0.0;
            for i in 0..n {
                let e = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
                let sk = self.atol + self.rtol * y[i].abs().max(yn[i].abs());
                err += (e / sk) * (e / sk);
            }
            let err = (err / n.max(1) as f64).sqrt();
            if !err.is_finite() {
                self.stats.rejected += 1;
                self.h = h * FAC_MIN;
                rejected_last = true;
                if self.h < h_floor(t) {
                    return Err(StepFailure::NonFinite { t });
                }
                continue;
            }
            let fac11 = err.powf(0.2 - BETA * 0.75);
            if err <= 1.0 {
                // Accept: continuous extension, FSAL, next step.
                let [r1, r2, r3, r4, r5] = &mut self.r;
                for i in 0..n {
                    let dy = yn[i] - y[i];
                    let bspl = h * k1[i] - dy;
                    r1[i] = y[i];
                    r2[i] = dy;
                    r3[i] = bspl;
                    r4[i] = dy - h * k7[i] - bspl;
                    r5[i] = h
                        * (D1 * k1[i]
                            + D3 * k3[i]
                            + D4 * k4[i]
                            + D5 * k5[i]
                            + D6 * k6[i]
                            + D7 * k7[i]);
                }
                std::mem::swap(k1, k7);
                self.t_old = t;
                self.h_old = h;
                let fac =
                    (fac11 / self.err_old.powf(BETA) / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
                let mut h_next = h / fac;
                if rejected_last {
                    h_next = h_next.min(h);
                } else if last {
                    // A step shortened to land on t_stop says little about the scale:
                    // keep the step the error control had proposed before shortening.
                    h_next = h_next.max(h_full);
                }
                self.err_old = err.max(1e-4);
                self.h = h_next;
                self.stats.steps += 1;
                return Ok(t_new);
            }
            self.stats.rejected += 1;
            rejected_last = true;
            self.h = h / (fac11 / SAFETY).min(1.0 / FAC_MIN);
        }
    }

    /// Continuous extension (4th order) at t in [t_old, t_old + h_old].
    pub fn dense(&self, t: f64, out: &mut [f64]) {
        let th = if self.h_old > 0.0 {
            (t - self.t_old) / self.h_old
        } else {
            1.0
        };
        let th1 = 1.0 - th;
        let [r1, r2, r3, r4, r5] = &self.r;
        for i in 0..out.len() {
            out[i] = r1[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])));
        }
    }
}
