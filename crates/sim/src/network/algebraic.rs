//! The algebraic (structure-preserving) network formulation: the node voltages are the
//! unknowns of the sparse node equations, solved at every evaluation of the right-hand
//! side.
//!
//! Equations of one phase (pu on the system base), over the unknown nodes (buses not
//! grounded by a bolted fault, fault nodes of split lines):
//!
//! ```text
//! Y V + I_c(V) = Σ_g y_g E'_g e_node(g)
//! ```
//!
//! with `Y` the phase's node admittance matrix (`excite_grid::PhaseNetwork`: branches,
//! shunts, fault admittances, every load's admittance at its power-flow point
//! y0 = (P0 − jQ0)/V0², each machine's source admittance y_g = 1/(j x_g)), E'_g the
//! machines' EMFs and I_c the loads' correction currents ([`crate::loads`]: zero for a
//! constant impedance). The stator current of machine g is y_g (E'_g − V_node(g)).
//!
//! Solution: `Y` is factorised once per phase (faer's simplicial sparse LU, complex, on
//! an AMD fill-reducing order, its factors copied into a compact form whose solve is
//! one pass over each, allocation-free); with constant-impedance loads the equations are linear and one solve per
//! evaluation gives V exactly. With voltage-dependent loads they are solved by the chord
//! (fixed-Jacobian Newton) iteration V ← Y⁻¹ (I_src − I_c(V)), whose Jacobian `Y` is
//! exact at the power-flow voltages (dI_c/dV = 0 there for every load model) — one
//! triangular solve per iteration, no refactorisation. It starts from the previous
//! solution of the same phase, and after a switching from the phase's linear solution
//! (loads at y0), so it cannot start on the far side of a collapse. It stops when no node
//! voltage moves by more than [`TOLERANCE`] pu; if that takes more than
//! [`MAX_ITERATIONS`] (the loads ask for more than the network can deliver: no solution
//! near), the solution is marked failed ([`super::NetworkSolution::failure`]: the bus,
//! its |V|) and filled with NaN, which ends the run with the named outcome
//! `SimStatus::VoltageCollapse`.

use std::sync::OnceLock;

use faer::dyn_stack::MemStack;
use faer::sparse::SparseColMat;
use faer::sparse::linalg::lu::simplicial::{
    SimplicialLu, factorize_simplicial_numeric_lu, factorize_simplicial_numeric_lu_scratch,
};
use num_complex::Complex64;

use super::Reduced;
use crate::SimError;
use crate::loads::BusLoad;

/// Largest change of a node voltage [pu] at which the chord iteration has converged.
pub const TOLERANCE: f64 = 1e-13;
/// Chord iterations after which Newton's method takes over.
pub const MAX_ITERATIONS: usize = 60;
/// Newton iterations after which the network equations count as unsolvable.
pub const NEWTON_ITERATIONS: usize = 30;
/// Largest number of unknown nodes for the Newton fallback (a dense real Jacobian).
pub const NEWTON_MAX_NODES: usize = 400;

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

/// A voltage-dependent load of the phase.
#[derive(Debug, Clone, PartialEq)]
struct NodeLoad {
    node: usize,
    bus: u32,
    load: BusLoad,
}

/// One phase of the algebraic formulation: the factorised node admittance matrix and
/// where the machines and loads sit.
pub struct AlgebraicPhase {
    n_unknown: usize,
    /// The node admittance matrix (row, column, value; duplicates add up).
    triplets: Vec<(usize, usize, Complex64)>,
    factors: Factors,
    /// Per machine (G-order): its terminal node (None: grounded) and source admittance.
    gen_node: Vec<Option<usize>>,
    y_gen: Vec<Complex64>,
    /// Per bus (dense index): its unknown node.
    bus_node: Vec<Option<usize>>,
    /// External number of each bus (for messages).
    bus_id: Vec<u32>,
    loads: Vec<NodeLoad>,
    reduced: OnceLock<Reduced>,
    /// The phase in words.
    context: String,
}

