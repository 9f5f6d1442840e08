//! The network as the machines see it during one disturbance phase: the one interface
//! between the machines and the network equations ([`NetworkPhase::solve`]: the machines'
//! EMFs in, their stator currents and terminal voltages out), with two formulations.
//!
//! - **Reduced** (Kron): every machine is an EMF E'_k behind its source reactance and the
//!   loads are constant admittances, so the network is linear: I = Y_red·E' (currents out
//!   of the internal nodes) and V_bus = M·E' (`excite-grid`'s Kron reduction). The phase
//!   keeps, in the machines' G-order, Y_red and the rows of M for the terminal buses (Vt)
//!   and the ends of the monitored lines, split into real and imaginary parts for a fast,
//!   allocation-free and scalar-generic complex matrix–vector product.
//! - **Algebraic** ([`algebraic`]): the node voltages are unknowns of the sparse node
//!   equations with voltage-dependent loads ([`crate::loads`]), solved at every
//!   evaluation — for systems of thousands of buses and loads that are not impedances.
//!
//! Phases are built once before the integration, never inside the right-hand side. No
//! code outside this module reads a phase's matrices; [`NetworkPhase::y`] and
//! [`NetworkPhase::v_term`] give the reduced view of either formulation.

use excite_grid::{Branch, Complex64, DMatrix, ReducedNetwork};

use crate::SimError;
use crate::machine::Scalar;

pub mod algebraic;

/// A monitored line during one phase.
#[derive(Debug, Clone, PartialEq)]
pub struct LineMap {
    /// External bus numbers of the line's ends as the user named them.
    pub from: u32,
    pub to: u32,
    /// Whether the branch is in service in this phase (0 flow otherwise).
    pub in_service: bool,
    /// The branch data (π model), oriented as in the network file.
    pub branch: Branch,
    /// Whether the user's `from` is the branch's `to` end.
    pub reversed: bool,
    ends: LineEnds,
}

/// How a monitored line's end voltages are found.
#[derive(Debug, Clone, PartialEq)]
enum LineEnds {
    /// Rows of the reduced map M: V = row·E' (user's from, then to).
    Reduced {
        vf_re: Vec<f64>,
        vf_im: Vec<f64>,
        vt_re: Vec<f64>,
        vt_im: Vec<f64>,
    },
    /// The unknown node of each end in the algebraic formulation (None: grounded).
    Nodes {
        from: Option<usize>,
        to: Option<usize>,
    },
}

/// The reduced maps of a phase, in G-order, column-major, split into real and imaginary
/// parts: Y_red (I = Y_red·E') and M_t (V_t = M_t·E').
#[derive(Debug, Clone, PartialEq)]
struct Reduced {
    pub(crate) y_re: Vec<f64>,
    pub(crate) y_im: Vec<f64>,
    pub(crate) t_re: Vec<f64>,
    pub(crate) t_im: Vec<f64>,
}

/// Which formulation solves the phase.
#[derive(Debug, Clone, PartialEq)]
enum Formulation {
    Reduced(Reduced),
    /// The algebraic phase; `dense`: a linear phase small enough that its reduced view
    /// (two dense n×n products) is cheaper than the sparse solve ([`DENSE_CROSSOVER`]).
    Algebraic {
        phase: std::sync::Arc<algebraic::AlgebraicPhase>,
        dense: bool,
    },
}

/// A linear algebraic phase is solved through its dense reduced view (computed once,
/// n sparse solves) when 2·n² ≤ `DENSE_CROSSOVER`·nnz(L + U), n machines: the dense
/// products are contiguous and vectorise, the triangular solves are indexed. Measured
/// (`examples/scale.rs`, ns per complex multiply-add): the dense products ~0.4, the
/// sparse solve ~1.6 — the crossover 2n² = 4·nnz. The 39-bus system (n = 10,
/// nnz(L + U) ≈ 300) goes dense, ACTIVSg2000 (n = 432, nnz 20,506) sparse.
pub const DENSE_CROSSOVER: usize = 4;

