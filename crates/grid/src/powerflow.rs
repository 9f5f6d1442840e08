//! Newton–Raphson power flow in polar coordinates (MATPOWER `newtonpf`).
//!
//! Unknowns: the angle θ of every PV and PQ bus and the magnitude |V| of every PQ bus.
//! Equations: `S_i(V) = V_i·conj((Y V)_i) = S_spec,i − S_I,i·|V_i|` — active power at PV
//! and PQ buses, reactive power at PQ buses; `S_spec = S_gen − (pd + j qd)` and the
//! constant-current load `S_I = pi + j qi` (its constant-admittance part `gs, bs` is in Y). Each Newton step solves `J Δx = −F` with the sparse
//! Jacobian (∂P,∂Q / ∂θ,∂|V|) built from
//! `∂S/∂θ = j·diag(V)·conj(diag(I) − Y·diag(V))` and
//! `∂S/∂|V| = diag(V)·conj(Y·diag(V/|V|)) + conj(diag(I))·diag(V/|V|)`, plus `S_I,i` on
//! the diagonal of the |V| columns for the constant-current load (`∂(S_I|V|)/∂θ = 0`).
//!
//! The linear solves use faer's **sparse** LU: the Jacobian of an n-bus network has
//! O(n + branches) non-zeros, so a sparse factorisation costs far less than the O(n³) of a
//! dense one (3003 buses: 3–9 ms per Newton step measured, against ~1.4·10¹¹ flops for a
//! dense LU of the 6000-unknown Jacobian; see docs/performance.md). The symbolic analysis
//! (fill-reducing ordering) is done once per solve; every iteration refactorises
//! numerically on the same pattern.
//!
//! Conventions and rules (documented behaviour):
//! - Starting point: the case's Vm/Va ([`InitialGuess::Case`], as MATPOWER) or a flat start.
//!   The voltage magnitude of PV and slack buses is the generators' set-point VG.
//! - The reference angle is the slack bus's VA in the file (MATPOWER's convention); with a
//!   slack override that is the new slack bus's stored VA.
//! - A slack override makes the file's slack bus a PV bus at its generators' VG.
//! - A PV bus with no in-service generator is treated as a PQ bus (as MATPOWER does); the
//!   slack bus must have an in-service generator.
//! - Generators on a PQ bus are fixed injections Pg + jQg.
//! - **Generator reactive limits (QMAX/QMIN) are not enforced.**
//! - Several in-service generators on one PV/slack bus: each keeps its PG (on the slack bus
//!   the first one in `mpc.gen` order takes the balance, as MATPOWER does) and the bus's
//!   reactive generation is shared **in proportion to their machine bases** MBASE when
//!   every one of them has one (> 0) — so that machines alike on their own bases are
//!   alike in per unit, as one machine of the summed rating would be — and **equally**
//!   otherwise. Their VG must agree.

use faer::MatMut;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use num_complex::Complex64;

use crate::ybus::{CsrMatrix, components, ybus};
use crate::{BusType, GridError, Network};

/// Power-flow settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerFlowOptions {
    /// Slack bus (external number) overriding the file's type-3 bus; `None`: the file's.
    pub slack: Option<u32>,
    /// Convergence tolerance on the largest active/reactive mismatch, pu (default 1e-10).
    pub tolerance: f64,
    /// Newton iteration cap (default 20).
    pub max_iterations: usize,
}

impl Default for PowerFlowOptions {
    fn default() -> Self {
        PowerFlowOptions {
            slack: None,
            tolerance: 1e-10,
            max_iterations: 20,
        }
    }
}

