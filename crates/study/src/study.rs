//! The workbench layer: a design file + a case + a controller choice → a simulation and
//! its results.
//!
//! [`Study::load`] reads the design's system once (network, machine table, power flow,
//! network reduction). [`Study::scenario`] turns a `[[case]]` — possibly modified, or
//! replaced, by command-line overrides ([`ScenarioOverrides`]) — into an
//! [`excite_sim::Scenario`]; [`Study::simulation`] prepares it (one reduced network per
//! disturbance phase, initial equilibrium; cached); [`Study::variant`] resolves a
//! controller choice into a [`Variant`] and [`Study::controller`] builds it (the gain
//! design computed once). Runs go through [`crate::batch`].
//!
//! Errors: bad input (a file, a key, a flag, a bus that does not exist, a fault that
//! islands the system) is [`Error::Input`] (exit status 2); a numerical failure of a
//! valid request is [`Error::Runtime`].

use excite_control::FblDiagnosticsExt as _;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

use excite_control::cmpc::{CmpcSettings, Constraint, SampledMpc};
use excite_control::fbl::{
    FblController, FblLaw, FblOutput, FblSettings, LieSource, SpeedReference,
};
use excite_grid::{Complex64, Disturbance, Network};
use excite_sim::{
    AvrOnly, Controller, IntegratorSettings, MachineKind, MachineTable, ModelOptions, PowerSystem,
    Scenario, SimError, SimResult, SimSettings, Simulation, TimedDisturbance,
};

use crate::Error;
use crate::design_file::{CaseSpec, DesignFile, DisturbanceSpec, IntegratorSpec};
use crate::gains::GainDesign;
use crate::variant::{ControllerKind, Sampling, Variant};
use excite_control::tuning::{OperatingPoint, PssTuning, TuningSettings, tune_pss};

/// Command-line overrides of the design's `[control]` section.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ControlOverrides {
    /// Lie-derivative source (`--lie paper|exact`).
    pub lie: Option<LieSource>,
    /// Anti-windup of the FBL-MPC state (`--anti-windup true|false`).
    pub anti_windup: Option<bool>,
    /// Control period Δt [s] of the MPC laws (`--sample-dt`): 0 = continuous (`mpc`
    /// only); None = the default (continuous `mpc`, `[cmpc] sample_dt` for `cmpc`).
    pub sample_dt: Option<f64>,
    /// Constraint sets of `cmpc` (`--constraints`; None = `[cmpc] constraints`).
    pub constraints: Option<Vec<Constraint>>,
    /// Speed reference of the FBL output (`--omega-ref nominal|coi`; None =
    /// `[control] omega_ref`).
    pub omega_ref: Option<SpeedReference>,
    /// The FBL output and its angle gain c [1/s] (None = `[control] output`,
    /// `angle_gain`).
    pub output: Option<(FblOutput, f64)>,
}

impl ControlOverrides {
    /// Refuse, for the command line, an override that `kind` has no use for (it would be
    /// ignored): `--lie` and `--omega-ref` apply to the FBL laws, `--anti-windup` and
    /// `--sample-dt` to the MPC laws, `--constraints` to `cmpc`.
    pub fn check_applies(&self, kind: ControllerKind) -> Result<(), Error> {
        use ControllerKind as K;
        let mpc = matches!(kind, K::Mpc | K::Cmpc);
        let given = [
            (
                "--lie",
                self.lie.is_some(),
                kind.is_fbl(),
                "lqr, mpc and cmpc",
            ),
            (
                "--omega-ref",
                self.omega_ref.is_some(),
                kind.is_fbl(),
                "lqr, mpc and cmpc",
            ),
            (
                "--anti-windup",
                self.anti_windup.is_some(),
                mpc,
                "mpc and cmpc",
            ),
            ("--sample-dt", self.sample_dt.is_some(), mpc, "mpc and cmpc"),
            (
                "--constraints",
                self.constraints.is_some(),
                kind == K::Cmpc,
                "cmpc",
            ),
        ];
        match given.iter().find(|(_, set, applies, _)| *set && !applies) {
            Some((flag, _, _, to)) => Err(Error::Input(format!(
                "{flag} applies to {to}, not to --controller {}",
                kind.key()
            ))),
            None => Ok(()),
        }
    }
}

/// Machines reported when the design controls none (see [`Study::reported_machines`]).
pub const DEFAULT_MACHINES: &[&str] = &["G3", "G4"];

/// Name of a scenario defined by overrides alone (no `--case`).
pub const CUSTOM_CASE: &str = "custom";

/// A disturbance given on the command line.
#[derive(Debug, Clone, PartialEq)]
pub enum FaultArg {
    /// `bus:N` — bolted fault at bus N.
    Bus(u32),
    /// `line:A-B@F` — bolted fault on line A-B at fraction F from A (default 0.5).
    Line(u32, u32, f64),
}

impl std::str::FromStr for FaultArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: expected bus:N or line:A-B[@FRACTION]");
        if let Some(bus) = s.strip_prefix("bus:") {
            return bus.trim().parse().map(FaultArg::Bus).map_err(|_| bad());
        }
        if let Some(line) = s.strip_prefix("line:") {
            let (ends, fraction) = match line.split_once('@') {
                Some((e, f)) => (e, f.trim().parse::<f64>().map_err(|_| bad())?),
                None => (line, 0.5),
            };
            let (a, b) = parse_line(ends).ok_or_else(bad)?;
            return Ok(FaultArg::Line(a, b, fraction));
        }
        Err(bad())
    }
}

