//! State constraints of the constrained MPC QP: e^{Aτ} and Φ(τ) against quadrature, the
//! predicted state rows against a brute-force integration of the augmented model, the
//! unconstrained limit, the KKT conditions with active state bounds (against rows built
//! here from the definitions), warm start against Clarabel, one-sided and infeasible
//! bounds, and bad settings and bounds.
mod common;

use common::{Rng, Rule, laguerre_closed_form, rel_err};
use excite_design::{
    ConstrainedMpc, DesignError, FallbackReason, LinearModel, MpcDesign, MpcGains, QpMethod,
    QpSettings, QpStatus, Spacing, StateRow, design_mpc,
};
use nalgebra::{DMatrix, DVector};

fn paper_gains() -> MpcGains {
    let model = LinearModel::triple_integrator();
    let d = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    design_mpc(&model, &d).unwrap()
}

/// Two inputs on a plant with real dynamics (3 states, 2 outputs: n + q = 5), different
/// Laguerre bases per input.
fn mimo_gains() -> MpcGains {
    #[rustfmt::skip]
    let am = DMatrix::from_row_slice(3, 3, &[
        -0.5,  1.0,  0.0,
        -1.0, -0.2,  0.3,
         0.0,  0.4, -1.0,
    ]);
    let bm = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 0.5, 0.2, 1.0]);
    let cm = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let model = LinearModel::new(am, bm, cm).unwrap();
    let d =
        MpcDesign::output_weighted(&model, vec![1.2, 2.0], vec![3, 4], 3.5, 1.0, vec![0.5, 1.0]);
    design_mpc(&model, &d).unwrap()
}

/// Φ(τ) = ∫₀^τ e^{A(τ−s)} B L(s)ᵀ ds by composite Gauss–Legendre quadrature, one column
/// block per input, with nalgebra's exponential and the closed-form Laguerre functions.
fn phi_by_quadrature(g: &MpcGains, tau: f64) -> DMatrix<f64> {
    let na = g.a.nrows();
    let mut phi = DMatrix::<f64>::zeros(na, g.n_eta());
    if tau == 0.0 {
        return phi;
    }
    let rule = Rule::new(0.0, tau, (tau * 4.0).ceil() as usize, 16);
    let mut off = 0;
    for (k, basis) in g.bases.iter().enumerate() {
        let bk = g.b.column(k).into_owned();
        let block = rule.integrate(|s| {
            let e = (&g.a * (tau - s)).exp();
            (&e * &bk) * laguerre_closed_form(basis.p, basis.n, s).transpose()
        });
        phi.view_mut((0, off), (na, basis.n)).copy_from(&block);
        off += basis.n;
    }
    phi
}

/// v̇(τ) = L(τ)ᵀη per input, closed form.
fn v_dot(g: &MpcGains, eta: &[f64], tau: f64) -> DVector<f64> {
    let mut out = DVector::<f64>::zeros(g.bases.len());
    let mut off = 0;
    for (k, basis) in g.bases.iter().enumerate() {
        let l = laguerre_closed_form(basis.p, basis.n, tau);
        out[k] = (0..basis.n).map(|i| l[i] * eta[off + i]).sum();
        off += basis.n;
    }
    out
}