impl PowerFlowOptions {
    /// Check the settings: a positive finite tolerance and at least one iteration.
    pub fn validate(&self) -> Result<(), GridError> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(GridError::InvalidArgument {
                field: "power-flow tolerance".into(),
                value: self.tolerance.to_string(),
                message: "must be a positive number of pu".into(),
            });
        }
        if self.max_iterations == 0 {
            return Err(GridError::InvalidArgument {
                field: "power-flow max_iterations".into(),
                value: "0".into(),
                message: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}

/// Starting point of the Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InitialGuess {
    /// The case's stored Vm/Va (MATPOWER's default).
    #[default]
    Case,
    /// |V| = 1 pu at PQ buses and every angle equal to the reference angle.
    Flat,
}

/// A converged power flow.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerFlowSolution {
    /// Always `true` for a returned solution (a failed iteration is an error).
    pub converged: bool,
    /// Newton steps taken.
    pub iterations: usize,
    /// Voltage magnitude per bus (order of `net.buses`), pu.
    pub vm: Vec<f64>,
    /// Voltage angle per bus, rad.
    pub va: Vec<f64>,
    /// Active output per entry of `net.gens`, pu on the system base (0 if out of service).
    pub pg: Vec<f64>,
    /// Reactive output per entry of `net.gens`, pu (0 if out of service).
    pub qg: Vec<f64>,
    /// Series losses of the in-service branches, MW.
    pub losses_mw: f64,
    /// Largest |ΔP|, |ΔQ| mismatch at the solution, pu.
    pub max_mismatch: f64,
}

impl PowerFlowSolution {
    /// Complex bus voltages `|V|·e^{jθ}`, pu.
    pub fn v(&self) -> Vec<Complex64> {
        self.vm
            .iter()
            .zip(&self.va)
            .map(|(&m, &a)| Complex64::from_polar(m, a))
            .collect()
    }
}

/// Bus types as the power flow uses them (slack override and PV-without-generator rules
/// applied), per bus of `net.buses`.
pub fn bus_types(net: &Network, slack: Option<u32>) -> Result<Vec<BusType>, GridError> {
    net.validate()?;
    Ok(Setup::new(net, slack)?.kinds)
}

/// Newton–Raphson power flow from the case's stored voltages.
pub fn solve_power_flow(
    net: &Network,
    opts: &PowerFlowOptions,
) -> Result<PowerFlowSolution, GridError> {
    solve_power_flow_from(net, opts, InitialGuess::Case)
}

/// Per-bus data of a power-flow problem.
struct Setup {
    kinds: Vec<BusType>,
    slack: usize,
    /// Voltage set-point of PV/slack buses (unused for PQ).
    v_set: Vec<f64>,
    /// Specified injection S_gen − (pd + j qd), pu.
    s_spec: Vec<Complex64>,
    /// Constant-current load (pi + j qi) at |V| = 1 pu, pu: consumed `S_I·|V|`.
    s_cur: Vec<Complex64>,
    /// In-service generators per bus (indices into `net.gens`).
    gens_at: Vec<Vec<usize>>,
}

