//! Controller variants: which controller, with which Lie derivatives, anti-windup and
//! sampling — and the one name each variant has everywhere.
//!
//! A [`Variant`] is complete: every choice the design file leaves open is resolved
//! ([`crate::Study::variant`]), so two runs with the same label are the same controller.
//! [`Variant::label`] is its only name: the run folder (`runs/<design>/<case>-<label>`,
//! `reports/<design>/runs/<case>/<label>`), the tables, the figure legends and the Rerun
//! entity paths (`/<case>/<label>/…`) all use it. It is made of lower-case letters,
//! digits and `-`, so it is a valid file name and entity-path part as it is:
//!
//! | variant | label |
//! |---|---|
//! | AVR alone | `avr` |
//! | AVR + tuned PSS1A on the controlled machines | `pss` |
//! | FBL-LQR, paper Lie derivatives | `lqr-paper` |
//! | analytic FBL-MPC, continuous, exact Lie derivatives | `mpc-exact` |
//! | analytic FBL-MPC sampled every 10 ms, with anti-windup | `mpc-paper-10ms-aw` |
//! | constrained FBL-MPC (QP every 10 ms), bounds on the field voltage | `cmpc-paper-10ms-field` |
//! | the same with the command bound too | `cmpc-paper-10ms-field-command` |
//! | FBL-LQR, exact Lie derivatives, output Δω against the COI speed | `lqr-exact-coi` |
//! | analytic FBL-MPC, exact, output Δω + 0.5·Δδ (`speed_angle`, c = 0.5 1/s) | `mpc-exact-angle0p5` |

use std::fmt;
use std::str::FromStr;

use excite_control::cmpc::Constraint;
use excite_control::fbl::{FblOutput, LieSource, SpeedReference};

use crate::Error;

/// The controller families: the workbench's own and those registered from outside
/// ([`crate::controllers`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ControllerKind {
    /// The AVR alone (Vc = 0).
    Avr,
    /// The AVR with a PSS1A on each controlled machine, tuned by phase compensation
    /// ([`excite_control::tuning`]); Vc = 0.
    Pss,
    /// FBL-LQR: ṽ = −K_lqr z̃ (continuous).
    Lqr,
    /// Analytic Laguerre FBL-MPC: dṽ/dt = −K_mpc Z (continuous or sampled).
    Mpc,
    /// Constrained FBL-MPC: the Laguerre QP every control period (sampled only).
    Cmpc,
    /// A family registered with [`crate::controllers::register`], by its key.
    Custom(&'static str),
}

impl ControllerKind {
    /// Every built-in kind, in the order of the tables.
    pub const BUILT_IN: [ControllerKind; 5] = [
        ControllerKind::Avr,
        ControllerKind::Pss,
        ControllerKind::Lqr,
        ControllerKind::Mpc,
        ControllerKind::Cmpc,
    ];

    /// The key on the command line and in design files (`avr`, `lqr`, `mpc`, `cmpc`).
    pub fn key(self) -> &'static str {
        match self {
            ControllerKind::Avr => "avr",
            ControllerKind::Pss => "pss",
            ControllerKind::Lqr => "lqr",
            ControllerKind::Mpc => "mpc",
            ControllerKind::Cmpc => "cmpc",
            ControllerKind::Custom(key) => key,
        }
    }

    /// What the kind is, in words (legends of tables, not a name).
    pub fn title(self) -> &'static str {
        match self {
            ControllerKind::Avr => "AVR alone",
            ControllerKind::Pss => "AVR + PSS (PSS1A, phase compensation)",
            ControllerKind::Lqr => "FBL-LQR",
            ControllerKind::Mpc => "FBL-MPC (analytic Laguerre)",
            ControllerKind::Cmpc => "FBL-CMPC (Laguerre QP)",
            ControllerKind::Custom(key) => {
                crate::controllers::family(key).map_or(key, |f| f.title())
            }
        }
    }

    /// Whether the kind is a feedback-linearizing law (needs `[control]`).
    pub fn is_fbl(self) -> bool {
        matches!(
            self,
            ControllerKind::Lqr | ControllerKind::Mpc | ControllerKind::Cmpc
        )
    }

    /// Every kind: the built-in ones, then the registered families.
    pub fn all() -> Vec<ControllerKind> {
        let custom = crate::controllers::registered().into_iter();
        Self::BUILT_IN
            .into_iter()
            .chain(custom.map(ControllerKind::Custom))
            .collect()
    }

    /// The keys, comma-separated (for error messages).
    pub fn keys() -> String {
        Self::all()
            .into_iter()
            .map(Self::key)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

impl FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::all()
            .into_iter()
            .find(|k| k.key() == s.trim())
            .ok_or_else(|| format!("unknown controller `{s}` (available: {})", Self::keys()))
    }
}

