//! Voltage-dependent loads: the paper's exponential model (eq. 2) and the ZIP model of
//! PSS/E, with the standard low-voltage conversion to constant impedance.
//!
//! Per load bus, with the power-flow voltage V0 and load P0 + jQ0 (pu on the system base):
//! - exponential: P(V) = P0·(V/V0)^kp, Q(V) = Q0·(V/V0)^kq (kp = kq = 0 constant power,
//!   1 constant current, 2 constant impedance);
//! - ZIP: P(V) = P0·[z·(V/V0)² + i·(V/V0) + p] with z + i + p = 1 (likewise Q).
//!
//! Both are sums of power terms c·V^e ([`LoadTerm`]). Below a threshold voltage V_b a
//! term with e < 2 becomes a constant impedance matched at V_b: c·V_b^e·(V/V_b)² — so
//! that a fault cannot ask a constant-power load for its power at V → 0, where the
//! network equations have no solution. Constant-power terms (e < 1) convert below
//! [`LoadModel::power_to_impedance_below`] (default 0.7 pu, PSS/E's PQBRAK default), and
//! constant-current terms (1 ≤ e < 2) below [`LoadModel::current_to_impedance_below`]
//! (default 0 = never, as ANDES: a constant current stays bounded at any voltage).
//!
//! The network formulations see a load as the constant admittance of its power-flow
//! point, y0 = (P0 − jQ0)/V0², plus a correction current (the algebraic formulation only):
//! I_c(V) = V·[(P(|V|) − jQ(|V|))/|V|² − (P0 − jQ0)/V0²], which vanishes identically for
//! a constant-impedance load.

use num_complex::Complex64;

use crate::SimError;

/// How one of a load's powers (P or Q) depends on its voltage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoadCharacteristic {
    /// P = P0·(V/V0)^k (k ≥ 0).
    Exponential(f64),
    /// P = P0·[z (V/V0)² + i (V/V0) + p], fractions summing to 1.
    Zip { z: f64, i: f64, p: f64 },
}

impl LoadCharacteristic {
    /// Whether it is a constant impedance (the reduced formulation's only load).
    pub fn is_impedance(&self) -> bool {
        match *self {
            LoadCharacteristic::Exponential(k) => k == 2.0,
            LoadCharacteristic::Zip { z, .. } => z == 1.0,
        }
    }

    /// Its power terms c·V^e for a load of `p0` [pu] at the power-flow voltage `v0` [pu].
    fn terms(&self, p0: f64, v0: f64) -> Vec<LoadTerm> {
        let term = |share: f64, e: f64| LoadTerm {
            c: p0 * share / v0.powf(e),
            e,
        };
        match *self {
            LoadCharacteristic::Exponential(k) => vec![term(1.0, k)],
            LoadCharacteristic::Zip { z, i, p } => [(z, 2.0), (i, 1.0), (p, 0.0)]
                .into_iter()
                .filter(|&(s, _)| s != 0.0)
                .map(|(s, e)| term(s, e))
                .collect(),
        }
    }

    pub(crate) fn check(&self, key: &str) -> Result<(), SimError> {
        let bad = |value: String, reason: &str| SimError::InvalidSetting {
            key: key.into(),
            value,
            reason: reason.into(),
        };
        match *self {
            LoadCharacteristic::Exponential(k) => {
                if !(k.is_finite() && (0.0..=10.0).contains(&k)) {
                    return Err(bad(k.to_string(), "the exponent must lie in [0, 10]"));
                }
            }
            LoadCharacteristic::Zip { z, i, p } => {
                let v = format!("[z, i, p] = [{z}, {i}, {p}]");
                if ![z, i, p].iter().all(|s| s.is_finite() && *s >= 0.0) {
                    return Err(bad(v, "the fractions must be finite and ≥ 0"));
                }
                if (z + i + p - 1.0).abs() > 1e-12 {
                    return Err(bad(v, "the fractions must sum to 1"));
                }
            }
        }
        Ok(())
    }
}