impl Setup {
    fn new(net: &Network, slack_override: Option<u32>) -> Result<Setup, GridError> {
        let file = net.source().to_string();
        let n = net.buses.len();
        let mut gens_at = vec![Vec::new(); n];
        for (g, gen_) in net.gens.iter().enumerate() {
            if gen_.in_service {
                gens_at[net.bus_index(gen_.bus).expect("validated generator")].push(g);
            }
        }
        let slack = match slack_override {
            Some(id) => net.bus_index(id).ok_or_else(|| GridError::NoSuchBus {
                network: net.name.clone(),
                bus: id,
                context: "slack bus override".into(),
            })?,
            None => {
                let mut slacks = (0..n).filter(|&i| net.buses[i].kind == BusType::Slack);
                let first = slacks
                    .next()
                    .ok_or(GridError::NoSlack { file: file.clone() })?;
                if let Some(second) = slacks.next() {
                    return Err(GridError::TwoSlacks {
                        file,
                        line: net.bus_line(second),
                        first: net.buses[first].id,
                        second: net.buses[second].id,
                    });
                }
                first
            }
        };
        if gens_at[slack].is_empty() {
            let id = net.buses[slack].id;
            return Err(match slack_override {
                Some(_) => GridError::InvalidArgument {
                    field: "slack bus".into(),
                    value: id.to_string(),
                    message: "the bus has no in-service generator to take the slack".into(),
                },
                None => GridError::Parse {
                    file,
                    line: net.bus_line(slack),
                    field: "mpc.bus column 2 (BUS_TYPE)".into(),
                    message: format!("slack bus {id} has no in-service generator"),
                },
            });
        }
        let mut kinds = Vec::with_capacity(n);
        let mut v_set = vec![0.0; n];
        let mut s_spec = vec![Complex64::new(0.0, 0.0); n];
        let s_cur: Vec<Complex64> = net
            .buses
            .iter()
            .map(|b| Complex64::new(b.pi, b.qi) / net.base_mva)
            .collect();
        for (i, bus) in net.buses.iter().enumerate() {
            let kind = if i == slack {
                BusType::Slack
            } else if bus.kind != BusType::Pq && !gens_at[i].is_empty() {
                BusType::Pv
            } else {
                BusType::Pq
            };
            kinds.push(kind);
            let mut s = Complex64::new(-bus.pd, -bus.qd);
            for &g in &gens_at[i] {
                s += Complex64::new(net.gens[g].pg, net.gens[g].qg);
            }
            s_spec[i] = s / net.base_mva;
            if kind != BusType::Pq {
                let g0 = gens_at[i][0];
                v_set[i] = net.gens[g0].vg;
                for &g in &gens_at[i][1..] {
                    if (net.gens[g].vg - v_set[i]).abs() > 1e-9 {
                        return Err(GridError::InvalidGenerator {
                            file,
                            line: net.gen_line(g),
                            bus: bus.id,
                            field: "mpc.gen column 6 (VG)".into(),
                            message: format!(
                                "voltage set-point {} differs from {} of another generator on \
                                 the same bus",
                                net.gens[g].vg, v_set[i]
                            ),
                        });
                    }
                }
            }
        }
        Ok(Setup {
            kinds,
            slack,
            v_set,
            s_spec,
            s_cur,
            gens_at,
        })
    }
}

/// Buses and in-service generators outside the island of node `main`.
pub(crate) fn check_islands(
    net: &Network,
    labels: &[usize],
    main: usize,
    context: &str,
) -> Result<(), GridError> {
    let buses: Vec<u32> = (0..net.buses.len())
        .filter(|&i| labels[i] != labels[main])
        .map(|i| net.buses[i].id)
        .collect();
    if buses.is_empty() {
        return Ok(());
    }
    let gen_buses = net
        .gens
        .iter()
        .filter(|g| g.in_service && buses.contains(&g.bus))
        .map(|g| g.bus)
        .collect();
    Err(GridError::Islanded {
        context: context.to_string(),
        buses,
        gen_buses,
    })
}

/// Which Jacobian block a non-zero belongs to.
#[derive(Debug, Clone, Copy)]
enum Block {
    PTheta,
    PVm,
    QTheta,
    QVm,
}