/// X(τ_j) of Ẋ = A X + B v̇(τ), X(0) = Z, by the classical Runge–Kutta method with steps of
/// at most `h`, landing on every τ_j.
fn rk4_states(g: &MpcGains, z: &[f64], eta: &[f64], taus: &[f64], h: f64) -> Vec<DVector<f64>> {
    let f = |t: f64, x: &DVector<f64>| -> DVector<f64> { &g.a * x + &g.b * v_dot(g, eta, t) };
    let mut x = DVector::from_column_slice(z);
    let mut t = 0.0;
    let mut out = Vec::new();
    for &tj in taus {
        let steps = ((tj - t) / h).ceil().max(1.0) as usize;
        let dt = (tj - t) / steps as f64;
        for s in 0..steps {
            let t0 = t + s as f64 * dt;
            let k1 = f(t0, &x);
            let k2 = f(t0 + dt / 2.0, &(&x + &k1 * (dt / 2.0)));
            let k3 = f(t0 + dt / 2.0, &(&x + &k2 * (dt / 2.0)));
            let k4 = f(t0 + dt, &(&x + &k3 * dt));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
        t = tj;
        out.push(x.clone());
    }
    out
}

/// The full soft QP of one instant, built here from the definitions in the crate's
/// documented row order: P, q on x = [η; σ_v; (σ_r); (σ_x)], and G x ≤ h.
struct SoftQp {
    p: DMatrix<f64>,
    q: DVector<f64>,
    g: DMatrix<f64>,
    h: DVector<f64>,
}

#[allow(clippy::too_many_arguments)]
fn soft_qp(
    g: &MpcGains,
    settings: &QpSettings,
    z: &[f64],
    v_now: &[f64],
    v_lo: &[f64],
    v_hi: &[f64],
    state_bounds: &[(f64, f64)],
) -> SoftQp {
    let taus = settings.sample_points(g.tp).unwrap();
    let n = g.n_eta();
    let with_rate = settings.rate_bounds.is_some();
    let with_state = !settings.state_rows.is_empty();
    let ns = 1 + usize::from(with_rate) + usize::from(with_state);
    let nx = n + ns;
    // (η coefficients, σ column, h)
    let mut rows: Vec<(DVector<f64>, usize, f64)> = Vec::new();
    let mut off = 0;
    let mut rate_rows = Vec::new();
    for (k, basis) in g.bases.iter().enumerate() {
        let nk = basis.n;
        let ap = basis.ap();
        let l0 = basis.l0();
        let ap_inv = ap.clone().try_inverse().unwrap();
        let embed = |v: &DVector<f64>| {
            let mut e = DVector::<f64>::zeros(n);
            e.rows_mut(off, nk).copy_from(v);
            e
        };
        for &t in &taus {
            let i = &ap_inv * (((&ap * t).exp() - DMatrix::identity(nk, nk)) * &l0);
            rows.push((embed(&i), n, v_hi[k] - v_now[k]));
            rows.push((-embed(&i), n, v_now[k] - v_lo[k]));
        }
        if let Some((lo, hi)) = settings.rate_bounds {
            for t in std::iter::once(0.0).chain(taus.iter().copied()) {
                let l = laguerre_closed_form(basis.p, nk, t);
                rate_rows.push((embed(&l), n + 1, hi));
                rate_rows.push((-embed(&l), n + 1, -lo));
            }
        }
        off += nk;
    }
    rows.extend(rate_rows);
    let zv = DVector::from_column_slice(z);
    let phis: Vec<(DMatrix<f64>, DMatrix<f64>)> = taus
        .iter()
        .map(|&t| ((&g.a * t).exp(), phi_by_quadrature(g, t)))
        .collect();
    for (row, &(lo, hi)) in settings.state_rows.iter().zip(state_bounds) {
        let c = DVector::from_column_slice(&row.c);
        for (e, phi) in &phis {
            let coef = phi.transpose() * &c;
            let free = c.dot(&(e * &zv));
            rows.push((coef.clone(), nx - 1, hi - free));
            rows.push((-coef, nx - 1, free - lo));
        }
    }
    let nh = rows.len();
    let mut gm = DMatrix::<f64>::zeros(nh + ns, nx);
    let mut h = DVector::<f64>::zeros(nh + ns);
    for (r, (coef, col, hr)) in rows.iter().enumerate() {
        gm.view_mut((r, 0), (1, n)).copy_from(&coef.transpose());
        gm[(r, *col)] = -1.0;
        h[r] = *hr;
    }
    for s in 0..ns {
        gm[(nh + s, n + s)] = -1.0;
    }
    let mut p = DMatrix::<f64>::zeros(nx, nx);
    p.view_mut((0, 0), (n, n)).copy_from(&(&g.omega * 2.0));
    let mut q = DVector::<f64>::from_element(nx, settings.slack_weight);
    q.rows_mut(0, n).copy_from(&(&g.psi * &zv * 2.0));
    SoftQp { p, q, g: gm, h }
}

/// KKT residuals of (x, z) for the soft QP: stationarity ‖P x + q + Gᵀ z‖∞ / (1 + ‖q‖∞),
/// primal infeasibility max(G x − h), most negative multiplier, complementarity
/// max |z_r (h_r − G_r x)| / (1 + ‖q‖∞). A row with h = +∞ must have z = 0 (and is left
/// out of the rest).
fn kkt_residuals(qp: &SoftQp, x: &[f64], z: &[f64]) -> [f64; 4] {
    let x = DVector::from_column_slice(x);
    let z = DVector::from_column_slice(z);
    assert_eq!(z.len(), qp.g.nrows(), "one multiplier per row of G");
    let scale = 1.0 + qp.q.amax();
    let stat = (&qp.p * &x + &qp.q + qp.g.transpose() * &z).amax() / scale;
    let gx = &qp.g * &x;
    let (mut infeas, mut dual_neg, mut compl) = (0.0f64, 0.0f64, 0.0f64);
    for r in 0..qp.g.nrows() {
        dual_neg = dual_neg.max(-z[r]);
        if !qp.h[r].is_finite() {
            assert_eq!(z[r], 0.0, "row {r} with an infinite bound has a multiplier");
            continue;
        }
        let resid = qp.h[r] - gx[r];
        infeas = infeas.max(-resid / (1.0 + qp.h[r].abs()));
        compl = compl.max((z[r] * resid).abs() / scale);
    }
    [stat, infeas, dual_neg, compl]
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn phi_and_exponential_match_quadrature() {
    for (label, g) in [("SISO", paper_gains()), ("2 inputs", mimo_gains())] {
        let mut worst = [0.0f64; 2];
        for tau in [1e-3, 0.05, 0.4, 1.0, 1.7, 2.9, g.tp] {
            let (e, phi) = g.state_prediction(tau).unwrap();
            let e_ref = (&g.a * tau).exp();
            let phi_ref = phi_by_quadrature(&g, tau);
            let (ee, ep) = (rel_err(&e, &e_ref), rel_err(&phi, &phi_ref));
            worst = [worst[0].max(ee), worst[1].max(ep)];
            assert!(ee <= 1e-13, "{label}, τ = {tau}: e^(Aτ) error {ee:e}");
            assert!(ep <= 1e-12, "{label}, τ = {tau}: Φ error {ep:e}");
        }
        println!(
            "{label}: worst relative error e^(Aτ) {:e}, Φ(τ) {:e}",
            worst[0], worst[1]
        );
        let (e0, phi0) = g.state_prediction(0.0).unwrap();
        assert_eq!(e0, DMatrix::identity(g.a.nrows(), g.a.nrows()));
        assert!(phi0.iter().all(|&v| v == 0.0));
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                g.state_prediction(bad),
                Err(DesignError::Parameter { .. })
            ));
        }
    }
}