impl std::fmt::Debug for AlgebraicPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AlgebraicPhase")
            .field("context", &self.context)
            .field("n_unknown", &self.n_unknown)
            .field("nonzeros", &self.triplets.len())
            .field("voltage_dependent_loads", &self.loads.len())
            .finish()
    }
}

impl PartialEq for AlgebraicPhase {
    fn eq(&self, o: &Self) -> bool {
        self.n_unknown == o.n_unknown
            && self.triplets == o.triplets
            && self.gen_node == o.gen_node
            && self.y_gen == o.y_gen
            && self.loads == o.loads
    }
}

/// The algebraic formulation's per-run workspace (inside `NetworkSolution`).
#[derive(Debug, Clone, Default)]
pub(crate) struct Work {
    /// Node voltages of the last solution [pu].
    pub(crate) v: Vec<Complex64>,
    /// Source currents, then the right-hand side of an iteration.
    rhs: Vec<Complex64>,
    next: Vec<Complex64>,
    /// The permuted vector of a triangular solve.
    scratch: Vec<Complex64>,
    /// The phase `v` solves (its address), 0 for none.
    phase: usize,
    /// Why the last solution failed: (bus, |V| [pu]).
    pub(crate) failure: Option<(u32, f64)>,
}

impl AlgebraicPhase {
    /// Factorise the phase's node equations. `pn` is the grid's phase network, `column[k]`
    /// machine k's (G-order) generator column in it, and `loads` the voltage-dependent
    /// loads by dense bus index (a constant-impedance load needs no entry: its y0 is in
    /// `pn` already).
    pub fn new(
        pn: &excite_grid::PhaseNetwork,
        column: &[usize],
        bus_id: Vec<u32>,
        loads: Vec<(usize, BusLoad)>,
    ) -> Result<Self, SimError> {
        let n = pn.n_unknown;
        let singular = |message: String| SimError::InvalidScenario {
            scenario: pn.context.clone(),
            key: "network".into(),
            value: "algebraic".into(),
            reason: message,
        };
        let triplets: Vec<(usize, usize, Complex64)> =
            pn.triplets.iter().map(|t| (t.row, t.col, t.val)).collect();
        let a = SparseColMat::<usize, Complex64>::try_new_from_triplets(n, n, &pn.triplets)
            .map_err(|e| {
                singular(format!(
                    "cannot assemble the node admittance matrix ({e:?})"
                ))
            })?;
        let factors = Factors::new(a.as_ref()).map_err(singular)?;
        let gen_node = column.iter().map(|&c| pn.unknown[pn.gen_bus[c]]).collect();
        let y_gen = column.iter().map(|&c| pn.y_gen[c]).collect();
        let bus_node = pn.unknown[..pn.n_bus].to_vec();
        let loads = loads
            .into_iter()
            .filter(|(_, l)| !l.is_impedance())
            .filter_map(|(b, load)| {
                Some(NodeLoad {
                    node: bus_node[b]?,
                    bus: bus_id[b],
                    load,
                })
            })
            .collect();
        let phase = AlgebraicPhase {
            n_unknown: n,
            triplets,
            factors,
            gen_node,
            y_gen,
            bus_node,
            bus_id,
            loads,
            reduced: OnceLock::new(),
            context: pn.context.clone(),
        };
        phase.check_factorisation().map_err(singular)?;
        Ok(phase)
    }

    /// A solve of Y x = b for one b with known x must reproduce it: catches a (near-)
    /// singular factorisation before any run uses it.
    fn check_factorisation(&self) -> Result<(), String> {
        let n = self.n_unknown;
        if n == 0 {
            return Ok(());
        }
        let x: Vec<Complex64> = (0..n)
            .map(|i| Complex64::new(1.0 + i as f64 / n as f64, 0.5))
            .collect();
        let mut b = vec![ZERO; n];
        for &(r, c, v) in &self.triplets {
            b[r] += v * x[c];
        }
        let mut scratch = Vec::new();
        self.factors.solve(&mut b, &mut scratch);
        let err = b
            .iter()
            .zip(&x)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        if err.is_finite() && err < 1e-8 {
            Ok(())
        } else {
            Err(format!(
                "the node voltage solve is inaccurate (error {err:.3e}); a part of the network \
                 may have no path to ground"
            ))
        }
    }