/// Newton–Raphson power flow from a chosen starting point.
pub fn solve_power_flow_from(
    net: &Network,
    opts: &PowerFlowOptions,
    start: InitialGuess,
) -> Result<PowerFlowSolution, GridError> {
    opts.validate()?;
    net.validate()?;
    let setup = Setup::new(net, opts.slack)?;
    let n = net.buses.len();

    // Topology: every bus must be connected to the slack bus.
    let edges: Vec<(usize, usize)> = net
        .branches
        .iter()
        .filter(|b| b.in_service)
        .map(|b| (net.bus_index(b.from).unwrap(), net.bus_index(b.to).unwrap()))
        .collect();
    let labels = components(n, &edges);
    check_islands(
        net,
        &labels,
        setup.slack,
        &format!("{}: power flow", net.source()),
    )?;

    let y = ybus(net);

    // Starting point.
    let va_ref = net.buses[setup.slack].va_deg.to_radians();
    let mut vm: Vec<f64> = Vec::with_capacity(n);
    let mut va: Vec<f64> = Vec::with_capacity(n);
    for (i, bus) in net.buses.iter().enumerate() {
        let pq = setup.kinds[i] == BusType::Pq;
        match start {
            InitialGuess::Case => {
                vm.push(if pq { bus.vm } else { setup.v_set[i] });
                va.push(bus.va_deg.to_radians());
            }
            InitialGuess::Flat => {
                vm.push(if pq { 1.0 } else { setup.v_set[i] });
                va.push(va_ref);
            }
        }
    }
    va[setup.slack] = va_ref;

    // Unknown numbering: θ of PV+PQ buses first, then |V| of PQ buses.
    let mut th_col = vec![usize::MAX; n];
    let mut vm_col = vec![usize::MAX; n];
    let mut neq = 0;
    for (col, &kind) in th_col.iter_mut().zip(&setup.kinds) {
        if kind != BusType::Slack {
            *col = neq;
            neq += 1;
        }
    }
    for (col, &kind) in vm_col.iter_mut().zip(&setup.kinds) {
        if kind == BusType::Pq {
            *col = neq;
            neq += 1;
        }
    }

    let mut newton = Newton::new(&y, &th_col, &vm_col, neq)?;
    let mut v = vec![Complex64::new(0.0, 0.0); n];
    let mut cur = vec![Complex64::new(0.0, 0.0); n];
    let mut f = vec![0.0; neq];
    let mut iterations = 0usize;
    let max_mismatch;
    loop {
        for i in 0..n {
            v[i] = Complex64::from_polar(vm[i], va[i]);
        }
        y.mul_vec(&v, &mut cur);
        let mut mis: f64 = 0.0;
        for i in 0..n {
            let s = v[i] * cur[i].conj() - setup.s_spec[i] + setup.s_cur[i] * vm[i];
            if th_col[i] != usize::MAX {
                f[th_col[i]] = s.re;
                mis = mis.max(s.re.abs());
            }
            if vm_col[i] != usize::MAX {
                f[vm_col[i]] = s.im;
                mis = mis.max(s.im.abs());
            }
        }
        if !mis.is_finite() {
            return Err(GridError::Diverged {
                iterations,
                mismatch: mis,
            });
        }
        if mis < opts.tolerance {
            max_mismatch = mis;
            break;
        }
        if iterations >= opts.max_iterations {
            return Err(GridError::Diverged {
                iterations,
                mismatch: mis,
            });
        }
        iterations += 1;
        let dx = newton.step(&y, &v, &vm, &cur, &setup.s_cur, &f, iterations)?;
        for i in 0..n {
            if th_col[i] != usize::MAX {
                va[i] += dx[th_col[i]];
            }
            if vm_col[i] != usize::MAX {
                vm[i] += dx[vm_col[i]];
            }
        }
    }

    // Generator outputs.
    let mut pg = vec![0.0; net.gens.len()];
    let mut qg = vec![0.0; net.gens.len()];
    for i in 0..n {
        let gens = &setup.gens_at[i];
        if gens.is_empty() {
            continue;
        }
        let s_inj = v[i] * cur[i].conj();
        let bus = &net.buses[i];
        let s_gen_bus =
            s_inj + Complex64::new(bus.pd, bus.qd) / net.base_mva + setup.s_cur[i] * vm[i];
        for &g in gens {
            pg[g] = net.gens[g].pg / net.base_mva;
            qg[g] = net.gens[g].qg / net.base_mva;
        }
        if setup.kinds[i] == BusType::Pq {
            continue;
        }
        let by_mbase = gens.iter().all(|&g| net.gens[g].mbase > 0.0);
        let total: f64 = if by_mbase {
            gens.iter().map(|&g| net.gens[g].mbase).sum()
        } else {
            gens.len() as f64
        };
        for &g in gens {
            let weight = if by_mbase { net.gens[g].mbase } else { 1.0 };
            qg[g] = s_gen_bus.im * weight / total;
        }
        if setup.kinds[i] == BusType::Slack {
            let others: f64 = gens[1..].iter().map(|&g| pg[g]).sum();
            pg[gens[0]] = s_gen_bus.re - others;
        }
    }
    let mut losses = 0.0;
    for br in net.branches.iter().filter(|b| b.in_service) {
        let (sf, st) = br.flows(
            v[net.bus_index(br.from).unwrap()],
            v[net.bus_index(br.to).unwrap()],
        );
        losses += (sf + st).re;
    }
    Ok(PowerFlowSolution {
        converged: true,
        iterations,
        vm,
        va,
        pg,
        qg,
        losses_mw: losses * net.base_mva,
        max_mismatch,
    })
}