/// The QP's predicted c_iᵀX(tᵢ + τ_j) for its own η against RK4 (step 2·10⁻⁴ s) of the
/// augmented model driven by v̇(τ) = L(τ)ᵀη: uniform and geometric points, SISO and two
/// inputs, unit, mixed and random rows.
#[test]
fn state_rows_match_brute_force_integration() {
    let mut rng = Rng(31);
    let mut worst: f64 = 0.0;
    for (label, g) in [("SISO", paper_gains()), ("2 inputs", mimo_gains())] {
        let na = g.a.nrows();
        let m = g.bases.len();
        let rows = vec![
            StateRow::unit(na, na - 1),
            StateRow::unit(na, 0),
            StateRow::new((0..na).map(|_| rng.uniform()).collect()),
        ];
        for spacing in [Spacing::Uniform, Spacing::Geometric { ratio: 1.4 }] {
            let settings = QpSettings {
                spacing,
                state_rows: rows.clone(),
                ..QpSettings::default()
            };
            let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
            let taus = qp.constraint_points().to_vec();
            assert_eq!(taus, settings.sample_points(g.tp).unwrap());
            for _ in 0..3 {
                let z: Vec<f64> = (0..na).map(|_| rng.uniform()).collect();
                // Tight amplitude limits: a constrained η, not just η*.
                let v_now = vec![0.0; m];
                let out = qp.solve_with_states(
                    &z,
                    &v_now,
                    &vec![-0.05; m],
                    &vec![0.05; m],
                    &vec![(f64::NEG_INFINITY, f64::INFINITY); rows.len()],
                );
                assert_eq!(out.status, QpStatus::Solved, "{label}");
                let eta = out.eta.to_vec();
                let xs = rk4_states(&g, &z, &eta, &taus, 2e-4);
                for (i, row) in rows.iter().enumerate() {
                    let now: f64 = row.c.iter().zip(&z).map(|(c, x)| c * x).sum();
                    assert_eq!(qp.predicted_state_row(i, 0), Some(now));
                    let scale = xs
                        .iter()
                        .map(|x| row.c.iter().zip(x.iter()).map(|(c, v)| (c * v).abs()).sum())
                        .fold(1e-300f64, f64::max);
                    for (j, x) in xs.iter().enumerate() {
                        let exact: f64 = row.c.iter().zip(x.iter()).map(|(c, v)| c * v).sum();
                        let pred = qp.predicted_state_row(i, j + 1).unwrap();
                        let e = (pred - exact).abs() / scale;
                        worst = worst.max(e);
                        assert!(
                            e <= 1e-10,
                            "{label} {spacing:?}, row {i}, τ_{}: {pred} vs {exact} ({e:e})",
                            j + 1
                        );
                    }
                    assert_eq!(qp.predicted_state_row(i, taus.len() + 1), None);
                }
                assert_eq!(qp.predicted_state_row(rows.len(), 1), None);
            }
        }
    }
    println!("state rows against RK4: worst relative error {worst:e}");
}

