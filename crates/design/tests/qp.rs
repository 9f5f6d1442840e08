//! Constrained MPC QP: KKT conditions, an exact active-set reference, the unconstrained
//! limit, soft limits, the fallback and the exciter-limit mapping.
mod common;

use common::Rng;
use excite_design::{
    ConstrainedMpc, DesignError, FallbackReason, LinearModel, MpcDesign, MpcGains, QpMethod,
    QpSettings, QpStatus, Spacing, design_mpc,
};
use nalgebra::{DMatrix, DVector};

fn paper_gains() -> MpcGains {
    let model = LinearModel::triple_integrator();
    let d = MpcDesign::output_weighted(&model, vec![1.5], vec![4], 4.0, 1.0, vec![1.0]);
    design_mpc(&model, &d).unwrap()
}

/// The hard constraints G η ≤ h of one SISO instant, built here from the definitions:
/// ṽ(τ_j) = v_now + I(τ_j)ᵀη with I(τ) = Ap⁻¹(e^{Apτ} − I)L(0) (nalgebra's exponential),
/// v̇(τ_j) = L(τ_j)ᵀη at τ_0 = 0 and the τ_j. Row order as documented by the crate.
fn hard_rows(
    g: &MpcGains,
    taus: &[f64],
    v_now: f64,
    v_lo: f64,
    v_hi: f64,
    rate: Option<(f64, f64)>,
) -> (DMatrix<f64>, DVector<f64>) {
    let basis = g.bases[0];
    let n = basis.n;
    let ap = basis.ap();
    let l0 = basis.l0();
    let ap_inv = ap.clone().try_inverse().unwrap();
    let mut rows: Vec<(DVector<f64>, f64)> = Vec::new();
    for &t in taus {
        let i = &ap_inv * (((&ap * t).exp() - DMatrix::identity(n, n)) * &l0);
        rows.push((i.clone(), v_hi - v_now));
        rows.push((-i, v_now - v_lo));
    }
    if let Some((lo, hi)) = rate {
        for t in std::iter::once(0.0).chain(taus.iter().copied()) {
            let l = (&ap * t).exp() * &l0;
            rows.push((l.clone(), hi));
            rows.push((-l, -lo));
        }
    }
    let gm = DMatrix::from_fn(rows.len(), n, |r, c| rows[r].0[c]);
    let h = DVector::from_fn(rows.len(), |r, _| rows[r].1);
    (gm, h)
}

fn uniform(tp: f64, m: usize) -> Vec<f64> {
    (1..=m).map(|j| tp * j as f64 / m as f64).collect()
}

/// Call `f` on every subset of {0, …, rows − 1} with at most `max` elements (in
/// increasing order, the empty set first): the working sets the references enumerate.
fn for_each_subset(rows: usize, max: usize, f: &mut dyn FnMut(&[usize])) {
    fn rec(
        start: usize,
        rows: usize,
        max: usize,
        set: &mut Vec<usize>,
        f: &mut dyn FnMut(&[usize]),
    ) {
        f(set);
        if set.len() < max {
            for r in start..rows {
                set.push(r);
                rec(r + 1, rows, max, set, f);
                set.pop();
            }
        }
    }
    rec(0, rows, max, &mut Vec::with_capacity(max), f);
}

/// Exact solution of min ηᵀΩη + 2ηᵀΨZ s.t. Gη ≤ h by enumerating active sets of up to
/// N rows and solving each equality-constrained KKT system; the (unique) optimum is the
/// candidate that is primal feasible with non-negative multipliers.
fn active_set_solve(
    omega: &DMatrix<f64>,
    lin: &DVector<f64>, // ΨZ
    g: &DMatrix<f64>,
    h: &DVector<f64>,
) -> (DVector<f64>, Vec<usize>) {
    let n = omega.nrows();
    let rows = g.nrows();
    let mut best: Option<(f64, DVector<f64>, Vec<usize>)> = None;
    let mut visit = |act: &[usize]| {
        let k = act.len();
        // [[2Ω, G_Aᵀ], [G_A, 0]] [η; λ] = [−2ΨZ; h_A]
        let mut kkt = DMatrix::<f64>::zeros(n + k, n + k);
        let mut rhs = DVector::<f64>::zeros(n + k);
        kkt.view_mut((0, 0), (n, n)).copy_from(&(omega * 2.0));
        for (i, &r) in act.iter().enumerate() {
            for c in 0..n {
                kkt[(n + i, c)] = g[(r, c)];
                kkt[(c, n + i)] = g[(r, c)];
            }
            rhs[n + i] = h[r];
        }
        for c in 0..n {
            rhs[c] = -2.0 * lin[c];
        }
        let Some(sol) = kkt.lu().solve(&rhs) else {
            return;
        };
        let eta = sol.rows(0, n).into_owned();
        let lam = sol.rows(n, k).into_owned();
        let scale = 1.0 + h.abs().max();
        if lam.iter().any(|&l| l < -1e-9 * (1.0 + lam.abs().max())) {
            return;
        }
        if (g * &eta - h).iter().any(|&v| v > 1e-9 * scale) {
            return;
        }
        let cost = (eta.transpose() * omega * &eta)[0] + 2.0 * eta.dot(lin);
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, eta, act.to_vec()));
        }
    };
    for_each_subset(rows, n, &mut visit);
    let (_, eta, act) = best.expect("a KKT point exists for a feasible strictly convex QP");
    (eta, act)
}

