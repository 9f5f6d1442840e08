//! Bus admittance matrix (MATPOWER `makeYbus`) and network topology helpers.

use num_complex::Complex64;

use crate::Network;
use crate::network::BranchAdmittance;

/// Square sparse complex matrix in compressed-row form with every diagonal entry stored.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CsrMatrix {
    pub(crate) n: usize,
    pub(crate) row_ptr: Vec<usize>,
    pub(crate) col: Vec<usize>,
    pub(crate) val: Vec<Complex64>,
    /// Position of entry (i, i) in `col`/`val`.
    pub(crate) diag: Vec<usize>,
}

impl CsrMatrix {
    /// Assemble from (row, col, value) triplets; duplicates are summed; diagonals are
    /// always present (possibly zero).
    pub(crate) fn from_triplets(n: usize, mut t: Vec<(usize, usize, Complex64)>) -> Self {
        t.extend((0..n).map(|i| (i, i, Complex64::new(0.0, 0.0))));
        t.sort_unstable_by_key(|&(r, c, _)| (r, c));
        let mut row_ptr = vec![0usize; n + 1];
        let mut col = Vec::with_capacity(t.len());
        let mut val: Vec<Complex64> = Vec::with_capacity(t.len());
        let mut diag = vec![0usize; n];
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in t {
            if last == Some((r, c)) {
                *val.last_mut().expect("non-empty") += v;
                continue;
            }
            last = Some((r, c));
            if r == c {
                diag[r] = col.len();
            }
            col.push(c);
            val.push(v);
            row_ptr[r + 1] = col.len();
        }
        for r in 0..n {
            row_ptr[r + 1] = row_ptr[r + 1].max(row_ptr[r]);
        }
        CsrMatrix {
            n,
            row_ptr,
            col,
            val,
            diag,
        }
    }

    /// `out = self · v`.
    pub(crate) fn mul_vec(&self, v: &[Complex64], out: &mut [Complex64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.n) {
            let mut s = Complex64::new(0.0, 0.0);
            for p in self.row_ptr[i]..self.row_ptr[i + 1] {
                s += self.val[p] * v[self.col[p]];
            }
            *o = s;
        }
    }
}

/// Stamp the π model of one branch between dense nodes `f` and `t`.
pub(crate) fn stamp_branch(
    t: &mut Vec<(usize, usize, Complex64)>,
    f: usize,
    to: usize,
    y: BranchAdmittance,
) {
    t.push((f, f, y.yff));
    t.push((f, to, y.yft));
    t.push((to, f, y.ytf));
    t.push((to, to, y.ytt));
}

/// Y-bus triplets of the in-service branches (`branch_on`) and the bus shunts, pu:
/// `Y = Cfᵀ(Yff Cf + Yft Ct) + Ctᵀ(Ytf Cf + Ytt Ct) + diag((Gs + jBs)/baseMVA)`.
pub(crate) fn ybus_triplets(net: &Network, branch_on: &[bool]) -> Vec<(usize, usize, Complex64)> {
    let mut t = Vec::with_capacity(4 * net.branches.len() + net.buses.len());
    for (br, &on) in net.branches.iter().zip(branch_on) {
        if !on {
            continue;
        }
        let f = net.bus_index(br.from).expect("validated branch");
        let to = net.bus_index(br.to).expect("validated branch");
        stamp_branch(&mut t, f, to, br.admittance());
    }
    for (i, bus) in net.buses.iter().enumerate() {
        if bus.gs != 0.0 || bus.bs != 0.0 {
            t.push((i, i, Complex64::new(bus.gs, bus.bs) / net.base_mva));
        }
    }
    t
}

/// Y-bus of the network with its own branch statuses.
pub(crate) fn ybus(net: &Network) -> CsrMatrix {
    let on: Vec<bool> = net.branches.iter().map(|b| b.in_service).collect();
    CsrMatrix::from_triplets(net.buses.len(), ybus_triplets(net, &on))
}

/// Connected components of an undirected graph on `n` nodes: component label per node,
/// labels numbered in order of their smallest node.
pub(crate) fn components(n: usize, edges: &[(usize, usize)]) -> Vec<usize> {
    let mut adj_ptr = vec![0usize; n + 1];
    for &(a, b) in edges {
        adj_ptr[a + 1] += 1;
        adj_ptr[b + 1] += 1;
    }
    for i in 0..n {
        adj_ptr[i + 1] += adj_ptr[i];
    }
    let mut fill = adj_ptr.clone();
    let mut adj = vec![0usize; adj_ptr[n]];
    for &(a, b) in edges {
        adj[fill[a]] = b;
        fill[a] += 1;
        adj[fill[b]] = a;
        fill[b] += 1;
    }
    let mut label = vec![usize::MAX; n];
    let mut next = 0;
    let mut stack = Vec::new();
    for s in 0..n {
        if label[s] != usize::MAX {
            continue;
        }
        label[s] = next;
        stack.push(s);
        while let Some(u) = stack.pop() {
            for &w in &adj[adj_ptr[u]..adj_ptr[u + 1]] {
                if label[w] == usize::MAX {
                    label[w] = next;
                    stack.push(w);
                }
            }
        }
        next += 1;
    }
    label
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_are_merged_and_diagonals_kept() {
        let c = |x: f64| Complex64::new(x, 0.0);
        let m = CsrMatrix::from_triplets(3, vec![(0, 1, c(2.0)), (0, 1, c(3.0)), (2, 0, c(1.0))]);
        assert_eq!(m.row_ptr, vec![0, 2, 3, 5]);
        assert_eq!(m.col, vec![0, 1, 1, 0, 2]);
        assert_eq!(m.val[1], c(5.0));
        assert_eq!(m.diag, vec![0, 2, 4]);
        let mut out = vec![c(0.0); 3];
        m.mul_vec(&[c(1.0), c(1.0), c(1.0)], &mut out);
        assert_eq!(out, vec![c(5.0), c(0.0), c(1.0)]);
    }

    #[test]
    fn components_are_labelled() {
        assert_eq!(components(5, &[(0, 2), (3, 4)]), vec![0, 1, 0, 2, 2]);
    }
}
