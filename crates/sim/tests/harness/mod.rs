//! The device test harness: one device alone as a hybrid system (shared by the device
//! test files).
//!
//! It integrates one device driven by prescribed inputs with classical RK4 on a fixed grid
//! (h = 10⁻⁴ s), evaluates every limit's guards after each step, locates a crossing by
//! bisection on a re-integration from the step start (to 10⁻¹² s), switches with
//! `Limiter::after_crossing` and resets a lag's state with `Limiter::switched`; linear
//! references by the matrix exponential ([`Lti`]).
#![allow(dead_code)]

use excite_sim::device::{DeviceInput, DeviceModel, LimitKind, LimitState, Limiter};
use nalgebra::{DMatrix, DVector};

pub const OMEGA0: f64 = 2.0 * std::f64::consts::PI * 60.0;
/// Harness step [s].
pub const H: f64 = 1e-4;
/// Harness location tolerance of a switching [s].
pub const T_LOCATE: f64 = 1e-12;
/// Required accuracy of outputs and states [pu] and of switching instants [s].
pub const TOL_OUT: f64 = 1e-6;
pub const TOL_SWITCH: f64 = 1e-9;

pub fn input(v_t: f64, dw: f64, p_e: f64, v_s: f64) -> DeviceInput<f64> {
    DeviceInput {
        v_t,
        dw,
        p_e,
        v_s,
        dv_t: 0.0,
    }
}

/// dVt/dt of a Vt(t) piece by a central difference (the pieces are smooth: ramps and
/// constants, so this is exact to rounding).
pub fn rate(vt: impl Fn(f64) -> f64, t: f64) -> f64 {
    const H: f64 = 1e-6;
    (vt(t + H) - vt(t - H)) / (2.0 * H)
}

// ------------------------------------------------------------------------------------
// Harness: one device alone as a hybrid system.
// ------------------------------------------------------------------------------------

pub type InputFn = Box<dyn Fn(f64) -> DeviceInput<f64>>;

/// A prescribed input: pieces starting at t_k (the first at 0), each smooth on its closed
/// interval [t_k, t_{k+1}]; the input may jump at t_k.
pub struct Signal {
    pub pieces: Vec<(f64, InputFn)>,
}