/// `A-B` → (A, B).
pub fn parse_line(s: &str) -> Option<(u32, u32)> {
    let (a, b) = s.split_once('-')?;
    Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
}

/// Command-line modifications of a scenario.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScenarioOverrides {
    /// Faults replacing the case's disturbances.
    pub faults: Vec<FaultArg>,
    /// Branches opened (replacing the case's disturbances, with the faults).
    pub trips: Vec<(u32, u32)>,
    /// Time every disturbance is applied [s].
    pub t_fault: Option<f64>,
    /// Time every disturbance is removed [s].
    pub t_clear: Option<f64>,
    /// End of the run [s].
    pub t_end: Option<f64>,
}

impl ScenarioOverrides {
    /// Whether the overrides replace the disturbances.
    pub fn replaces_disturbances(&self) -> bool {
        !self.faults.is_empty() || !self.trips.is_empty()
    }
}

/// A design's system, ready to simulate its cases.
///
/// The gain design is computed once, on first use ([`Study::gains`]), and every scenario
/// is prepared once ([`Study::simulation`] caches one [`Simulation`] per scenario), so a
/// batch of runs never repeats either.
#[derive(Debug)]
pub struct Study {
    /// The design file.
    pub file: DesignFile,
    /// The power system at its power-flow operating point.
    pub system: PowerSystem,
    /// Integration settings from `[simulation]`.
    pub settings: SimSettings,
    /// Default end of a run [s] (`[simulation] t_end`).
    pub t_end: f64,
    gains: OnceLock<Result<GainDesign, Error>>,
    simulations: Mutex<Vec<(Scenario, Arc<Simulation>)>>,
    pss: OnceLock<Result<Arc<PssStudy>, Error>>,
}

/// The study's system with a tuned PSS1A on each controlled machine (the `pss` variant's
/// plant), and the tunings.
#[derive(Debug)]
pub struct PssStudy {
    /// The tuning of each stabilizer, in `[control] machines` order.
    pub tunings: Vec<PssTuning>,
    /// The settings it was tuned with.
    pub settings: TuningSettings,
    /// The same study on the system with the stabilizers.
    pub study: Study,
}

fn input<E: std::fmt::Display>(file: &Path, e: E) -> Error {
    Error::Input(format!("{}: {e}", file.display()))
}

/// A simulation set-up error in `context`, classed by [`SimError::is_input`].
pub fn sim_error(context: &str, e: SimError) -> Error {
    let msg = format!("{context}: {e}");
    if e.is_input() {
        Error::Input(msg)
    } else {
        Error::Runtime(msg)
    }
}

impl Study {
    /// Load the design's system; `machine_model` overrides `[system] machine_model`.
    pub fn load(file: DesignFile, machine_model: Option<MachineKind>) -> Result<Self, Error> {
        let spec = &file.spec;
        let net_path = file.resolve(&spec.system.network);
        let network = Network::from_matpower_file(&net_path)
            .map_err(|e| Error::Input(format!("{}: [system] network: {e}", file.path.display())))?;
        let kind = machine_model.unwrap_or(spec.system.machine_model);
        let mut table = if spec.system.machines == crate::design_file::CLASSICAL_DEFAULT {
            if kind != MachineKind::Classical {
                return Err(input(
                    &file.path,
                    format!(
                        "[system] machines = \"{}\" makes classical machines (H and x'_d \
                         only) and needs machine_model = \"classical\", got \"{}\"",
                        crate::design_file::CLASSICAL_DEFAULT,
                        kind.as_str()
                    ),
                ));
            }
            let rule = spec.system.classical_default.unwrap_or_default();
            MachineTable::classical_default(&network, &rule)
                .map_err(|e| input(&file.path, format!("[system] machines: {e}")))?
        } else {
            if spec.system.classical_default.is_some() {
                return Err(input(
                    &file.path,
                    format!(
                        "[system.classical_default] is the rule of machines = \"{}\"; \
                         machines is the table `{}`",
                        crate::design_file::CLASSICAL_DEFAULT,
                        spec.system.machines
                    ),
                ));
            }
            let table_path = file.resolve(&spec.system.machines);
            MachineTable::from_csv_file(&table_path)
                .map_err(|e| input(&file.path, format!("[system] machines: {e}")))?
        };
        file.apply_controls(&mut table)?;
        let options = ModelOptions {
            kind,
            omega0: 2.0 * std::f64::consts::PI * spec.system.frequency_hz,
            efd_limits: (spec.system.efd_limits[0], spec.system.efd_limits[1]),
        };
        let loads = spec.loads.to_model().map_err(|e| input(&file.path, e))?;
        let network_model = excite_sim::NetworkModel {
            formulation: match spec.network.formulation {
                crate::design_file::FormulationSpec::Reduced => {
                    excite_sim::NetworkFormulation::Reduced
                }
                crate::design_file::FormulationSpec::Algebraic => {
                    excite_sim::NetworkFormulation::Algebraic
                }
            },
            loads,
            buses: match &spec.loads.table {
                Some(t) => excite_sim::LoadTable::from_csv_file(&file.resolve(t), &loads)
                    .map_err(|e| input(&file.path, format!("[loads] table: {e}")))?,
                None => Default::default(),
            },
        };
        let system = PowerSystem::new(network, table, spec.system.slack_bus, options)
            .and_then(|s| s.with_network_model(network_model))
            .map_err(|e| sim_error(&file.path.display().to_string(), e))?;
        let s = &spec.simulation;
        let settings = SimSettings {
            integrator: match s.integrator {
                IntegratorSpec::Dopri5 => IntegratorSettings::Dopri5 {
                    rtol: s.rtol,
                    atol: s.atol,
                    h_max: s.h_max,
                },
                IntegratorSpec::Rk4 => IntegratorSettings::Rk4 { dt: s.rk4_dt },
            },
            output_dt: s.output_dt,
            stop_on_loss: s.stop_on_loss,
            local_stability_dt: s.local_stability_dt,
            criteria: spec.criteria.clone(),
            ..SimSettings::default()
        };
        settings
            .validate()
            .map_err(|e| input(&file.path, format!("[simulation] {e}")))?;
        Ok(Study {
            t_end: s.t_end,
            file,
            system,
            settings,
            gains: OnceLock::new(),
            simulations: Mutex::new(Vec::new()),
            pss: OnceLock::new(),
        })
    }

