//! Network reduction to the generator internal nodes, and network events.
//!
//! Model (classical interface, x'q = x'd, stator resistance neglected): every in-service
//! generator g is a Norton source — its internal EMF `E'_g` behind the admittance
//! `y_g = 1/(j·x'_g)` to its terminal bus. Loads are constant admittances at the
//! power-flow voltages, `y_L = (Pd − jQd)/(baseMVA·|V|²)`; bus shunts Gs/Bs stay in
//! Y-bus. With `E'` as sources, the node equations of the augmented network are
//!
//! ```text
//! I_g = y_g (E'_g − V_bus(g))                     (generator current out of node g)
//! Y_bb V = Y_bg E'     with Y_bb = Ybus + diag(y_L) + Σ_g y_g e_bus(g) e_bus(g)ᵀ
//! ```
//!
//! so `V = M E'` with `M = Y_bb⁻¹ Y_bg` (the `v_map`) and the Kron-reduced admittance is
//! `Y_red = diag(y_g) − diag(y_g) M_gen`, i.e. `I = Y_red E'`, where `M_gen` holds the rows
//! of `M` at the generator buses.
//!
//! Events (combined freely in one slice, one [`ReducedNetwork`] per disturbance phase):
//! - [`Disturbance::BusFault`]: a three-phase fault through `z` at a bus. A bolted fault
//!   (`z = 0`) grounds the bus: it is eliminated with V = 0 exactly (no large admittance).
//! - [`Disturbance::LineFault`]: the line is split at `fraction` of its length from the
//!   `from` end named in the disturbance into two π sections (r·f, x·f, b·f and
//!   r(1−f), x(1−f), b(1−f)) with the fault at the new node. A tapped branch keeps its
//!   transformer (tap ratio and phase shift) at its own from terminal, i.e. in the section
//!   adjacent to `Branch::from`.
//! - [`Disturbance::BranchOpen`]: the branch is out of service for this phase; reclosing
//!   is the next phase built without it.
//! - [`Disturbance::Shunt`]: an admittance added to the bus's diagonal (a load step).
//! - [`Disturbance::GeneratorTrip`]: a generator disconnected (no source admittance, no
//!   injection).
//!
//! Any phase whose topology leaves a bus without a path to the main island (the largest
//! connected part) is reported as [`GridError::Islanded`]. Faults do not change the
//! topology (a bolted fault grounds a node but disconnects nothing).
//!
//! Linear algebra: `Y_bb` is factorised with faer's sparse LU (complex), so the reduction
//! scales to networks of thousands of buses; `Y_red` and `v_map` are small dense nalgebra
//! matrices (n_gen columns).

use faer::Mat;
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::network::BranchAdmittance;
use crate::powerflow::check_islands;
use crate::ybus::{components, stamp_branch, ybus_triplets};
use crate::{GridError, Network, PowerFlowSolution};

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

/// A change of the network (disturbance phase): combine several in one slice.
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance {
    /// Three-phase fault at `bus` through impedance `z` (pu; 0 = bolted).
    BusFault { bus: u32, z: Complex64 },
    /// Three-phase fault on the branch `from`–`to` at `fraction` ∈ (0, 1) of its length
    /// measured from `from`, through impedance `z` (pu; 0 = bolted).
    LineFault {
        from: u32,
        to: u32,
        fraction: f64,
        z: Complex64,
    },
    /// The branch `from`–`to` (either orientation) is open.
    BranchOpen { from: u32, to: u32 },
    /// A shunt admittance `y` [pu] added at `bus` (a load step as constant impedance:
    /// y = (ΔP − jΔQ)/|V0|²); it combines with anything else at the bus.
    Shunt { bus: u32, y: Complex64 },
    /// The generator `net.gens[generator]` is disconnected: its source admittance leaves its
    /// terminal bus and it injects nothing (its column of Y_red and of the voltage map is
    /// zero).
    GeneratorTrip { generator: usize },
}

