//! The `[control]` section shared by the feedback-linearizing controllers
//! ([`FblSettings`]), the Lie-derivative source ([`LieSource`]) and the size limits.

use serde::{Deserialize, Serialize};

use excite_sim::SimError;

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

/// The speed the output Δω is measured against (`[control] omega_ref`).
///
/// - `"nominal"` (default): ω_ref = ω0, h_i = ω_i − ω0 (the paper);
/// - `"coi"`: the centre-of-inertia speed, h_i = ω_i − ω_COI with
///   ω_COI = Σ_l H_l ω_l / Σ_l H_l over every machine: the law regulates the machine's
///   speed relative to the system's instead of pinning it to ω0 while the frequency
///   moves. With `lie = "exact"` the Lie derivatives are those of this output (a linear
///   function of every speed); with `lie = "paper"` the decentralized derivatives stay
///   local (only z̃₁ is re-centred: the COI acceleration and jerk are neglected);
/// - a number: a fixed speed [rad/s].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SpeedReference {
    #[default]
    Nominal,
    Coi,
    Fixed(f64),
}

impl SpeedReference {
    /// Key in design files and labels (`nominal`, `coi`, or the number).
    pub fn as_string(self) -> String {
        match self {
            SpeedReference::Nominal => "nominal".into(),
            SpeedReference::Coi => "coi".into(),
            SpeedReference::Fixed(w) => w.to_string(),
        }
    }
}

impl Serialize for SpeedReference {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            SpeedReference::Fixed(w) => s.serialize_f64(*w),
            other => s.serialize_str(&other.as_string()),
        }
    }
}

impl<'de> Deserialize<'de> for SpeedReference {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = SpeedReference;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"nominal\", \"coi\" or a speed in rad/s")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                match v {
                    "nominal" => Ok(SpeedReference::Nominal),
                    "coi" => Ok(SpeedReference::Coi),
                    _ => Err(E::custom(format!(
                        "`{v}` is not a speed reference (\"nominal\", \"coi\" or a speed in rad/s)"
                    ))),
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Self::Value, E> {
                Ok(SpeedReference::Fixed(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
                Ok(SpeedReference::Fixed(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
                Ok(SpeedReference::Fixed(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

impl std::str::FromStr for SpeedReference {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "nominal" => Ok(SpeedReference::Nominal),
            "coi" => Ok(SpeedReference::Coi),
            _ => s
                .parse::<f64>()
                .map(SpeedReference::Fixed)
                .map_err(|_| format!("`{s}` is not a speed reference (nominal | coi | rad/s)")),
        }
    }
}

/// The regulated output of each controlled machine (`[control] output`).
///
/// - `"speed"` (default, the paper): y_i = Δω_i (against the speed reference), relative
///   degree 3 from Vc_i;
/// - `"speed_angle"`: y_i = Δω_i + c·Δδ_i with c = `angle_gain` [1/s] and
///   Δδ_i = δ_i − δ_i(x0) [rad] (with `omega_ref = "coi"` both terms are taken relative
///   to the centre of inertia: Δω_i − Δω_COI + c·(Δ(δ_i − δ_COI))), so y is in rad/s.
///
/// **Relative degree and decoupling of `speed_angle`.** With g_j = (KA_j/TA_j)·e_{Efd_j}
/// (the only place Vc enters), δ̇_i = Δω_i and Δω̇_i = f_ω_i(δ, E', …) free of every Efd:
///
/// ```text
/// L_g y_i      = 0,   L_g L_f y_i = Df_ω_i[g] + c·Df_δ_i[g] = 0 + c·0 = 0,
/// L_f y_i      = L_f Δω_i + c·Δω_i,
/// L_f² y_i     = L_f² Δω_i + c·L_f Δω_i,
/// L_f³ y_i     = L_f³ Δω_i + c·L_f² Δω_i,
/// L_{g_j} L_f² y_i = L_{g_j} L_f² Δω_i + c·L_{g_j} L_f Δω_i = L_{g_j} L_f² Δω_i,
/// ```
///
/// so the relative degree stays 3, the decoupling matrix D is the paper output's
/// (its invertibility and the guard are unchanged), and the linear design is the same
/// chain of three integrators on z̃ = [y, L_f y, L_f² y]. What changes is the zero
/// dynamics: on y ≡ 0 the angle obeys Δδ̇_i = −c·Δδ_i, so the rotor-angle direction the
/// speed output leaves free (a near-neutral mode at the operating point) decays at the
/// rate c — the sliding variable s = Δω + c·Δδ of sliding-mode excitation control, here
/// as the output of an input–output linearization. c = 0 is the speed output exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FblOutput {
    #[default]
    Speed,
    SpeedAngle,
}

impl FblOutput {
    /// `speed` or `speed_angle` (the key in design files).
    pub fn as_str(self) -> &'static str {
        match self {
            FblOutput::Speed => "speed",
            FblOutput::SpeedAngle => "speed_angle",
        }
    }
}

impl std::str::FromStr for FblOutput {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "speed" => Ok(FblOutput::Speed),
            "speed_angle" => Ok(FblOutput::SpeedAngle),
            _ => Err(format!("`{s}` is not an FBL output (speed | speed_angle)")),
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
/// omega_ref = "nominal"          # "nominal" (ω0) | "coi" | a speed [rad/s]
/// output = "speed"               # "speed" (Δω) | "speed_angle" (Δω + angle_gain·Δδ)
/// angle_gain = 0.0               # c [1/s] of "speed_angle", ≥ 0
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
    /// Speed reference of the output h = ω − ω_ref ([`SpeedReference`]).
    #[serde(default)]
    pub omega_ref: SpeedReference,
    /// The regulated output ([`FblOutput`]).
    #[serde(default)]
    pub output: FblOutput,
    /// c [1/s] of the `speed_angle` output y = Δω + c·Δδ (0 for `speed`).
    #[serde(default)]
    pub angle_gain: f64,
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
            omega_ref: SpeedReference::Nominal,
            output: FblOutput::Speed,
            angle_gain: 0.0,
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
        if let SpeedReference::Fixed(w) = self.omega_ref
            && !(w.is_finite() && w > 0.0)
        {
            return Err(bad(
                "omega_ref",
                w.to_string(),
                "must be a finite speed > 0 [rad/s]",
            ));
        }
        let c = self.angle_gain;
        if !(c.is_finite() && c >= 0.0) {
            return Err(bad(
                "angle_gain",
                c.to_string(),
                "must be a finite rate ≥ 0 [1/s]",
            ));
        }
        match self.output {
            FblOutput::Speed if c != 0.0 => {
                return Err(bad(
                    "angle_gain",
                    c.to_string(),
                    "applies to output = \"speed_angle\" only (output is \"speed\")",
                ));
            }
            FblOutput::SpeedAngle if self.lie == LieSource::Paper => {
                return Err(bad(
                    "output",
                    "\"speed_angle\"".into(),
                    "the paper's closed-form Lie derivatives are those of the output Δω \
                     (\"speed\"); use lie = \"exact\" with another output",
                ));
            }
            _ => {}
        }
        let r = self.singular_ratio;
        if !(r.is_finite() && r > 0.0 && r < 1.0) {
            return Err(bad("singular_ratio", r.to_string(), "must lie in (0, 1)"));
        }
        Ok(())
    }
}