/// With wide state bounds (±10³ or ±∞) the QP with state rows returns what the
/// QP without them returns — bit for bit when η* is feasible (the short-cut), to 10⁻¹²
/// when an amplitude limit is active and the answer is exact (warm start, polishing) —
/// along correlated sequences, for the default, warm-start-off and Clarabel-only settings.
#[test]
fn wide_state_bounds_reproduce_the_qp_without_state_rows() {
    let mut worst: f64 = 0.0;
    let (mut bitwise, mut exact, mut constrained) = (0, 0, 0);
    for (label, g) in [("SISO", paper_gains()), ("2 inputs", mimo_gains())] {
        let na = g.a.nrows();
        let m = g.bases.len();
        let rows = vec![StateRow::unit(na, 0), StateRow::unit(na, na - 1)];
        for (skip, warm) in [(true, true), (true, false), (false, false)] {
            let base = QpSettings {
                skip_unconstrained: skip,
                warm_start: warm,
                ..QpSettings::default()
            };
            let with_rows = QpSettings {
                state_rows: rows.clone(),
                ..base.clone()
            };
            let mut plain = ConstrainedMpc::new(&g, &base).unwrap();
            let mut finite = ConstrainedMpc::new(&g, &with_rows).unwrap();
            let mut infinite = ConstrainedMpc::new(&g, &with_rows).unwrap();
            let mut rng = Rng(5);
            let mut z: Vec<f64> = (0..na).map(|_| rng.uniform()).collect();
            for i in 0..120 {
                if i % 20 == 0 {
                    z = (0..na).map(|_| rng.uniform()).collect();
                }
                for zi in z.iter_mut() {
                    *zi += 0.03 * rng.uniform();
                }
                let v_now = vec![0.01 * rng.uniform(); m];
                let v_max = if i % 3 == 0 { 1e3 } else { 0.05 };
                let (lo, hi) = (vec![-v_max; m], vec![v_max; m]);
                let a = plain.solve_multi(&z, &v_now, &lo, &hi);
                assert_eq!(a.status, QpStatus::Solved);
                let (eta_a, method_a) = (a.eta.to_vec(), a.method);
                // (A finite bound 10⁶ next to limits of 0.05 can leave Clarabel at
                // `AlmostSolved`; an absent bound is ±∞.)
                for (qp, bound) in [(&mut finite, 1e3), (&mut infinite, f64::INFINITY)] {
                    let b = qp.solve_with_states(&z, &v_now, &lo, &hi, &[(-bound, bound); 2]);
                    assert_eq!(b.status, QpStatus::Solved, "{label}, bound {bound}, {i}");
                    assert_eq!(b.state_slack, 0.0);
                    let e = max_rel(b.eta, &eta_a);
                    let is_exact = |m: QpMethod| m != QpMethod::InteriorPoint;
                    if method_a == QpMethod::Unconstrained && b.method == QpMethod::Unconstrained {
                        assert_eq!(b.eta, &eta_a[..], "{label}: short-cut not bitwise");
                        bitwise += 1;
                    } else {
                        constrained += 1;
                        if is_exact(method_a) && is_exact(b.method) {
                            assert!(e <= 1e-12, "{label} {:?}/{method_a:?}: {e:e}", b.method);
                            worst = worst.max(e);
                            exact += 1;
                        } else {
                            assert!(e <= 1e-8, "{label} {:?}/{method_a:?}: {e:e}", b.method);
                        }
                    }
                }
            }
        }
    }
    println!(
        "wide state bounds: {bitwise} bitwise (short-cut), {exact}/{constrained} constrained \
         instants exact, worst relative |Δη| {worst:e}"
    );
    assert!(bitwise > 100 && exact > 400, "{bitwise} {exact}");
}

