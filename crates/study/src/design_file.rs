//! The design file (TOML): system data, controller design and scenarios in one place.
//!
//! Every section is typed by the crate that owns it and rejects unknown keys, so a typo
//! in a design file is an error naming the file, the line and the key — never a silently
//! ignored setting. Semantic checks (a pole p ≤ 0, a weight that is not positive
//! definite, …) are run by the owning crate's `validate` and reported with the file,
//! the dotted key and the offending value.
//!
//! Sections and their owners:
//! - `name`, `description` — this crate;
//! - `[plant]`, `[mpc]`, `[lqr]` — `excite-design` (linear model of the linearized
//!   subsystem and the controller weights);
//! - `[system]`, `[simulation]`, `[control]`, `[cmpc]`, `[[case]]` — `excite-sim`.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use excite_design::spec::SpecError;

use crate::Error;

/// The raw, typed contents of a design file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    /// Short name of the design (used for the default report folder).
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// Linear model of each controlled machine's linearized subsystem.
    pub plant: excite_design::spec::PlantSpec,
    /// Laguerre continuous-time MPC design.
    pub mpc: excite_design::spec::MpcSpec,
    /// LQR comparator design.
    pub lqr: excite_design::spec::LqrSpec,
    /// Power system: network file, machine data, slack bus, model choices.
    pub system: SystemSpec,
    /// Integration settings.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Feedback-linearizing control settings (`excite_sim::control::fbl`): controlled
    /// machines, Lie-derivative source, speed reference, guard, anti-windup. Needed by
    /// the `lqr` and `mpc` controllers.
    #[serde(default)]
    pub control: Option<excite_sim::control::fbl::FblSettings>,
    /// Constrained FBL-MPC settings (`excite_sim::control::cmpc`): control period, QP
    /// constraint points, field limits, slack weight. Used by the `cmpc` controller (and
    /// by the sampled `mpc` for its default period); defaults when absent.
    #[serde(default)]
    pub cmpc: Option<excite_sim::control::cmpc::CmpcSettings>,
    /// Scenarios.
    #[serde(default)]
    pub case: Vec<CaseSpec>,
}

/// `[system]`: the power system a design acts on (read by `excite-sim`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    /// MATPOWER case file (format version 2), relative to the design file.
    pub network: String,
    /// Machine and exciter table (CSV), relative to the design file.
    pub machines: String,
    /// Slack bus of the power flow (external bus number); overrides the case file.
    #[serde(default)]
    pub slack_bus: Option<u32>,
    /// Machine model of every machine: `two-axis` (default; machines with T'_qo = 0 are
    /// one-axis), `one-axis` or `classical` (constant EMF behind x'_d, no exciter).
    #[serde(default)]
    pub machine_model: MachineModelSpec,
    /// Field-voltage limits [Efd_min, Efd_max] of every exciter [pu] (paper: ±5).
    #[serde(default = "default_efd_limits")]
    pub efd_limits: [f64; 2],
    /// Transient q-axis reactance: `x_d_prime` (default, the paper's x'_q := x'_d) or
    /// `table` (the tabulated x'_q — transient saliency; not supported by the
    /// EMF-behind-x'_d network interface, refused with an error).
    #[serde(default)]
    pub x_q_prime: XqPrimeSpec,
    /// Nominal frequency f0 [Hz]; ω0 = 2π f0.
    #[serde(default = "default_frequency_hz")]
    pub frequency_hz: f64,
}

fn default_efd_limits() -> [f64; 2] {
    [-5.0, 5.0]
}
fn default_frequency_hz() -> f64 {
    60.0
}

/// `[system] machine_model`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MachineModelSpec {
    #[default]
    TwoAxis,
    OneAxis,
    Classical,
}

/// `[system] x_q_prime`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum XqPrimeSpec {
    #[default]
    XDPrime,
    Table,
}

/// `[simulation]`: integration settings (every key optional).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// End of each run [s].
    pub t_end: f64,
    /// Output interval [s].
    pub output_dt: f64,
    /// `dopri5` (adaptive, default) or `rk4` (fixed step).
    pub integrator: IntegratorSpec,
    /// DOPRI5 relative tolerance.
    pub rtol: f64,
    /// DOPRI5 absolute tolerance (rad, rad/s, pu).
    pub atol: f64,
    /// DOPRI5 largest step [s].
    pub h_max: f64,
    /// RK4 step [s].
    pub rk4_dt: f64,
    /// Stop a run at the first loss of synchronism.
    pub stop_on_loss: bool,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        use excite_sim::IntegratorSettings as I;
        let (rtol, atol, h_max) = (I::DEFAULT_RTOL, I::DEFAULT_ATOL, I::DEFAULT_H_MAX);
        SimulationSpec {
            t_end: 20.0,
            output_dt: 0.01,
            integrator: IntegratorSpec::Dopri5,
            rtol,
            atol,
            h_max,
            rk4_dt: 1e-3,
            stop_on_loss: false,
        }
    }
}

