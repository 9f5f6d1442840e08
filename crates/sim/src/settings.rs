//! Simulation settings, validated before any work.

use crate::SimError;

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IntegratorSettings {
    /// Adaptive Dormand–Prince 5(4) with relative/absolute tolerances and a largest step
    /// `h_max` [s].
    Dopri5 { rtol: f64, atol: f64, h_max: f64 },
    /// Classical RK4 with the fixed step `dt` [s].
    Rk4 { dt: f64 },
}

impl IntegratorSettings {
    /// Default relative tolerance of DOPRI5.
    pub const DEFAULT_RTOL: f64 = 1e-6;
    /// Default absolute tolerance of DOPRI5 (rad, rad/s, pu).
    pub const DEFAULT_ATOL: f64 = 1e-7;
    /// Default largest DOPRI5 step [s]: inside the method's stability region for the
    /// fastest exciter modes of the 39-bus system (λ ≈ −50 s⁻¹, |hλ| ≤ 2.5).
    pub const DEFAULT_H_MAX: f64 = 0.05;
    /// Default adaptive integrator (the tolerances above). On the 39-bus case 1 it agrees
    /// with a 1e-12 reference to ~1e-5 rad in every rotor angle.
    pub const DEFAULT_DOPRI5: IntegratorSettings = IntegratorSettings::Dopri5 {
        rtol: Self::DEFAULT_RTOL,
        atol: Self::DEFAULT_ATOL,
        h_max: Self::DEFAULT_H_MAX,
    };

    /// Short description, e.g. `dopri5(rtol=1e-6, atol=1e-7, h_max=0.05)`.
    pub fn describe(&self) -> String {
        match self {
            IntegratorSettings::Dopri5 { rtol, atol, h_max } => {
                format!("dopri5(rtol={rtol:e}, atol={atol:e}, h_max={h_max})")
            }
            IntegratorSettings::Rk4 { dt } => format!("rk4(dt={dt})"),
        }
    }
}

/// Settings of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    pub integrator: IntegratorSettings,
    /// Output interval [s] (plus every event instant).
    pub output_dt: f64,
    /// Stop at the first loss of synchronism.
    pub stop_on_loss: bool,
    /// Largest number of accepted steps (a guard against runaway runs).
    pub max_steps: usize,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            integrator: IntegratorSettings::DEFAULT_DOPRI5,
            output_dt: 0.01,
            stop_on_loss: false,
            max_steps: 10_000_000,
        }
    }
}

impl SimSettings {
    /// Check every setting; the key names follow the `[simulation]` section.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |key: &str, value: f64, reason: &str| SimError::InvalidSetting {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key, v, "must be a finite number > 0"))
            }
        };
        match self.integrator {
            IntegratorSettings::Dopri5 { rtol, atol, h_max } => {
                positive("rtol", rtol)?;
                positive("atol", atol)?;
                positive("h_max", h_max)?;
                if rtol < 1e-13 {
                    return Err(bad(
                        "rtol",
                        rtol,
                        "below 1e-13 the error estimate is rounding",
                    ));
                }
            }
            IntegratorSettings::Rk4 { dt } => positive("rk4_dt", dt)?,
        }
        positive("output_dt", self.output_dt)?;
        if self.max_steps == 0 {
            return Err(bad("max_steps", 0.0, "must be ≥ 1"));
        }
        Ok(())
    }
}
