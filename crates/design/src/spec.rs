//! Design-file sections owned by `excite-design`: `[plant]`, `[mpc]`, `[lqr]`.
//! (Contract for the workbench; fields and validation are completed with the design crate.)

use serde::Deserialize;

/// A semantic error in a design section: the dotted key, the offending value and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("key `{key}` = {value}: {reason}")]
pub struct SpecError {
    pub key: String,
    pub value: String,
    pub reason: String,
}

/// `[plant]`: the linear model (Am, Bm, Cm) of the linearized subsystem, as rows.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    pub am: Vec<Vec<f64>>,
    pub bm: Vec<Vec<f64>>,
    pub cm: Vec<Vec<f64>>,
}

/// `[mpc]`: Laguerre CT-MPC parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSpec {}

/// `[lqr]`: LQR weights.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrSpec {}

impl PlantSpec {
    pub fn validate(&self) -> Result<(), SpecError> {
        Ok(())
    }
}
impl MpcSpec {
    pub fn validate(&self, _plant: &PlantSpec) -> Result<(), SpecError> {
        Ok(())
    }
}
impl LqrSpec {
    pub fn validate(&self, _plant: &PlantSpec) -> Result<(), SpecError> {
        Ok(())
    }
}
