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
    /// The stability criteria of the run's verdict ([`crate::criteria`]).
    pub criteria: crate::criteria::Criteria,
    /// End the run as soon as a criterion judged on the rows is violated (its verdict
    /// is then decided: a CCT search needs no more of it).
    pub stop_on_violation: bool,
    /// Record the local stability along the run every Δt_ls [s] (None: off, and a run
    /// costs what it did): at the first output row at or after each multiple of Δt_ls,
    /// the closed-loop Jacobian's eigenvalue of the largest real part and its top
    /// participating states ([`crate::trajectory::LocalStability`]).
    pub local_stability_dt: Option<f64>,
    /// The first local-stability sample is at the first multiple of Δt_ls at or after
    /// this time [s] (default 0: from the start; e.g. the fault onset, to skip the
    /// interval at rest).
    pub local_stability_from: f64,
    /// The run is judged, not read (a CCT search): the controller is told to skip the
    /// diagnostics that do not act on the plant ([`crate::Controller::set_verdict_only`]),
    /// and the output rows evaluate the plant, not the control law (a row's Vc is
    /// recorded as 0). The dynamics, the criteria and the verdict are the same as with
    /// `false`: the law is evaluated at every right-hand side either way.
    pub verdict_only: bool,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            integrator: IntegratorSettings::DEFAULT_DOPRI5,
            output_dt: 0.01,
            stop_on_loss: false,
            max_steps: 10_000_000,
            criteria: crate::criteria::Criteria::default(),
            stop_on_violation: false,
            local_stability_dt: None,
            local_stability_from: 0.0,
            verdict_only: false,
        }
    }
}

/// Memory the output rows of one run may take [bytes] ([`SimSettings::check_budget`]).
pub const MAX_OUTPUT_BYTES: f64 = 2.0 * 1024.0 * 1024.0 * 1024.0;

/// What a streamed run may write to `trajectory.csv` [bytes], estimated at
/// [`CSV_VALUE_BYTES`] per value ([`crate::Simulation::run_streamed`]): rows on disk are
/// bounded too (a 1-h 39-bus run at 10 ms writes about 0.6 GB).
pub const MAX_FILE_BYTES: f64 = 8.0 * 1024.0 * 1024.0 * 1024.0;

/// Bytes of one CSV value, an upper estimate (ryu's shortest form of a full-precision
/// f64 with its sign, exponent and comma is up to 24; most are 18–20).
pub const CSV_VALUE_BYTES: usize = 20;

/// The share of `max_steps` a run's fewest steps (t_end / h, or its control instants)
/// may take, checked before the run ([`SimSettings::check_budget`]).
pub const BUDGET_SHARE: f64 = 0.9;

/// RK4's stability limit on the negative real axis: |h·λ| < 2.785.
pub const RK4_STABILITY: f64 = 2.785;