    /// Number of machines.
    pub fn n_machines(&self) -> usize {
        self.gen_node.len()
    }

    /// Number of unknown nodes.
    pub fn n_nodes(&self) -> usize {
        self.n_unknown
    }

    /// The unknown node of bus `b` (dense index; None: grounded by a bolted fault).
    pub fn bus_node(&self, b: usize) -> Option<usize> {
        self.bus_node[b]
    }

    /// Whether the equations are linear (every load a constant impedance).
    pub fn is_linear(&self) -> bool {
        self.loads.is_empty()
    }

    /// Solve Y x = b in place (allocation-free once `scratch` is sized).
    #[inline]
    fn solve_in_place(&self, b: &mut [Complex64], scratch: &mut Vec<Complex64>) {
        self.factors.solve(b, scratch);
    }

    /// Non-zeros of the LU factors (L strictly lower, U with its diagonal): the work of
    /// one solve is proportional to it.
    pub fn factor_nonzeros(&self) -> usize {
        self.factors.nonzeros()
    }

    /// The network solution for the EMFs in `sol.e_re`, `sol.e_im`.
    pub(crate) fn solve(&self, sol: &mut super::NetworkSolution<f64>) {
        let n = self.n_unknown;
        let w = &mut sol.work;
        w.failure = None;
        if w.rhs.len() != n {
            w.rhs.resize(n, ZERO);
            w.next.resize(n, ZERO);
            w.v.resize(n, ZERO);
            w.phase = 0;
        }
        w.rhs.iter_mut().for_each(|z| *z = ZERO);
        for (k, node) in self.gen_node.iter().enumerate() {
            if let Some(node) = *node {
                w.rhs[node] += self.y_gen[k] * Complex64::new(sol.e_re[k], sol.e_im[k]);
            }
        }
        let id = self as *const Self as usize;
        if self.loads.is_empty() || w.phase != id {
            // The linear solution (loads at y0): exact for impedance loads, and the start
            // after a switching.
            w.v.copy_from_slice(&w.rhs);
            self.solve_in_place(&mut w.v, &mut w.scratch);
            w.phase = id;
        }
        if !self.loads.is_empty() {
            let mut converged = false;
            let mut worst = (0usize, 0.0f64);
            for _ in 0..MAX_ITERATIONS {
                w.next.copy_from_slice(&w.rhs);
                for l in &self.loads {
                    w.next[l.node] -= l.load.correction(w.v[l.node]);
                }
                self.solve_in_place(&mut w.next, &mut w.scratch);
                worst = (0, 0.0);
                for (i, (a, b)) in w.next.iter().zip(&w.v).enumerate() {
                    let d = (a - b).norm();
                    if d > worst.1 || d.is_nan() {
                        worst = (i, d);
                    }
                }
                std::mem::swap(&mut w.v, &mut w.next);
                if worst.1 <= TOLERANCE {
                    converged = true;
                    break;
                }
                if worst.1.is_nan() {
                    break;
                }
            }
            if !converged && self.n_unknown <= NEWTON_MAX_NODES {
                // The chord iteration does not contract here (loads far from their
                // power-flow point): Newton's method with the exact Jacobian, from the
                // linear solution.
                w.v.copy_from_slice(&w.rhs);
                self.solve_in_place(&mut w.v, &mut w.scratch);
                if let Some(node) = self.newton(&w.rhs, &mut w.v) {
                    worst = (node, f64::NAN);
                } else {
                    converged = true;
                }
            }
            if !converged {
                let node = worst.0;
                let bus = self
                    .bus_node
                    .iter()
                    .position(|&b| b == Some(node))
                    .map_or(0, |b| self.bus_id[b]);
                w.failure = Some((bus, w.v[node].norm()));
                w.phase = 0;
                for v in [&mut sol.i_re, &mut sol.i_im, &mut sol.v_re, &mut sol.v_im] {
                    v.iter_mut().for_each(|x| *x = f64::NAN);
                }
                return;
            }
        }
        for (k, node) in self.gen_node.iter().enumerate() {
            let vt = node.map_or(ZERO, |n| w.v[n]);
            let i = self.y_gen[k] * (Complex64::new(sol.e_re[k], sol.e_im[k]) - vt);
            sol.i_re[k] = i.re;
            sol.i_im[k] = i.im;
            sol.v_re[k] = vt.re;
            sol.v_im[k] = vt.im;
        }
    }