/// A line split by a [`Disturbance::LineFault`] in one phase.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitBranch {
    /// Index into `net.branches`.
    pub branch: usize,
    /// Position of the fault from the branch's own `from` terminal, in (0, 1).
    pub fraction: f64,
    /// Map from the internal EMFs to the fault-point voltage (`n_g` entries); all zero for
    /// a bolted fault.
    pub v_map: Vec<Complex64>,
}

/// The node equations of one disturbance phase ([`NetworkReduction::phase_network`]):
/// `Y V = I_src` over the unknown nodes, with `I_src,g = y_g·E'_g` injected at generator
/// g's terminal node. Nodes: the buses in `net.buses` order, then one fault node per split
/// line; a node grounded by a bolted fault is not an unknown (V = 0).
#[derive(Debug, Clone)]
pub struct PhaseNetwork {
    /// Number of buses (the first nodes).
    pub n_bus: usize,
    /// Number of unknown nodes.
    pub n_unknown: usize,
    /// The admittance matrix of the unknown nodes, pu (duplicates add up).
    pub triplets: Vec<Triplet<usize, usize, Complex64>>,
    /// Per node: its unknown index (None: grounded by a bolted fault).
    pub unknown: Vec<Option<usize>>,
    /// Source admittance `1/(j x')` per reduced generator (already in `triplets`).
    pub y_gen: Vec<Complex64>,
    /// Dense terminal-bus index per reduced generator.
    pub gen_bus: Vec<usize>,
    /// Status of every branch of `net.branches` in this phase.
    pub branch_in_service: Vec<bool>,
    /// Lines split by a fault: (index into `net.branches`, fraction from its own from end).
    pub splits: Vec<(usize, f64)>,
    /// The phase in words (for messages).
    pub context: String,
}

/// Reduced network seen by the generator internal EMFs (Norton sources behind j·x'd).
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedNetwork {
    /// `I = Y_red · E'`: n_g × n_g, in-service generators in `net.gens` order, pu.
    pub y_red: DMatrix<Complex64>,
    /// `V_bus = v_map · E'`: n_bus × n_g (rows in `net.buses` order).
    pub v_map: DMatrix<Complex64>,
    /// Status of every branch of `net.branches` in this phase.
    pub branch_in_service: Vec<bool>,
    /// Lines split by a fault in this phase.
    pub split_branches: Vec<SplitBranch>,
}

impl ReducedNetwork {
    /// Generator currents `I = Y_red E'` (pu, out of the internal nodes), no allocation.
    pub fn gen_currents(&self, e: &[Complex64], out: &mut [Complex64]) {
        mat_vec(&self.y_red, e, out);
    }

    /// Bus voltages `V = v_map E'` (pu), no allocation.
    pub fn bus_voltages(&self, e: &[Complex64], out: &mut [Complex64]) {
        mat_vec(&self.v_map, e, out);
    }

    /// Complex power into every branch at its from and to terminals (pu) for internal
    /// EMFs `e`: `(0, 0)` for an open branch; for a split line, the flows at its two
    /// terminals (their sum then includes the power into the fault).
    pub fn branch_flows(&self, net: &Network, e: &[Complex64]) -> Vec<(Complex64, Complex64)> {
        let mut v = vec![ZERO; self.v_map.nrows()];
        self.bus_voltages(e, &mut v);
        let mut out = Vec::with_capacity(net.branches.len());
        for (k, br) in net.branches.iter().enumerate() {
            if !self.branch_in_service[k] {
                out.push((ZERO, ZERO));
                continue;
            }
            let vf = v[net.bus_index(br.from).expect("validated")];
            let vt = v[net.bus_index(br.to).expect("validated")];
            if let Some(s) = self.split_branches.iter().find(|s| s.branch == k) {
                let vn: Complex64 = s.v_map.iter().zip(e).map(|(m, e)| m * e).sum();
                let (a, b) = split_sections(br, s.fraction);
                let sf = vf * (a.yff * vf + a.yft * vn).conj();
                let st = vt * (b.ytf * vn + b.ytt * vt).conj();
                out.push((sf, st));
            } else {
                let y = br.admittance();
                out.push((
                    vf * (y.yff * vf + y.yft * vt).conj(),
                    vt * (y.ytf * vf + y.ytt * vt).conj(),
                ));
            }
        }
        out
    }
}