/// The load model of every load (`[loads]` of a design).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadModel {
    /// Active power.
    pub p: LoadCharacteristic,
    /// Reactive power.
    pub q: LoadCharacteristic,
    /// Constant-power terms become constant impedance below this voltage [pu] (0 = never).
    pub power_to_impedance_below: f64,
    /// Constant-current terms become constant impedance below this voltage [pu] (0 = never).
    pub current_to_impedance_below: f64,
}

impl Default for LoadModel {
    /// Constant impedance (the paper's reproduction and the reduced formulation).
    fn default() -> Self {
        LoadModel {
            p: LoadCharacteristic::Exponential(2.0),
            q: LoadCharacteristic::Exponential(2.0),
            power_to_impedance_below: 0.7,
            current_to_impedance_below: 0.0,
        }
    }
}

impl LoadModel {
    /// Whether every load is a constant impedance.
    pub fn is_impedance(&self) -> bool {
        self.p.is_impedance() && self.q.is_impedance()
    }

    /// Check the model, naming the key (`loads.*`).
    pub fn validate(&self) -> Result<(), SimError> {
        for (c, exponent, shares) in [
            (&self.p, "loads.kp", "loads.zip_p"),
            (&self.q, "loads.kq", "loads.zip_q"),
        ] {
            c.check(match c {
                LoadCharacteristic::Exponential(_) => exponent,
                LoadCharacteristic::Zip { .. } => shares,
            })?;
        }
        for (key, v) in [
            (
                "loads.power_to_impedance_below",
                self.power_to_impedance_below,
            ),
            (
                "loads.current_to_impedance_below",
                self.current_to_impedance_below,
            ),
        ] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return Err(SimError::InvalidSetting {
                    key: key.into(),
                    value: v.to_string(),
                    reason: "must lie in [0, 1) pu (0 = never convert)".into(),
                });
            }
        }
        Ok(())
    }

    /// The load of one bus: `s0` = P0 + jQ0 [pu] at the power-flow voltage `v0` [pu].
    pub fn bus_load(&self, s0: Complex64, v0: f64) -> BusLoad {
        let threshold = |e: f64| {
            if e >= 2.0 {
                0.0
            } else if e < 1.0 {
                self.power_to_impedance_below
            } else {
                self.current_to_impedance_below
            }
        };
        let with_threshold = |t: Vec<LoadTerm>| {
            t.into_iter()
                .map(|t| (t, threshold(t.e)))
                .collect::<Vec<_>>()
        };
        BusLoad {
            y0: s0.conj() / (v0 * v0),
            p: with_threshold(self.p.terms(s0.re, v0)),
            q: with_threshold(self.q.terms(s0.im, v0)),
        }
    }
}

/// A power term c·V^e [pu] (V in pu).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadTerm {
    pub c: f64,
    pub e: f64,
}

/// One bus's load: its power terms (each with its conversion voltage) and the constant
/// admittance y0 of its power-flow point, which the network matrix already holds.
#[derive(Debug, Clone, PartialEq)]
pub struct BusLoad {
    /// (P0 − jQ0)/V0² [pu].
    pub y0: Complex64,
    /// Active-power terms and the voltage below which each is an impedance.
    pub p: Vec<(LoadTerm, f64)>,
    /// Reactive-power terms likewise.
    pub q: Vec<(LoadTerm, f64)>,
}

/// Σ c·V^e of the terms at |V| = `v`, each converted to c·V_b^e·(V/V_b)² below its V_b.
#[inline]
fn power(terms: &[(LoadTerm, f64)], v: f64) -> f64 {
    terms
        .iter()
        .map(|&(t, vb)| {
            if v < vb {
                t.c * vb.powf(t.e) * (v / vb) * (v / vb)
            } else if t.e == 0.0 {
                t.c
            } else if t.e == 1.0 {
                t.c * v
            } else if t.e == 2.0 {
                t.c * v * v
            } else {
                t.c * v.powf(t.e)
            }
        })
        .sum()
}