    /// Newton's method on F(V) = Y V + I_c(V) − I_src in real form ([Re V; Im V]), with
    /// the exact Jacobian: Y's real blocks plus each load's 2×2 ∂I_c/∂V (central
    /// differences, h = 1e-7 pu: the load current is smooth away from V = 0 and its
    /// conversion voltages). Dense (at most [`NEWTON_MAX_NODES`] nodes): a fallback,
    /// not the hot path. Returns None on convergence, else the node that moved most.
    fn newton(&self, src: &[Complex64], v: &mut [Complex64]) -> Option<usize> {
        let n = self.n_unknown;
        let mut base = nalgebra::DMatrix::<f64>::zeros(2 * n, 2 * n);
        for &(r, c, y) in &self.triplets {
            base[(r, c)] += y.re;
            base[(r, n + c)] -= y.im;
            base[(n + r, c)] += y.im;
            base[(n + r, n + c)] += y.re;
        }
        let mut f = nalgebra::DVector::<f64>::zeros(2 * n);
        let mut worst = 0;
        for _ in 0..NEWTON_ITERATIONS {
            let mut r: Vec<Complex64> = src.iter().map(|s| -s).collect();
            for &(i, c, y) in &self.triplets {
                r[i] += y * v[c];
            }
            let mut jac = base.clone();
            for l in &self.loads {
                let k = l.node;
                r[k] += l.load.correction(v[k]);
                let h = 1e-7;
                for (col, dv) in [(k, Complex64::new(h, 0.0)), (n + k, Complex64::new(0.0, h))] {
                    let d =
                        (l.load.correction(v[k] + dv) - l.load.correction(v[k] - dv)) / (2.0 * h);
                    jac[(k, col)] += d.re;
                    jac[(n + k, col)] += d.im;
                }
            }
            for i in 0..n {
                f[i] = r[i].re;
                f[n + i] = r[i].im;
            }
            let Some(dx) = jac.lu().solve(&f) else {
                return Some(worst);
            };
            if dx.iter().any(|d| !d.is_finite()) {
                return Some(worst);
            }
            let mut step = 0.0f64;
            for i in 0..n {
                let d = Complex64::new(dx[i], dx[n + i]);
                if d.norm() > step {
                    step = d.norm();
                    worst = i;
                }
                v[i] -= d;
            }
            if !step.is_finite() {
                return Some(worst);
            }
            if step <= TOLERANCE {
                return None;
            }
        }
        Some(worst)
    }

    /// Rows of the voltage map V = M·E' at `nodes` (None: a grounded node, a zero row),
    /// split into real and imaginary parts: n_machines solves (for the dense path of a
    /// small phase, [`super::DENSE_CROSSOVER`]).
    pub(super) fn voltage_rows(&self, nodes: &[Option<usize>]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let ng = self.gen_node.len();
        let mut rows = vec![(vec![0.0; ng], vec![0.0; ng]); nodes.len()];
        if nodes.is_empty() {
            return rows;
        }
        let (mut col, mut scratch) = (vec![ZERO; self.n_unknown], Vec::new());
        for j in 0..ng {
            let Some(node) = self.gen_node[j] else {
                continue;
            };
            col.iter_mut().for_each(|z| *z = ZERO);
            col[node] = self.y_gen[j];
            self.solve_in_place(&mut col, &mut scratch);
            for (r, n) in rows.iter_mut().zip(nodes) {
                if let Some(n) = n {
                    r.0[j] = col[*n].re;
                    r.1[j] = col[*n].im;
                }
            }
        }
        rows
    }