fn random_instance(rng: &mut Rng, spread: f64) -> (Vec<f64>, f64, f64, f64) {
    // Z ~ typical post-fault state of the chain: [ẋ1, ẋ2, ẋ3, y].
    let z: Vec<f64> = (0..4).map(|_| rng.uniform() * 2.0).collect();
    let v_now = rng.uniform() * 0.5;
    // Bounds around v_now (v_now inside, so η = 0 is feasible).
    let v_lo = v_now - spread * (0.02 + rng.uniform().abs());
    let v_hi = v_now + spread * (0.02 + rng.uniform().abs());
    (z, v_now, v_lo, v_hi)
}

#[test]
fn wide_limits_give_the_analytic_law() {
    // With the unconstrained short-cut (η* returned directly), with the warm start
    // (from the slack sign rows: the same point, certified by its KKT conditions), and
    // with Clarabel solving every instance.
    let g = paper_gains();
    for (skip, warm) in [(true, true), (false, true), (false, false)] {
        let settings = QpSettings {
            skip_unconstrained: skip,
            warm_start: warm,
            ..QpSettings::default()
        };
        let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
        let mut rng = Rng(7);
        let mut worst: f64 = 0.0;
        for _ in 0..300 {
            let z: Vec<f64> = (0..4).map(|_| rng.uniform() * 3.0).collect();
            let v_now = rng.uniform();
            let eta_ref = g
                .eta_unconstrained(&DVector::from_column_slice(&z))
                .unwrap();
            let out = qp.solve(&z, v_now, v_now - 1e6, v_now + 1e6);
            assert_eq!(out.status, QpStatus::Solved);
            let expected = match (skip, warm) {
                (true, _) => QpMethod::Unconstrained,
                (false, true) => QpMethod::WarmStart,
                (false, false) => QpMethod::Polished,
            };
            assert_eq!(out.method, expected);
            assert_eq!(out.active, 0);
            assert!(out.slack_max <= settings.slack_tol);
            let err = out
                .eta
                .iter()
                .zip(eta_ref.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            worst = worst.max(err / eta_ref.amax().max(1.0));
            assert!(err <= 1e-8 * eta_ref.amax().max(1.0), "error {err:e}");
            // v̇ = L(0)ᵀη = −K_mpc Z.
            let law: f64 = -(0..4).map(|j| g.k_mpc[(0, j)] * z[j]).sum::<f64>();
            assert!((out.v_dot[0] - law).abs() <= 1e-8 * law.abs().max(1.0));
        }
        println!(
            "wide limits (short-cut {skip}, warm start {warm}): worst |η − η*| / max(1, |η*|) \
             = {worst:e}"
        );
        let st = qp.stats();
        assert_eq!((st.solves, st.fallbacks, st.slack_used), (300, 0, 0));
        assert_eq!(st.unconstrained, if skip { 300 } else { 0 });
        assert_eq!(st.clarabel, if warm { 0 } else { 300 });
    }
}

#[test]
fn kkt_conditions_hold_on_random_instances() {
    let g = paper_gains();
    let mut rng = Rng(2024);
    let mut worst = [[0.0f64; 4]; 2];
    let mut n_active = 0;
    // Clarabel's own solution (polishing, warm start and short-cut off) and the
    // delivered one (short-cut, warm start, polishing).
    let variants = [
        (None, false),
        (Some((-2.0, 2.0)), false),
        (None, true),
        (Some((-2.0, 2.0)), true),
    ];
    for (case, (rate, refine)) in variants.into_iter().enumerate() {
        let settings = QpSettings {
            rate_bounds: rate,
            polish: refine,
            skip_unconstrained: refine,
            warm_start: refine,
            ..QpSettings::default()
        };
        let taus = uniform(g.tp, settings.n_points);
        let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
        for _ in 0..200 {
            let (z, v_now, v_lo, v_hi) = random_instance(&mut rng, 1.0);
            let out = qp.solve(&z, v_now, v_lo, v_hi);
            assert_eq!(out.status, QpStatus::Solved, "case {case}");
            assert!(out.slack_max <= settings.slack_tol, "feasible: no slack");
            n_active += usize::from(out.active > 0);
            let (gh, h) = hard_rows(&g, &taus, v_now, v_lo, v_hi, rate);
            let x = DVector::from_column_slice(qp.primal());
            let zd = DVector::from_column_slice(qp.duals());
            let nh = gh.nrows();
            let ns = qp.n_slack();
            assert_eq!(zd.len(), nh + ns);
            // Full G on x = [η; σ]: slacks relax their rows.
            let n = g.n_eta();
            let mut gf = DMatrix::<f64>::zeros(nh + ns, n + ns);
            gf.view_mut((0, 0), (nh, n)).copy_from(&gh);
            let (n_amp, _) = qp.n_rows();
            for r in 0..nh {
                gf[(r, n + usize::from(r >= n_amp))] = -1.0;
            }
            for s in 0..ns {
                gf[(nh + s, n + s)] = -1.0;
            }
            let mut hf = DVector::<f64>::zeros(nh + ns);
            hf.rows_mut(0, nh).copy_from(&h);
            let zv = DVector::from_column_slice(&z);
            let mut pq = DVector::<f64>::zeros(n + ns);
            pq.rows_mut(0, n)
                .copy_from(&(&g.omega * x.rows(0, n) * 2.0 + &g.psi * &zv * 2.0));
            for s in 0..ns {
                pq[n + s] = settings.slack_weight;
            }
            let stationarity = (&pq + gf.transpose() * &zd).amax();
            let resid = &hf - &gf * &x;
            let infeas = resid.iter().fold(0.0f64, |a, &v| a.max(-v));
            let dual_neg = zd.iter().fold(0.0f64, |a, &v| a.max(-v));
            let compl = resid
                .iter()
                .zip(zd.iter())
                .map(|(r, z)| (r * z).abs())
                .fold(0.0, f64::max);
            let scale = 1.0 + pq.amax();
            for (w, v) in worst[usize::from(refine)].iter_mut().zip([
                stationarity / scale,
                infeas,
                dual_neg,
                compl / scale,
            ]) {
                *w = w.max(v);
            }
            assert!(
                stationarity <= 1e-7 * scale,
                "stationarity {stationarity:e}"
            );
            assert!(infeas <= 1e-7, "primal infeasibility {infeas:e}");
            assert!(dual_neg <= 1e-7, "negative multiplier {dual_neg:e}");
            assert!(compl <= 1e-7 * scale, "complementarity {compl:e}");
        }
    }
    for (label, w) in ["Clarabel as returned", "short-cut + warm start + polished"]
        .iter()
        .zip(worst)
    {
        println!(
            "KKT worst, {label} (400 instances): stationarity {:e}, infeasibility {:e}, \
             dual sign {:e}, complementarity {:e}",
            w[0], w[1], w[2], w[3]
        );
    }
    println!("{n_active}/800 instances with active limits");
    assert!(
        n_active > 400,
        "the instances must exercise the limits ({n_active})"
    );
}

#[test]
fn agrees_with_active_set_enumeration() {
    let g = paper_gains();
    let mut rng = Rng(99);
    let mut worst: f64 = 0.0;
    let mut max_active = 0;
    let mut n_polished = 0;
    let mut n_warm = 0;
    let variants = [
        (None, true, true),
        (Some((-1.5, 1.5)), true, true),
        (Some((-1.5, 1.5)), false, true),
        (None, true, false),
        (Some((-1.5, 1.5)), false, false),
    ];
    for (i, (rate, skip, warm)) in variants.into_iter().enumerate() {
        let settings = QpSettings {
            n_points: 3,
            rate_bounds: rate,
            skip_unconstrained: skip,
            warm_start: warm,
            ..QpSettings::default()
        };
        let taus = uniform(g.tp, 3);
        let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
        for _ in 0..150 {
            let (z, v_now, v_lo, v_hi) = random_instance(&mut rng, 0.6);
            let (gh, h) = hard_rows(&g, &taus, v_now, v_lo, v_hi, rate);
            let lin = &g.psi * DVector::from_column_slice(&z);
            let (eta_ref, act) = active_set_solve(&g.omega, &lin, &gh, &h);
            max_active = max_active.max(act.len());
            let out = qp.solve(&z, v_now, v_lo, v_hi);
            assert_eq!(out.status, QpStatus::Solved);
            let err = out
                .eta
                .iter()
                .zip(eta_ref.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / eta_ref.amax().max(1.0);
            worst = worst.max(err);
            assert!(
                err <= 1e-7,
                "case {i}: |η − η_ref| = {err:e}, active {act:?}"
            );
            n_polished += usize::from(out.method == QpMethod::Polished);
            n_warm += usize::from(out.method == QpMethod::WarmStart);
            if out.method == QpMethod::Unconstrained {
                assert!(act.is_empty());
            }
        }
    }
    println!(
        "active-set reference: worst relative error {worst:e}, up to {max_active} active \
         rows, {n_polished}/750 polished, {n_warm}/750 warm-started"
    );
    assert!(max_active >= 2);
    assert!(
        n_warm > 50 && n_polished > 50,
        "both paths must be exercised"
    );
}

#[test]
fn crossed_limits_use_the_slack_and_say_so() {
    // v_lo > v_hi: no input satisfies both; the soft QP still solves, with
    // σ ≥ (v_lo − v_hi)/2, and counts the slack use.
    let g = paper_gains();
    let settings = QpSettings::default();
    let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
    let out = qp.solve(&[0.1, 0.0, 0.0, 0.05], 0.0, 0.2, -0.2);
    assert_eq!(out.status, QpStatus::Solved);
    assert!(out.slack_max >= 0.2 - 1e-7, "slack {}", out.slack_max);
    assert_eq!(qp.stats().slack_used, 1);
    assert_eq!(qp.stats().fallbacks, 0);
    // A current input far outside the limits: the first sample is only τ₁ = Tp/10
    // away, so the limits cannot all be met; the slack is used, the QP still solves.
    let out = qp.solve(&[0.0; 4], 50.0, -1.0, 1.0);
    assert_eq!(out.status, QpStatus::Solved);
    assert!(out.slack_max > settings.slack_tol);
    assert_eq!(qp.stats().slack_used, 2);
}

#[test]
fn non_solved_status_falls_back_to_the_clipped_analytic_law() {
    let g = paper_gains();
    let settings = QpSettings {
        max_iter: 1,
        skip_unconstrained: false,
        warm_start: false,
        ..QpSettings::default()
    };
    let taus = uniform(g.tp, settings.n_points);
    let mut qp = ConstrainedMpc::new(&g, &settings).unwrap();
    let z = [0.5, -0.3, 0.2, 0.4];
    let eta_star = g
        .eta_unconstrained(&DVector::from_column_slice(&z))
        .unwrap();
    // Wide limits: the fallback is the analytic law itself.
    let out = qp.solve(&z, 0.0, -1e6, 1e6);
    assert_eq!(
        out.status,
        QpStatus::Fallback(FallbackReason::Solver(
            clarabel::solver::SolverStatus::MaxIterations
        ))
    );
    for (a, b) in out.eta.iter().zip(eta_star.iter()) {
        assert!((a - b).abs() <= 1e-12 * eta_star.amax());
    }
    // Tight limits: η = α η* with the largest α keeping every limit.
    let (v_lo, v_hi) = (-0.05, 0.05);
    let out = qp.solve(&z, 0.0, v_lo, v_hi);
    assert!(matches!(out.status, QpStatus::Fallback(_)));
    let eta = DVector::from_column_slice(out.eta);
    let alpha = eta.dot(&eta_star) / eta_star.norm_squared();
    assert!(alpha > 0.0 && alpha < 1.0, "α = {alpha}");
    assert!((&eta - &eta_star * alpha).amax() < 1e-12);
    let (gh, h) = hard_rows(&g, &taus, 0.0, v_lo, v_hi, None);
    let slack = &h - &gh * &eta;
    assert!(slack.min() >= -1e-12, "limits hold");
    assert!(
        slack.min() <= 1e-12,
        "and one is reached (α is the largest)"
    );
    assert_eq!(qp.stats().fallbacks, 2);
}

#[test]
fn invalid_calls_hold_the_input() {
    let g = paper_gains();
    let mut qp = ConstrainedMpc::new(&g, &QpSettings::default()).unwrap();
    for out in [
        qp.solve(&[0.0; 3], 0.0, -1.0, 1.0).status,
        qp.solve(&[f64::NAN, 0.0, 0.0, 0.0], 0.0, -1.0, 1.0).status,
        qp.solve(&[0.0; 4], 0.0, f64::NEG_INFINITY, 1.0).status,
    ] {
        assert_eq!(out, QpStatus::Fallback(FallbackReason::InvalidInput));
    }
    let out = qp.solve_multi(&[0.0; 4], &[0.0, 0.0], &[-1.0, -1.0], &[1.0, 1.0]);
    assert_eq!(out.status, QpStatus::Fallback(FallbackReason::InvalidInput));
    assert!(out.eta.iter().all(|&e| e == 0.0));
    assert_eq!(qp.stats().fallbacks, 4);
}

#[test]
fn geometric_spacing_and_multi_input() {
    let s = QpSettings {
        n_points: 4,
        horizon: Some(2.0),
        spacing: Spacing::Geometric { ratio: 2.0 },
        ..QpSettings::default()
    };
    // τ_j = 2 (2^j − 1) / 15.
    let t = s.sample_points(4.0).unwrap();
    for (a, b) in t.iter().zip([2.0 / 15.0, 6.0 / 15.0, 14.0 / 15.0, 2.0]) {
        assert!((a - b).abs() < 1e-15);
    }
    // Two inputs: wide limits reproduce −Ω⁻¹ΨZ.
    let am = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, -0.3]);
    let bm = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    let cm = DMatrix::identity(2, 2);
    let model = LinearModel::new(am, bm, cm).unwrap();
    let d =
        MpcDesign::output_weighted(&model, vec![1.0, 2.0], vec![3, 2], 3.0, 1.0, vec![1.0, 0.5]);
    let g = design_mpc(&model, &d).unwrap();
    let mut qp = ConstrainedMpc::new(&g, &s).unwrap();
    let z = [0.3, -0.2, 0.1, 0.4];
    let out = qp.solve_multi(&z, &[0.0, 0.0], &[-1e6, -1e6], &[1e6, 1e6]);
    assert_eq!(out.status, QpStatus::Solved);
    let eta_star = g
        .eta_unconstrained(&DVector::from_column_slice(&z))
        .unwrap();
    for (a, b) in out.eta.iter().zip(eta_star.iter()) {
        assert!((a - b).abs() < 1e-8);
    }
    // SISO call on a MIMO design is refused.
    assert_eq!(
        qp.solve(&z, 0.0, -1.0, 1.0).status,
        QpStatus::Fallback(FallbackReason::InvalidInput)
    );
}

