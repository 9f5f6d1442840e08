//! Design-file sections owned by `excite-design`: `[plant]`, `[mpc]`, `[lqr]`.
//!
//! ```toml
//! [plant]                 # ẋm = Am xm + Bm u, y = Cm xm (matrices as arrays of rows)
//! am = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
//! bm = [[0.0], [0.0], [1.0]]
//! cm = [[1.0, 0.0, 0.0]]
//!
//! [mpc]                   # Laguerre CT-MPC, one entry per input in p, n, r
//! p = [1.5]               # Laguerre poles [1/s], > 0
//! n = [4]                 # Laguerre terms, 1 … 64
//! tp = 4.0                # prediction horizon [s], > 0
//! q = "output"            # "output" = q_scale · CᵀC on X = [ẋm; y], or a full (n+q)² matrix
//! # q_scale = 1.0         # only with q = "output", > 0
//! r = [1.0]               # input-rate weights, > 0
//!
//! [lqr]                   # LQR on (Am, Bm) itself
//! q = "output"            # "output" = q_scale · Cmᵀ Cm, or a full n × n matrix
//! r = [[1.0]]             # m × m, symmetric positive definite
//! ```
//!
//! Semantic errors name the dotted key and the offending value ([`SpecError`]).

use nalgebra::DMatrix;
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

use crate::error::{DesignError, fmt_mode, fmt_num};
use crate::lqr::check_stabilizable;
use crate::model::LinearModel;
use crate::mpc::MpcDesign;
use crate::weights::{check_pd, check_psd};

/// Largest number of Laguerre terms accepted per input.
pub const MAX_LAGUERRE_TERMS: usize = 64;

/// A semantic error in a design section: the dotted key, the offending value and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("key `{key}` = {value}: {reason}")]
pub struct SpecError {
    pub key: String,
    pub value: String,
    pub reason: String,
}

impl SpecError {
    fn new(key: impl Into<String>, value: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            value: value.into(),
            reason: reason.into(),
        }
    }
}

/// A state weight: `"output"` (CᵀC, scaled by `q_scale`) or a full matrix as rows.
#[derive(Debug, Clone, PartialEq)]
pub enum WeightSpec {
    /// Output weighting CᵀC.
    Output,
    /// A full symmetric PSD matrix, as rows.
    Matrix(Vec<Vec<f64>>),
}