/// Sparse Jacobian pattern, symbolic LU and workspaces of the Newton iteration.
struct Newton {
    neq: usize,
    symbolic: SymbolicSparseColMat<usize>,
    symbolic_lu: Option<SymbolicLu<usize>>,
    /// For each Jacobian non-zero (CSC order): Y-bus entry and block.
    fill: Vec<(usize, Block)>,
    /// Row of each Y-bus entry.
    ybus_row: Vec<usize>,
    values: Vec<f64>,
    ds_dth: Vec<Complex64>,
    ds_dvm: Vec<Complex64>,
    dx: Vec<f64>,
}

impl Newton {
    fn new(
        y: &CsrMatrix,
        th_col: &[usize],
        vm_col: &[usize],
        neq: usize,
    ) -> Result<Newton, GridError> {
        let none = usize::MAX;
        let mut ybus_row = vec![0usize; y.col.len()];
        let mut entries: Vec<(usize, usize, usize, Block)> = Vec::new();
        for i in 0..y.n {
            let (start, end) = (y.row_ptr[i], y.row_ptr[i + 1]);
            ybus_row[start..end].fill(i);
            for (p, &k) in (start..end).zip(&y.col[start..end]) {
                if th_col[i] != none {
                    if th_col[k] != none {
                        entries.push((th_col[i], th_col[k], p, Block::PTheta));
                    }
                    if vm_col[k] != none {
                        entries.push((th_col[i], vm_col[k], p, Block::PVm));
                    }
                }
                if vm_col[i] != none {
                    if th_col[k] != none {
                        entries.push((vm_col[i], th_col[k], p, Block::QTheta));
                    }
                    if vm_col[k] != none {
                        entries.push((vm_col[i], vm_col[k], p, Block::QVm));
                    }
                }
            }
        }
        entries.sort_unstable_by_key(|&(r, c, _, _)| (c, r));
        let mut col_ptr = vec![0usize; neq + 1];
        let mut row_idx = Vec::with_capacity(entries.len());
        let mut fill = Vec::with_capacity(entries.len());
        for &(r, c, p, blk) in &entries {
            col_ptr[c + 1] += 1;
            row_idx.push(r);
            fill.push((p, blk));
        }
        for c in 0..neq {
            col_ptr[c + 1] += col_ptr[c];
        }
        let symbolic = SymbolicSparseColMat::new_checked(neq, neq, col_ptr, None, row_idx);
        let symbolic_lu = if neq > 0 {
            Some(SymbolicLu::try_new(symbolic.as_ref()).map_err(|e| {
                GridError::SingularJacobian {
                    iteration: 0,
                    message: format!("symbolic analysis failed: {e:?}"),
                }
            })?)
        } else {
            None
        };
        Ok(Newton {
            neq,
            values: vec![0.0; fill.len()],
            symbolic,
            symbolic_lu,
            fill,
            ybus_row,
            ds_dth: vec![Complex64::new(0.0, 0.0); y.col.len()],
            ds_dvm: vec![Complex64::new(0.0, 0.0); y.col.len()],
            dx: vec![0.0; neq],
        })
    }