#[test]
fn settings_are_validated() {
    let g = paper_gains();
    let cases = [
        QpSettings {
            n_points: 0,
            ..QpSettings::default()
        },
        QpSettings {
            horizon: Some(-1.0),
            ..QpSettings::default()
        },
        QpSettings {
            spacing: Spacing::Geometric { ratio: 1.0 },
            ..QpSettings::default()
        },
        QpSettings {
            rate_bounds: Some((1.0, -1.0)),
            ..QpSettings::default()
        },
        QpSettings {
            rate_bounds: Some((f64::NAN, 1.0)),
            ..QpSettings::default()
        },
        QpSettings {
            slack_weight: 0.0,
            ..QpSettings::default()
        },
        QpSettings {
            tol_feas: -1e-9,
            ..QpSettings::default()
        },
        QpSettings {
            max_iter: 0,
            ..QpSettings::default()
        },
    ];
    for s in cases {
        assert!(
            matches!(s.validate(), Err(DesignError::QpSetting { .. })),
            "{s:?}"
        );
        assert!(ConstrainedMpc::new(&g, &s).is_err());
    }
}

/// Closed-loop runs of the augmented chain (as in the QP benchmark), with one QP on the
/// defaults (short-cut, warm start, polishing) driving the loop and a second one with
/// the warm start off (Clarabel + polishing) solving the same instants: the warm-started
/// η equals Clarabel's at every instant, including instants where ṽ(tᵢ) starts outside
/// its limits and the slack is used; and the warm start answers most constrained ones.
#[test]
fn warm_start_matches_clarabel_along_closed_loop_runs() {
    let model = LinearModel::triple_integrator();
    let g = paper_gains();
    let (a, b, _) = model.augmented();
    let mut warm_qp = ConstrainedMpc::new(&g, &QpSettings::default()).unwrap();
    let cold_settings = QpSettings {
        warm_start: false,
        ..QpSettings::default()
    };
    let mut cold_qp = ConstrainedMpc::new(&g, &cold_settings).unwrap();
    let (dt, v_max) = (0.01, 0.05);
    let mut worst: f64 = 0.0;
    let (mut constrained, mut warm, mut warm_slack) = (0usize, 0usize, 0usize);
    // The last start has ṽ(0) = 50 ≫ v_max: meeting every sample of the band would take
    // multipliers beyond ρ, so the exact penalty lets the slack act at first.
    for z0 in [
        [0.0, 0.0, 0.0, 0.2],
        [0.2, 0.0, 0.0, 0.0],
        [-0.1, 0.05, -0.03, -0.1],
        [0.0, 0.0, 50.0, 0.0],
    ] {
        let mut z = z0;
        let mut v = z0[2];
        for _ in 0..1500 {
            let cold = cold_qp.solve(&z, v, -v_max, v_max);
            assert_eq!(cold.status, QpStatus::Solved);
            let eta_cold = [cold.eta[0], cold.eta[1], cold.eta[2], cold.eta[3]];
            let out = warm_qp.solve(&z, v, -v_max, v_max);
            assert_eq!(out.status, QpStatus::Solved);
            let scale = eta_cold.iter().fold(1.0f64, |m, e| m.max(e.abs()));
            let err = out
                .eta
                .iter()
                .zip(&eta_cold)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
                / scale;
            worst = worst.max(err);
            assert!(err <= 1e-8, "{:?}: |η − η_Clarabel| = {err:e}", out.method);
            if out.method != QpMethod::Unconstrained {
                constrained += 1;
            }
            if out.method == QpMethod::WarmStart {
                warm += 1;
                warm_slack += usize::from(out.slack_max > 1e-6);
            }
            let v_dot = out.v_dot[0];
            // Exact step of Ż = A Z + B v̇ with v̇ held (the chain is nilpotent: the
            // Taylor series of e^{A dt} ends after four terms).
            let mut dz = [0.0; 4];
            let mut term = [0.0; 4];
            for i in 0..4 {
                term[i] = (0..4).map(|j| a[(i, j)] * z[j]).sum::<f64>() + b[(i, 0)] * v_dot;
                dz[i] = term[i] * dt;
            }
            let mut fact = dt;
            for k in 2..=4 {
                let next: [f64; 4] =
                    std::array::from_fn(|i| (0..4).map(|j| a[(i, j)] * term[j]).sum::<f64>());
                fact *= dt / k as f64;
                for i in 0..4 {
                    dz[i] += next[i] * fact;
                }
                term = next;
            }
            for i in 0..4 {
                z[i] += dz[i];
            }
            v += dt * v_dot;
        }
    }
    println!(
        "warm start vs Clarabel: worst relative |Δη| {worst:e}; {constrained} constrained \
         instants, {warm} warm-started ({warm_slack} with the slack in use)"
    );
    assert!(
        constrained > 300,
        "the limits must be active ({constrained})"
    );
    assert!(
        warm * 2 > constrained,
        "warm start answers most constrained instants"
    );
    assert!(warm_slack > 0, "a warm start with the slack in use");
}

