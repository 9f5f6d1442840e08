//! Independent reference computations for the design tests: Gauss–Legendre quadrature
//! and closed-form Laguerre functions.
#![allow(dead_code)]

use nalgebra::{DMatrix, DVector};

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton iteration on P_n).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            // P_n(z) and P_n'(z) by the three-term recurrence.
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (z * pn - pn1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Composite Gauss–Legendre rule on [a, b]: `panels` equal panels of `order` points.
pub struct Rule {
    pub nodes: Vec<f64>,
    pub weights: Vec<f64>,
}

impl Rule {
    pub fn new(a: f64, b: f64, panels: usize, order: usize) -> Self {
        let (x, w) = gauss_legendre(order);
        let h = (b - a) / panels as f64;
        let mut nodes = Vec::new();
        let mut weights = Vec::new();
        for k in 0..panels {
            let lo = a + k as f64 * h;
            for (xi, wi) in x.iter().zip(&w) {
                nodes.push(lo + 0.5 * h * (xi + 1.0));
                weights.push(0.5 * h * wi);
            }
        }
        Self { nodes, weights }
    }

    /// ∫ f over the rule for a matrix-valued f.
    pub fn integrate(&self, mut f: impl FnMut(f64) -> DMatrix<f64>) -> DMatrix<f64> {
        let mut acc: Option<DMatrix<f64>> = None;
        for (&t, &w) in self.nodes.iter().zip(&self.weights) {
            let v = f(t) * w;
            acc = Some(match acc {
                None => v,
                Some(a) => a + v,
            });
        }
        acc.expect("empty rule")
    }
}

/// Laguerre polynomial L_k(x) by the recurrence (k+1) L_{k+1} = (2k+1−x) L_k − k L_{k−1}.
pub fn laguerre_poly(k: usize, x: f64) -> f64 {
    let (mut l0, mut l1) = (1.0, 1.0 - x);
    if k == 0 {
        return l0;
    }
    for j in 1..k {
        let l2 = ((2 * j + 1) as f64 - x) * l1 / (j + 1) as f64 - j as f64 * l0 / (j + 1) as f64;
        l0 = l1;
        l1 = l2;
    }
    l1
}

/// Closed-form Laguerre functions lᵢ(τ) = √(2p) e^{−pτ} L_{i−1}(2pτ), i = 1 … N.
pub fn laguerre_closed_form(p: f64, n: usize, tau: f64) -> DVector<f64> {
    let s = (2.0 * p).sqrt() * (-p * tau).exp();
    DVector::from_fn(n, |i, _| s * laguerre_poly(i, 2.0 * p * tau))
}

/// max |a − b| / max |b|.
pub fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).abs().max() / b.abs().max()
}

/// A small deterministic pseudo-random generator (xorshift64*), uniform on [−1, 1).
pub struct Rng(pub u64);
impl Rng {
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    pub fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.uniform())
    }
}
