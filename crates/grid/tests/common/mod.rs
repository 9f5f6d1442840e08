//! Helpers shared by the integration tests: data paths and an independent dense
//! implementation of the network equations used as a second route.
#![allow(dead_code)]

use std::path::PathBuf;

use excite_grid::{Complex64, DMatrix, Network};

pub fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

/// The project's own copy of the 39-bus case.
pub fn case39_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39/case39.m")
}

pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/grid")
        .join(name)
}

pub fn case39() -> Network {
    Network::from_matpower_file(&case39_path()).expect("case39.m parses")
}

/// x'd (pu on 100 MVA) per generator bus, from the project's `designs/ieee39/machines.csv`.
pub fn case39_x_d_prime(net: &Network) -> Vec<f64> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39/machines.csv");
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (bus_c, xdp_c) = (col("bus"), col("xd_p"));
    let rows: Vec<(u32, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[bus_c].parse().unwrap(), f[xdp_c].parse().unwrap())
        })
        .collect();
    net.gens
        .iter()
        .filter(|g| g.in_service)
        .map(|g| rows.iter().find(|r| r.0 == g.bus).unwrap().1)
        .collect()
}

/// A two-terminal π element between dense nodes: series r + jx, total charging b, ideal
/// transformer ratio·e^{j·shift} at the `f` end.
#[derive(Clone, Copy, Debug)]
pub struct Element {
    pub f: usize,
    pub t: usize,
    pub r: f64,
    pub x: f64,
    pub b: f64,
    pub ratio: f64,
    pub shift_deg: f64,
}

/// Dense nodal admittance matrix derived from the circuit: an ideal transformer
/// V_f' = V_f/t at the from end, then the π line (charging b/2 at V_f' and at V_t).
/// Line-side current I' = (V_f' − V_t)·y_s + j(b/2)·V_f'; power through the ideal
/// transformer is conserved, V_f·conj(I_f) = V_f'·conj(I'), so I_f = I'/conj(t); at the to
/// end I_t = (V_t − V_f')·y_s + j(b/2)·V_t.
pub fn dense_nodal(n: usize, elements: &[Element]) -> DMatrix<Complex64> {
    let mut y = DMatrix::from_element(n, n, c(0.0, 0.0));
    for e in elements {
        let ys = c(e.r, e.x).inv();
        let t = Complex64::from_polar(e.ratio, e.shift_deg.to_radians());
        let half = c(0.0, e.b / 2.0);
        y[(e.f, e.f)] += (ys + half) / (t * t.conj());
        y[(e.f, e.t)] += -ys / t.conj();
        y[(e.t, e.f)] += -ys / t;
        y[(e.t, e.t)] += ys + half;
    }
    y
}

/// The branches of `net` in service as elements on dense bus indices.
pub fn branch_elements(net: &Network, on: &[bool]) -> Vec<Element> {
    net.branches
        .iter()
        .zip(on)
        .filter(|(_, on)| **on)
        .map(|(br, _)| Element {
            f: net.bus_index(br.from).unwrap(),
            t: net.bus_index(br.to).unwrap(),
            r: br.r,
            x: br.x,
            b: br.b,
            ratio: br.ratio,
            shift_deg: br.angle_deg,
        })
        .collect()
}

/// Dense Y-bus of `net` (its own statuses) including bus shunts.
pub fn dense_ybus(net: &Network) -> DMatrix<Complex64> {
    let on: Vec<bool> = net.branches.iter().map(|b| b.in_service).collect();
    let mut y = dense_nodal(net.buses.len(), &branch_elements(net, &on));
    for (i, b) in net.buses.iter().enumerate() {
        y[(i, i)] += c(b.gs, b.bs) / net.base_mva;
    }
    y
}

/// Bus injections S = V·conj(Y V), pu.
pub fn injections(y: &DMatrix<Complex64>, v: &[Complex64]) -> Vec<Complex64> {
    (0..v.len())
        .map(|i| {
            let cur: Complex64 = (0..v.len()).map(|k| y[(i, k)] * v[k]).sum();
            v[i] * cur.conj()
        })
        .collect()
}

pub fn max_abs_diff(a: &[Complex64], b: &[Complex64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
}

pub fn mat_vec(m: &DMatrix<Complex64>, x: &[Complex64]) -> Vec<Complex64> {
    (0..m.nrows())
        .map(|r| (0..m.ncols()).map(|k| m[(r, k)] * x[k]).sum())
        .collect()
}