/// Every row of the soft QP on x = [η; σ_v; (σ_r)], built here from the definitions
/// (as [`hard_rows`], plus the slack columns and the slack sign rows), in the crate's
/// documented order.
fn soft_rows(
    g: &MpcGains,
    taus: &[f64],
    v_now: f64,
    v_lo: f64,
    v_hi: f64,
    rate: Option<(f64, f64)>,
) -> (DMatrix<f64>, DVector<f64>) {
    let (gh, h) = hard_rows(g, taus, v_now, v_lo, v_hi, rate);
    let n = g.n_eta();
    let ns = if rate.is_some() { 2 } else { 1 };
    let n_amp = 2 * taus.len();
    let nh = gh.nrows();
    let mut gf = DMatrix::<f64>::zeros(nh + ns, n + ns);
    gf.view_mut((0, 0), (nh, n)).copy_from(&gh);
    for r in 0..nh {
        gf[(r, n + usize::from(r >= n_amp))] = -1.0;
    }
    for s in 0..ns {
        gf[(nh + s, n + s)] = -1.0;
    }
    let mut hf = DVector::<f64>::zeros(nh + ns);
    hf.rows_mut(0, nh).copy_from(&h);
    (gf, hf)
}

/// Exact minimiser of ½ xᵀPx + qᵀx s.t. G x ≤ h (P = blockdiag(2Ω, 0), q = [2ΨZ; ρ…]):
/// over every working set of up to n_x rows, the equality-constrained KKT point, kept
/// whose η, with the least slacks that make it feasible, is a feasible point; the answer
/// is the candidate of least cost — no multiplier sign test, and no tolerance beyond
/// round-off.
fn soft_reference(
    g: &MpcGains,
    z: &[f64],
    rho: f64,
    gf: &DMatrix<f64>,
    hf: &DVector<f64>,
) -> DVector<f64> {
    let n = g.n_eta();
    let nx = gf.ncols();
    let mut p = DMatrix::<f64>::zeros(nx, nx);
    p.view_mut((0, 0), (n, n)).copy_from(&(&g.omega * 2.0));
    let mut q = DVector::<f64>::from_element(nx, rho);
    q.rows_mut(0, n)
        .copy_from(&(&g.psi * DVector::from_column_slice(z) * 2.0));
    let rows = gf.nrows();
    let mut best: Option<(f64, DVector<f64>)> = None;
    let mut visit = |act: &[usize]| {
        let k = act.len();
        let mut kkt = DMatrix::<f64>::zeros(nx + k, nx + k);
        let mut rhs = DVector::<f64>::zeros(nx + k);
        kkt.view_mut((0, 0), (nx, nx)).copy_from(&p);
        rhs.rows_mut(0, nx).copy_from(&(-&q));
        for (i, &r) in act.iter().enumerate() {
            for c in 0..nx {
                kkt[(nx + i, c)] = gf[(r, c)];
                kkt[(c, nx + i)] = gf[(r, c)];
            }
            rhs[nx + i] = hf[r];
        }
        let lu = kkt.clone().full_piv_lu();
        let Some(mut sol) = lu.solve(&rhs) else {
            return;
        };
        // Iterative refinement: with ρ = 10¹⁰ in the right-hand side the first solve
        // leaves errors of order 10⁻⁶ in η.
        for _ in 0..3 {
            if let Some(d) = lu.solve(&(&rhs - &kkt * &sol)) {
                sol += d;
            }
        }
        if !sol.iter().all(|v| v.is_finite())
            || (&kkt * &sol - &rhs).amax() > 1e-8 * (1.0 + rhs.amax())
        {
            return;
        }
        // Only η is taken from the candidate: for that η the least slacks are
        // σ_c = max(0, max over the limit rows r it relaxes of G_r η − h_r), which makes
        // x feasible and is optimal for it (the cost grows with σ). Taking σ from the
        // solve instead would let round-off in σ, times a large ρ, pick the candidate.
        let mut x = sol.rows(0, nx).into_owned();
        for c in n..nx {
            let mut need = 0.0f64;
            for r in 0..rows - (nx - n) {
                if gf[(r, c)] != 0.0 {
                    let g_eta: f64 = (0..n).map(|j| gf[(r, j)] * x[j]).sum();
                    let mag: f64 = (0..n).map(|j| (gf[(r, j)] * x[j]).abs()).sum();
                    // An active row is met to round-off only; with ρ = 10¹⁰ a 10⁻¹⁷
                    // excess would cost 10⁻⁷, so excesses at round-off count as 0.
                    let excess = g_eta - hf[r];
                    if excess > 1e-14 * (1.0 + hf[r].abs() + mag) {
                        need = need.max(excess);
                    }
                }
            }
            x[c] = need;
        }
        let cost = 0.5 * (x.transpose() * &p * &x)[0] + q.dot(&x);
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, x));
        }
    };
    for_each_subset(rows, nx, &mut visit);
    best.expect("the soft QP is always feasible")
        .1
        .rows(0, n)
        .into_owned()
}