    /// Solve `J Δx = −F` at the voltages `v` (with `cur = Y v`; `s_cur`: the
    /// constant-current loads).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        y: &CsrMatrix,
        v: &[Complex64],
        vm: &[f64],
        cur: &[Complex64],
        s_cur: &[Complex64],
        f: &[f64],
        iteration: usize,
    ) -> Result<&[f64], GridError> {
        let j = Complex64::new(0.0, 1.0);
        for p in 0..y.col.len() {
            let i = self.ybus_row[p];
            let k = y.col[p];
            let yv_conj = (y.val[p] * v[k]).conj();
            let mut dth = -j * v[i] * yv_conj;
            let mut dvm = v[i] * yv_conj / vm[k];
            if i == k {
                dth += j * v[i] * cur[i].conj();
                dvm += cur[i].conj() * v[i] / vm[i] + s_cur[i];
            }
            self.ds_dth[p] = dth;
            self.ds_dvm[p] = dvm;
        }
        for (val, &(p, blk)) in self.values.iter_mut().zip(&self.fill) {
            *val = match blk {
                Block::PTheta => self.ds_dth[p].re,
                Block::PVm => self.ds_dvm[p].re,
                Block::QTheta => self.ds_dth[p].im,
                Block::QVm => self.ds_dvm[p].im,
            };
        }
        let singular = |message: String| GridError::SingularJacobian { iteration, message };
        let Some(symbolic_lu) = &self.symbolic_lu else {
            return Ok(&self.dx);
        };
        let jac = SparseColMatRef::new(self.symbolic.as_ref(), &self.values);
        let lu = Lu::try_new_with_symbolic(symbolic_lu.clone(), jac)
            .map_err(|e| singular(format!("LU factorisation failed ({e:?})")))?;
        for (d, &fi) in self.dx.iter_mut().zip(f) {
            *d = -fi;
        }
        lu.solve_in_place(MatMut::from_column_major_slice_mut(
            &mut self.dx,
            self.neq,
            1,
        ));
        check_solve(jac, &self.dx, f).map_err(singular)?;
        Ok(&self.dx)
    }
}

/// Reject a linear solve `J x = −f` whose result is not finite or whose residual is not
/// small: the sign of a (numerically) singular matrix.
fn check_solve(jac: SparseColMatRef<'_, usize, f64>, x: &[f64], f: &[f64]) -> Result<(), String> {
    if x.iter().any(|d| !d.is_finite()) {
        return Err("the Newton step is not finite (zero pivot)".into());
    }
    let (sym, val) = jac.parts();
    let mut r: Vec<f64> = f.to_vec();
    let mut row_abs = vec![0.0f64; f.len()];
    for (c, &xc) in x.iter().enumerate() {
        let (a, b) = (sym.col_ptr()[c], sym.col_ptr()[c + 1]);
        for (&row, &v) in sym.row_idx()[a..b].iter().zip(&val[a..b]) {
            r[row] += v * xc;
            row_abs[row] += (v * xc).abs();
        }
    }
    let scale = f
        .iter()
        .zip(&row_abs)
        .map(|(fi, ra)| fi.abs() + ra)
        .fold(0.0, f64::max);
    let res = r.iter().fold(0.0f64, |m, ri| m.max(ri.abs()));
    if res > 1e-8 * scale.max(f64::MIN_POSITIVE) {
        return Err(format!(
            "the linear solve is inaccurate (residual {res:.3e} against scale {scale:.3e})"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_solve_rejects_a_singular_system() {
        // J = [[1, 1], [1, 1]] is singular: faer's LU produces a zero pivot.
        let sym = SymbolicSparseColMat::new_checked(2, 2, vec![0, 2, 4], None, vec![0, 1, 0, 1]);
        let vals = vec![1.0, 1.0, 1.0, 1.0];
        let jac = SparseColMatRef::new(sym.as_ref(), &vals);
        let slu = SymbolicLu::try_new(sym.as_ref()).unwrap();
        let f = [1.0, 2.0];
        let mut x = vec![-1.0, -2.0];
        match Lu::try_new_with_symbolic(slu, jac) {
            Err(_) => {} // also acceptable: reported as singular by the caller
            Ok(lu) => {
                lu.solve_in_place(MatMut::from_column_major_slice_mut(&mut x, 2, 1));
                assert!(check_solve(jac, &x, &f).is_err());
            }
        }
        // A regular system passes.
        let vals = vec![2.0, 1.0, 1.0, 3.0];
        let jac = SparseColMatRef::new(sym.as_ref(), &vals);
        let x = [-0.2, -0.6]; // solves J x = −f
        assert!(check_solve(jac, &x, &f).is_ok());
    }
}