/// The network of one disturbance phase, as the machines (G-order) see it.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkPhase {
    n: usize,
    formulation: Formulation,
    /// Monitored lines.
    pub lines: Vec<LineMap>,
    /// System base [MVA] for line flows.
    pub base_mva: f64,
    /// Per machine (G-order): the mechanical power step ΔPm [pu] active in this phase.
    pub pm_step: Vec<f64>,
    /// Per machine: the exciter voltage-reference step ΔVref [pu] active in this phase.
    pub vref_step: Vec<f64>,
    /// Per machine: whether it is tripped (disconnected) in this phase.
    pub tripped: Vec<bool>,
}

/// The sub-matrix `m[rows, cols]` split into real and imaginary parts, stored column by
/// column (column-major), so that a matrix–vector product is a sequence of vectorizable
/// axpy updates.
fn split(m: &DMatrix<Complex64>, rows: &[usize], cols: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let mut re = Vec::with_capacity(rows.len() * cols.len());
    let mut im = Vec::with_capacity(rows.len() * cols.len());
    for &c in cols {
        for &r in rows {
            re.push(m[(r, c)].re);
            im.push(m[(r, c)].im);
        }
    }
    (re, im)
}

/// A line to monitor: its branch in the network and the user's orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitoredLine {
    pub from: u32,
    pub to: u32,
    /// Index of the branch in `Network::branches`.
    pub branch_index: usize,
    pub branch: Branch,
    /// Dense bus indices of the user's from and to buses.
    pub from_bus: usize,
    pub to_bus: usize,
}

impl NetworkPhase {
    /// A phase from hand-built matrices in G-order: `y_red` (n×n, I = Y_red·E') and
    /// `v_term` (n×n, terminal voltages V_t = v_term·E'). No monitored lines.
    pub fn from_matrices(
        y_red: &DMatrix<Complex64>,
        v_term: &DMatrix<Complex64>,
    ) -> Result<Self, SimError> {
        let n = y_red.nrows();
        for (what, m) in [("Y_red", y_red), ("v_term", v_term)] {
            if m.nrows() != n || m.ncols() != n {
                return Err(SimError::Dimension {
                    what: format!("{what} ({}×{})", m.nrows(), m.ncols()),
                    expected: n,
                    got: if m.nrows() != n { m.nrows() } else { m.ncols() },
                });
            }
        }
        let idx: Vec<usize> = (0..n).collect();
        let (y_re, y_im) = split(y_red, &idx, &idx);
        let (t_re, t_im) = split(v_term, &idx, &idx);
        Ok(NetworkPhase {
            n,
            formulation: Formulation::Reduced(Reduced {
                y_re,
                y_im,
                t_re,
                t_im,
            }),
            lines: Vec::new(),
            base_mva: 100.0,
            pm_step: vec![0.0; n],
            vref_step: vec![0.0; n],
            tripped: vec![false; n],
        })
    }

    /// The same phase with machine steps ΔPm and ΔVref [pu] (G-order).
    pub fn with_steps(mut self, pm_step: Vec<f64>, vref_step: Vec<f64>) -> Self {
        assert_eq!((pm_step.len(), vref_step.len()), (self.n, self.n));
        self.pm_step = pm_step;
        self.vref_step = vref_step;
        self
    }

    /// A phase from `excite-grid`'s reduction. `order[k]` is the column of machine k (G-
    /// order) in `red`, `terminal_bus[k]` the dense index of its terminal bus.
    pub fn from_reduced(
        red: &ReducedNetwork,
        order: &[usize],
        terminal_bus: &[usize],
        monitored: &[MonitoredLine],
        base_mva: f64,
    ) -> Self {
        let (y_re, y_im) = split(&red.y_red, order, order);
        let (t_re, t_im) = split(&red.v_map, terminal_bus, order);
        let lines = monitored
            .iter()
            .map(|l| {
                let (vf_re, vf_im) = split(&red.v_map, &[l.from_bus], order);
                let (vt_re, vt_im) = split(&red.v_map, &[l.to_bus], order);
                LineMap {
                    from: l.from,
                    to: l.to,
                    in_service: red.branch_in_service[l.branch_index],
                    reversed: l.branch.from != l.from,
                    branch: l.branch.clone(),
                    ends: LineEnds::Reduced {
                        vf_re,
                        vf_im,
                        vt_re,
                        vt_im,
                    },
                }
            })
            .collect();
        NetworkPhase {
            n: order.len(),
            formulation: Formulation::Reduced(Reduced {
                y_re,
                y_im,
                t_re,
                t_im,
            }),
            lines,
            base_mva,
            pm_step: vec![0.0; order.len()],
            vref_step: vec![0.0; order.len()],
            tripped: vec![false; order.len()],
        }
    }

