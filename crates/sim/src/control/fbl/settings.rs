//! The `[control]` section shared by the feedback-linearizing controllers
//! ([`FblSettings`]), the Lie-derivative source ([`LieSource`]) and the size limits.

use serde::{Deserialize, Serialize};

use crate::SimError;

/// Largest number of controlled machines (stack workspaces of the input solve).
pub const MAX_CONTROLLED: usize = 16;

/// Default guard ratio ρ: hold the input while the decoupling term is below 5 % of its
/// value at the operating point.
pub const DEFAULT_SINGULAR_RATIO: f64 = 0.05;

/// Where the Lie derivatives come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LieSource {
    /// The published decentralized expressions (local measurements).
    Paper,
    /// The exact derivatives of the full multimachine model (automatic differentiation).
    Exact,
}

impl LieSource {
    /// `paper` or `exact`.
    pub fn as_str(self) -> &'static str {
        match self {
            LieSource::Paper => "paper",
            LieSource::Exact => "exact",
        }
    }
}

impl std::str::FromStr for LieSource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(LieSource::Paper),
            "exact" => Ok(LieSource::Exact),
            _ => Err(format!(
                "`{s}` is not a Lie-derivative source (paper | exact)"
            )),
        }
    }
}

fn default_ratio() -> f64 {
    DEFAULT_SINGULAR_RATIO
}

/// The `[control]` section: settings shared by the feedback-linearizing controllers.
///
/// ```toml
/// [control]
/// machines = ["G3", "G4"]        # controlled machines (names of the machine table)
/// lie = "paper"                  # "paper" | "exact"
/// omega_ref = 376.99111843077515 # speed reference [rad/s]; default: the system's ω0
/// singular_ratio = 0.05          # guard: hold Vc while |D| < ratio·|D(x0)|, 0 < ratio < 1
/// anti_windup = false            # conditional integration of the MPC state ṽ
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FblSettings {
    /// Controlled machines by name.
    pub machines: Vec<String>,
    /// Lie-derivative source.
    pub lie: LieSource,
    /// Speed reference ω_ref [rad/s] of the output h = ω − ω_ref (None: the system's ω0).
    #[serde(default)]
    pub omega_ref: Option<f64>,
    /// Guard ratio ρ (see the module documentation).
    #[serde(default = "default_ratio")]
    pub singular_ratio: f64,
    /// Conditional integration of the MPC state (see the module documentation).
    #[serde(default)]
    pub anti_windup: bool,
}

impl FblSettings {
    /// Settings for `machines` with the given source and the defaults otherwise.
    pub fn new(machines: &[&str], lie: LieSource) -> Self {
        FblSettings {
            machines: machines.iter().map(|s| s.to_string()).collect(),
            lie,
            omega_ref: None,
            singular_ratio: DEFAULT_SINGULAR_RATIO,
            anti_windup: false,
        }
    }

    /// Check the settings on their own (names are resolved against a plant by
    /// [`FblCore::new`](super::FblCore::new)). Keys are named as in the `[control]`
    /// section.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |key: &str, value: String, reason: &str| SimError::InvalidSetting {
            key: format!("control.{key}"),
            value,
            reason: reason.into(),
        };
        if self.machines.is_empty() {
            return Err(bad(
                "machines",
                "[]".into(),
                "name at least one controlled machine",
            ));
        }
        if self.machines.len() > MAX_CONTROLLED {
            return Err(bad(
                "machines",
                format!("{} machines", self.machines.len()),
                &format!("at most {MAX_CONTROLLED} controlled machines"),
            ));
        }
        for (k, name) in self.machines.iter().enumerate() {
            if self.machines[..k].contains(name) {
                return Err(bad(
                    "machines",
                    format!("{:?}", self.machines),
                    &format!("`{name}` is named twice"),
                ));
            }
        }
        if let Some(w) = self.omega_ref
            && !(w.is_finite() && w > 0.0)
        {
            return Err(bad(
                "omega_ref",
                w.to_string(),
                "must be a finite speed > 0 [rad/s]",
            ));
        }
        let r = self.singular_ratio;
        if !(r.is_finite() && r > 0.0 && r < 1.0) {
            return Err(bad("singular_ratio", r.to_string(), "must lie in (0, 1)"));
        }
        Ok(())
    }
}