/// When a law is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sampling {
    /// At every right-hand-side evaluation.
    Continuous,
    /// Every Δt [s] (zero-order hold of dṽ/dt between the instants).
    Every(f64),
}

impl Sampling {
    /// The control period [s], None when continuous.
    pub fn period(self) -> Option<f64> {
        match self {
            Sampling::Continuous => None,
            Sampling::Every(dt) => Some(dt),
        }
    }
}

/// One fully resolved controller configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// The controller family.
    pub kind: ControllerKind,
    /// Source of the Lie derivatives (FBL kinds; ignored by `avr`).
    pub lie: LieSource,
    /// Conditional integration of the MPC state at a field limit (MPC kinds).
    pub anti_windup: bool,
    /// Continuous or sampled (`mpc`: either; `cmpc`: sampled; `avr`, `lqr`: continuous).
    pub sampling: Sampling,
    /// The constraint sets of `cmpc`, in [`Constraint::ALL`] order (empty otherwise).
    pub constraints: Vec<Constraint>,
    /// Speed reference of the FBL output (FBL kinds; `nominal` otherwise).
    pub omega_ref: SpeedReference,
    /// The FBL output (FBL kinds; `speed` otherwise) and its angle gain c [1/s]
    /// (`speed_angle` has c > 0: c = 0 is the speed output, and resolves to it).
    pub output: FblOutput,
    pub angle_gain: f64,
}

impl Variant {
    /// The AVR alone.
    pub fn avr() -> Self {
        Variant {
            kind: ControllerKind::Avr,
            lie: LieSource::Paper,
            anti_windup: false,
            sampling: Sampling::Continuous,
            constraints: Vec::new(),
            omega_ref: SpeedReference::Nominal,
            output: FblOutput::Speed,
            angle_gain: 0.0,
        }
    }

    /// The variant's one name (see the module documentation).
    pub fn label(&self) -> String {
        let mut s = self.kind.key().to_string();
        if !self.kind.is_fbl() {
            return s;
        }
        s.push('-');
        s.push_str(self.lie.as_str());
        if let Sampling::Every(dt) = self.sampling {
            s.push('-');
            s.push_str(&period_text(dt));
        }
        for c in &self.constraints {
            s.push('-');
            s.push_str(c.as_str());
        }
        if self.anti_windup && self.has_state() {
            s.push_str("-aw");
        }
        match self.omega_ref {
            SpeedReference::Nominal => {}
            SpeedReference::Coi => s.push_str("-coi"),
            // A fixed speed: its value in mrad/s, so the label stays a file name.
            SpeedReference::Fixed(w) => s.push_str(&format!("-wref{}", (w * 1e3).round())),
        }
        if self.output == FblOutput::SpeedAngle {
            // c [1/s] with `p` for the decimal point (0.5 → `angle0p5`): a file name.
            s.push_str("-angle");
            s.push_str(&self.angle_gain.to_string().replace('.', "p"));
        }
        s
    }

    /// Whether the law has an integrator state (the MPC kinds), i.e. anti-windup matters.
    pub fn has_state(&self) -> bool {
        matches!(self.kind, ControllerKind::Mpc | ControllerKind::Cmpc)
    }

    /// Check the combination (sampling and kind): a clear error otherwise.
    pub fn validate(&self) -> Result<(), Error> {
        match (self.kind, self.sampling) {
            (
                ControllerKind::Avr
                | ControllerKind::Pss
                | ControllerKind::Lqr
                | ControllerKind::Custom(_),
                Sampling::Every(dt),
            ) => Err(Error::Input(format!(
                "--sample-dt {}: `{}` runs continuously (sampling applies to mpc and cmpc)",
                excite_sim::error::readable_value(dt),
                self.kind
            ))),
            (ControllerKind::Cmpc, Sampling::Continuous) => Err(Error::Input(
                "--sample-dt 0: the constrained MPC is sampled-data only (its QP is solved \
                 every Δt); give Δt > 0"
                    .into(),
            )),
            (_, Sampling::Every(dt)) if !(dt.is_finite() && dt > 0.0) => {
                Err(Error::Input(format!(
                    "--sample-dt {}: must be a finite number of seconds > 0",
                    excite_sim::error::readable_value(dt)
                )))
            }
            (_, Sampling::Every(dt)) if !is_whole_us(dt) => Err(Error::Input(format!(
                "--sample-dt / [cmpc] sample_dt = {}: give the control period in whole \
                 microseconds, at most 3600 s",
                excite_sim::error::readable_value(dt)
            ))),
            (ControllerKind::Cmpc, _) if self.constraints.is_empty() => Err(Error::Input(
                "--constraints: the constrained MPC needs at least one of field, command, vc"
                    .into(),
            )),
            (k, _) if k != ControllerKind::Cmpc && !self.constraints.is_empty() => {
                Err(Error::Input(format!(
                    "--constraints: `{k}` imposes no constraint sets (only cmpc does)"
                )))
            }
            _ => Ok(()),
        }
    }
}

impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.label())
    }
}

/// Whether dt is a whole number of microseconds, 1 µs to 1 h (longer periods would
/// saturate the label's integer, and no excitation controller samples that slowly).
fn is_whole_us(dt: f64) -> bool {
    let us = dt * 1e6;
    (us - us.round()).abs() <= 1e-6 * us.max(1.0) && us.round() >= 1.0 && dt <= 3600.0
}

/// A control period as a name part: whole milliseconds as `10ms`, else microseconds
/// (`2500us`).
fn period_text(dt: f64) -> String {
    let us = (dt * 1e6).round() as u64;
    if us.is_multiple_of(1000) {
        format!("{}ms", us / 1000)
    } else {
        format!("{us}us")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(kind: ControllerKind, lie: LieSource, aw: bool, sampling: Sampling) -> Variant {
        Variant {
            kind,
            lie,
            anti_windup: aw,
            sampling,
            constraints: if kind == ControllerKind::Cmpc {
                vec![Constraint::Field]
            } else {
                Vec::new()
            },
            omega_ref: SpeedReference::Nominal,
            output: FblOutput::Speed,
            angle_gain: 0.0,
        }
    }

    #[test]
    fn labels_are_one_scheme() {
        use ControllerKind::*;
        use LieSource::*;
        let c = Sampling::Continuous;
        assert_eq!(Variant::avr().label(), "avr");
        assert_eq!(v(Lqr, Paper, true, c).label(), "lqr-paper");
        assert_eq!(v(Mpc, Exact, false, c).label(), "mpc-exact");
        assert_eq!(v(Mpc, Exact, true, c).label(), "mpc-exact-aw");
        assert_eq!(
            v(Mpc, Paper, false, Sampling::Every(0.01)).label(),
            "mpc-paper-10ms"
        );
        assert_eq!(
            v(Cmpc, Paper, true, Sampling::Every(0.0025)).label(),
            "cmpc-paper-2500us-field-aw"
        );
        let mut both = v(Cmpc, Exact, false, Sampling::Every(0.01));
        both.constraints = vec![Constraint::Field, Constraint::Command];
        assert_eq!(both.label(), "cmpc-exact-10ms-field-command");
        both.constraints.clear();
        assert!(both.validate().is_err());
        for k in ControllerKind::BUILT_IN {
            assert_eq!(k.key().parse::<ControllerKind>().unwrap(), k);
        }
        assert!("pss2".parse::<ControllerKind>().is_err());
        let mut coi = v(Lqr, Exact, false, c);
        coi.omega_ref = SpeedReference::Coi;
        assert_eq!(coi.label(), "lqr-exact-coi");
        coi.omega_ref = SpeedReference::Fixed(376.5);
        assert_eq!(coi.label(), "lqr-exact-wref376500");
        let mut angle = v(Mpc, Exact, false, c);
        angle.output = FblOutput::SpeedAngle;
        angle.angle_gain = 0.5;
        assert_eq!(angle.label(), "mpc-exact-angle0p5");
        angle.angle_gain = 2.0;
        angle.omega_ref = SpeedReference::Coi;
        assert_eq!(angle.label(), "mpc-exact-coi-angle2");
        assert_eq!(
            Variant {
                kind: Pss,
                ..Variant::avr()
            }
            .label(),
            "pss"
        );
    }

    #[test]
    fn combinations_are_checked() {
        use ControllerKind::*;
        let p = LieSource::Paper;
        assert!(v(Lqr, p, false, Sampling::Every(0.01)).validate().is_err());
        assert!(v(Cmpc, p, false, Sampling::Continuous).validate().is_err());
        assert!(v(Mpc, p, false, Sampling::Every(-1.0)).validate().is_err());
        assert!(v(Mpc, p, false, Sampling::Every(1e-7)).validate().is_err());
        assert!(v(Mpc, p, false, Sampling::Every(0.01)).validate().is_ok());
        assert!(v(Cmpc, p, false, Sampling::Every(0.02)).validate().is_ok());
    }
}