fn mat_vec(m: &DMatrix<Complex64>, x: &[Complex64], out: &mut [Complex64]) {
    assert_eq!(
        m.ncols(),
        x.len(),
        "vector length must equal the number of generators"
    );
    assert_eq!(m.nrows(), out.len(), "output length mismatch");
    for (r, o) in out.iter_mut().enumerate() {
        let mut s = ZERO;
        for (c, xc) in x.iter().enumerate() {
            s += m[(r, c)] * xc;
        }
        *o = s;
    }
}

/// The two π sections of a branch split at `f` from its from terminal: the first keeps the
/// branch's transformer, the second is a plain line.
fn split_sections(br: &crate::Branch, f: f64) -> (BranchAdmittance, BranchAdmittance) {
    (
        BranchAdmittance::new(br.r * f, br.x * f, br.b * f, br.ratio, br.angle_deg),
        BranchAdmittance::new(
            br.r * (1.0 - f),
            br.x * (1.0 - f),
            br.b * (1.0 - f),
            1.0,
            0.0,
        ),
    )
}

/// Built once from the power flow: load admittances and generator reactances; then one
/// [`ReducedNetwork`] per disturbance phase.
#[derive(Debug, Clone)]
pub struct NetworkReduction {
    net: Network,
    /// Constant-impedance load per bus, pu.
    y_load: Vec<Complex64>,
    /// Indices into `net.gens` of the in-service generators (the reduced order).
    gens: Vec<usize>,
    /// Dense terminal-bus index per reduced generator.
    gen_bus: Vec<usize>,
    /// `1/(j x')` per reduced generator.
    y_gen: Vec<Complex64>,
    /// Power-flow terminal current per reduced generator, pu.
    i_pf: Vec<Complex64>,
    /// `E' = V + j x' I` at the power flow.
    e_pf: Vec<Complex64>,
}

fn invalid(
    field: impl Into<String>,
    value: impl ToString,
    message: impl Into<String>,
) -> GridError {
    GridError::InvalidArgument {
        field: field.into(),
        value: value.to_string(),
        message: message.into(),
    }
}

impl NetworkReduction {
    /// `x_internal`: the reactance x'd behind which each in-service generator's EMF sits,
    /// pu on the system base, one per in-service generator in `net.gens` order.
    pub fn new(
        net: &Network,
        pf: &PowerFlowSolution,
        x_internal: &[f64],
    ) -> Result<Self, GridError> {
        net.validate()?;
        let n = net.buses.len();
        if !pf.converged || pf.vm.len() != n || pf.va.len() != n || pf.pg.len() != net.gens.len() {
            return Err(invalid(
                "power-flow solution",
                format!("{} buses / {} generators", pf.vm.len(), pf.pg.len()),
                format!(
                    "must be a converged solution of network `{}` ({n} buses, {} generators)",
                    net.name,
                    net.gens.len()
                ),
            ));
        }
        let gens: Vec<usize> = (0..net.gens.len())
            .filter(|&g| net.gens[g].in_service)
            .collect();
        if x_internal.len() != gens.len() {
            return Err(invalid(
                "x_internal",
                format!("{} values", x_internal.len()),
                format!(
                    "one reactance per in-service generator is required ({})",
                    gens.len()
                ),
            ));
        }
        let v = pf.v();
        let y_load = net
            .buses
            .iter()
            .enumerate()
            .map(|(i, b)| {
                // Constant power and constant current as the admittance that draws the
                // same power at the power-flow voltage: y = conj(S(V))/|V|².
                let vm = pf.vm[i];
                (Complex64::new(b.pd, -b.qd) / (vm * vm) + Complex64::new(b.pi, -b.qi) / vm)
                    / net.base_mva
            })
            .collect();
        let mut gen_bus = Vec::with_capacity(gens.len());
        let mut y_gen = Vec::with_capacity(gens.len());
        let mut i_pf = Vec::with_capacity(gens.len());
        let mut e_pf = Vec::with_capacity(gens.len());
        for (k, &g) in gens.iter().enumerate() {
            let x = x_internal[k];
            let gen_ = &net.gens[g];
            if !(x.is_finite() && x > 0.0) {
                return Err(invalid(
                    format!("x_internal[{k}] (generator {} at bus {})", g + 1, gen_.bus),
                    x,
                    "the internal reactance x'd must be a positive number of pu",
                ));
            }
            let b = net.bus_index(gen_.bus).expect("validated generator");
            let i = (Complex64::new(pf.pg[g], pf.qg[g]) / v[b]).conj();
            gen_bus.push(b);
            y_gen.push(Complex64::new(0.0, -1.0 / x));
            i_pf.push(i);
            e_pf.push(v[b] + Complex64::new(0.0, x) * i);
        }
        Ok(NetworkReduction {
            net: net.clone(),
            y_load,
            gens,
            gen_bus,
            y_gen,
            i_pf,
            e_pf,
        })
    }