impl BusLoad {
    /// Whether it is a constant impedance at every voltage (no correction current).
    pub fn is_impedance(&self) -> bool {
        self.p.iter().chain(&self.q).all(|(t, _)| t.e == 2.0)
    }

    /// P(|V|) + jQ(|V|) [pu] drawn at voltage magnitude `v` [pu].
    pub fn power(&self, v: f64) -> Complex64 {
        Complex64::new(power(&self.p, v), power(&self.q, v))
    }

    /// The correction current I_c(V) = V·[conj(S(|V|))/|V|² − y0] [pu] drawn beyond the
    /// constant admittance y0 (0 at V = 0: every term is an impedance there, or a
    /// constant current whose direction is undefined — taken as 0).
    #[inline]
    pub fn correction(&self, v: Complex64) -> Complex64 {
        let v2 = v.norm_sqr();
        if v2 == 0.0 {
            return Complex64::new(0.0, 0.0);
        }
        let s = self.power(v2.sqrt());
        v * (s.conj() / v2 - self.y0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_model_draws_its_closed_form_power() {
        let s0 = Complex64::new(0.8, 0.3);
        let v0 = 0.97;
        for (k, name) in [(0.0, "P"), (1.0, "I"), (2.0, "Z"), (1.5, "1.5")] {
            let m = LoadModel {
                p: LoadCharacteristic::Exponential(k),
                q: LoadCharacteristic::Exponential(k),
                power_to_impedance_below: 0.0,
                current_to_impedance_below: 0.0,
            };
            let l = m.bus_load(s0, v0);
            for v in [0.3, 0.8, 0.97, 1.1] {
                let want = s0 * (v / v0).powf(k);
                assert!((l.power(v) - want).norm() < 1e-14, "{name} at {v}");
                // The network sees y0·V plus the correction: together conj(S/V).
                let vc = Complex64::from_polar(v, 0.4);
                let i = l.y0 * vc + l.correction(vc);
                assert!(
                    (i - (want / vc).conj()).norm() < 1e-14,
                    "{name} current at {v}"
                );
            }
            assert_eq!(l.is_impedance(), k == 2.0);
        }
        // ZIP with shares.
        let m = LoadModel {
            p: LoadCharacteristic::Zip {
                z: 0.5,
                i: 0.3,
                p: 0.2,
            },
            ..LoadModel::default()
        };
        let l = m.bus_load(s0, v0);
        let a: f64 = 0.9 / v0;
        let want = 0.8 * (0.5 * a * a + 0.3 * a + 0.2);
        assert!((l.power(0.9).re - want).abs() < 1e-14);
    }

    #[test]
    fn low_voltage_conversion_is_continuous_and_an_impedance_below() {
        let m = LoadModel {
            p: LoadCharacteristic::Exponential(0.0),
            q: LoadCharacteristic::Exponential(1.0),
            power_to_impedance_below: 0.7,
            current_to_impedance_below: 0.5,
        };
        let l = m.bus_load(Complex64::new(1.0, 0.4), 1.0);
        let eps = 1e-12;
        assert!((l.power(0.7 - eps).re - l.power(0.7 + eps).re).abs() < 1e-11);
        assert!((l.power(0.5 - eps).im - l.power(0.5 + eps).im).abs() < 1e-11);
        // Below: P ∝ V² (1.0 at 0.7 → 1/4 of that at 0.35).
        assert!((l.power(0.35).re - 0.25).abs() < 1e-14);
        assert!((l.power(0.25).im - 0.4 * 0.5 * 0.25).abs() < 1e-14);
    }

    #[test]
    fn bad_settings_are_refused_naming_the_key() {
        let m = LoadModel {
            p: LoadCharacteristic::Zip {
                z: 0.5,
                i: 0.6,
                p: 0.0,
            },
            ..LoadModel::default()
        };
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("loads.zip_p") && e.contains("sum to 1"), "{e}");
        let m = LoadModel {
            power_to_impedance_below: 1.2,
            ..LoadModel::default()
        };
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("power_to_impedance_below"), "{e}");
    }
}