/// Random instances with state bounds that bind (two-sided and one-sided, SISO and two
/// inputs): the KKT conditions of the soft QP built here from the definitions hold to
/// 10⁻⁸ for the delivered solutions (short-cut, warm start, polished Clarabel) and for
/// Clarabel as returned; the state rows are active at most instances.
#[test]
fn active_state_bounds_satisfy_the_kkt_conditions() {
    let mut rng = Rng(777);
    let mut worst = [[0.0f64; 4]; 2];
    let (mut n, mut n_state_active, mut n_warm) = (0usize, 0usize, 0usize);
    for (label, g) in [("SISO", paper_gains()), ("2 inputs", mimo_gains())] {
        let na = g.a.nrows();
        let m = g.bases.len();
        let rows = vec![
            StateRow::unit(na, 0),
            StateRow::new((0..na).map(|i| 0.5 - 0.2 * i as f64).collect()),
        ];
        for (variant, refine) in [(0, false), (1, true), (2, true)] {
            let settings = QpSettings {
                n_points: 6,
                rate_bounds: (variant == 2).then_some((-3.0, 3.0)),
                state_rows: rows.clone(),
                skip_unconstrained: refine,
                warm_start: refine,
                polish: refine,
                ..QpSettings::default()
            };
            let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
            let state = qp.rows().state;
            let mut z: Vec<f64> = (0..na).map(|_| rng.uniform()).collect();
            for i in 0..80 {
                if i % 10 == 0 {
                    z = (0..na).map(|_| rng.uniform()).collect();
                } else {
                    for zi in z.iter_mut() {
                        *zi += 0.02 * rng.uniform();
                    }
                }
                let v_now: Vec<f64> = (0..m).map(|_| 0.1 * rng.uniform()).collect();
                let v_lo: Vec<f64> = v_now
                    .iter()
                    .map(|v| v - 0.3 - rng.uniform().abs())
                    .collect();
                let v_hi: Vec<f64> = v_now
                    .iter()
                    .map(|v| v + 0.3 + rng.uniform().abs())
                    .collect();
                // Bounds just around the current value of each row (it holds at τ = 0).
                let bounds: Vec<(f64, f64)> = rows
                    .iter()
                    .enumerate()
                    .map(|(k, r)| {
                        let now: f64 = r.c.iter().zip(&z).map(|(c, x)| c * x).sum();
                        let lo = now.min(0.0) - 0.05 - 0.2 * rng.uniform().abs();
                        let hi = now.max(0.0) + 0.05 + 0.2 * rng.uniform().abs();
                        match (i + k) % 4 {
                            0 => (f64::NEG_INFINITY, hi),
                            1 => (lo, f64::INFINITY),
                            _ => (lo, hi),
                        }
                    })
                    .collect();
                let out = qp.solve_with_states(&z, &v_now, &v_lo, &v_hi, &bounds);
                assert_eq!(out.status, QpStatus::Solved, "{label} variant {variant}");
                let method = out.method;
                n_warm += usize::from(method == QpMethod::WarmStart);
                let soft = soft_qp(&g, &settings, &z, &v_now, &v_lo, &v_hi, &bounds);
                let res = kkt_residuals(&soft, qp.primal(), qp.duals());
                for (w, r) in worst[usize::from(refine)].iter_mut().zip(res) {
                    *w = w.max(r);
                }
                assert!(
                    res.iter().all(|&r| r <= 1e-8),
                    "{label} variant {variant}, instance {i} ({method:?}): KKT residuals {res:?}"
                );
                n += 1;
                n_state_active += usize::from(qp.duals()[state.clone()].iter().any(|&d| d > 1e-9));
                // The diagnostics are the constraint rows themselves.
                for (k, _) in rows.iter().enumerate() {
                    for j in 1..=settings.n_points {
                        let r = state.start + 2 * ((k * settings.n_points) + j - 1);
                        let h = soft.h[r];
                        if h.is_finite() {
                            let g_eta: f64 = (0..g.n_eta())
                                .map(|c| soft.g[(r, c)] * qp.primal()[c])
                                .sum();
                            let pred = qp.predicted_state_row(k, j).unwrap();
                            // upper row: g_eta = c Φ η, h = hi − c e^{Aτ} Z.
                            let (_, hi) = bounds[k];
                            assert!((pred - (g_eta + hi - h)).abs() <= 1e-9 * (1.0 + hi.abs()));
                        }
                    }
                }
            }
        }
    }
    for (label, w) in ["Clarabel as returned", "short-cut + warm start + polished"]
        .iter()
        .zip(worst)
    {
        println!(
            "state bounds, KKT worst, {label}: stationarity {:e}, infeasibility {:e}, dual \
             sign {:e}, complementarity {:e}",
            w[0], w[1], w[2], w[3]
        );
    }
    println!("{n_state_active}/{n} instances with an active state row, {n_warm} warm-started");
    assert!(
        n_state_active * 2 > n,
        "state rows must bind ({n_state_active}/{n})"
    );
    assert!(n_warm > 50, "the warm start must answer some ({n_warm})");
}