    /// Indices into `net.gens` of the generators of the reduced network, in order.
    pub fn gen_indices(&self) -> &[usize] {
        &self.gens
    }

    /// Constant-impedance load admittance per bus, pu.
    pub fn load_admittances(&self) -> &[Complex64] {
        &self.y_load
    }

    /// Generator terminal currents at the power flow, `I = conj(S_g / V)`, pu.
    pub fn gen_currents_at_power_flow(&self) -> &[Complex64] {
        &self.i_pf
    }

    /// Internal EMFs at the power flow, `E' = V + j x' I`, pu (network frame).
    pub fn e_prime_at_power_flow(&self) -> &[Complex64] {
        &self.e_pf
    }

    /// The node equations of one disturbance phase (`&[]`: the pre-fault / reclosed
    /// network) before any reduction: the admittance matrix of the unknown nodes with the
    /// constant-impedance loads, the generators' source admittances, shunts and fault
    /// admittances, and where each bus, fault node and generator sits in it. Both network
    /// formulations start here: [`Self::reduce`] eliminates every node, the algebraic
    /// formulation (`excite-sim`) keeps them as unknowns.
    pub fn phase_network(&self, disturbances: &[Disturbance]) -> Result<PhaseNetwork, GridError> {
        let net = &self.net;
        let n = net.buses.len();
        let mut branch_on: Vec<bool> = net.branches.iter().map(|b| b.in_service).collect();

        // Openings first, so that a fault on an opened branch is caught.
        for d in disturbances {
            if let Disturbance::BranchOpen { from, to } = *d {
                let k = self.find_branch(from, to, "branch opening")?;
                if !branch_on[k] {
                    return Err(self.branch_err(
                        from,
                        to,
                        "branch opening",
                        "the branch is already out of service",
                    ));
                }
                branch_on[k] = false;
            }
        }
        // Faults: (node, fault admittance or None for bolted).
        let mut faults: Vec<(usize, Option<Complex64>)> = Vec::new();
        let mut splits: Vec<(usize, f64)> = Vec::new();
        let mut shunts: Vec<(usize, Complex64)> = Vec::new();
        let mut y_gen = self.y_gen.clone();
        for d in disturbances {
            match *d {
                Disturbance::BranchOpen { .. } => {}
                Disturbance::GeneratorTrip { generator } => {
                    let Some(k) = self.gens.iter().position(|&g| g == generator) else {
                        return Err(invalid(
                            "generator trip",
                            generator + 1,
                            "no such in-service generator (1-based row of the generator table)",
                        ));
                    };
                    if y_gen[k] == ZERO {
                        return Err(invalid(
                            "generator trip",
                            generator + 1,
                            "the generator is tripped twice in one phase",
                        ));
                    }
                    y_gen[k] = ZERO;
                }
                Disturbance::Shunt { bus, y } => {
                    let i = net.bus_index(bus).ok_or_else(|| GridError::NoSuchBus {
                        network: net.name.clone(),
                        bus,
                        context: "shunt".into(),
                    })?;
                    if !(y.re.is_finite() && y.im.is_finite()) {
                        return Err(invalid("shunt admittance at bus", bus, "must be finite"));
                    }
                    shunts.push((i, y));
                }
                Disturbance::BusFault { bus, z } => {
                    let i = net.bus_index(bus).ok_or_else(|| GridError::NoSuchBus {
                        network: net.name.clone(),
                        bus,
                        context: "bus fault".into(),
                    })?;
                    let y = fault_admittance(z, &format!("fault impedance at bus {bus}"))?;
                    if faults.iter().any(|&(node, _)| node == i) {
                        return Err(invalid(
                            "bus fault",
                            bus,
                            "two faults at the same bus in one phase",
                        ));
                    }
                    faults.push((i, y));
                }
                Disturbance::LineFault {
                    from,
                    to,
                    fraction,
                    z,
                } => {
                    if !(fraction.is_finite() && fraction > 0.0 && fraction < 1.0) {
                        return Err(invalid(
                            format!("line fault {from}-{to} fraction"),
                            fraction,
                            "must lie strictly inside (0, 1); use a bus fault at a line end",
                        ));
                    }
                    let k = self.find_branch(from, to, "line fault")?;
                    if !branch_on[k] {
                        return Err(self.branch_err(
                            from,
                            to,
                            "line fault",
                            "the branch is out of service in this phase",
                        ));
                    }
                    if splits.iter().any(|&(b, _)| b == k) {
                        return Err(self.branch_err(
                            from,
                            to,
                            "line fault",
                            "two faults on the same line in one phase",
                        ));
                    }
                    let y = fault_admittance(z, &format!("fault impedance on line {from}-{to}"))?;
                    let f = if net.branches[k].from == from {
                        fraction
                    } else {
                        1.0 - fraction
                    };
                    faults.push((n + splits.len(), y));
                    splits.push((k, f));
                }
            }
        }
        let n_nodes = n + splits.len();

        // Topology of this phase.
        let mut edges = Vec::with_capacity(net.branches.len() + splits.len());
        for (k, br) in net.branches.iter().enumerate() {
            if !branch_on[k] {
                continue;
            }
            let f = net.bus_index(br.from).expect("validated");
            let t = net.bus_index(br.to).expect("validated");
            match splits.iter().position(|&(b, _)| b == k) {
                Some(s) => {
                    edges.push((f, n + s));
                    edges.push((n + s, t));
                }
                None => edges.push((f, t)),
            }
        }
        let labels = components(n_nodes, &edges);
        let mut size = vec![0usize; n_nodes];
        for &l in &labels[..n] {
            size[l] += 1;
        }
        let main_label = (0..n_nodes)
            .max_by_key(|&l| (size[l], usize::MAX - l))
            .unwrap_or(0);
        let main_bus = labels[..n]
            .iter()
            .position(|&l| l == main_label)
            .unwrap_or(0);
        check_islands(net, &labels, main_bus, &phase_context(net, disturbances))?;

        // Admittance matrix of all nodes.
        let mut plain_on = branch_on.clone();
        for &(k, _) in &splits {
            plain_on[k] = false;
        }
        let mut t = ybus_triplets(net, &plain_on);
        for (s, &(k, f)) in splits.iter().enumerate() {
            let br = &net.branches[k];
            let (a, b) = split_sections(br, f);
            let bf = net.bus_index(br.from).expect("validated");
            let bt = net.bus_index(br.to).expect("validated");
            stamp_branch(&mut t, bf, n + s, a);
            stamp_branch(&mut t, n + s, bt, b);
        }
        for (i, &yl) in self.y_load.iter().enumerate() {
            if yl != ZERO {
                t.push((i, i, yl));
            }
        }
        for (k, &b) in self.gen_bus.iter().enumerate() {
            if y_gen[k] != ZERO {
                t.push((b, b, y_gen[k]));
            }
        }
        for &(i, y) in &shunts {
            t.push((i, i, y));
        }
        let mut grounded = vec![false; n_nodes];
        for &(node, y) in &faults {
            match y {
                Some(y) => t.push((node, node, y)),
                None => grounded[node] = true,
            }
        }

        // Unknown (non-grounded) nodes.
        let mut unknown = vec![None; n_nodes];
        let mut nu = 0;
        for i in 0..n_nodes {
            if !grounded[i] {
                unknown[i] = Some(nu);
                nu += 1;
            }
        }
        let triplets: Vec<Triplet<usize, usize, Complex64>> = t
            .iter()
            .filter_map(|&(r, c, v)| Some(Triplet::new(unknown[r]?, unknown[c]?, v)))
            .collect();
        Ok(PhaseNetwork {
            n_bus: n,
            n_unknown: nu,
            triplets,
            unknown,
            y_gen,
            gen_bus: self.gen_bus.clone(),
            branch_in_service: branch_on,
            splits,
            context: phase_context(net, disturbances),
        })
    }