    /// Number of machines.
    pub fn n_machines(&self) -> usize {
        self.n
    }

    /// A phase of the algebraic formulation (built by [`algebraic::AlgebraicPhase::new`]),
    /// with its monitored lines.
    pub fn algebraic(
        phase: algebraic::AlgebraicPhase,
        lines: Vec<(MonitoredLine, bool)>,
        base_mva: f64,
    ) -> Self {
        let n = phase.n_machines();
        let dense = phase.is_linear() && 2 * n * n <= DENSE_CROSSOVER * phase.factor_nonzeros();
        // The dense path has no node voltages: a monitored line's ends are rows of the
        // voltage map then, as in the reduced formulation.
        let ends: Vec<Option<usize>> = lines
            .iter()
            .flat_map(|(l, _)| [phase.bus_node(l.from_bus), phase.bus_node(l.to_bus)])
            .collect();
        let mut rows = if dense {
            phase.voltage_rows(&ends).into_iter()
        } else {
            Vec::new().into_iter()
        };
        let lines = lines
            .into_iter()
            .map(|(l, in_service)| {
                let (from, to) = (phase.bus_node(l.from_bus), phase.bus_node(l.to_bus));
                let ends = match (rows.next(), rows.next()) {
                    (Some((vf_re, vf_im)), Some((vt_re, vt_im))) => LineEnds::Reduced {
                        vf_re,
                        vf_im,
                        vt_re,
                        vt_im,
                    },
                    _ => LineEnds::Nodes { from, to },
                };
                LineMap {
                    from: l.from,
                    to: l.to,
                    in_service,
                    reversed: l.branch.from != l.from,
                    ends,
                    branch: l.branch,
                }
            })
            .collect();
        NetworkPhase {
            n,
            formulation: Formulation::Algebraic {
                phase: std::sync::Arc::new(phase),
                dense,
            },
            lines,
            base_mva,
            pm_step: vec![0.0; n],
            vref_step: vec![0.0; n],
            tripped: vec![false; n],
        }
    }

    /// Choose the dense (true) or the sparse path of a linear algebraic phase without
    /// monitored lines, overriding [`DENSE_CROSSOVER`] (to measure the crossover);
    /// returns whether the phase could take the choice.
    pub fn set_dense(&mut self, choice: bool) -> bool {
        let lines = self.lines.is_empty();
        match &mut self.formulation {
            Formulation::Algebraic { phase, dense } if phase.is_linear() && lines => {
                *dense = choice;
                true
            }
            _ => false,
        }
    }

    /// Whether an algebraic phase is solved through its dense reduced view (a small
    /// linear one, [`DENSE_CROSSOVER`]); false for the reduced formulation.
    pub fn is_dense_algebraic(&self) -> bool {
        matches!(self.formulation, Formulation::Algebraic { dense: true, .. })
    }

    /// The algebraic formulation's unknown nodes and the non-zeros of its LU factors (the
    /// work of one solve); None for the reduced formulation.
    pub fn sparse_size(&self) -> Option<(usize, usize)> {
        match &self.formulation {
            Formulation::Algebraic { phase: a, .. } => Some((a.n_nodes(), a.factor_nonzeros())),
            Formulation::Reduced(_) => None,
        }
    }

