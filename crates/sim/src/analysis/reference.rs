//! Elimination of the angle reference, for a plant Jacobian whose zero eigenvalue is
//! defective (no damping, no governor: the angle reference and the frequency drift form
//! a 2×2 Jordan block, so R is singular and J has no left eigenvectors there).
//!
//! δ enters the model only through angle differences, so r0 = Σ_k e_δk (every angle
//! shifted alike) is an exact null vector of J. In the coordinates z = T⁻¹x with
//! δ'_k = δ_k − δ_ref (k ≠ ref) and everything else unchanged, T⁻¹ J T has a zero
//! column at δ_ref and its row there is b (dδ_ref/dt = Δω_ref):
//!
//! ```text
//! T⁻¹ J T = [ 0  b  ]      eig(J) = {0} ∪ eig(J_r)
//!           [ 0  J_r]
//! ```
//!
//! J_r (the system in relative angles) has the drift as a simple eigenvalue. Every
//! eigenpair (λ ≠ 0, r̂, l̂) of J_r lifts exactly to an eigenpair of J: right
//! r = T [a; r̂] with a = b·r̂/λ (every δ_k gets + a, δ_ref = a), left l = [0; l̂]ᵀ T⁻¹
//! (l_δref = −Σ_{k≠ref} l̂_δ'k, the rest as l̂), and l·r = l̂·r̂ = 1 — so these modes get
//! their true participation factors in the full state.

use nalgebra::DMatrix;
use num_complex::Complex64;

use super::StateLabels;

/// Largest |J·r0|_∞ / max(1, |J|_max) for which the angle-reference invariance is taken
/// to hold (exact in the model; a central-difference Jacobian has ~1e-9 of noise).
const INVARIANCE_TOLERANCE: f64 = 1e-6;

/// The reduced system and how to lift its eigenvectors.
pub(super) struct Reduced {
    /// The relative-angle Jacobian J_r.
    pub jr: DMatrix<f64>,
    /// Index of the reference machine (in the labels' machine order).
    pub machine: usize,
    /// Full index of each reduced coordinate.
    pub keep: Vec<usize>,
    /// Full index of δ_ref.
    d_ref: usize,
    /// Reduced indices of the other machines' δ'.
    deltas: Vec<usize>,
    /// Row δ_ref of J on the kept columns.
    b: Vec<f64>,
}

/// The reduction of `jac`, if its states are a plant's (machines known) and the angle
/// reference is a null vector. The reference machine is the one with the largest
/// inertia.
pub(super) fn reduce(jac: &DMatrix<f64>, labels: &StateLabels) -> Option<Reduced> {
    let machines = &labels.machines;
    let machine = (0..machines.len()).max_by(|&a, &b| machines[a].h.total_cmp(&machines[b].h))?;
    let n = jac.nrows();
    let scale = jac.amax().max(1.0);
    let invariant = (0..n).all(|i| {
        let s: f64 = machines.iter().map(|m| jac[(i, m.delta)]).sum();
        s.abs() <= INVARIANCE_TOLERANCE * scale
    });
    if !invariant {
        return None;
    }
    let d_ref = machines[machine].delta;
    let keep: Vec<usize> = (0..n).filter(|&j| j != d_ref).collect();
    let position = |j: usize| keep.iter().position(|&k| k == j).expect("kept index");
    let others: Vec<usize> = machines
        .iter()
        .enumerate()
        .filter(|&(k, _)| k != machine)
        .map(|(_, m)| m.delta)
        .collect();
    // T⁻¹ J T on the kept rows and columns: columns unchanged (only column δ_ref of
    // J T differs, and it is dropped), rows δ'_k = row δ_k − row δ_ref.
    let jr = DMatrix::from_fn(n - 1, n - 1, |i, j| {
        let (fi, fj) = (keep[i], keep[j]);
        let v = jac[(fi, fj)];
        if others.contains(&fi) {
            v - jac[(d_ref, fj)]
        } else {
            v
        }
    });
    Some(Reduced {
        b: keep.iter().map(|&j| jac[(d_ref, j)]).collect(),
        deltas: others.iter().map(|&j| position(j)).collect(),
        jr,
        machine,
        keep,
        d_ref,
    })
}

impl Reduced {
    /// The full-state right and left eigenvectors of eigenvalue λ ≠ 0 of J from J_r's
    /// (r̂, l̂).
    pub fn lift(
        &self,
        lambda: Complex64,
        r_hat: &[Complex64],
        l_hat: &[Complex64],
    ) -> (Vec<Complex64>, Vec<Complex64>) {
        let n = self.keep.len() + 1;
        let a: Complex64 = self
            .b
            .iter()
            .zip(r_hat)
            .map(|(&b, &r)| r * b)
            .sum::<Complex64>()
            / lambda;
        let zero = Complex64::new(0.0, 0.0);
        let (mut r, mut l) = (vec![zero; n], vec![zero; n]);
        for (k, &j) in self.keep.iter().enumerate() {
            r[j] = r_hat[k];
            l[j] = l_hat[k];
        }
        r[self.d_ref] = a;
        let mut l_ref = zero;
        for &k in &self.deltas {
            r[self.keep[k]] += a;
            l_ref -= l_hat[k];
        }
        l[self.d_ref] = l_ref;
        (r, l)
    }
}