impl SimSettings {
    /// Check, before any work, what a run over [0, t_end] will need: output rows
    /// (t_end/output_dt, at `row_bytes` each, within [`MAX_OUTPUT_BYTES`]), integration
    /// steps (t_end/rk4_dt or t_end/h_max at least) and control instants (t_end/Δt of a
    /// sampled-data law, each a restart of the integrator) within `max_steps`. The error
    /// names the key and says what the setting implies.
    pub fn check_budget(
        &self,
        t_end: f64,
        row_bytes: usize,
        sample_period: Option<f64>,
    ) -> Result<(), SimError> {
        let bad = |key: &str, value: f64, reason: String| SimError::InvalidSetting {
            key: key.into(),
            value: value.to_string(),
            reason,
        };
        self.check_rows(t_end, row_bytes, MAX_OUTPUT_BYTES, "in memory")?;
        let max = self.max_steps as f64;
        let (key, h) = match self.integrator {
            IntegratorSettings::Rk4 { dt } => ("simulation.rk4_dt", dt),
            IntegratorSettings::Dopri5 { h_max, .. } => ("simulation.h_max", h_max),
        };
        // At least t_end / h steps, and rejected steps, switchings and sample instants
        // add to them: a run whose minimum takes more than BUDGET_SHARE of the budget
        // would exhaust it (after minutes), so that is refused too.
        let max = BUDGET_SHARE * max;
        if t_end / h > max {
            return Err(bad(
                key,
                h,
                format!(
                    "t_end / {} = {:.3e} steps at least; at most {max:.1e}, {:.0} % of the step \
                     budget max_steps (rejected steps and restarts take the rest)",
                    key.rsplit('.').next().unwrap_or(key),
                    t_end / h,
                    100.0 * BUDGET_SHARE
                ),
            ));
        }
        // A step never crosses a control instant: each period takes ceil(Δt / h) steps
        // at least, and the instants and the step size add up.
        if let Some(dt) = sample_period
            && t_end / dt <= max
            && (t_end / dt).ceil() * (dt / h).ceil().max(1.0) > max
        {
            let steps = (t_end / dt).ceil() * (dt / h).ceil().max(1.0);
            return Err(bad(
                key,
                h,
                format!(
                    "with a control period of {} s, each period takes ceil(Δt / {}) = {} \
                     steps at least: {steps:.3e} steps; at most {max:.1e}, {:.0} % of the \
                     step budget max_steps — raise {key} or the control period \
                     ([cmpc] sample_dt / --sample-dt)",
                    crate::error::readable_value(dt),
                    key.rsplit('.').next().unwrap_or(key),
                    (dt / h).ceil().max(1.0),
                    100.0 * BUDGET_SHARE
                ),
            ));
        }
        if let Some(dt) = sample_period
            && t_end / dt > max
        {
            return Err(bad(
                "[cmpc] sample_dt / --sample-dt",
                dt,
                format!(
                    "t_end / sample_dt = {:.3e} control instants (each an integrator restart); \
                     at most {max:.1e}, {:.0} % of max_steps",
                    t_end / dt,
                    100.0 * BUDGET_SHARE
                ),
            ));
        }
        Ok(())
    }

    /// Check that the output rows of a run over [0, t_end] (t_end / output_dt of them, at
    /// `row_bytes` each) take at most `max_bytes` `where_` (in memory, in a file); the
    /// error names `simulation.output_dt`.
    pub fn check_rows(
        &self,
        t_end: f64,
        row_bytes: usize,
        max_bytes: f64,
        where_: &str,
    ) -> Result<(), SimError> {
        let rows = t_end / self.output_dt;
        let max_rows = max_bytes / row_bytes.max(1) as f64;
        if rows > max_rows {
            return Err(SimError::InvalidSetting {
                key: "simulation.output_dt".into(),
                value: self.output_dt.to_string(),
                reason: format!(
                    "t_end / output_dt = {rows:.3e} output rows ({:.3e} bytes {where_}); at \
                     most {max_rows:.3e} rows ({} GiB) — raise output_dt or shorten t_end",
                    rows * row_bytes as f64,
                    max_bytes / (1024.0 * 1024.0 * 1024.0)
                ),
            });
        }
        Ok(())
    }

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
                if rtol >= 1.0 {
                    return Err(bad(
                        "rtol",
                        rtol,
                        "a relative tolerance of 1 or more controls no error (use e.g. 1e-6)",
                    ));
                }
                if atol >= 1.0 {
                    return Err(bad(
                        "atol",
                        atol,
                        "an error of 1 pu (or rad, rad/s) per step is no accuracy (use e.g. 1e-7)",
                    ));
                }
            }
            IntegratorSettings::Rk4 { dt } => positive("rk4_dt", dt)?,
        }
        positive("output_dt", self.output_dt)?;
        if !(self.local_stability_from.is_finite() && self.local_stability_from >= 0.0) {
            return Err(bad(
                "local_stability_from",
                self.local_stability_from,
                "must be a finite time ≥ 0 s",
            ));
        }
        if let Some(dt) = self.local_stability_dt {
            positive("local_stability_dt", dt)?;
            if dt < self.output_dt {
                return Err(bad(
                    "local_stability_dt",
                    dt,
                    &format!(
                        "below the output interval {} s: the local stability is sampled on \
                         the output rows",
                        self.output_dt
                    ),
                ));
            }
        }
        if self.max_steps == 0 {
            return Err(bad("max_steps", 0.0, "must be ≥ 1"));
        }
        Ok(())
    }
}