    /// The reduced view of the phase's constant-admittance network (loads at y0), computed
    /// once: column j of V = Y⁻¹ (y_j e_node(j)) gives M_t and Y_red = diag(y) − diag(y) M_t.
    pub(super) fn reduced_view(&self) -> &Reduced {
        self.reduced.get_or_init(|| {
            let ng = self.gen_node.len();
            let n = self.n_unknown;
            let mut mem = Vec::new();
            let mut m_t = vec![ZERO; ng * ng];
            let mut col = vec![ZERO; n];
            for j in 0..ng {
                col.iter_mut().for_each(|z| *z = ZERO);
                if let Some(node) = self.gen_node[j] {
                    col[node] = self.y_gen[j];
                    self.solve_in_place(&mut col, &mut mem);
                }
                for i in 0..ng {
                    m_t[j * ng + i] = self.gen_node[i].map_or(ZERO, |node| col[node]);
                }
            }
            let mut r = Reduced {
                y_re: vec![0.0; ng * ng],
                y_im: vec![0.0; ng * ng],
                t_re: vec![0.0; ng * ng],
                t_im: vec![0.0; ng * ng],
            };
            for j in 0..ng {
                for i in 0..ng {
                    let t = m_t[j * ng + i];
                    let direct = if i == j { self.y_gen[i] } else { ZERO };
                    let y = direct - self.y_gen[i] * t;
                    r.y_re[j * ng + i] = y.re;
                    r.y_im[j * ng + i] = y.im;
                    r.t_re[j * ng + i] = t.re;
                    r.t_im[j * ng + i] = t.im;
                }
            }
            r
        })
    }
}

/// The LU factors of a phase's node admittance matrix in a compact form for the solve
/// of every right-hand side: P Y Q = L U (faer's simplicial left-looking LU with partial
/// pivoting, on the AMD fill-reducing order Q), L unit lower and U upper, both
/// column by column with `u32` row indices, U's diagonal kept inverted apart. One solve
/// is a gather, one pass over each factor and a scatter — O(nnz(L + U)), allocation-free
/// — where faer's general solve copies and permutes twice more.
#[derive(Debug, Clone)]
struct Factors {
    n: usize,
    /// The gather: y_i = b[row_fwd[i]].
    row_fwd: Vec<u32>,
    /// The scatter: x_i = y[col_inv[i]].
    col_inv: Vec<u32>,
    l_ptr: Vec<u32>,
    l_idx: Vec<u32>,
    l_val: Vec<Complex64>,
    u_ptr: Vec<u32>,
    u_idx: Vec<u32>,
    u_val: Vec<Complex64>,
    u_diag_inv: Vec<Complex64>,
}