fn rel_err(eta: &[f64], reference: &DVector<f64>) -> f64 {
    eta.iter()
        .zip(reference.iter())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / reference.amax().max(1.0)
}

/// Instances that once made the warm start accept a wrong point (a bound of 10⁹ hid
/// the violation of the other rows; ρ = 10¹⁰ hid a negative limit multiplier), and
/// correlated random sequences with one-sided wide bounds, rate bounds, the slack in
/// use and small to large ρ — every `Solved` answer against the exact minimiser of the
/// full soft QP.
#[test]
fn agrees_with_full_soft_qp_enumeration_on_hard_cases() {
    let g = paper_gains();
    let mut worst: f64 = 0.0;
    // 1. A very wide lower bound.
    for lo in [-1e9, -1e12, -1e30] {
        let s = QpSettings::default();
        let mut qp = ConstrainedMpc::new(&g, &s).unwrap();
        let z = [-0.2, 0.0, 0.0, 0.0];
        let out = qp.solve(&z, 0.0, lo, 0.1127);
        let taus = uniform(g.tp, s.n_points);
        let (gf, hf) = soft_rows(&g, &taus, 0.0, lo, 0.1127, None);
        let reference = soft_reference(&g, &z, s.slack_weight, &gf, &hf);
        if out.status == QpStatus::Solved {
            let e = rel_err(out.eta, &reference);
            assert!(e <= 1e-7, "v_lo = {lo}: {:?} |Δη| = {e:e}", out.method);
            worst = worst.max(e);
        }
    }
    // 2. A large slack weight, from a warm start.
    let s = QpSettings {
        slack_weight: 1e10,
        ..QpSettings::default()
    };
    let mut qp = ConstrainedMpc::new(&g, &s).unwrap();
    let (lo, hi) = (-1e3, 0.122_510_041_412_629_06);
    let taus = uniform(g.tp, s.n_points);
    for f in [1.054_858_964_300_696_5, 0.907_820_198_024_183_7] {
        let z = [-0.2 * f, 0.0, 0.0, 0.0];
        let out = qp.solve(&z, 0.0, lo, hi);
        let (gf, hf) = soft_rows(&g, &taus, 0.0, lo, hi, None);
        let reference = soft_reference(&g, &z, s.slack_weight, &gf, &hf);
        assert_eq!(out.status, QpStatus::Solved);
        let e = rel_err(out.eta, &reference);
        assert!(e <= 1e-7, "ρ = 1e10: {:?} |Δη| = {e:e}", out.method);
        worst = worst.max(e);
    }
    // 3. Correlated random sequences (the warm start's home ground).
    let mut rng = Rng(4242);
    let (mut solved, mut warm, mut slack) = (0, 0, 0);
    for (rate, rho) in [
        (None, 1e4),
        (None, 1.0),
        (Some((-0.3, 0.3)), 1e4),
        (Some((-0.3, 0.3)), 0.05),
        (None, 1e8),
    ] {
        let s = QpSettings {
            n_points: 3,
            rate_bounds: rate,
            slack_weight: rho,
            ..QpSettings::default()
        };
        let taus = uniform(g.tp, 3);
        let mut qp = ConstrainedMpc::new(&g, &s).unwrap();
        let (mut z, mut v_now, mut v_lo, mut v_hi) = random_instance(&mut rng, 0.6);
        for i in 0..60 {
            if i % 12 == 0 {
                (z, v_now, v_lo, v_hi) = random_instance(&mut rng, 0.6);
                if rng.uniform() > 0.5 {
                    v_lo = -1e9; // one-sided
                }
            } else {
                for zi in z.iter_mut() {
                    *zi += 0.05 * rng.uniform();
                }
                v_now += 0.02 * rng.uniform();
            }
            let out = qp.solve(&z, v_now, v_lo, v_hi);
            if out.status != QpStatus::Solved {
                continue;
            }
            solved += 1;
            warm += usize::from(out.method == QpMethod::WarmStart);
            slack += usize::from(out.slack_max > s.slack_tol);
            let (gf, hf) = soft_rows(&g, &taus, v_now, v_lo, v_hi, rate);
            let reference = soft_reference(&g, &z, rho, &gf, &hf);
            let e = rel_err(out.eta, &reference);
            assert!(
                e <= 1e-7,
                "rate {rate:?}, ρ {rho}, instant {i}: {:?} |Δη| = {e:e}",
                out.method
            );
            worst = worst.max(e);
        }
    }
    println!(
        "full soft-QP enumeration: worst relative |Δη| {worst:e}; {solved}/300 solved, \
         {warm} warm-started, {slack} with the slack in use"
    );
    assert!(
        solved >= 295 && warm > 100 && slack > 20,
        "{solved} {warm} {slack}"
    );
}