/// Closed-loop runs of the chain with |ṽ| ≤ v_max and a bound on the acceleration
/// X[0] = dΔω/dt: the warm-started QP and Clarabel (warm start off) agree at every instant,
/// and the warm start answers instants where the state bound is active.
#[test]
fn warm_start_matches_clarabel_with_state_bounds_along_closed_loop_runs() {
    let g = paper_gains();
    let rows = vec![StateRow::unit(4, 0), StateRow::unit(4, 3)];
    let settings = QpSettings {
        state_rows: rows,
        ..QpSettings::default()
    };
    let cold_settings = QpSettings {
        warm_start: false,
        ..settings.clone()
    };
    let mut warm_qp = ConstrainedMpc::new(&g, &settings).unwrap();
    let mut cold_qp = ConstrainedMpc::new(&g, &cold_settings).unwrap();
    let state = warm_qp.rows().state;
    let (dt, v_max, a_max) = (0.01, 0.1, 0.06);
    let bounds = [(-a_max, a_max), (f64::NEG_INFINITY, 0.25)];
    let mut worst: f64 = 0.0;
    let (mut constrained, mut warm, mut warm_state) = (0usize, 0usize, 0usize);
    for z0 in [
        [0.0, 0.0, 0.0, 0.2],
        [0.05, 0.0, 0.0, 0.0],
        [-0.04, 0.05, -0.03, -0.1],
    ] {
        let mut z = z0;
        let mut v = z0[2];
        for _ in 0..1000 {
            let cold = cold_qp.solve_with_states(&z, &[v], &[-v_max], &[v_max], &bounds);
            assert_eq!(cold.status, QpStatus::Solved);
            let eta_cold = cold.eta.to_vec();
            let out = warm_qp.solve_with_states(&z, &[v], &[-v_max], &[v_max], &bounds);
            assert_eq!(out.status, QpStatus::Solved);
            let err = max_rel(out.eta, &eta_cold);
            worst = worst.max(err);
            assert!(err <= 1e-8, "{:?}: |η − η_Clarabel| = {err:e}", out.method);
            let method = out.method;
            let v_dot = out.v_dot[0];
            if method != QpMethod::Unconstrained {
                constrained += 1;
            }
            if method == QpMethod::WarmStart {
                warm += 1;
                warm_state += usize::from(warm_qp.duals()[state.clone()].iter().any(|&d| d > 0.0));
            }
            // Exact step of Ż = A Z + B v̇ (v̇ held; the chain is nilpotent).
            let zv = DVector::from_column_slice(&z);
            let mut term = &g.a * &zv + &g.b * v_dot;
            let mut dz = &term * dt;
            let mut fact = dt;
            for k in 2..=4 {
                term = &g.a * term;
                fact *= dt / k as f64;
                dz += &term * fact;
            }
            for i in 0..4 {
                z[i] += dz[i];
            }
            v += dt * v_dot;
        }
    }
    println!(
        "state bounds, warm start vs Clarabel: worst relative |Δη| {worst:e}; {constrained} \
         constrained instants, {warm} warm-started ({warm_state} with a state row active)"
    );
    assert!(constrained > 200, "{constrained}");
    assert!(warm * 2 > constrained, "{warm}/{constrained}");
    assert!(warm_state > 20, "{warm_state}");
}

