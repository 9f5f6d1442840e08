//! End-to-end tests of `excite gains`.
#![allow(clippy::needless_range_loop)] // index loops read like the matrix algebra

use std::process::{Command, Output};

use serde_json::Value;

const EXE: &str = env!("CARGO_BIN_EXE_excite");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn run(args: &[&str]) -> Output {
    Command::new(EXE)
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run excite")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}
fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Butterworth coefficients of order 4: a₁ = √(4 + 2√2), a₂ = 2 + √2.
fn butterworth4() -> (f64, f64) {
    ((4.0 + 2.0 * 2f64.sqrt()).sqrt(), 2.0 + 2f64.sqrt())
}

#[test]
fn paper_text_output_has_every_table() {
    let o = run(&["gains", "designs/paper.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    for needle in [
        "Laguerre continuous-time MPC",
        "L(0) of input 1 (N = 4)",
        "Ω (4×4)",
        "Ψ (4×4)",
        "K_mpc (u̇ = −K_mpc X) (1×4)",
        "Closed-loop poles of A − B K_mpc",
        "ζ",
        "ωn [rad/s]",
        "verdict: stable",
        "K (u = −K xm) (1×3)",
        "Closed-loop poles of Am − Bm K",
        "Riccati residual",
        "Van Loan",
    ] {
        assert!(s.contains(needle), "missing “{needle}” in\n{s}");
    }
    // The K_mpc row as printed.
    assert!(
        s.contains("    1.952218    2.469117    2.202329    0.836797"),
        "{s}"
    );
    // L(0) = √3 · [1 1 1 1].
    assert!(
        s.contains("    1.732051    1.732051    1.732051    1.732051"),
        "{s}"
    );
    // LQR on the triple chain: Butterworth 3, K = [1, 2, 2].
    assert!(s.contains("    1.000000    2.000000    2.000000"), "{s}");
}

fn as_f64(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn matrix(v: &Value, rows: usize, cols: usize) -> Vec<Vec<f64>> {
    let a = v.as_array().expect("array of rows");
    assert_eq!(a.len(), rows);
    a.iter()
        .map(|r| {
            let r = r.as_array().expect("row");
            assert_eq!(r.len(), cols);
            r.iter().map(as_f64).collect()
        })
        .collect()
}

fn keys(v: &Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().expect("object").keys().cloned().collect();
    k.sort();
    k
}

#[test]
fn paper_json_has_the_pinned_shape_and_values() {
    let o = run(&["gains", "designs/paper.toml", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).expect("stdout is JSON only");
    assert_eq!(keys(&v), ["lqr", "mpc"]);
    let mpc = &v["mpc"];
    assert_eq!(
        keys(mpc),
        ["k", "l0", "n", "omega", "p", "poles", "psi", "tp"]
    );
    assert_eq!(keys(&v["lqr"]), ["k", "poles"]);

    assert_eq!(mpc["p"], serde_json::json!([1.5]));
    assert_eq!(mpc["n"], serde_json::json!([4]));
    assert!(mpc["n"][0].is_u64());
    assert_eq!(as_f64(&mpc["tp"]), 4.0);
    let l0: Vec<f64> = mpc["l0"].as_array().unwrap().iter().map(as_f64).collect();
    assert_eq!(l0, vec![3f64.sqrt(); 4]);

    let omega = matrix(&mpc["omega"], 4, 4);
    for i in 0..4 {
        for j in 0..4 {
            assert_eq!(omega[i][j], omega[j][i], "Ω symmetric");
        }
        assert!(omega[i][i] > 1.0, "Ω = ∫φQφᵀ + I has diagonal > 1");
    }
    let psi = matrix(&mpc["psi"], 4, 4);
    let k = matrix(&mpc["k"], 1, 4);
    // K = L(0)ᵀ Ω⁻¹ Ψ recomputed from the printed Ω and Ψ (Gauss–Jordan, 4×4).
    let mut aug: Vec<Vec<f64>> = (0..4)
        .map(|i| omega[i].iter().chain(psi[i].iter()).copied().collect())
        .collect();
    for c in 0..4 {
        let piv = (c..4)
            .max_by(|&a, &b| aug[a][c].abs().total_cmp(&aug[b][c].abs()))
            .unwrap();
        aug.swap(c, piv);
        let d = aug[c][c];
        for x in aug[c].iter_mut() {
            *x /= d;
        }
        for r in 0..4 {
            if r != c {
                let f = aug[r][c];
                let row_c = aug[c].clone();
                for (x, y) in aug[r].iter_mut().zip(row_c) {
                    *x -= f * y;
                }
            }
        }
    }
    for j in 0..4 {
        let kj: f64 = (0..4).map(|i| l0[i] * aug[i][4 + j]).sum();
        assert!((kj - k[0][j]).abs() < 1e-9 * k[0][j].abs(), "K[{j}]");
    }
    let expected = [1.952218, 2.469117, 2.202329, 0.836797];
    for (x, e) in k[0].iter().zip(expected) {
        assert!((x - e).abs() < 5e-7);
    }

    // Poles as [re, im] pairs: 4 for the augmented MPC loop, 3 for the LQR loop.
    let poles = |v: &Value, n: usize| -> Vec<(f64, f64)> {
        let a = v.as_array().unwrap();
        assert_eq!(a.len(), n);
        a.iter()
            .map(|p| {
                let p = p.as_array().unwrap();
                assert_eq!(p.len(), 2);
                (as_f64(&p[0]), as_f64(&p[1]))
            })
            .collect()
    };
    let mp = poles(&mpc["poles"], 4);
    assert!(mp.iter().all(|p| p.0 < 0.0));
    // The characteristic polynomial of A − BK_mpc for the 4-chain is
    // s⁴ + k₃ s³ + k₂ s² + k₁ s + k_y: the product of the poles is k_y.
    let prod: num_like::C = mp
        .iter()
        .fold(num_like::C(1.0, 0.0), |acc, &(re, im)| acc.mul(re, im));
    assert!((prod.0 - k[0][3]).abs() < 1e-9 && prod.1.abs() < 1e-9);
    let lp = poles(&v["lqr"]["poles"], 3);
    // Butterworth 3: −1 and −1/2 ± j√3/2.
    let mut lp_sorted = lp.clone();
    lp_sorted.sort_by(|a, b| a.1.total_cmp(&b.1));
    let s3 = 0.75f64.sqrt();
    for (p, e) in lp_sorted.iter().zip([(-0.5, -s3), (-1.0, 0.0), (-0.5, s3)]) {
        assert!(
            (p.0 - e.0).abs() < 1e-9 && (p.1 - e.1).abs() < 1e-9,
            "{p:?}"
        );
    }
    let lk = matrix(&v["lqr"]["k"], 1, 3);
    for (x, e) in lk[0].iter().zip([1.0, 2.0, 2.0]) {
        assert!((x - e).abs() < 1e-12);
    }
}

/// Complex product without a dependency.
mod num_like {
    #[derive(Clone, Copy)]
    pub struct C(pub f64, pub f64);
    impl C {
        pub fn mul(self, re: f64, im: f64) -> C {
            C(self.0 * re - self.1 * im, self.0 * im + self.1 * re)
        }
    }
}

#[test]
fn long_horizon_design_file_approaches_lqr() {
    // A design file with N = 8, Tp = 10 and the LQR on the *augmented* chain written
    // as a full 4-state plant: the MPC gain is within 3 % of the LQR gain.
    let dir = std::env::temp_dir().join(format!("excite-gains-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("long.toml");
    std::fs::write(
        &path,
        r#"name = "long"
[plant]
am = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
bm = [[0.0], [0.0], [1.0]]
cm = [[1.0, 0.0, 0.0]]
[mpc]
p = [1.5]
n = [8]
tp = 10
q = "output"
r = [1.0]
[lqr]
q = "output"
r = [[1.0]]
[system]
network = "case39.m"
machines = "machines.csv"
"#,
    )
    .unwrap();
    let o = run(&["gains", path.to_str().unwrap(), "--json"]);
    std::fs::remove_dir_all(&dir).ok();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let k = matrix(&v["mpc"]["k"], 1, 4);
    let (a1, a2) = butterworth4();
    for (x, e) in k[0].iter().zip([a1, a2, a1, 1.0]) {
        assert!(((x - e) / e).abs() < 0.03, "{x} vs {e}");
    }
    assert_eq!(v["mpc"]["l0"].as_array().unwrap().len(), 8);
}

#[test]
fn bench_mode_prints_timings() {
    let o = run(&["gains", "designs/paper.toml", "--bench", "--reps", "50"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("50 repetitions"), "{s}");
    assert!(s.contains("median") && s.contains("min"), "{s}");
    let line = s
        .lines()
        .find(|l| l.contains("full gain design"))
        .expect("full-design line");
    let median: f64 = line
        .split_whitespace()
        .rev()
        .nth(3)
        .unwrap()
        .parse()
        .expect("median in µs");
    assert!(median > 0.0);
}

/// `excite gains FIXTURE` fails with exit status 2, and stderr names the file and
/// contains every needle.
fn rejected(fixture: &str, needles: &[&str]) {
    let path = format!("tests/fixtures/design/{fixture}.toml");
    let o = run(&["gains", &path]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{fixture}: {err}");
    assert!(o.stdout.is_empty(), "{fixture}: nothing on stdout");
    assert!(!err.contains("panicked"), "{fixture}: {err}");
    assert!(err.contains(&path), "{fixture}: file not named in {err}");
    for n in needles {
        assert!(err.contains(n), "{fixture}: “{n}” not in {err}");
    }
}

#[test]
fn bad_values_are_rejected_with_key_and_value() {
    rejected("p_negative", &["key `mpc.p[0]` = -1.5", "positive"]);
    rejected("n_zero", &["key `mpc.n[0]` = 0", "Laguerre terms"]);
    rejected("tp_zero", &["key `mpc.tp` = 0", "horizon"]);
    rejected("mpc_r_zero", &["key `mpc.r[0]` = 0", "positive definite"]);
    rejected(
        "lqr_r_not_pd",
        &[
            "key `lqr.r` = [[-2]]",
            "not positive definite",
            "smallest eigenvalue -2",
        ],
    );
    rejected(
        "lqr_q_not_symmetric",
        &[
            "key `lqr.q` = [[1, 0.3, 0], [0, 1, 0], [0, 0, 1]]",
            "not symmetric",
            "[0][1] = 0.3",
        ],
    );
    rejected(
        "mpc_q_not_psd",
        &[
            "key `mpc.q` =",
            "not positive semidefinite",
            "smallest eigenvalue -0.5",
        ],
    );
    rejected(
        "mpc_q_wrong_size",
        &["key `mpc.q`", "expected 4×4", "found 3×3"],
    );
    rejected(
        "bm_wrong_rows",
        &["key `plant.bm` = [[0], [1]]", "expected 3"],
    );
    rejected(
        "am_ragged",
        &["key `plant.am[1]` = [0, 0]", "row 1 has 2 entries"],
    );
    rejected("p_per_input", &["key `mpc.p` = [1.5, 2]", "1 input"]);
    rejected("not_stabilizable", &["key `plant.bm`", "not stabilizable"]);
}

#[test]
fn bad_syntax_is_rejected_with_key_and_value() {
    rejected("missing_tp", &["missing field `tp`", "[mpc]"]);
    rejected(
        "unknown_key",
        &["unknown field `horizon`", "horizon = 10.0"],
    );
    rejected(
        "non_numeric_p",
        &["p = [\"fast\"]", "invalid type: string \"fast\""],
    );
}

#[test]
fn missing_file_and_bad_flags() {
    let o = run(&["gains", "tests/fixtures/design/no_such_file.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no_such_file.toml"));
    let o = run(&["gains", "designs/paper.toml", "--reps", "10"]);
    assert_eq!(o.status.code(), Some(2), "--reps needs --bench");
    let o = run(&["gains", "designs/paper.toml", "--bench", "--reps", "0"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["gains", "designs/paper.toml", "--json", "--bench"]);
    assert_eq!(o.status.code(), Some(2));
}