/// `[simulation] integrator`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegratorSpec {
    #[default]
    Dopri5,
    Rk4,
}

/// `[[case]]`: a scenario.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Unique name (`excite run --case NAME`).
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// Lines whose active power is reported, `[[from, to], …]` (power into the line at
    /// `from`).
    #[serde(default)]
    pub monitored_lines: Vec<[u32; 2]>,
    /// The disturbances (`[[case.disturbance]]`).
    #[serde(default)]
    pub disturbance: Vec<DisturbanceSpec>,
}

/// `[[case.disturbance]]`, by `kind`. Times in s; `t_off` absent = never removed; a fault
/// impedance `z = [r, x]` in pu (absent = bolted).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceSpec {
    /// Three-phase fault at a bus.
    BusFault {
        bus: u32,
        t_on: f64,
        #[serde(default)]
        t_off: Option<f64>,
        #[serde(default)]
        z: Option<[f64; 2]>,
    },
    /// Three-phase fault on a line at `fraction` of its length from `line[0]`.
    LineFault {
        line: [u32; 2],
        fraction: f64,
        t_on: f64,
        #[serde(default)]
        t_off: Option<f64>,
        #[serde(default)]
        z: Option<[f64; 2]>,
    },
    /// A branch opened at `t_on` and reclosed at `t_off`.
    BranchOpen {
        line: [u32; 2],
        t_on: f64,
        #[serde(default)]
        t_off: Option<f64>,
    },
}

impl DisturbanceSpec {
    /// Switching times (t_on, t_off).
    pub fn times(&self) -> (f64, Option<f64>) {
        match *self {
            DisturbanceSpec::BusFault { t_on, t_off, .. }
            | DisturbanceSpec::LineFault { t_on, t_off, .. }
            | DisturbanceSpec::BranchOpen { t_on, t_off, .. } => (t_on, t_off),
        }
    }
}

fn spec_err(key: String, value: impl ToString, reason: impl Into<String>) -> SpecError {
    SpecError {
        key,
        value: value.to_string(),
        reason: reason.into(),
    }
}

impl SystemSpec {
    /// Checks that need no data file.
    pub fn validate(&self) -> Result<(), SpecError> {
        let [lo, hi] = self.efd_limits;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(spec_err(
                "system.efd_limits".into(),
                format!("[{lo}, {hi}]"),
                "must be [min, max] with min < max",
            ));
        }
        if !(self.frequency_hz.is_finite() && self.frequency_hz > 0.0) {
            return Err(spec_err(
                "system.frequency_hz".into(),
                self.frequency_hz,
                "must be > 0",
            ));
        }
        if self.x_q_prime == XqPrimeSpec::Table {
            return Err(spec_err(
                "system.x_q_prime".into(),
                "\"table\"",
                "transient saliency (x'_q ≠ x'_d) is not supported: the network interface is \
                 an EMF behind x'_d; use \"x_d_prime\" (the paper's model)",
            ));
        }
        Ok(())
    }
}

impl SimulationSpec {
    /// Checks of every setting.
    pub fn validate(&self) -> Result<(), SpecError> {
        for (key, v) in [
            ("t_end", self.t_end),
            ("output_dt", self.output_dt),
            ("rtol", self.rtol),
            ("atol", self.atol),
            ("h_max", self.h_max),
            ("rk4_dt", self.rk4_dt),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(spec_err(
                    format!("simulation.{key}"),
                    v,
                    "must be a number > 0",
                ));
            }
        }
        Ok(())
    }
}

impl CaseSpec {
    /// Checks that need no network: times inside the run, t_off after t_on, fractions.
    /// `k` is the case's position (for the key), `t_end` the run's end.
    pub fn validate(&self, k: usize, t_end: f64) -> Result<(), SpecError> {
        let key = |f: String| format!("case[{k}].{f}");
        if self.name.trim().is_empty() {
            return Err(spec_err(key("name".into()), "\"\"", "must not be empty"));
        }
        for (j, d) in self.disturbance.iter().enumerate() {
            let dk = |f: &str| key(format!("disturbance[{j}].{f}"));
            let (t_on, t_off) = d.times();
            if !(t_on.is_finite() && (0.0..t_end).contains(&t_on)) {
                return Err(spec_err(
                    dk("t_on"),
                    t_on,
                    format!("outside the run [0, {t_end}) s of case `{}`", self.name),
                ));
            }
            if let Some(t_off) = t_off {
                if t_off.is_nan() || t_off <= t_on {
                    return Err(spec_err(
                        dk("t_off"),
                        t_off,
                        format!("must be after t_on = {t_on} (case `{}`)", self.name),
                    ));
                }
                if t_off.is_nan() || t_off > t_end {
                    return Err(spec_err(
                        dk("t_off"),
                        t_off,
                        format!(
                            "outside the run (t_end = {t_end} s) of case `{}`",
                            self.name
                        ),
                    ));
                }
            }
            if let DisturbanceSpec::LineFault { fraction, .. } = d
                && !(*fraction > 0.0 && *fraction < 1.0)
            {
                return Err(spec_err(
                    dk("fraction"),
                    fraction,
                    "must lie strictly between 0 and 1",
                ));
            }
            if let DisturbanceSpec::BusFault { z: Some(z), .. }
            | DisturbanceSpec::LineFault { z: Some(z), .. } = d
                && !(z[0].is_finite() && z[1].is_finite() && z[0] >= 0.0)
            {
                return Err(spec_err(
                    dk("z"),
                    format!("[{}, {}]", z[0], z[1]),
                    "fault impedance [r, x] must be finite with r ≥ 0",
                ));
            }
        }
        Ok(())
    }
}