    /// Whether the phase is solved by the algebraic formulation.
    pub fn is_algebraic(&self) -> bool {
        matches!(self.formulation, Formulation::Algebraic { .. })
    }

    /// Whether the phase's equations are linear in the EMFs (every load a constant
    /// impedance), so that they can be differentiated through dual numbers (the reduced
    /// view); false for the algebraic formulation with voltage-dependent loads.
    pub fn is_linear(&self) -> bool {
        match &self.formulation {
            Formulation::Reduced(_) => true,
            Formulation::Algebraic { phase: a, .. } => a.is_linear(),
        }
    }

    /// The reduced maps (the algebraic formulation computes them once, on first use).
    fn reduced(&self) -> &Reduced {
        match &self.formulation {
            Formulation::Reduced(r) => r,
            Formulation::Algebraic { phase: a, .. } => a.reduced_view(),
        }
    }

    /// Y_red[i][j] (G-order): the reduced view, I = Y_red·E' (of the constant-admittance
    /// part of the network for the algebraic formulation).
    pub fn y(&self, i: usize, j: usize) -> Complex64 {
        let r = self.reduced();
        Complex64::new(r.y_re[j * self.n + i], r.y_im[j * self.n + i])
    }

    /// Terminal-voltage map M_t[i][j] (G-order): V_t,i = Σ_j M_t[i][j] E'_j.
    pub fn v_term(&self, i: usize, j: usize) -> Complex64 {
        let r = self.reduced();
        Complex64::new(r.t_re[j * self.n + i], r.t_im[j * self.n + i])
    }

    /// A 1×n split matrix (one row) times the complex vector (e_re, e_im).
    #[inline]
    fn row_times(re: &[f64], im: &[f64], e_re: &[f64], e_im: &[f64]) -> (f64, f64) {
        let (mut sr, mut si) = (0.0, 0.0);
        for j in 0..e_re.len() {
            let (a, b) = (re[j], im[j]);
            sr += e_re[j] * a - e_im[j] * b;
            si += e_im[j] * a + e_re[j] * b;
        }
        (sr, si)
    }

    /// The network solution for the EMFs `sol.e_re`, `sol.e_im` (network frame): the
    /// stator currents `sol.i_*` and terminal voltages `sol.v_*`. Scalar-generic for the
    /// reduced formulation and for a linear algebraic one (through its reduced view); the
    /// algebraic formulation with voltage-dependent loads solves on f64 only, and fills
    /// NaN for any other scalar (the exact Lie derivatives and the AD Jacobian refuse such
    /// a system before they get here).
    #[inline]
    pub fn solve<T: Scalar>(&self, sol: &mut NetworkSolution<T>) {
        if let Formulation::Algebraic { phase: a, dense } = &self.formulation {
            if *dense {
                return Self::solve_reduced(self.n, a.reduced_view(), sol);
            }
            if let Some(s) = (sol as &mut dyn std::any::Any).downcast_mut::<NetworkSolution<f64>>()
            {
                a.solve(s);
                return;
            }
            if !a.is_linear() {
                let nan = T::from(f64::NAN);
                for v in [&mut sol.i_re, &mut sol.i_im, &mut sol.v_re, &mut sol.v_im] {
                    v.iter_mut().for_each(|x| *x = nan);
                }
                return;
            }
            return Self::solve_reduced(self.n, a.reduced_view(), sol);
        }
        Self::solve_reduced(self.n, self.reduced(), sol)
    }

    #[inline]
    fn solve_reduced<T: Scalar>(n: usize, r: &Reduced, sol: &mut NetworkSolution<T>) {
        let (e_re, e_im) = (&sol.e_re, &sol.e_im);
        let (i_re, i_im) = (&mut sol.i_re[..n], &mut sol.i_im[..n]);
        let (v_re, v_im) = (&mut sol.v_re[..n], &mut sol.v_im[..n]);
        for i in 0..n {
            i_re[i] = T::from(0.0);
            i_im[i] = T::from(0.0);
            v_re[i] = T::from(0.0);
            v_im[i] = T::from(0.0);
        }
        // Column by column: out += column_j · E'_j (independent updates over i).
        for j in 0..n {
            let (er, ei) = (e_re[j], e_im[j]);
            let c = j * n..(j + 1) * n;
            let (g, b) = (&r.y_re[c.clone()], &r.y_im[c.clone()]);
            for i in 0..n {
                i_re[i] += er * g[i] - ei * b[i];
                i_im[i] += ei * g[i] + er * b[i];
            }
            let (g, b) = (&r.t_re[c.clone()], &r.t_im[c]);
            for i in 0..n {
                v_re[i] += er * g[i] - ei * b[i];
                v_im[i] += ei * g[i] + er * b[i];
            }
        }
    }