impl Factors {
    /// Factorise `a` (square); an error in words when it is singular.
    fn new(a: faer::sparse::SparseColMatRef<'_, usize, Complex64>) -> Result<Self, String> {
        let n = a.nrows();
        if n > u32::MAX as usize / 2 {
            return Err(format!("{n} nodes are more than this solver indexes"));
        }
        // The fill-reducing column order: approximate minimum degree on the pattern of
        // Y + Yᵀ (Y is structurally symmetric but for phase shifters), which on power
        // networks fills less than the column order COLAMD, and a solve costs in
        // proportion (measured nnz(L + U): ACTIVSg2000 20,506 against 29,952;
        // case2869pegase 17,956 against 23,126).
        let nnz = a.compute_nnz();
        let (mut fwd, mut inv) = (vec![0usize; n], vec![0usize; n]);
        let req = faer::sparse::linalg::amd::order_maybe_unsorted_scratch::<usize>(n, nnz);
        let mut mem = vec![std::mem::MaybeUninit::<u8>::uninit(); req.unaligned_bytes_required()];
        faer::sparse::linalg::amd::order_maybe_unsorted(
            &mut fwd,
            &mut inv,
            a.symbolic(),
            Default::default(),
            MemStack::new(&mut mem),
        )
        .map_err(|e| format!("fill-reducing ordering failed ({e:?})"))?;
        let col_perm = faer::perm::PermRef::new_checked(&fwd, &inv, n);
        let mut lu = SimplicialLu::<usize, Complex64>::new();
        let (mut row_fwd, mut row_inv) = (vec![0usize; n], vec![0usize; n]);
        let req = factorize_simplicial_numeric_lu_scratch::<usize, Complex64>(n, n);
        let mut mem = vec![std::mem::MaybeUninit::<u8>::uninit(); req.unaligned_bytes_required()];
        factorize_simplicial_numeric_lu(
            &mut row_fwd,
            &mut row_inv,
            &mut lu,
            a,
            col_perm,
            MemStack::new(&mut mem),
        )
        .map_err(|e| {
            format!(
                "the node admittance matrix is singular ({e:?}); a part of the network \
                 may have no path to ground"
            )
        })?;
        let (_, col_inv) = col_perm.arrays();
        let col_inv = col_inv.iter().map(|&i| i as u32).collect();
        let row_fwd = row_fwd.iter().map(|&i| i as u32).collect();
        let l = lu.l_factor_unsorted();
        let (mut l_ptr, mut l_idx, mut l_val) = (vec![0u32], Vec::new(), Vec::new());
        for j in 0..n {
            for (&i, &v) in l.row_idx_of_col_raw(j).iter().zip(l.val_of_col(j)) {
                // The unit diagonal is implied.
                if i > j {
                    l_idx.push(i as u32);
                    l_val.push(v);
                } else if i < j {
                    return Err("the LU's L factor is not lower triangular".into());
                }
            }
            l_ptr.push(l_idx.len() as u32);
        }
        let u = lu.u_factor_unsorted();
        let (mut u_ptr, mut u_idx, mut u_val) = (vec![0u32], Vec::new(), Vec::new());
        let mut u_diag_inv = vec![ZERO; n];
        for (j, d_inv) in u_diag_inv.iter_mut().enumerate() {
            let mut diag = ZERO;
            for (&i, &v) in u.row_idx_of_col_raw(j).iter().zip(u.val_of_col(j)) {
                if i == j {
                    diag += v;
                } else if i < j {
                    u_idx.push(i as u32);
                    u_val.push(v);
                } else {
                    return Err("the LU's U factor is not upper triangular".into());
                }
            }
            if diag == ZERO || !diag.is_finite() {
                return Err(
                    "the node admittance matrix is singular (a zero pivot); a part of the \
                     network may have no path to ground"
                        .into(),
                );
            }
            *d_inv = diag.inv();
            u_ptr.push(u_idx.len() as u32);
        }
        Ok(Factors {
            n,
            row_fwd,
            col_inv,
            l_ptr,
            l_idx,
            l_val,
            u_ptr,
            u_idx,
            u_val,
            u_diag_inv,
        })
    }

    /// Non-zeros of L (strictly lower) and U (with its diagonal).
    fn nonzeros(&self) -> usize {
        self.l_val.len() + self.u_val.len() + self.n
    }

    /// b ← Y⁻¹ b; `y` is scratch (sized here once).
    #[inline]
    fn solve(&self, b: &mut [Complex64], y: &mut Vec<Complex64>) {
        let n = self.n;
        debug_assert_eq!(b.len(), n);
        if y.len() != n {
            y.resize(n, ZERO);
        }
        for (yi, &r) in y.iter_mut().zip(&self.row_fwd) {
            *yi = b[r as usize];
        }
        // L y = P b, column by column (a zero entry of y, most of the generator-sparse
        // right-hand side, updates nothing).
        for j in 0..n {
            let yj = y[j];
            if yj == ZERO {
                continue;
            }
            let c = self.l_ptr[j] as usize..self.l_ptr[j + 1] as usize;
            for (&i, &v) in self.l_idx[c.clone()].iter().zip(&self.l_val[c]) {
                y[i as usize] -= v * yj;
            }
        }
        // U z = y, from the last column.
        for j in (0..n).rev() {
            let zj = y[j] * self.u_diag_inv[j];
            y[j] = zj;
            if zj == ZERO {
                continue;
            }
            let c = self.u_ptr[j] as usize..self.u_ptr[j + 1] as usize;
            for (&i, &v) in self.u_idx[c.clone()].iter().zip(&self.u_val[c]) {
                y[i as usize] -= v * zj;
            }
        }
        for (bi, &c) in b.iter_mut().zip(&self.col_inv) {
            *bi = y[c as usize];
        }
    }
}