    /// Reduced network for one disturbance phase (`&[]`: the pre-fault / reclosed network).
    pub fn reduce(&self, disturbances: &[Disturbance]) -> Result<ReducedNetwork, GridError> {
        let PhaseNetwork {
            n_bus: n,
            n_unknown: nu,
            triplets,
            unknown,
            branch_in_service: branch_on,
            splits,
            context,
            y_gen,
            ..
        } = self.phase_network(disturbances)?;
        let ng = self.gens.len();
        let grounded: Vec<bool> = unknown.iter().map(|u| u.is_none()).collect();
        let unknown: Vec<usize> = unknown.iter().map(|u| u.unwrap_or(usize::MAX)).collect();
        let singular = |message: String| GridError::Singular {
            context: context.clone(),
            message,
        };
        // Solve Y_uu X = Y_ug (right-hand side y_g at each generator's terminal node).
        let mut x = Mat::<Complex64>::zeros(nu, ng);
        for (k, &b) in self.gen_bus.iter().enumerate() {
            if !grounded[b] {
                x[(unknown[b], k)] = y_gen[k];
            }
        }
        if nu > 0 {
            let y_uu = SparseColMat::<usize, Complex64>::try_new_from_triplets(nu, nu, &triplets)
                .map_err(|e| singular(format!("cannot assemble the matrix ({e:?})")))?;
            let lu = y_uu
                .sp_lu()
                .map_err(|e| singular(format!("LU factorisation failed ({e:?})")))?;
            lu.solve_in_place(x.as_mut());
            // Accuracy check: every entry finite, and the residual of one weighted
            // combination of the columns, Y_uu·(X w) − B w with w_k = 1 + k/n_g (the solve is
            // linear, so an inaccurate column shows up in it), in |·|₁ norms. A zero pivot
            // shows up as a non-finite or inaccurate solution. Column k of B holds y_k at
            // the generator's terminal node.
            let l1 = |z: Complex64| z.re.abs() + z.im.abs();
            let weight = |k: usize| 1.0 + k as f64 / ng as f64;
            let mut finite = true;
            let mut xw = vec![ZERO; nu];
            let mut r = vec![ZERO; nu];
            for (k, &b) in self.gen_bus.iter().enumerate() {
                if !grounded[b] {
                    r[unknown[b]] += y_gen[k] * weight(k);
                }
            }
            for k in 0..ng {
                let (w, xk) = (weight(k), x.col_as_slice(k));
                finite &= xk.iter().all(|z| z.re.is_finite() && z.im.is_finite());
                for (a, &xi) in xw.iter_mut().zip(xk) {
                    *a += xi * w;
                }
            }
            let mut scale = r.iter().fold(1.0f64, |m, &z| m.max(l1(z)));
            for tr in &triplets {
                let v = tr.val * xw[tr.col];
                r[tr.row] -= v;
                scale = scale.max(l1(v));
            }
            let worst = r.iter().fold(0.0f64, |m, &z| m.max(l1(z)));
            if !finite || !worst.is_finite() || worst > 1e-9 * scale {
                return Err(singular(format!(
                    "the node-voltage solve failed (residual {worst:.3e}); a part of the \
                     network may have no path to ground"
                )));
            }
        }

        let node_map = |node: usize, k: usize| {
            if grounded[node] {
                ZERO
            } else {
                x[(unknown[node], k)]
            }
        };
        let v_map = DMatrix::from_fn(n, ng, &node_map);
        let y_red = DMatrix::from_fn(ng, ng, |g, k| {
            let direct = if g == k { y_gen[g] } else { ZERO };
            direct - y_gen[g] * v_map[(self.gen_bus[g], k)]
        });
        let split_branches = splits
            .iter()
            .enumerate()
            .map(|(s, &(k, f))| SplitBranch {
                branch: k,
                fraction: f,
                v_map: (0..ng).map(|g| node_map(n + s, g)).collect(),
            })
            .collect();
        Ok(ReducedNetwork {
            y_red,
            v_map,
            branch_in_service: branch_on,
            split_branches,
        })
    }

