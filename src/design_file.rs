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

use crate::CliError;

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
    #[serde(default)]
    pub system: Option<toml::Value>,
    /// Integration settings.
    #[serde(default)]
    pub simulation: Option<toml::Value>,
    /// Feedback-linearizing control settings.
    #[serde(default)]
    pub control: Option<toml::Value>,
    /// Constrained MPC settings.
    #[serde(default)]
    pub cmpc: Option<toml::Value>,
    /// Scenarios.
    #[serde(default)]
    pub case: Vec<toml::Value>,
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

impl DesignFile {
    /// Read, parse and validate a design file.
    pub fn load(path: &Path) -> Result<Self, CliError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            CliError::Input(format!("{}: cannot read design file: {e}", path.display()))
        })?;
        let spec: DesignSpec = toml::from_str(&text).map_err(|e| {
            CliError::Input(format!("{}: {}", path.display(), e.to_string().trim_end()))
        })?;
        let file = DesignFile {
            path: path.to_path_buf(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            spec,
        };
        file.validate()?;
        Ok(file)
    }

    fn validate(&self) -> Result<(), CliError> {
        let s = &self.spec;
        s.plant.validate().map_err(|e| self.spec_error(e))?;
        s.mpc.validate(&s.plant).map_err(|e| self.spec_error(e))?;
        s.lqr.validate(&s.plant).map_err(|e| self.spec_error(e))?;
        Ok(())
    }

    /// Turn a semantic error of a section into a message naming this file.
    pub fn spec_error(&self, e: excite_design::spec::SpecError) -> CliError {
        CliError::Input(format!("{}: {e}", self.path.display()))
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