/// A loaded and validated design file.
#[derive(Debug, Clone)]
pub struct DesignFile {
    /// Path as given by the user.
    pub path: PathBuf,
    /// Folder of the file: relative paths inside the file are resolved against it.
    pub dir: PathBuf,
    /// The typed contents.
    pub spec: DesignSpec,
}

/// Whether `name` is usable as one path component (it names a folder: `runs/<design>/…`,
/// `reports/<design>`): 1–64 characters, no `/`, `\\` or control character, not `.` or
/// `..`, not starting with `.` (a hidden folder) or `-` (an option). A recording further
/// needs an entity-path part, which the viewer checks.
pub fn path_component(name: &str) -> Result<(), String> {
    if name.is_empty() || name.chars().count() > 64 {
        return Err("must be 1 to 64 characters long".into());
    }
    if name.starts_with('.') || name.starts_with('-') {
        return Err("must not start with `.` or `-` (it names a folder)".into());
    }
    if let Some(c) = name
        .chars()
        .find(|&c| c == '/' || c == '\\' || c.is_control())
    {
        return Err(format!(
            "contains {c:?}: it names a folder, so it must be a single path component"
        ));
    }
    Ok(())
}

impl DesignFile {
    /// Read, parse and validate a design file.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            Error::Input(format!("{}: cannot read design file: {e}", path.display()))
        })?;
        let spec: DesignSpec = toml::from_str(&text).map_err(|e| {
            Error::Input(format!("{}: {}", path.display(), e.to_string().trim_end()))
        })?;
        let file = DesignFile {
            path: path.to_path_buf(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            spec,
        };
        file.validate()?;
        Ok(file)
    }

    pub(crate) fn validate(&self) -> Result<(), Error> {
        let s = &self.spec;
        // Names become folder names (runs/<design>/<case>-<label>, reports/<design>) and
        // Rerun entity-path parts: one plain path component each.
        let names = std::iter::once(("name".to_string(), &s.name)).chain(
            s.case
                .iter()
                .enumerate()
                .map(|(k, c)| (format!("case[{k}].name"), &c.name)),
        );
        for (key, name) in names {
            if let Err(why) = path_component(name) {
                return Err(self.spec_error(spec_err(key, format!("\"{name}\""), why)));
            }
        }
        s.system.validate().map_err(|e| self.spec_error(e))?;
        s.simulation.validate().map_err(|e| self.spec_error(e))?;
        for (k, c) in s.case.iter().enumerate() {
            c.validate(k, s.simulation.t_end)
                .map_err(|e| self.spec_error(e))?;
            if let Some(j) = s.case[..k].iter().position(|d| d.name == c.name) {
                return Err(self.spec_error(spec_err(
                    format!("case[{k}].name"),
                    format!("\"{}\"", c.name),
                    format!("duplicate case name (also case[{j}])"),
                )));
            }
        }
        s.plant.validate().map_err(|e| self.spec_error(e))?;
        s.mpc.validate(&s.plant).map_err(|e| self.spec_error(e))?;
        s.lqr.validate(&s.plant).map_err(|e| self.spec_error(e))?;
        if let Some(control) = &s.control {
            let sim_err = |e: excite_sim::SimError| {
                Error::Input(format!("{}: [control] {e}", self.path.display()))
            };
            control.validate().map_err(sim_err)?;
            // Feedback linearization of Δω yields the chain of three integrators.
            let model = s.plant.model().map_err(|e| self.spec_error(e))?;
            excite_sim::control::fbl::check_chain(&model).map_err(sim_err)?;
        }
        if let Some(cmpc) = &s.cmpc {
            cmpc.validate()
                .map_err(|e| Error::Input(format!("{}: [cmpc] {e}", self.path.display())))?;
        }
        Ok(())
    }

    /// Turn a semantic error of a section into a message naming this file.
    pub fn spec_error(&self, e: excite_design::spec::SpecError) -> Error {
        Error::Input(format!("{}: {e}", self.path.display()))
    }

    /// Resolve a path written inside the design file.
    pub fn resolve(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }
}