/// A one-sided bound binds without slack (the open side has multiplier 0); switching a
/// bound between finite and infinite between calls (Clarabel's G updated in place) gives
/// what a fresh QP gives; equal bounds are accepted.
#[test]
fn one_sided_state_bounds() {
    let g = paper_gains();
    let settings = QpSettings {
        state_rows: vec![StateRow::unit(4, 0)],
        skip_unconstrained: false,
        warm_start: false,
        ..QpSettings::default()
    };
    let np = settings.n_points;
    let mut reused = ConstrainedMpc::new(&g, &settings).unwrap();
    // Δω < 0: the unconstrained optimum accelerates beyond X[0] = 0.06.
    let z = [0.05, 0.0, 0.0, -0.3];
    let hi = 0.06;
    let cases = [
        (f64::NEG_INFINITY, hi),
        (-0.2, hi),
        (f64::NEG_INFINITY, f64::INFINITY),
        (-0.08, f64::INFINITY),
        (f64::NEG_INFINITY, hi),
        (0.06, 0.06),
    ];
    for (k, &(lo, hi)) in cases.iter().enumerate() {
        let out = reused.solve_with_states(&z, &[0.0], &[-1.0], &[1.0], &[(lo, hi)]);
        assert_eq!(out.status, QpStatus::Solved, "case {k}");
        let eta = out.eta.to_vec();
        let method = out.method;
        let mut fresh = ConstrainedMpc::new(&g, &settings).unwrap();
        let f = fresh.solve_with_states(&z, &[0.0], &[-1.0], &[1.0], &[(lo, hi)]);
        assert_eq!(f.method, method, "case {k}");
        let e = max_rel(f.eta, &eta);
        assert!(e <= 1e-12, "case {k}: reused vs fresh {e:e}");
        let preds: Vec<f64> = (1..=np)
            .map(|j| reused.predicted_state_row(0, j).unwrap())
            .collect();
        let state = reused.rows().state;
        let duals = &reused.duals()[state];
        if lo == f64::NEG_INFINITY && hi.is_finite() {
            // The unconstrained optimum overshoots hi: the bound binds, without slack.
            let top = preds.iter().fold(f64::NEG_INFINITY, |m, &p| m.max(p));
            assert!((top - hi).abs() <= 1e-9, "case {k}: max prediction {top}");
            assert!(out_state_slack(&reused) <= settings.slack_tol);
            assert!(duals.iter().skip(1).step_by(2).all(|&d| d == 0.0));
            assert!(duals.iter().step_by(2).any(|&d| d > 1e-6));
        }
        if lo == 0.06 {
            // Equality: the rows are soft, met where possible.
            assert!(preds.iter().all(|p| p.is_finite()));
        }
    }
    // ∞ on both sides: the answer of the QP without state rows.
    let mut plain = ConstrainedMpc::new(
        &g,
        &QpSettings {
            state_rows: vec![],
            ..settings.clone()
        },
    )
    .unwrap();
    let a = plain.solve(&z, 0.0, -1.0, 1.0).eta.to_vec();
    let b = reused.solve_with_states(
        &z,
        &[0.0],
        &[-1.0],
        &[1.0],
        &[(f64::NEG_INFINITY, f64::INFINITY)],
    );
    assert!(max_rel(b.eta, &a) <= 1e-12);
}

fn out_state_slack(qp: &ConstrainedMpc) -> f64 {
    *qp.primal().last().unwrap()
}

/// A bound that no admissible input can meet (Δω = 0.5 now, Δω ≤ 0.1 from τ₁ on, with
/// |ṽ| ≤ 0.05): the soft QP still solves, σ_x is the largest violation, the slack is
/// reported and counted, and the KKT conditions of the soft QP hold — on every path.
#[test]
fn infeasible_state_bounds_use_the_slack_and_report_it() {
    let g = paper_gains();
    for (skip, warm, polish) in [
        (true, true, true),
        (false, false, true),
        (false, false, false),
    ] {
        let settings = QpSettings {
            state_rows: vec![StateRow::unit(4, 3)],
            skip_unconstrained: skip,
            warm_start: warm,
            polish,
            ..QpSettings::default()
        };
        let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
        let z = [0.0, 0.0, 0.0, 0.5];
        let bounds = [(f64::NEG_INFINITY, 0.1)];
        for call in 1..=2 {
            let out = qp.solve_with_states(&z, &[0.0], &[-0.05], &[0.05], &bounds);
            assert_eq!(out.status, QpStatus::Solved);
            let sx = out.state_slack;
            assert!(sx > 0.3, "σ_x = {sx}");
            assert!(out.slack_max >= sx);
            let method = out.method;
            let st = qp.stats();
            assert_eq!((st.state_slack_used, st.slack_used), (call, call));
            let top = (1..=settings.n_points)
                .map(|j| qp.predicted_state_row(0, j).unwrap())
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                (top - 0.1 - sx).abs() <= 1e-7 * (1.0 + sx),
                "{method:?}: max violation {} vs σ_x {sx}",
                top - 0.1
            );
            let soft = soft_qp(&g, &settings, &z, &[0.0], &[-0.05], &[0.05], &bounds);
            let res = kkt_residuals(&soft, qp.primal(), qp.duals());
            let tol = if polish { 1e-8 } else { 1e-7 };
            assert!(res.iter().all(|&r| r <= tol), "{method:?}: {res:?}");
        }
    }
}