    /// The same study on another system (e.g. perturbed data): settings and design
    /// file kept, the gain design and the prepared simulations made afresh.
    pub fn with_system(&self, system: PowerSystem) -> Study {
        Study {
            file: self.file.clone(),
            system,
            settings: self.settings.clone(),
            t_end: self.t_end,
            gains: OnceLock::new(),
            simulations: Mutex::new(Vec::new()),
            pss: OnceLock::new(),
        }
    }

    /// The same study with another network formulation and load model (checked): the
    /// data, the operating point and the settings kept, and the `pss` variant's
    /// stabilizers as tuned on this study's own loads (a stabilizer is tuned once, on
    /// the planning model; the PSS tuning needs constant-impedance loads) — where that
    /// tuning fails, the `pss` variant of the new study fails the same way.
    pub fn with_network_model(&self, model: excite_sim::NetworkModel) -> Result<Study, Error> {
        let ctx = |e| {
            sim_error(
                &format!("{}: [network]/[loads]", self.file.path.display()),
                e,
            )
        };
        let study = self.with_system(
            self.system
                .clone()
                .with_network_model(model.clone())
                .map_err(ctx)?,
        );
        let pss = match self.pss() {
            Ok(p) => p
                .study
                .system
                .clone()
                .with_network_model(model)
                .map_err(ctx)
                .map(|system| {
                    Arc::new(PssStudy {
                        tunings: p.tunings.clone(),
                        settings: p.settings,
                        study: p.study.with_system(system),
                    })
                }),
            Err(e) => Err(e),
        };
        let _ = study.pss.set(pss);
        Ok(study)
    }

    /// Names of the design's cases.
    pub fn case_names(&self) -> Vec<String> {
        self.file.spec.case.iter().map(|c| c.name.clone()).collect()
    }

