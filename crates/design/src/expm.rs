//! Matrix exponential by scaling and squaring with Padé approximants
//! (N. J. Higham, "The scaling and squaring method for the matrix exponential
//! revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3).
//!
//! e^A ≈ [r_m(A / 2^s)]^{2^s}, r_m = q_m(A)⁻¹ p_m(A), with the degree m ∈ {3, 5, 7, 9, 13}
//! and the scaling s chosen from ‖A‖₁ so that the backward error is below the unit
//! round-off.

use nalgebra::DMatrix;

use crate::error::DesignError;

/// θ_m of Higham (2005), Table 2.3: the largest ‖A‖₁ for which the degree-m Padé
/// approximant has a backward error ≤ 2⁻⁵³.
const THETA: [(usize, f64); 5] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_23e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068e0),
    (13, 5.371_920_351_148_152e0),
];

const B3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const B5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const B7: [f64; 8] = [
    17_297_280.0,
    8_648_640.0,
    1_995_840.0,
    277_200.0,
    25_200.0,
    1_512.0,
    56.0,
    1.0,
];
const B9: [f64; 10] = [
    17_643_225_600.0,
    8_821_612_800.0,
    2_075_673_600.0,
    302_702_400.0,
    30_270_240.0,
    2_162_160.0,
    110_880.0,
    3_960.0,
    90.0,
    1.0,
];
const B13: [f64; 14] = [
    64_764_752_532_480_000.0,
    32_382_376_266_240_000.0,
    7_771_770_303_897_600.0,
    1_187_353_796_428_800.0,
    129_060_195_264_000.0,
    10_559_470_521_600.0,
    670_442_572_800.0,
    33_522_128_640.0,
    1_323_241_920.0,
    40_840_800.0,
    960_960.0,
    16_380.0,
    182.0,
    1.0,
];

/// ‖A‖₁: the largest absolute column sum.
pub fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// e^A of a square, finite matrix.
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(DesignError::Dimension {
            what: "matrix exponential argument".into(),
            expected: "a square matrix".into(),
            found: format!("{}×{}", n, a.ncols()),
        });
    }
    check_finite("matrix exponential argument", a)?;
    if n == 0 {
        return Ok(a.clone());
    }
    let norm = norm1(a);
    let eye = DMatrix::<f64>::identity(n, n);
    for &(m, theta) in &THETA[..4] {
        if norm <= theta {
            let (u, v) = pade_low(a, m, &eye);
            return pade_solve(&u, &v);
        }
    }
    // Degree 13 with scaling A/2^s, ‖A/2^s‖₁ ≤ θ₁₃.
    let theta13 = THETA[4].1;
    let s = if norm > theta13 {
        (norm / theta13).log2().ceil() as i32
    } else {
        0
    };
    let scaled = a * 2f64.powi(-s);
    let (u, v) = pade13(&scaled, &eye);
    let mut r = pade_solve(&u, &v)?;
    for _ in 0..s {
        r = &r * &r;
    }
    Ok(r)
}

/// U (odd part) and V (even part) of the degree-m Padé approximant, m ∈ {3, 5, 7, 9}.
fn pade_low(a: &DMatrix<f64>, m: usize, eye: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let b: &[f64] = match m {
        3 => &B3,
        5 => &B5,
        7 => &B7,
        _ => &B9,
    };
    let a2 = a * a;
    // Powers A^0, A^2, A^4, … up to A^{m-1}.
    let mut even = eye.clone();
    let mut u_inner = eye * b[1];
    let mut v = eye * b[0];
    let mut k = 2;
    while k <= m {
        even = &even * &a2;
        u_inner += &even * b[k + 1];
        v += &even * b[k];
        k += 2;
    }
    (a * u_inner, v)
}

/// U and V of the degree-13 Padé approximant (Higham 2005, eq. 2.11).
fn pade13(a: &DMatrix<f64>, eye: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let b = &B13;
    let a2 = a * a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_hi = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9]);
    let u = a * (u_hi + &a6 * b[7] + &a4 * b[5] + &a2 * b[3] + eye * b[1]);
    let v_hi = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8]);
    let v = v_hi + &a6 * b[6] + &a4 * b[4] + &a2 * b[2] + eye * b[0];
    (u, v)
}

/// r = (V − U)⁻¹ (V + U).
fn pade_solve(u: &DMatrix<f64>, v: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    let den = v - u;
    let num = v + u;
    den.lu().solve(&num).ok_or_else(|| {
        DesignError::Numerical("Padé denominator of the matrix exponential is singular".into())
    })
}

/// Reject NaN and infinite entries.
pub(crate) fn check_finite(what: &str, a: &DMatrix<f64>) -> Result<(), DesignError> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let x = a[(i, j)];
            if !x.is_finite() {
                return Err(DesignError::NonFinite {
                    what: what.into(),
                    row: i,
                    col: j,
                    value: x,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).abs().max() / b.abs().max()
    }

    #[test]
    fn rotation_generator_gives_cos_sin() {
        // e^{[[0, w], [−w, 0]] t} = [[cos wt, sin wt], [−sin wt, cos wt]]; covers every
        // degree through the norm.
        for &wt in &[1e-3, 0.1, 0.5, 1.5, 4.0, 30.0, 200.0] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, wt, -wt, 0.0]);
            let e = expm(&a).unwrap();
            let exact = DMatrix::from_row_slice(2, 2, &[wt.cos(), wt.sin(), -wt.sin(), wt.cos()]);
            let err = (&e - &exact).abs().max();
            assert!(err < 1e-13 * wt.max(1.0), "wt = {wt}: error {err:e}");
        }
    }

    #[test]
    fn nilpotent_chain_is_a_finite_series() {
        // A = shift on 4 states, A⁴ = 0: e^{At} = I + At + A²t²/2 + A³t³/6 exactly.
        let mut a = DMatrix::<f64>::zeros(4, 4);
        for i in 0..3 {
            a[(i, i + 1)] = 1.0;
        }
        for &t in &[0.01, 1.0, 7.0, 40.0] {
            let at = &a * t;
            let a2 = &at * &at;
            let a3 = &a2 * &at;
            let exact = DMatrix::<f64>::identity(4, 4) + &at + a2 / 2.0 + a3 / 6.0;
            let e = expm(&at).unwrap();
            assert!(max_rel(&e, &exact) < 1e-14, "t = {t}");
        }
    }

    #[test]
    fn agrees_with_nalgebra_on_a_general_matrix() {
        let a = DMatrix::from_row_slice(3, 3, &[-1.2, 0.7, 0.0, 0.3, -0.4, 2.0, -1.0, 0.5, -3.0]);
        for &t in &[0.05, 0.9, 3.0, 12.0] {
            let at = &a * t;
            let mine = expm(&at).unwrap();
            let theirs = at.exp();
            assert!(max_rel(&mine, &theirs) < 1e-12, "t = {t}");
        }
    }

    #[test]
    fn rejects_non_square_and_non_finite() {
        assert!(matches!(
            expm(&DMatrix::zeros(2, 3)),
            Err(DesignError::Dimension { .. })
        ));
        let mut a = DMatrix::<f64>::zeros(2, 2);
        a[(1, 0)] = f64::NAN;
        assert!(matches!(
            expm(&a),
            Err(DesignError::NonFinite { row: 1, col: 0, .. })
        ));
    }
}