    /// Active power [MW] into each monitored line at the user's `from` end, from the
    /// network solution `sol` of this phase.
    pub fn line_flows(&self, sol: &NetworkSolution<f64>, p_mw: &mut [f64]) {
        for (l, p) in self.lines.iter().zip(p_mw.iter_mut()) {
            if !l.in_service {
                *p = 0.0;
                continue;
            }
            let (v_user_from, v_user_to) = match &l.ends {
                LineEnds::Reduced {
                    vf_re,
                    vf_im,
                    vt_re,
                    vt_im,
                } => {
                    let (a, b) = Self::row_times(vf_re, vf_im, &sol.e_re, &sol.e_im);
                    let (c, d) = Self::row_times(vt_re, vt_im, &sol.e_re, &sol.e_im);
                    (Complex64::new(a, b), Complex64::new(c, d))
                }
                LineEnds::Nodes { from, to } => {
                    let v =
                        |n: &Option<usize>| n.map_or(Complex64::new(0.0, 0.0), |n| sol.work.v[n]);
                    (v(from), v(to))
                }
            };
            let s = if l.reversed {
                l.branch.flows(v_user_to, v_user_from).1
            } else {
                l.branch.flows(v_user_from, v_user_to).0
            };
            *p = s.re * self.base_mva;
        }
    }
}

/// Intermediate results of the network solution, per machine (scalar-generic).
#[derive(Debug, Clone)]
pub struct NetworkSolution<T> {
    pub sin_delta: Vec<T>,
    pub cos_delta: Vec<T>,
    /// E'_d, E'_q in the machine frame.
    pub e_d: Vec<T>,
    pub e_q: Vec<T>,
    /// E' in the network frame.
    pub e_re: Vec<T>,
    pub e_im: Vec<T>,
    /// Stator current in the network frame.
    pub i_re: Vec<T>,
    pub i_im: Vec<T>,
    /// Terminal voltage phasor.
    pub v_re: Vec<T>,
    pub v_im: Vec<T>,
    pub i_d: Vec<T>,
    pub i_q: Vec<T>,
    pub p_e: Vec<T>,
    pub q_e: Vec<T>,
    pub v_t: Vec<T>,
    /// The algebraic formulation's workspace: the node voltages of the last solution (its
    /// next starting point), scratch, and the cause of a failed solution.
    pub(crate) work: algebraic::Work,
}

impl<T: Scalar> NetworkSolution<T> {
    /// Why the last network solution failed (the algebraic formulation: no voltage solves
    /// the node equations with these loads), if it did: the bus whose voltage moved
    /// most in the last iteration and its magnitude [pu].
    pub fn failure(&self) -> Option<(u32, f64)> {
        self.work.failure
    }

    /// Workspace for `n` machines.
    pub fn new(n: usize) -> Self {
        let z = vec![T::from(0.0); n];
        NetworkSolution {
            sin_delta: z.clone(),
            cos_delta: z.clone(),
            e_d: z.clone(),
            e_q: z.clone(),
            e_re: z.clone(),
            e_im: z.clone(),
            i_re: z.clone(),
            i_im: z.clone(),
            v_re: z.clone(),
            v_im: z.clone(),
            i_d: z.clone(),
            i_q: z.clone(),
            p_e: z.clone(),
            q_e: z.clone(),
            v_t: z,
            work: algebraic::Work::default(),
        }
    }
}