impl Signal {
    pub fn new() -> Self {
        Signal { pieces: Vec::new() }
    }
    pub fn then(mut self, t0: f64, f: impl Fn(f64) -> DeviceInput<f64> + 'static) -> Self {
        assert!(self.pieces.last().is_none_or(|p| p.0 < t0));
        assert!(!self.pieces.is_empty() || t0 == 0.0);
        self.pieces.push((t0, Box::new(f)));
        self
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Switch {
    pub t: f64,
    pub limit: usize,
    pub from: LimitState,
    pub to: LimitState,
}

/// Recorded solution (right-continuous at the input's jumps).
#[derive(Default)]
pub struct Run {
    pub t: Vec<f64>,
    pub x: Vec<Vec<f64>>,
    pub out: Vec<f64>,
    pub modes: Vec<Vec<LimitState>>,
    pub switches: Vec<Switch>,
}

pub type In<'a> = &'a dyn Fn(f64) -> DeviceInput<f64>;

pub fn rhs(dev: &DeviceModel, f: In, t: f64, x: &[f64], modes: &[LimitState]) -> Vec<f64> {
    let mut dx = vec![0.0; x.len()];
    dev.derivatives(x, &f(t), modes, &mut dx);
    dx
}

pub fn axpy(x: &[f64], a: f64, k: &[f64]) -> Vec<f64> {
    x.iter().zip(k).map(|(x, k)| x + a * k).collect()
}

pub fn rk4(dev: &DeviceModel, f: In, t: f64, x: &[f64], modes: &[LimitState], h: f64) -> Vec<f64> {
    let k1 = rhs(dev, f, t, x, modes);
    let k2 = rhs(dev, f, t + 0.5 * h, &axpy(x, 0.5 * h, &k1), modes);
    let k3 = rhs(dev, f, t + 0.5 * h, &axpy(x, 0.5 * h, &k2), modes);
    let k4 = rhs(dev, f, t + h, &axpy(x, h, &k3), modes);
    (0..x.len())
        .map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
        .collect()
}

/// Guards of every limit, two per limit.
pub fn guards(dev: &DeviceModel, f: In, t: f64, x: &[f64], modes: &[LimitState]) -> Vec<f64> {
    let u = f(t);
    (0..dev.n_limits())
        .flat_map(|j| dev.limiter(j, x, &u, modes).guards(modes[j]))
        .collect()
}

pub fn crossed(before: &[f64], after: &[f64]) -> bool {
    before.iter().zip(after).any(|(b, a)| *b < 0.0 && *a >= 0.0)
}

/// Switch every limit one of whose guards crossed from < 0 (before) to ≥ 0 (after) at
/// (t, x); a lag's state is reset to the value `switched` gives.
#[allow(clippy::too_many_arguments)]
pub fn switch(
    dev: &DeviceModel,
    f: In,
    t: f64,
    x: &mut [f64],
    modes: &mut [LimitState],
    before: &[f64],
    after: &[f64],
    run: &mut Run,
) {
    let u = f(t);
    let old = modes.to_vec();
    for j in 0..dev.n_limits() {
        let Some(which) = (0..2).find(|&w| before[2 * j + w] < 0.0 && after[2 * j + w] >= 0.0)
        else {
            continue;
        };
        let from = old[j];
        let to = Limiter::after_crossing(from, which);
        let lim = dev.limiter(j, x, &u, &old);
        if let (Some(v), LimitKind::Lag { state }) = (lim.switched(from, to), lim.kind) {
            x[state] = v;
        }
        modes[j] = to;
        run.switches.push(Switch {
            t,
            limit: j,
            from,
            to,
        });
    }
    // The new modes are consistent with the signals (no immediate second switching).
    for j in 0..dev.n_limits() {
        let lim = dev.limiter(j, x, &u, modes);
        assert_eq!(
            lim.settled(modes[j]),
            modes[j],
            "limit {j} at t = {t} after a switching"
        );
    }
}

pub fn record(run: &mut Run, dev: &DeviceModel, f: In, t: f64, x: &[f64], modes: &[LimitState]) {
    run.t.push(t);
    run.x.push(x.to_vec());
    run.out.push(dev.output(x, &f(t), modes));
    run.modes.push(modes.to_vec());
}

/// Integrate `dev` from x0 (all limits free) under `sig` to `t_end`.
pub fn simulate(dev: &DeviceModel, x0: &[f64], sig: &Signal, t_end: f64) -> Run {
    let mut modes = vec![LimitState::Free; dev.n_limits()];
    let mut x = x0.to_vec();
    let mut t = 0.0;
    let mut run = Run::default();
    let mut g_left: Option<Vec<f64>> = None;
    for (k, (t0, f)) in sig.pieces.iter().enumerate() {
        assert_eq!(t, *t0);
        let t1 = sig.pieces.get(k + 1).map_or(t_end, |p| p.0);
        let f: In = f.as_ref();
        // The input may jump at the piece's start: a guard crossing there switches now.
        let mut g = guards(dev, f, t, &x, &modes);
        if let Some(gl) = g_left.take()
            && crossed(&gl, &g)
        {
            switch(dev, f, t, &mut x, &mut modes, &gl, &g, &mut run);
            g = guards(dev, f, t, &x, &modes);
        }
        if run.t.last() == Some(&t) {
            run.t.pop();
            run.x.pop();
            run.out.pop();
            run.modes.pop();
        }
        record(&mut run, dev, f, t, &x, &modes);
        while t1 - t > 1e-13 {
            let mut t_next = ((t / H).floor() + 1.0) * H;
            if t_next - t < 1e-13 {
                t_next += H;
            }
            let t_next = t_next.min(t1);
            let hs = t_next - t;
            let xn = rk4(dev, f, t, &x, &modes, hs);
            let gn = guards(dev, f, t_next, &xn, &modes);
            if crossed(&g, &gn) {
                let (mut lo, mut hi) = (0.0, hs);
                while hi - lo > T_LOCATE {
                    let mid = 0.5 * (lo + hi);
                    let xm = rk4(dev, f, t, &x, &modes, mid);
                    if crossed(&g, &guards(dev, f, t + mid, &xm, &modes)) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                let te = t + hi;
                let mut xe = rk4(dev, f, t, &x, &modes, hi);
                let ge = guards(dev, f, te, &xe, &modes);
                switch(dev, f, te, &mut xe, &mut modes, &g, &ge, &mut run);
                t = te;
                x = xe;
                g = guards(dev, f, t, &x, &modes);
            } else {
                t = if t1 - t_next <= 1e-13 { t1 } else { t_next };
                x = xn;
                g = gn;
            }
            record(&mut run, dev, f, t, &x, &modes);
        }
        t = t1;
        g_left = Some(g);
    }
    run
}

/// The input of the piece in force at t (right-continuous).
pub fn input_at(sig: &Signal, t: f64) -> DeviceInput<f64> {
    let k = sig.pieces.iter().rposition(|p| p.0 <= t).unwrap();
    (sig.pieces[k].1)(t)
}

pub fn check_switches(name: &str, got: &[Switch], want: &[(f64, LimitState, LimitState)]) -> f64 {
    assert_eq!(
        got.len(),
        want.len(),
        "{name}: switchings {got:?}, expected {want:?}"
    );
    let mut err: f64 = 0.0;
    for (g, w) in got.iter().zip(want) {
        assert_eq!((g.from, g.to), (w.1, w.2), "{name}: {g:?} vs {w:?}");
        err = err.max((g.t - w.0).abs());
    }
    assert!(
        err <= TOL_SWITCH,
        "{name}: switching instants off by {err:e} s"
    );
    err
}

pub fn report(name: &str, items: &[(&str, f64)]) {
    let s: Vec<String> = items.iter().map(|(k, v)| format!("{k} {v:.2e}")).collect();
    println!("{name}: {}", s.join(", "));
}

// ------------------------------------------------------------------------------------
// Linear systems by the matrix exponential.
// ------------------------------------------------------------------------------------

pub struct Lti {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

impl Lti {
    /// State after τ from x0 under the constant input u: the top block of
    /// exp([[A, B], [0, 0]]·τ)·[x0; u].
    pub fn propagate(&self, x0: &DVector<f64>, u: &DVector<f64>, tau: f64) -> DVector<f64> {
        let (n, m) = (self.a.nrows(), self.b.ncols());
        let mut mm = DMatrix::zeros(n + m, n + m);
        mm.view_mut((0, 0), (n, n)).copy_from(&self.a);
        mm.view_mut((0, n), (n, m)).copy_from(&self.b);
        let e = (mm * tau).exp();
        let mut z = DVector::zeros(n + m);
        z.rows_mut(0, n).copy_from(x0);
        z.rows_mut(n, m).copy_from(u);
        (e * z).rows(0, n).into_owned()
    }

    /// State and output at t under a piecewise-constant input (t_k, u_k), right-continuous.
    pub fn at(
        &self,
        x0: &DVector<f64>,
        steps: &[(f64, DVector<f64>)],
        t: f64,
    ) -> (DVector<f64>, DVector<f64>) {
        let mut x = x0.clone();
        for (k, (tk, u)) in steps.iter().enumerate() {
            let t_next = steps.get(k + 1).map_or(f64::INFINITY, |s| s.0);
            if t < t_next {
                let x = self.propagate(&x, u, t - tk);
                let y = &self.c * &x + &self.d * u;
                return (x, y);
            }
            x = self.propagate(&x, u, t_next - tk);
        }
        unreachable!()
    }
}

pub fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    assert!(fa * f(b) <= 0.0);
    while b - a > 1e-14 {
        let m = 0.5 * (a + b);
        if (f(m) < 0.0) == (fa < 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}