#[test]
fn bad_state_settings_and_bounds_are_refused() {
    let g = paper_gains();
    let with = |rows: Vec<StateRow>| QpSettings {
        state_rows: rows,
        ..QpSettings::default()
    };
    for (s, field) in [
        (
            with(vec![StateRow::new(vec![1.0, f64::NAN, 0.0, 0.0])]),
            "state_rows[0].c[1]",
        ),
        (
            with(vec![
                StateRow::unit(4, 0),
                StateRow::new(vec![0.0, f64::INFINITY, 0.0, 0.0]),
            ]),
            "state_rows[1].c[1]",
        ),
        (with(vec![StateRow::new(vec![0.0; 4])]), "state_rows[0].c"),
        (with(vec![StateRow::new(vec![])]), "state_rows[0].c"),
        (with(vec![StateRow::unit(4, 9)]), "state_rows[0].c"),
        (with(vec![StateRow::unit(4, 0); 65]), "state_rows"),
    ] {
        match s.validate() {
            Err(e @ (DesignError::Parameter { .. } | DesignError::QpSetting { .. })) => {
                assert!(e.to_string().contains(field), "{e} should name {field}")
            }
            other => panic!("{field}: {other:?}"),
        }
        assert!(ConstrainedMpc::new(&g, &s).is_err());
    }
    // A row of the wrong length is refused at set-up (the length is the design's).
    let s = with(vec![StateRow::unit(3, 0)]);
    assert!(s.validate().is_ok());
    match ConstrainedMpc::new(&g, &s) {
        Err(DesignError::Dimension { what, found, .. }) => {
            assert!(
                what.contains("state_rows[0].c") && found == "3",
                "{what} {found}"
            );
        }
        other => panic!("{other:?}"),
    }
    // Bad bounds in a call: the inconsistent-data path (η = 0, no prediction).
    let mut qp = ConstrainedMpc::new(&g, &with(vec![StateRow::unit(4, 0)])).unwrap();
    let z = [0.1, 0.0, 0.0, 0.0];
    let ok = qp.solve_with_states(&z, &[0.0], &[-1.0], &[1.0], &[(-1.0, 1.0)]);
    assert_eq!(ok.status, QpStatus::Solved);
    assert!(qp.predicted_state_row(0, 1).is_some());
    for bounds in [
        &[(1.0, -1.0)][..],
        &[(f64::NAN, 1.0)],
        &[(-1.0, f64::NAN)],
        &[(f64::INFINITY, f64::INFINITY)],
        &[(f64::NEG_INFINITY, f64::NEG_INFINITY)],
        &[],
        &[(-1.0, 1.0), (-1.0, 1.0)],
    ] {
        let out = qp.solve_with_states(&z, &[0.0], &[-1.0], &[1.0], bounds);
        assert_eq!(
            out.status,
            QpStatus::Fallback(FallbackReason::InvalidInput),
            "{bounds:?}"
        );
        assert!(out.eta.iter().all(|&e| e == 0.0));
        assert_eq!(qp.predicted_state_row(0, 1), None);
    }
    // The calls without state bounds are refused on a QP with state rows.
    assert_eq!(
        qp.solve(&z, 0.0, -1.0, 1.0).status,
        QpStatus::Fallback(FallbackReason::InvalidInput)
    );
    assert_eq!(qp.stats().fallbacks, 8);
}

/// A QP with state rows only (`amplitude_bounds = false`): the same solution as with
/// amplitude bounds so wide that they never bind, by Clarabel and by the warm start, and
/// v_lo, v_hi (even ±∞) ignored.
#[test]
fn state_rows_without_amplitude_rows() {
    let g = paper_gains();
    for warm_start in [false, true] {
        let with_amp = QpSettings {
            state_rows: vec![StateRow::unit(4, 1)],
            warm_start,
            ..QpSettings::default()
        };
        let without = QpSettings {
            amplitude_bounds: false,
            ..with_amp.clone()
        };
        let mut a = ConstrainedMpc::new(&g, &with_amp).unwrap();
        let mut b = ConstrainedMpc::new(&g, &without).unwrap();
        assert_eq!(b.rows().amplitude.len(), 0);
        let mut active = 0;
        for k in 0..60 {
            let s = k as f64 / 60.0;
            let z = [0.3 * (1.0 - s), 0.5 * (s - 0.4), 0.02 * s, -0.2 + 0.1 * s];
            // z̃₃ (X[1]) bounded to [−0.1, 0.1] over the horizon.
            let bounds = [(-0.1, 0.1)];
            let ea = a
                .solve_with_states(&z, &[z[2]], &[-1e3], &[1e3], &bounds)
                .eta
                .to_vec();
            let out =
                b.solve_with_states(&z, &[z[2]], &[f64::NEG_INFINITY], &[f64::INFINITY], &bounds);
            assert_ne!(out.status, QpStatus::Fallback(FallbackReason::InvalidInput));
            active += usize::from(out.active > 0);
            let e = max_rel(out.eta, &ea);
            assert!(e <= 1e-8, "warm start {warm_start}, instant {k}: {e:e}");
        }
        assert!(active > 10, "the state bound binds: {active}");
    }
}