impl<'de> Deserialize<'de> for WeightSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = WeightSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"output\" or a matrix given as an array of rows")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<WeightSpec, E> {
                if v == "output" {
                    Ok(WeightSpec::Output)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<WeightSpec, A::Error> {
                let mut rows = Vec::new();
                while let Some(row) = seq.next_element::<Vec<f64>>()? {
                    rows.push(row);
                }
                Ok(WeightSpec::Matrix(rows))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[plant]`: the linear model (Am, Bm, Cm) of the linearized subsystem, as rows.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Am, n × n.
    pub am: Vec<Vec<f64>>,
    /// Bm, n × m.
    pub bm: Vec<Vec<f64>>,
    /// Cm, q × n.
    pub cm: Vec<Vec<f64>>,
}

/// `[mpc]`: Laguerre CT-MPC parameters (see the module documentation).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSpec {
    /// Laguerre pole per input [1/s].
    pub p: Vec<f64>,
    /// Number of Laguerre terms per input.
    pub n: Vec<usize>,
    /// Prediction horizon [s].
    pub tp: f64,
    /// State weight on the augmented state X = [ẋm; y].
    pub q: WeightSpec,
    /// Scale of the output weighting (only with `q = "output"`); 1 when absent.
    #[serde(default)]
    pub q_scale: Option<f64>,
    /// Input-rate weight per input.
    pub r: Vec<f64>,
}

/// `[lqr]`: LQR weights on the plant's own state.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrSpec {
    /// State weight (n × n) or `"output"` (Cmᵀ Cm).
    pub q: WeightSpec,
    /// Scale of the output weighting (only with `q = "output"`); 1 when absent.
    #[serde(default)]
    pub q_scale: Option<f64>,
    /// Input weight, m × m symmetric positive definite.
    pub r: Vec<Vec<f64>>,
}

/// `[a, b, …]` with shortest round-trip formatting.
fn fmt_list<T: std::fmt::Display>(v: &[T]) -> String {
    let items: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("[{}]", items.join(", "))
}

fn fmt_rows(rows: &[Vec<f64>]) -> String {
    let items: Vec<String> = rows.iter().map(|r| fmt_list(r)).collect();
    format!("[{}]", items.join(", "))
}

/// A matrix from rows: non-empty, rectangular, finite.
fn matrix(key: &str, rows: &[Vec<f64>]) -> Result<DMatrix<f64>, SpecError> {
    let cols = rows.first().map_or(0, Vec::len);
    if rows.is_empty() || cols == 0 {
        return Err(SpecError::new(key, fmt_rows(rows), "empty matrix"));
    }
    for (i, row) in rows.iter().enumerate() {
        if row.len() != cols {
            return Err(SpecError::new(
                format!("{key}[{i}]"),
                fmt_list(row),
                format!("row {i} has {} entries but row 0 has {cols}", row.len()),
            ));
        }
        for (j, &x) in row.iter().enumerate() {
            if !x.is_finite() {
                return Err(SpecError::new(
                    format!("{key}[{i}][{j}]"),
                    x.to_string(),
                    "not a finite number",
                ));
            }
        }
    }
    Ok(DMatrix::from_fn(rows.len(), cols, |i, j| rows[i][j]))
}

/// A weight-check failure as a message for `key`.
fn weight_error(key: &str, value: String, e: DesignError) -> SpecError {
    let reason = match e {
        DesignError::NotSymmetric { row, col, a, b, .. } => {
            format!("not symmetric: entry [{row}][{col}] = {a} but [{col}][{row}] = {b}")
        }
        DesignError::NotDefinite {
            kind,
            min_eigenvalue,
            ..
        } => format!(
            "not positive {kind}: smallest eigenvalue {}",
            fmt_num(min_eigenvalue)
        ),
        DesignError::Dimension {
            expected, found, ..
        } => format!("expected {expected}, found {found}"),
        other => other.to_string(),
    };
    SpecError::new(key, value, reason)
}

/// Q from a weight spec: `"output"` → q_scale · CᵀC, or a checked n × n PSD matrix.
fn state_weight(
    section: &str,
    q: &WeightSpec,
    q_scale: Option<f64>,
    c: &DMatrix<f64>,
    what: &str,
) -> Result<DMatrix<f64>, SpecError> {
    let n = c.ncols();
    match q {
        WeightSpec::Output => {
            let s = q_scale.unwrap_or(1.0);
            if !(s.is_finite() && s > 0.0) {
                return Err(SpecError::new(
                    format!("{section}.q_scale"),
                    s.to_string(),
                    "the output weight scale must be a finite positive number",
                ));
            }
            Ok(c.transpose() * c * s)
        }
        WeightSpec::Matrix(rows) => {
            let key = format!("{section}.q");
            if let Some(s) = q_scale {
                return Err(SpecError::new(
                    format!("{section}.q_scale"),
                    s.to_string(),
                    "q_scale applies only to q = \"output\"; scale the matrix q instead",
                ));
            }
            let m = matrix(&key, rows)?;
            check_psd(what, &m, n).map_err(|e| {
                let e = match e {
                    DesignError::Dimension { found, .. } => DesignError::Dimension {
                        what: what.into(),
                        expected: format!("{n}×{n} ({what})"),
                        found,
                    },
                    e => e,
                };
                weight_error(&key, fmt_rows(rows), e)
            })?;
            Ok(m)
        }
    }
}

impl PlantSpec {
    /// The linear model, with every dimension checked.
    pub fn model(&self) -> Result<LinearModel, SpecError> {
        let am = matrix("plant.am", &self.am)?;
        let bm = matrix("plant.bm", &self.bm)?;
        let cm = matrix("plant.cm", &self.cm)?;
        let n = am.nrows();
        if am.ncols() != n {
            return Err(SpecError::new(
                "plant.am",
                fmt_rows(&self.am),
                format!("Am must be square, found {}×{}", n, am.ncols()),
            ));
        }
        if bm.nrows() != n {
            return Err(SpecError::new(
                "plant.bm",
                fmt_rows(&self.bm),
                format!(
                    "Bm has {} rows, expected {n} (the states of plant.am)",
                    bm.nrows()
                ),
            ));
        }
        if cm.ncols() != n {
            return Err(SpecError::new(
                "plant.cm",
                fmt_rows(&self.cm),
                format!(
                    "Cm has {} columns, expected {n} (the states of plant.am)",
                    cm.ncols()
                ),
            ));
        }
        LinearModel::new(am, bm, cm).map_err(|e| SpecError::new("plant", "", e.to_string()))
    }

    pub fn validate(&self) -> Result<(), SpecError> {
        self.model().map(|_| ())
    }
}

impl MpcSpec {
    /// The MPC design for `model`, with every parameter checked.
    pub fn design(&self, model: &LinearModel) -> Result<MpcDesign, SpecError> {
        let m = model.n_inputs();
        let per_input = |key: &str, len: usize, value: String| {
            if len == m {
                Ok(())
            } else {
                Err(SpecError::new(
                    format!("mpc.{key}"),
                    value,
                    format!(
                        "one entry per input is needed: the plant has {m} input(s) \
                         (columns of plant.bm), found {len}"
                    ),
                ))
            }
        };
        per_input("p", self.p.len(), fmt_list(&self.p))?;
        per_input("n", self.n.len(), fmt_list(&self.n))?;
        per_input("r", self.r.len(), fmt_list(&self.r))?;
        for (k, &p) in self.p.iter().enumerate() {
            if !(p.is_finite() && p > 0.0) {
                return Err(SpecError::new(
                    format!("mpc.p[{k}]"),
                    p.to_string(),
                    "the Laguerre pole must be a finite positive number (1/s)",
                ));
            }
        }
        for (k, &n) in self.n.iter().enumerate() {
            if n == 0 || n > MAX_LAGUERRE_TERMS {
                return Err(SpecError::new(
                    format!("mpc.n[{k}]"),
                    n.to_string(),
                    format!("the number of Laguerre terms must be 1 … {MAX_LAGUERRE_TERMS}"),
                ));
            }
        }
        if !(self.tp.is_finite() && self.tp > 0.0) {
            return Err(SpecError::new(
                "mpc.tp",
                self.tp.to_string(),
                "the prediction horizon must be a finite positive number of seconds",
            ));
        }
        for (k, &r) in self.r.iter().enumerate() {
            if !(r.is_finite() && r > 0.0) {
                return Err(SpecError::new(
                    format!("mpc.r[{k}]"),
                    r.to_string(),
                    "the input-rate weight must be finite and positive (R positive definite)",
                ));
            }
        }
        let (_, _, c) = model.augmented();
        let q = state_weight(
            "mpc",
            &self.q,
            self.q_scale,
            &c,
            "the weight on the augmented state [ẋm; y]",
        )?;
        let design = MpcDesign {
            p: self.p.clone(),
            n: self.n.clone(),
            tp: self.tp,
            q,
            r: self.r.clone(),
        };
        design
            .validate(model)
            .map_err(|e| SpecError::new("mpc", "", e.to_string()))?;
        Ok(design)
    }

    pub fn validate(&self, plant: &PlantSpec) -> Result<(), SpecError> {
        let model = plant.model()?;
        self.design(&model).map(|_| ())
    }
}

impl LqrSpec {
    /// The weights (Q, R) on the plant's own state and input.
    pub fn weights(&self, model: &LinearModel) -> Result<(DMatrix<f64>, DMatrix<f64>), SpecError> {
        let q = state_weight(
            "lqr",
            &self.q,
            self.q_scale,
            &model.cm,
            "the weight on the plant state xm",
        )?;
        let r = matrix("lqr.r", &self.r)?;
        let m = model.n_inputs();
        check_pd("R", &r, m).map_err(|e| {
            let e = match e {
                DesignError::Dimension { found, .. } => DesignError::Dimension {
                    what: "R".into(),
                    expected: format!("{m}×{m} (one row and column per input)"),
                    found,
                },
                e => e,
            };
            weight_error("lqr.r", fmt_rows(&self.r), e)
        })?;
        Ok((q, r))
    }

    /// Weights checked, and (Am, Bm) stabilizable.
    pub fn validate(&self, plant: &PlantSpec) -> Result<(), SpecError> {
        let model = plant.model()?;
        self.weights(&model)?;
        check_stabilizable(&model.am, &model.bm).map_err(|e| {
            let reason = match e {
                DesignError::NotStabilizable { re, im, .. } => format!(
                    "(Am, Bm) is not stabilizable, so the LQR has no stabilizing solution: \
                     the mode λ = {} of plant.am is not reached by the input",
                    fmt_mode(re, im)
                ),
                other => other.to_string(),
            };
            SpecError::new("plant.bm", fmt_rows(&plant.bm), reason)
        })
    }
}