    fn case(&self, name: &str) -> Result<&CaseSpec, Error> {
        self.file
            .spec
            .case
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| {
                let known = self.case_names();
                input(
                    &self.file.path,
                    format!(
                        "unknown case `{name}` (the design has {})",
                        if known.is_empty() {
                            "no case".to_string()
                        } else {
                            known.join(", ")
                        }
                    ),
                )
            })
    }

    /// The scenario of case `name` (None: defined by the overrides alone, on the design's
    /// system), modified by `ov`.
    pub fn scenario(&self, name: Option<&str>, ov: &ScenarioOverrides) -> Result<Scenario, Error> {
        let t_end = ov.t_end.unwrap_or(self.t_end);
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(Error::Input(format!("--t-end {t_end}: must be > 0")));
        }
        let mut sc = match name {
            Some(name) => {
                let case = self.case(name)?;
                Scenario {
                    name: case.name.clone(),
                    description: case.description.clone(),
                    disturbances: case.disturbance.iter().map(to_timed).collect(),
                    monitored_lines: case.monitored_lines.iter().map(|l| (l[0], l[1])).collect(),
                    t_end,
                }
            }
            None => {
                let mut lines: Vec<(u32, u32)> = Vec::new();
                for c in &self.file.spec.case {
                    for l in &c.monitored_lines {
                        if !lines.contains(&(l[0], l[1])) {
                            lines.push((l[0], l[1]));
                        }
                    }
                }
                Scenario {
                    name: CUSTOM_CASE.into(),
                    description: String::new(),
                    disturbances: Vec::new(),
                    monitored_lines: lines,
                    t_end,
                }
            }
        };
        // Times without anything they could time: refused, not silently ignored.
        if name.is_none()
            && !ov.replaces_disturbances()
            && let Some((flag, t)) = ov
                .t_fault
                .map(|t| ("--t-fault", t))
                .or(ov.t_clear.map(|t| ("--t-clear", t)))
        {
            return Err(Error::Input(format!(
                "{flag} {t}: there is no disturbance to time — give --fault or --trip, or \
                 --case to move a case's disturbances"
            )));
        }
        if let (Some(on), Some(off)) = (ov.t_fault, ov.t_clear)
            && (off.is_nan() || off <= on)
        {
            return Err(Error::Input(format!(
                "--t-clear {off} must be after --t-fault {on}"
            )));
        }
        for (flag, t) in [("--t-fault", ov.t_fault), ("--t-clear", ov.t_clear)] {
            if let Some(t) = t
                && !(t.is_finite() && t >= 0.0 && t <= t_end)
            {
                return Err(Error::Input(format!(
                    "{flag} {}: outside the run [0, {}] s",
                    excite_sim::error::readable_value(t),
                    excite_sim::error::readable_value(t_end)
                )));
            }
        }
        if ov.replaces_disturbances() {
            // Times: the flags, else those of the case's first disturbance.
            let (case_on, case_off) = sc
                .disturbances
                .first()
                .map_or((None, None), |d| (Some(d.t_on), d.t_off));
            let t_on = ov.t_fault.or(case_on).ok_or_else(|| {
                Error::Input("--fault/--trip without --case needs --t-fault".into())
            })?;
            let t_off = ov.t_clear.or(case_off);
            let zero = Complex64::new(0.0, 0.0);
            let mut ds: Vec<Disturbance> = ov
                .faults
                .iter()
                .map(|f| match *f {
                    FaultArg::Bus(bus) => Disturbance::BusFault { bus, z: zero },
                    FaultArg::Line(from, to, fraction) => Disturbance::LineFault {
                        from,
                        to,
                        fraction,
                        z: zero,
                    },
                })
                .collect();
            ds.extend(
                ov.trips
                    .iter()
                    .map(|&(from, to)| Disturbance::BranchOpen { from, to }),
            );
            let what: Vec<String> = ds
                .iter()
                .map(excite_sim::scenario::describe_network)
                .collect();
            sc.description = format!(
                "{} at {t_on} s{}",
                what.join(" and "),
                t_off.map_or(String::new(), |t| format!(", removed at {t} s"))
            );
            sc.disturbances = ds
                .into_iter()
                .map(|d| TimedDisturbance {
                    disturbance: d.into(),
                    t_on,
                    t_off,
                })
                .collect();
            // A faulted line cannot be monitored.
            let faulted: Vec<(u32, u32)> = ov
                .faults
                .iter()
                .filter_map(|f| match *f {
                    FaultArg::Line(a, b, _) => Some((a, b)),
                    FaultArg::Bus(_) => None,
                })
                .collect();
            sc.monitored_lines.retain(|&(a, b)| {
                !faulted
                    .iter()
                    .any(|&(c, d)| (a, b) == (c, d) || (a, b) == (d, c))
            });
        } else if (ov.t_fault.is_some() || ov.t_clear.is_some())
            && let Some(first) = sc.disturbances.first()
        {
            // A case's events move as one: --t-fault shifts them all (their spacing kept),
            // --t-clear moves the clearing — the first disturbance's end and every event
            // at that instant (the opening of a faulted line) — and nothing else: a
            // permanent opening stays permanent.
            let (on0, off0) = (first.t_on, first.t_off);
            let case = name.unwrap_or(CUSTOM_CASE);
            if ov.t_clear.is_some() && off0.is_none() {
                return Err(Error::Input(format!(
                    "--t-clear: case `{case}`'s first disturbance is never removed; there is \
                     no clearing to move"
                )));
            }
            let shift = ov.t_fault.map_or(0.0, |t| t - on0);
            let moved = |t: f64| match (ov.t_clear, off0) {
                (Some(c), Some(off)) if t == off => c,
                _ => t + shift,
            };
            let onset = on0 + shift;
            if let Some(c) = ov.t_clear
                && c <= onset
            {
                return Err(Error::Input(format!(
                    "--t-clear {}: must be after the onset of case `{case}`'s first \
                     disturbance, {} s{}",
                    excite_sim::error::readable_value(c),
                    excite_sim::error::readable_value(onset),
                    if ov.t_fault.is_some() {
                        " (--t-fault)"
                    } else {
                        ""
                    }
                )));
            }
            for d in &mut sc.disturbances {
                d.t_on = moved(d.t_on);
                d.t_off = d.t_off.map(moved);
            }
            // A clearing moved past a later event of the case (a reclosing) reverses it.
            if let Some(d) = sc
                .disturbances
                .iter()
                .find(|d| d.t_off.is_some_and(|off| off <= d.t_on))
            {
                return Err(Error::Input(format!(
                    "--t-fault/--t-clear: case `{case}`'s {} would end at {} s, not after it \
                     begins at {} s: the case's later events do not move with its clearing",
                    excite_sim::scenario::describe(&d.disturbance),
                    excite_sim::error::readable_value(d.t_off.unwrap_or(f64::NAN)),
                    excite_sim::error::readable_value(d.t_on)
                )));
            }
            let to_end = sc
                .disturbances
                .iter()
                .flat_map(|d| [Some(d.t_on), d.t_off])
                .flatten()
                .fold(0.0, f64::max);
            if to_end > t_end {
                // (rounded to the ns: 9.95 + 0.0833 is 10.033299999999999 in binary)
                return Err(Error::Input(format!(
                    "--t-fault/--t-clear: case `{case}`'s events, moved, end at {} s, after \
                     the end of the run, {} s",
                    excite_sim::error::readable_value((to_end * 1e9).round() / 1e9),
                    excite_sim::error::readable_value(t_end)
                )));
            }
            sc.description = format!(
                "{} — moved: onset at {} s{}",
                sc.description,
                excite_sim::error::readable_value(onset),
                ov.t_clear.map_or(String::new(), |c| format!(
                    ", cleared at {} s",
                    excite_sim::error::readable_value(c)
                ))
            );
        }
        if let Some(name) = name
            && sc
                .disturbances
                .iter()
                .any(|d| d.t_on >= t_end || d.t_off.is_some_and(|t| t > t_end))
            && ov.t_end.is_some()
        {
            return Err(Error::Input(format!(
                "--t-end {t_end}: case `{name}` has a disturbance event after the end of the run"
            )));
        }
        let context = match name {
            Some(_) => self.file.path.display().to_string(),
            None => "command-line scenario".to_string(),
        };
        sc.validate(&self.system.network)
            .map_err(|e| sim_error(&context, e))?;
        Ok(sc)
    }

    /// The prepared scenario (network reductions per phase, initial equilibrium), made
    /// once per distinct scenario and shared.
    pub fn simulation(&self, scenario: &Scenario) -> Result<Arc<Simulation>, Error> {
        let cached = |c: &Vec<(Scenario, Arc<Simulation>)>| {
            c.iter()
                .find(|(s, _)| s == scenario)
                .map(|(_, sim)| sim.clone())
        };
        if let Some(sim) = cached(&self.simulations.lock().expect("cache lock")) {
            return Ok(sim);
        }
        let sim =
            Simulation::from_scenario(&self.system, scenario, &self.settings).map_err(|e| {
                sim_error(
                    &format!("{} / {}", self.file.path.display(), scenario.name),
                    e,
                )
            })?;
        let mut cache = self.simulations.lock().expect("cache lock");
        if let Some(sim) = cached(&cache) {
            return Ok(sim);
        }
        let sim = Arc::new(sim);
        cache.push((scenario.clone(), sim.clone()));
        Ok(sim)
    }

    /// The prepared scenario for a variant: the `pss` variant runs on the system with its
    /// stabilizers ([`Self::pss`]), every other on the study's own.
    pub fn simulation_for(
        &self,
        v: &Variant,
        scenario: &Scenario,
    ) -> Result<Arc<Simulation>, Error> {
        match v.kind {
            ControllerKind::Pss => self.pss()?.study.simulation(scenario),
            _ => self.simulation(scenario),
        }
    }

    /// The PSS1A tuning of the controlled machines (`[control] machines`), made once:
    /// phase compensation of the GEP at each machine's local mode and the gain from the
    /// damping target ([`excite_control::tuning`]), tuned in turn with the previous ones in
    /// place; and the study on the system with the stabilizers.
    pub fn pss(&self) -> Result<&PssStudy, Error> {
        self.pss
            .get_or_init(|| self.tune_pss(&TuningSettings::default()).map(Arc::new))
            .as_ref()
            .map(|p| p.as_ref())
            .map_err(Clone::clone)
    }

    /// Tune a PSS1A on each controlled machine with `settings` (see [`Self::pss`]).
    pub fn tune_pss(&self, settings: &TuningSettings) -> Result<PssStudy, Error> {
        let ctx = |e: SimError| sim_error(&format!("{}: PSS tuning", self.file.path.display()), e);
        if !self.system.network_model.is_impedance() {
            return Err(Error::Input(format!(
                "{}: PSS tuning differentiates the plant through dual numbers, and the \
                 algebraic network with voltage-dependent loads ([loads]) is solved on f64 \
                 only; tune on constant-impedance loads (kp = kq = 2)",
                self.file.path.display()
            )));
        }
        let names = &self.control()?.machines;
        let table = &self.system.machines;
        let targets = names
            .iter()
            .map(|n| {
                table
                    .machines
                    .iter()
                    .position(|m| &m.name == n)
                    .ok_or_else(|| {
                        Error::Input(format!(
                            "{}: [control] machines: unknown machine `{n}`",
                            self.file.path.display()
                        ))
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let phase = self.system.phase(&[], &[]).map_err(ctx)?;
        let terminals = self.system.terminal_points();
        let op = OperatingPoint {
            options: &self.system.options,
            phase: &phase,
            terminals: &terminals,
        };
        let (machines, tunings) =
            tune_pss(&op, &table.machines, &targets, settings).map_err(ctx)?;
        let table = MachineTable {
            source: table.source.clone(),
            machines,
        };
        let system = PowerSystem::new(
            self.system.network.clone(),
            table,
            self.file.spec.system.slack_bus,
            self.system.options,
        )
        .and_then(|s| s.with_network_model(self.system.network_model.clone()))
        .map_err(ctx)?;
        Ok(PssStudy {
            tunings,
            settings: *settings,
            study: self.with_system(system),
        })
    }

    /// The `[control]` settings of a variant (its Lie source and anti-windup applied).
    pub fn fbl_settings(&self, v: &Variant) -> Result<FblSettings, Error> {
        let mut s = self.control()?.clone();
        s.lie = v.lie;
        s.anti_windup = v.anti_windup;
        s.omega_ref = v.omega_ref;
        s.output = v.output;
        s.angle_gain = v.angle_gain;
        Ok(s)
    }

    /// The design's `[control]` section (the FBL controllers need it).
    pub fn control(&self) -> Result<&FblSettings, Error> {
        self.file.spec.control.as_ref().ok_or_else(|| {
            Error::Input(format!(
                "{}: the FBL controllers (lqr, mpc, cmpc) need a [control] section",
                self.file.path.display()
            ))
        })
    }

    /// The gain design of the file (L(0), Ω, Ψ, K_mpc, K_lqr, closed-loop analysis),
    /// computed once, on first use.
    pub fn gains(&self) -> Result<&GainDesign, Error> {
        self.gains
            .get_or_init(|| crate::gains::compute(&self.file))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// The `[cmpc]` settings (defaults when the section is absent).
    pub fn cmpc_settings(&self) -> CmpcSettings {
        self.file.spec.cmpc.clone().unwrap_or_default()
    }

    /// The variant of controller `kind` under the overrides, every open choice resolved
    /// from the design (Lie source and anti-windup from `[control]`, the control period
    /// of `cmpc` from `[cmpc] sample_dt`; `mpc` is continuous unless `sample_dt > 0`).
    pub fn variant(&self, kind: ControllerKind, ov: &ControlOverrides) -> Result<Variant, Error> {
        if let Some(dt) = ov.sample_dt
            && !(dt.is_finite() && dt >= 0.0)
        {
            return Err(Error::Input(format!(
                "--sample-dt {}: must be a finite number of seconds ≥ 0 (0 = continuous)",
                excite_sim::error::readable_value(dt)
            )));
        }
        let sampling = match (kind, ov.sample_dt) {
            (_, Some(dt)) if dt > 0.0 => Sampling::Every(dt),
            (ControllerKind::Cmpc, None) => Sampling::Every(self.cmpc_settings().sample_dt),
            _ => Sampling::Continuous,
        };
        let (lie, anti_windup, omega_ref, (output, angle_gain)) = if kind.is_fbl() {
            let c = self.control()?;
            let (output, angle_gain) = ov.output.unwrap_or((c.output, c.angle_gain));
            let lie = ov.lie.unwrap_or(c.lie);
            // The output with the variant's Lie source, checked as the file's section is
            // (a paper source with another output than Δω is refused, naming the key).
            let mut own = c.clone();
            own.lie = lie;
            own.output = output;
            own.angle_gain = angle_gain;
            own.validate().map_err(|e| {
                Error::Input(format!("{}: [control] {e}", self.file.path.display()))
            })?;
            (
                lie,
                ov.anti_windup.unwrap_or(c.anti_windup),
                // A fixed reference at ω0 is the nominal one (one name per thing).
                match ov.omega_ref.unwrap_or(c.omega_ref) {
                    SpeedReference::Fixed(w)
                        if (w - self.system.options.omega0).abs()
                            <= 1e-12 * self.system.options.omega0 =>
                    {
                        SpeedReference::Nominal
                    }
                    // Elsewhere the output Δω is not 0 at the operating point (which runs
                    // at ω0): the closed loop would have no equilibrium to start from.
                    SpeedReference::Fixed(w) => {
                        return Err(Error::Input(format!(
                            "{}: [control] omega_ref / --omega-ref = {} rad/s: the operating point \
                             runs at ω0 = {} rad/s, and a fixed reference elsewhere leaves the \
                             FBL output off zero there (no equilibrium); use \"nominal\", \
                             \"coi\" or ω0",
                            self.file.path.display(),
                            excite_sim::error::readable_value(w),
                            self.system.options.omega0
                        )));
                    }
                    r => r,
                },
                // c = 0 is the speed output exactly (one name per thing).
                match output {
                    FblOutput::SpeedAngle if angle_gain == 0.0 => (FblOutput::Speed, 0.0),
                    o => (o, angle_gain),
                },
            )
        } else {
            (
                LieSource::Paper,
                false,
                SpeedReference::Nominal,
                (FblOutput::Speed, 0.0),
            )
        };
        let constraints = match kind {
            ControllerKind::Cmpc => {
                let mut c = ov
                    .constraints
                    .clone()
                    .unwrap_or_else(|| self.cmpc_settings().constraints);
                c.sort();
                c.dedup();
                // vc_max against the sets in force (the file's or --constraints), not
                // against the section's own list alone.
                let from_flag = ov.constraints.is_some();
                let mut effective = self.cmpc_settings();
                effective.constraints = c.clone();
                if from_flag && !c.contains(&Constraint::Vc) {
                    effective.vc_max = None; // the file's limit, unused by these sets
                }
                effective.validate().map_err(|e| {
                    Error::Input(format!(
                        "{}: [cmpc] {e} (constraint sets in force: {}, from {})",
                        self.file.path.display(),
                        c.iter().map(|x| x.as_str()).collect::<Vec<_>>().join(","),
                        if from_flag {
                            "--constraints"
                        } else {
                            "[cmpc] constraints"
                        }
                    ))
                })?;
                c
            }
            _ => Vec::new(),
        };
        let v = Variant {
            kind,
            lie,
            anti_windup: anti_windup && matches!(kind, ControllerKind::Mpc | ControllerKind::Cmpc),
            sampling,
            constraints,
            omega_ref,
            output,
            angle_gain,
        };
        // A period from the design file (no --sample-dt) is the file's to fix.
        v.validate().map_err(|e| match e {
            Error::Input(m) if ov.sample_dt.is_none() && m.contains("[cmpc] sample_dt") => {
                Error::Input(format!("{}: {m}", self.file.path.display()))
            }
            e => e,
        })?;
        Ok(v)
    }

    /// The variants a study compares by default (the report): the AVR alone, the AVR
    /// with the tuned PSS (the industrial baseline), FBL-LQR,
    /// the analytic FBL-MPC continuous and sampled at the `[cmpc]` period (with and
    /// without anti-windup), and the constrained FBL-MPC at that period with the `field`
    /// set and with the `command` set — so the constraints' effect is the difference of
    /// two rows with the same period; then FBL-LQR with the other speed reference
    /// (nominal ↔ coi) and with the exact Lie derivatives under both references. Lie
    /// source and the rest from the design.
    pub fn study_variants(&self) -> Result<Vec<Variant>, Error> {
        let dt = Some(self.cmpc_settings().sample_dt);
        let aw = self.control()?.anti_windup;
        let ov = |sample_dt, anti_windup, constraints| ControlOverrides {
            sample_dt,
            anti_windup,
            constraints,
            ..ControlOverrides::default()
        };
        let own_ref = self.control()?.omega_ref;
        let other_ref = match own_ref {
            SpeedReference::Coi => SpeedReference::Nominal,
            _ => SpeedReference::Coi,
        };
        let reference = |omega_ref, lie| ControlOverrides {
            omega_ref: Some(omega_ref),
            lie,
            ..ControlOverrides::default()
        };
        [
            (ControllerKind::Avr, ov(None, None, None)),
            (ControllerKind::Pss, ov(None, None, None)),
            (ControllerKind::Lqr, ov(None, None, None)),
            (ControllerKind::Mpc, ov(None, None, None)),
            (ControllerKind::Mpc, ov(dt, Some(aw), None)),
            (ControllerKind::Mpc, ov(dt, Some(!aw), None)),
            (
                ControllerKind::Cmpc,
                ov(None, None, Some(vec![Constraint::Field])),
            ),
            (
                ControllerKind::Cmpc,
                ov(None, None, Some(vec![Constraint::Command])),
            ),
            // The speed reference and the Lie source of the law, one at a time: the
            // other reference with the design's source, the exact source with each.
            (ControllerKind::Lqr, reference(other_ref, None)),
            (
                ControllerKind::Lqr,
                reference(own_ref, Some(LieSource::Exact)),
            ),
            (
                ControllerKind::Lqr,
                reference(other_ref, Some(LieSource::Exact)),
            ),
        ]
        .into_iter()
        .map(|(k, o)| self.variant(k, &o))
        .collect::<Result<Vec<_>, _>>()
        .map(|mut vs| {
            // A design whose own choices are the exact source or the COI reference
            // names some of these rows twice: keep each variant once.
            let mut seen = std::collections::HashSet::new();
            vs.retain(|v| seen.insert(v.label()));
            vs
        })
    }

    /// Build the controller of a variant for a prepared simulation. A controller that
    /// refuses the operating point is an [`Error::Runtime`].
    pub fn controller(&self, v: &Variant, sim: &Simulation) -> Result<Box<dyn Controller>, Error> {
        v.validate()?;
        let ctx = |e: SimError| {
            sim_error(
                &format!("{}: [control]/[cmpc]", self.file.path.display()),
                e,
            )
        };
        Ok(match (v.kind, v.sampling) {
            (ControllerKind::Avr | ControllerKind::Pss, _) => Box::new(AvrOnly),
            (ControllerKind::Lqr, _) => {
                let law = FblLaw::lqr(&self.gains()?.lqr).map_err(ctx)?;
                Box::new(FblController::new(sim.model(), &self.fbl_settings(v)?, law).map_err(ctx)?)
            }
            (ControllerKind::Mpc, Sampling::Continuous) => {
                let law = FblLaw::mpc(&self.gains()?.mpc).map_err(ctx)?;
                Box::new(FblController::new(sim.model(), &self.fbl_settings(v)?, law).map_err(ctx)?)
            }
            (ControllerKind::Mpc, Sampling::Every(dt)) => Box::new(
                SampledMpc::analytic(sim.model(), &self.fbl_settings(v)?, &self.gains()?.mpc, dt)
                    .map_err(ctx)?,
            ),
            (ControllerKind::Cmpc, Sampling::Every(dt)) => {
                let file = self.cmpc_settings();
                let cmpc = CmpcSettings {
                    sample_dt: dt,
                    constraints: v.constraints.clone(),
                    // Checked against these sets by `variant`; unused without `vc`.
                    vc_max: file
                        .vc_max
                        .filter(|_| v.constraints.contains(&Constraint::Vc)),
                    ..file
                };
                Box::new(
                    SampledMpc::constrained(
                        sim.model(),
                        &self.fbl_settings(v)?,
                        &self.gains()?.mpc,
                        &cmpc,
                    )
                    .map_err(ctx)?,
                )
            }
            (ControllerKind::Cmpc, Sampling::Continuous) => unreachable!("validated"),
            (ControllerKind::Custom(key), _) => {
                let family = crate::controllers::family(key).ok_or_else(|| {
                    Error::Input(format!(
                        "controller `{key}` is not registered in this process"
                    ))
                })?;
                family.build(self, sim)?
            }
        })
    }

    /// The `[controllers.<key>]` table of the design file: a registered family's own
    /// options ([`crate::controllers`]); None when the design has none.
    pub fn controller_options(&self, key: &str) -> Option<&toml::Table> {
        self.file.spec.controllers.get(key)
    }

    /// Check a list of machine names against the system.
    pub fn check_machines(&self, names: &[String]) -> Result<(), Error> {
        let known: Vec<&str> = self
            .system
            .machines
            .machines
            .iter()
            .map(|m| m.name.as_str())
            .collect();
        for n in names {
            if !known.contains(&n.as_str()) {
                return Err(Error::Input(format!(
                    "unknown machine `{n}` (the system has {})",
                    known.join(", ")
                )));
            }
        }
        Ok(())
    }

    /// The machines whose results are reported: the controlled ones (`[control]
    /// machines`), else G3 and G4 where the system has them, else every machine.
    pub fn reported_machines(&self) -> Vec<String> {
        if let Some(c) = &self.file.spec.control {
            return c.machines.clone();
        }
        let all: Vec<String> = self
            .system
            .machines
            .machines
            .iter()
            .map(|m| m.name.clone())
            .collect();
        let default: Vec<String> = DEFAULT_MACHINES
            .iter()
            .map(|s| s.to_string())
            .filter(|m| all.contains(m))
            .collect();
        if default.is_empty() { all } else { default }
    }
}

fn to_timed(d: &DisturbanceSpec) -> TimedDisturbance {
    use excite_sim::scenario::Disturbance as Plant;
    let z =
        |z: &Option<[f64; 2]>| z.map_or(Complex64::new(0.0, 0.0), |z| Complex64::new(z[0], z[1]));
    let (t_on, t_off) = d.times();
    let disturbance = match d {
        DisturbanceSpec::BusFault { bus, z: zf, .. } => Disturbance::BusFault {
            bus: *bus,
            z: z(zf),
        }
        .into(),
        DisturbanceSpec::LineFault {
            line,
            fraction,
            z: zf,
            ..
        } => Disturbance::LineFault {
            from: line[0],
            to: line[1],
            fraction: *fraction,
            z: z(zf),
        }
        .into(),
        DisturbanceSpec::BranchOpen { line, .. } => Disturbance::BranchOpen {
            from: line[0],
            to: line[1],
        }
        .into(),
        DisturbanceSpec::LoadStep { bus, p, q, .. } => Plant::LoadStep {
            bus: *bus,
            p: *p,
            q: *q,
        },
        DisturbanceSpec::PmStep { machine, dp, .. } => Plant::PmStep {
            machine: machine.clone(),
            dp: *dp,
        },
        DisturbanceSpec::VrefStep { machine, dv, .. } => Plant::VrefStep {
            machine: machine.clone(),
            dv: *dv,
        },
        DisturbanceSpec::GeneratorTrip { machine, .. } => Plant::GeneratorTrip {
            machine: machine.clone(),
        },
    };
    TimedDisturbance {
        disturbance,
        t_on,
        t_off,
    }
}

/// The summary document: the run summary plus the scenario and its events.
pub fn summary_json(scenario: &Scenario, result: &SimResult) -> serde_json::Value {
    let mut v = result.summary.to_json();
    if let serde_json::Value::Object(m) = &mut v {
        m.insert("description".into(), scenario.description.clone().into());
        m.insert("t_end".into(), scenario.t_end.into());
        m.insert(
            "events".into(),
            serde_json::to_value(&result.trajectory.events).expect("events serialize"),
        );
        // The local stability along the run (`--local-stability`): per sample t [s], the
        // run's row, max Re λ [1/s], its Im λ and the top participations [state, share].
        if let Some(ls) = &result.trajectory.local_stability {
            m.insert(
                "local_stability".into(),
                serde_json::to_value(ls).expect("local stability serializes"),
            );
        }
        // The constrained MPC's QP statistics and field-constraint violation, at the top
        // level (issue 6 §5).
        let d = &result.summary.controller_diagnostics;
        if let (Some(qp), Some(sampled)) = (d.qp(), d.sampled()) {
            m.insert(
                "qp".into(),
                serde_json::to_value(qp.qp).expect("qp serializes"),
            );
            m.insert(
                "max_field_violation_pu".into(),
                sampled.max_field_violation_pu.into(),
            );
            m.insert(
                "constraints".into(),
                serde_json::to_value(&qp.constraints).expect("constraints serialize"),
            );
            if let Some(p) = &qp.efd_prediction {
                m.insert(
                    "efd_prediction".into(),
                    serde_json::to_value(p).expect("prediction serializes"),
                );
            }
        }
    }
    v
}

/// Write `DIR/trajectory.csv` and `DIR/summary.json` (creating DIR). Each file is
/// written beside its target and renamed over it: an interrupted write leaves the
/// previous file whole, and an existing file is replaced, not truncated (truncating a
/// large file waits for its pending write-back).
pub fn write_run(dir: &Path, scenario: &Scenario, result: &SimResult) -> Result<(), Error> {
    let io = |what: &str, e: std::io::Error| {
        Error::Runtime(format!("{}: cannot write {what}: {e}", dir.display()))
    };
    std::fs::create_dir_all(dir).map_err(|e| io("the folder", e))?;
    let tmp = |name: &str| dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let (csv_tmp, json_tmp) = (tmp("trajectory.csv"), tmp("summary.json"));
    let written = (|| {
        let csv = std::fs::File::create(&csv_tmp).map_err(|e| io("trajectory.csv", e))?;
        result
            .trajectory
            .write_csv(csv)
            .map_err(|e| io("trajectory.csv", e))?;
        let json = serde_json::to_string_pretty(&summary_json(scenario, result)).expect("json");
        std::fs::write(&json_tmp, json + "\n").map_err(|e| io("summary.json", e))?;
        std::fs::rename(&csv_tmp, dir.join("trajectory.csv"))
            .map_err(|e| io("trajectory.csv", e))?;
        std::fs::rename(&json_tmp, dir.join("summary.json")).map_err(|e| io("summary.json", e))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&csv_tmp);
        let _ = std::fs::remove_file(&json_tmp);
    }
    written
}