    fn branch_err(&self, from: u32, to: u32, context: &str, message: &str) -> GridError {
        GridError::NoSuchBranch {
            network: self.net.name.clone(),
            from,
            to,
            context: context.into(),
            message: message.into(),
        }
    }

    /// The unique branch joining `from` and `to` (either orientation).
    fn find_branch(&self, from: u32, to: u32, context: &str) -> Result<usize, GridError> {
        let matches: Vec<usize> = (0..self.net.branches.len())
            .filter(|&k| {
                let b = &self.net.branches[k];
                (b.from == from && b.to == to) || (b.from == to && b.to == from)
            })
            .collect();
        match matches.len() {
            1 => Ok(matches[0]),
            0 => Err(self.branch_err(from, to, context, "no such branch")),
            m => Err(self.branch_err(
                from,
                to,
                context,
                &format!("ambiguous: {m} parallel branches join these buses"),
            )),
        }
    }
}

/// `None` for a bolted fault (z = 0), else `Some(1/z)`.
fn fault_admittance(z: Complex64, field: &str) -> Result<Option<Complex64>, GridError> {
    if !(z.re.is_finite() && z.im.is_finite()) || z.re < 0.0 {
        return Err(invalid(
            field,
            z,
            "must be finite with a non-negative resistance (0 = bolted fault)",
        ));
    }
    Ok(if z == ZERO { None } else { Some(z.inv()) })
}

fn phase_context(net: &Network, disturbances: &[Disturbance]) -> String {
    if disturbances.is_empty() {
        return format!("network `{}`", net.name);
    }
    let parts: Vec<String> = disturbances
        .iter()
        .map(|d| match d {
            Disturbance::BusFault { bus, .. } => format!("fault at bus {bus}"),
            Disturbance::LineFault {
                from, to, fraction, ..
            } => format!("fault on line {from}-{to} at {fraction}"),
            Disturbance::BranchOpen { from, to } => format!("branch {from}-{to} open"),
            Disturbance::Shunt { bus, y } => format!("shunt {} + j{} pu at bus {bus}", y.re, y.im),
            Disturbance::GeneratorTrip { generator } => format!(
                "generator {} at bus {} tripped",
                generator + 1,
                net.gens.get(*generator).map_or(0, |g| g.bus)
            ),
        })
        .collect();
    format!("network `{}` with {}", net.name, parts.join(", "))
}
