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
//!
//! `extends = "parent.toml"` (top level, relative to the file) makes a design the
//! parent's (itself possibly extending another; a cycle is refused with the chain named)
//! deep-merged with the file's own keys: tables merge key by key, recursively; any other
//! value (number, string, array — `[[case]]` included) replaces the parent's. The paths a
//! design holds ([`PATH_KEYS`]) are relative to the file that holds them: a parent's are
//! rewritten relative to the extending file before the merge, so the merged design's
//! paths are all relative to it (and [`DesignFile::resolve`] needs no provenance). The
//! merged document is then typed and validated exactly as a single file; an error names
//! the file that holds the offending key where one does ([`Origin`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use excite_design::spec::SpecError;

use crate::Error;
use excite_control::cmpc::Constraint;
use excite_sim::MachineKind;
use excite_sim::error::readable_value;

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
    /// Feedback-linearizing control settings (`excite_control::fbl`): controlled
    /// machines, Lie-derivative source, speed reference, guard, anti-windup. Needed by
    /// the `lqr` and `mpc` controllers.
    #[serde(default)]
    pub control: Option<excite_control::fbl::FblSettings>,
    /// Constrained FBL-MPC settings (`excite_control::cmpc`): control period, QP
    /// constraint points, field limits, slack weight. Used by the `cmpc` controller (and
    /// by the sampled `mpc` for its default period); defaults when absent.
    #[serde(default)]
    pub cmpc: Option<excite_control::cmpc::CmpcSettings>,
    /// `[criteria]`: what a stable run is (`excite_sim::criteria`: angle, frequency,
    /// voltage, settling; documented defaults).
    #[serde(default)]
    pub criteria: excite_sim::criteria::Criteria,
    /// `[network]`: the formulation of the network equations.
    #[serde(default)]
    pub network: NetworkSpec,
    /// `[loads]`: how the loads depend on their voltage (default: constant impedance).
    #[serde(default)]
    pub loads: LoadsSpec,
    /// Scenarios.
    #[serde(default)]
    pub case: Vec<CaseSpec>,
    /// `[report]`: what `excite report` adds to the design's own sections.
    #[serde(default)]
    pub report: ReportSpec,
    /// `[controllers.<key>]`: the options of controller families registered from outside
    /// the workbench ([`crate::controllers`]), each read by its own family's builder
    /// (`Study::controller_options`); the workbench itself reads none of them.
    #[serde(default)]
    pub controllers: std::collections::BTreeMap<String, toml::Table>,
}

/// `[report]`: further testbeds (design files, relative to the reported design's folder)
/// whose cases the report runs side by side with this design's. Only the reported
/// design's own list is followed (a testbed's `[report]` is not), and a testbed that
/// is the reported design itself is skipped — so a design that `extends` this one may
/// inherit the key.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportSpec {
    #[serde(default)]
    pub testbeds: Vec<String>,
}

/// `[system]`: the power system a design acts on (read by `excite-sim`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    /// MATPOWER case file (format version 2), relative to the design file.
    pub network: String,
    /// Machine and exciter table (CSV), relative to the design file; or
    /// [`CLASSICAL_DEFAULT`] (`"classical-default"`, not a file): a classical machine per
    /// in-service generator by the rule of `excite_sim::MachineTable::classical_default`
    /// (H, x'_d on each generator's MBASE, `[system.classical_default]`), for cases
    /// without dynamic data; it needs `machine_model = "classical"`.
    pub machines: String,
    /// `[system.classical_default]`: the rule's H_s [s], xd_p [pu] and D on the machine
    /// base (defaults 5 s, 0.3 pu, 0); only with `machines = "classical-default"`.
    #[serde(default)]
    pub classical_default: Option<excite_sim::ClassicalDefaults>,
    /// Controls table (CSV, `excite_sim::controls_table`), relative to the design file:
    /// each machine's exciter (first-order or DC1A) and governor (TGOV1), amending the
    /// machine table. Absent: the machine table's exciters, constant Pm.
    #[serde(default)]
    pub controls: Option<String>,
    /// Device table (CSV, long format `machine,device,parameter,value`,
    /// `excite_sim::device_table`), relative to the design file: any registered device
    /// model on any machine, by the parameter names the model declares; applied after
    /// `controls`, a device replaces the machine's device of the same role.
    #[serde(default)]
    pub devices: Option<String>,
    /// Slack bus of the power flow (external bus number); overrides the case file.
    #[serde(default)]
    pub slack_bus: Option<u32>,
    /// Machine model of every machine, by its name in the registry
    /// (`excite_sim::MachineKind`): `two-axis` (default; machines with T'_qo = 0 are
    /// one-axis), `one-axis` or `classical` (constant EMF behind x'_d, no exciter).
    #[serde(default = "default_machine_model")]
    pub machine_model: MachineKind,
    /// Field-voltage limits [Efd_min, Efd_max] of every exciter [pu] (paper: ±5).
    #[serde(
        default = "default_efd_limits",
        deserialize_with = "excite_sim::serde_exact::exactly"
    )]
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

fn default_machine_model() -> MachineKind {
    MachineKind::TwoAxis
}

/// `[network]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSpec {
    /// `reduced` (default: Kron-reduced to the machines, constant-impedance loads) or
    /// `algebraic` (node voltages as unknowns: voltage-dependent loads, large systems).
    #[serde(default)]
    pub formulation: FormulationSpec,
}

/// `[network] formulation`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FormulationSpec {
    #[default]
    Reduced,
    Algebraic,
}

/// `[loads]`: the paper's exponential model (`kp`, `kq`; eq. 2) or ZIP shares
/// (`zip_p`, `zip_q` = [z, i, p], summing to 1), for every load, relative to its
/// power-flow voltage; and the voltages below which constant-power and constant-current
/// parts become constant impedance (`excite_sim::loads`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadsSpec {
    /// Exponent of P (0 constant power, 1 constant current, 2 constant impedance).
    #[serde(default)]
    pub kp: Option<f64>,
    /// Exponent of Q.
    #[serde(default)]
    pub kq: Option<f64>,
    /// ZIP shares of P, [z, i, p].
    #[serde(default)]
    pub zip_p: Option<[f64; 3]>,
    /// ZIP shares of Q, [z, i, p].
    #[serde(default)]
    pub zip_q: Option<[f64; 3]>,
    /// Constant-power parts become constant impedance below this voltage [pu]; 0 = never
    /// (default 0.7: PSS/E's PQBRAK).
    #[serde(default = "default_power_to_impedance")]
    pub power_to_impedance_below: f64,
    /// Constant-current parts become constant impedance below this voltage [pu]; 0 =
    /// never (default, as ANDES).
    #[serde(default)]
    pub current_to_impedance_below: f64,
    /// A per-bus load table (CSV, next to the design; format: `excite_sim::load_table`):
    /// its buses' models replace the uniform one there.
    #[serde(default)]
    pub table: Option<String>,
}

fn default_power_to_impedance() -> f64 {
    0.7
}

impl Default for LoadsSpec {
    fn default() -> Self {
        LoadsSpec {
            kp: None,
            kq: None,
            zip_p: None,
            zip_q: None,
            power_to_impedance_below: default_power_to_impedance(),
            current_to_impedance_below: 0.0,
            table: None,
        }
    }
}

impl LoadsSpec {
    /// The load model (checked by `excite_sim::NetworkModel::validate`); giving both an
    /// exponent and ZIP shares for one power is an error naming both keys.
    pub fn to_model(&self) -> Result<excite_sim::LoadModel, String> {
        use excite_sim::LoadCharacteristic as C;
        let one = |k: Option<f64>, zip: Option<[f64; 3]>, kk: &str, kz: &str| match (k, zip) {
            (Some(_), Some(_)) => Err(format!(
                "[loads] gives both `{kk}` and `{kz}`; choose the exponential model or the \
                 ZIP shares"
            )),
            (Some(k), None) => Ok(C::Exponential(k)),
            (None, Some([z, i, p])) => Ok(C::Zip { z, i, p }),
            (None, None) => Ok(C::Exponential(2.0)),
        };
        Ok(excite_sim::LoadModel {
            p: one(self.kp, self.zip_p, "kp", "zip_p")?,
            q: one(self.kq, self.zip_q, "kq", "zip_q")?,
            power_to_impedance_below: self.power_to_impedance_below,
            current_to_impedance_below: self.current_to_impedance_below,
        })
    }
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
    /// Record the local stability along each run every this many seconds (absent:
    /// off; `excite run --local-stability` sets it for one run).
    pub local_stability_dt: Option<f64>,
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
            local_stability_dt: None,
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
    #[serde(default, deserialize_with = "excite_sim::serde_exact::each_exactly")]
    pub monitored_lines: Vec<[u32; 2]>,
    /// The disturbances (`[[case.disturbance]]`).
    #[serde(default)]
    pub disturbance: Vec<DisturbanceSpec>,
}

/// `[[case.disturbance]]`, by `kind`. Times in s; `t_off` absent = never removed; a fault
/// impedance `z = [r, x]` in pu (absent = bolted).
///
/// Read through [`RawDisturbance`], a plain table of every key: an internally tagged enum
/// would be buffered by serde before typing, and its errors (`bus = -1`) would point at
/// the `[[case.disturbance]]` header instead of the key.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "RawDisturbance")]
pub enum DisturbanceSpec {
    /// Three-phase fault at a bus.
    BusFault {
        bus: u32,
        t_on: f64,
        #[serde(default)]
        t_off: Option<f64>,
        #[serde(default, deserialize_with = "excite_sim::serde_exact::exactly_opt")]
        z: Option<[f64; 2]>,
    },
    /// Three-phase fault on a line at `fraction` of its length from `line[0]`.
    LineFault {
        #[serde(deserialize_with = "excite_sim::serde_exact::exactly")]
        line: [u32; 2],
        fraction: f64,
        t_on: f64,
        #[serde(default)]
        t_off: Option<f64>,
        #[serde(default, deserialize_with = "excite_sim::serde_exact::exactly_opt")]
        z: Option<[f64; 2]>,
    },
    /// A branch opened at `t_on` and reclosed at `t_off`.
    BranchOpen {
        #[serde(deserialize_with = "excite_sim::serde_exact::exactly")]
        line: [u32; 2],
        t_on: f64,
        #[serde(default)]
        t_off: Option<f64>,
    },
    /// A load step `p` + j`q` [pu on the system base] at `bus` (constant impedance at the
    /// bus's pre-disturbance voltage).
    LoadStep {
        bus: u32,
        p: f64,
        q: f64,
        t_on: f64,
        t_off: Option<f64>,
    },
    /// A mechanical power step `dp` [pu] on `machine`'s shaft.
    PmStep {
        machine: String,
        dp: f64,
        t_on: f64,
        t_off: Option<f64>,
    },
    /// A voltage-reference step `dv` [pu] of `machine`'s exciter.
    VrefStep {
        machine: String,
        dv: f64,
        t_on: f64,
        t_off: Option<f64>,
    },
    /// `machine` disconnected at `t_on` (permanent: a `t_off` is refused).
    GeneratorTrip {
        machine: String,
        t_on: f64,
        t_off: Option<f64>,
    },
}

/// The kinds of `[[case.disturbance]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum DisturbanceKind {
    BusFault,
    LineFault,
    BranchOpen,
    LoadStep,
    PmStep,
    VrefStep,
    GeneratorTrip,
}

/// A `[[case.disturbance]]` table as written: every key of every kind, typed where it
/// stands; [`DisturbanceSpec::try_from`] then checks which keys the kind takes.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDisturbance {
    kind: DisturbanceKind,
    #[serde(default)]
    bus: Option<u32>,
    #[serde(default, deserialize_with = "excite_sim::serde_exact::exactly_opt")]
    line: Option<[u32; 2]>,
    #[serde(default)]
    fraction: Option<f64>,
    t_on: f64,
    #[serde(default)]
    t_off: Option<f64>,
    #[serde(default, deserialize_with = "excite_sim::serde_exact::exactly_opt")]
    z: Option<[f64; 2]>,
    #[serde(default)]
    machine: Option<String>,
    #[serde(default)]
    p: Option<f64>,
    #[serde(default)]
    q: Option<f64>,
    #[serde(default)]
    dp: Option<f64>,
    #[serde(default)]
    dv: Option<f64>,
}

impl TryFrom<RawDisturbance> for DisturbanceSpec {
    type Error = String;

    fn try_from(r: RawDisturbance) -> Result<Self, String> {
        let (kind, needs, takes): (&str, &[&str], &[&str]) = match r.kind {
            DisturbanceKind::BusFault => ("bus_fault", &["bus"], &["bus", "z"]),
            DisturbanceKind::LineFault => (
                "line_fault",
                &["line", "fraction"],
                &["line", "fraction", "z"],
            ),
            DisturbanceKind::BranchOpen => ("branch_open", &["line"], &["line"]),
            DisturbanceKind::LoadStep => ("load_step", &["bus", "p", "q"], &["bus", "p", "q"]),
            DisturbanceKind::PmStep => ("pm_step", &["machine", "dp"], &["machine", "dp"]),
            DisturbanceKind::VrefStep => ("vref_step", &["machine", "dv"], &["machine", "dv"]),
            DisturbanceKind::GeneratorTrip => ("generator_trip", &["machine"], &["machine"]),
        };
        let given = [
            ("bus", r.bus.is_some()),
            ("line", r.line.is_some()),
            ("fraction", r.fraction.is_some()),
            ("z", r.z.is_some()),
            ("machine", r.machine.is_some()),
            ("p", r.p.is_some()),
            ("q", r.q.is_some()),
            ("dp", r.dp.is_some()),
            ("dv", r.dv.is_some()),
        ];
        for (key, present) in given {
            if present && !takes.contains(&key) {
                return Err(format!(
                    "`{key}` is not a key of a {kind} (it takes {}, t_on, t_off)",
                    takes.join(", ")
                ));
            }
            if !present && needs.contains(&key) {
                return Err(format!("a {kind} needs `{key}`"));
            }
        }
        let (t_on, t_off) = (r.t_on, r.t_off);
        Ok(match r.kind {
            DisturbanceKind::BusFault => DisturbanceSpec::BusFault {
                bus: r.bus.unwrap_or_default(),
                t_on,
                t_off,
                z: r.z,
            },
            DisturbanceKind::LineFault => DisturbanceSpec::LineFault {
                line: r.line.unwrap_or_default(),
                fraction: r.fraction.unwrap_or_default(),
                t_on,
                t_off,
                z: r.z,
            },
            DisturbanceKind::BranchOpen => DisturbanceSpec::BranchOpen {
                line: r.line.unwrap_or_default(),
                t_on,
                t_off,
            },
            DisturbanceKind::LoadStep => DisturbanceSpec::LoadStep {
                bus: r.bus.unwrap_or_default(),
                p: r.p.unwrap_or_default(),
                q: r.q.unwrap_or_default(),
                t_on,
                t_off,
            },
            DisturbanceKind::PmStep => DisturbanceSpec::PmStep {
                machine: r.machine.unwrap_or_default(),
                dp: r.dp.unwrap_or_default(),
                t_on,
                t_off,
            },
            DisturbanceKind::VrefStep => DisturbanceSpec::VrefStep {
                machine: r.machine.unwrap_or_default(),
                dv: r.dv.unwrap_or_default(),
                t_on,
                t_off,
            },
            DisturbanceKind::GeneratorTrip => DisturbanceSpec::GeneratorTrip {
                machine: r.machine.unwrap_or_default(),
                t_on,
                t_off,
            },
        })
    }
}

impl DisturbanceSpec {
    /// Switching times (t_on, t_off).
    pub fn times(&self) -> (f64, Option<f64>) {
        match *self {
            DisturbanceSpec::BusFault { t_on, t_off, .. }
            | DisturbanceSpec::LineFault { t_on, t_off, .. }
            | DisturbanceSpec::BranchOpen { t_on, t_off, .. }
            | DisturbanceSpec::LoadStep { t_on, t_off, .. }
            | DisturbanceSpec::PmStep { t_on, t_off, .. }
            | DisturbanceSpec::VrefStep { t_on, t_off, .. }
            | DisturbanceSpec::GeneratorTrip { t_on, t_off, .. } => (t_on, t_off),
        }
    }
}

fn spec_err(key: String, value: impl ToString, reason: impl Into<String>) -> SpecError {
    SpecError {
        key,
        value: readable_value(value),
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
        if !(self.frequency_hz.is_finite() && (1.0..=1000.0).contains(&self.frequency_hz)) {
            return Err(spec_err(
                "system.frequency_hz".into(),
                self.frequency_hz,
                "must be a nominal frequency in [1, 1000] Hz (50 or 60 for a power system)",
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
        if let Some(v) = self.local_stability_dt
            && !(v.is_finite() && v >= self.output_dt)
        {
            return Err(spec_err(
                "simulation.local_stability_dt".into(),
                v,
                "must be a number ≥ simulation.output_dt (it is sampled on the output rows)",
            ));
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
                    format!(
                        "outside the run [0, {}) s of case `{}`",
                        readable_value(t_end),
                        self.name
                    ),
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
                            "outside the run (t_end = {} s) of case `{}`",
                            readable_value(t_end),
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
    /// The files the design was merged from (`extends`) and which holds which key.
    pub origin: Origin,
    /// The `--set` overrides applied on top of the file, in order.
    pub settings: Vec<Setting>,
}

/// One `--set section.key=value` override of a design key.
///
/// The key is a dotted path into the design (`mpc.p`, `control.lie`,
/// `simulation.rtol`, `controllers.leadlag.k`); the value is read as TOML (`1.5`,
/// `true`, `[-5, 5]`, `"exact"`), and a bare word that is not TOML is a string
/// (`control.lie=exact`). A key holding a list of numbers given one number gets it in
/// every entry (the sweep's `--design` rule: `mpc.p=1.5` with `p = [1, 2]`). Missing
/// sections are created; a key the section does not know is refused by the section's own
/// parser. `[[case]]` entries are chosen with `--case` and set with the run flags, not
/// here.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The dotted key, e.g. `mpc.p`.
    pub key: String,
    /// The value.
    pub value: toml::Value,
}

impl Setting {
    /// Parse `section.key=value`.
    pub fn parse(s: &str) -> Result<Setting, String> {
        let bad = || format!("--set `{s}`: expected section.key=value (e.g. mpc.p=1.5)");
        let (key, value) = s.split_once('=').ok_or_else(bad)?;
        let key = key.trim();
        let parts: Vec<&str> = key.split('.').collect();
        if parts.len() < 2 || parts.iter().any(|p| p.trim().is_empty()) {
            return Err(bad());
        }
        if parts[0] == "case" {
            return Err(format!(
                "--set `{s}`: [[case]] entries are chosen with --case and changed with the \
                 run flags (--t-fault, --t-clear, --t-end, …), not with --set"
            ));
        }
        if parts[0] == "extends" {
            return Err(format!(
                "--set `{s}`: `extends` is the file's own, not a setting"
            ));
        }
        let value = value.trim();
        if value.is_empty() {
            return Err(format!("--set `{s}`: no value after `=`"));
        }
        // A TOML value (`v = …` parses it exactly); else a bare word is a string.
        let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"));
        let value = match parsed {
            Some(v) => v,
            None if value
                .chars()
                .all(|c| c.is_alphanumeric() || "-_+.".contains(c)) =>
            {
                toml::Value::String(value.into())
            }
            None => {
                return Err(format!(
                    "--set `{s}`: `{value}` is not a TOML value (quote a string: \"…\")"
                ));
            }
        };
        if let toml::Value::Float(x) = value
            && !x.is_finite()
        {
            return Err(format!("--set `{s}`: the value must be a finite number"));
        }
        Ok(Setting {
            key: key.into(),
            value,
        })
    }

    /// `key=value` as the user could have typed it.
    pub fn describe(&self) -> String {
        format!("{}={}", self.key, self.value)
    }

    /// Apply to the untyped design document.
    pub fn apply(&self, doc: &mut toml::Table) -> Result<(), Error> {
        let parts: Vec<&str> = self.key.split('.').collect();
        let (last, sections) = parts.split_last().expect("parsed: two parts or more");
        let mut table = doc;
        for (depth, part) in sections.iter().enumerate() {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| {
                Error::Input(format!(
                    "--set {}: `{}` is not a section (it holds a value)",
                    self.describe(),
                    parts[..=depth].join(".")
                ))
            })?;
        }
        let new = match (table.get(*last), &self.value) {
            (
                Some(toml::Value::Array(old)),
                v @ (toml::Value::Float(_) | toml::Value::Integer(_)),
            ) if old.iter().all(|x| x.is_float() || x.is_integer()) => {
                toml::Value::Array(vec![v.clone(); old.len()])
            }
            // An integer where the file has a float (and the other way) keeps the file's
            // type when the value allows it, so `mpc.p=2` sets `p = 2.0`.
            (Some(toml::Value::Float(_)), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
            (Some(toml::Value::Integer(_)), toml::Value::Float(x)) if x.fract() == 0.0 => {
                toml::Value::Integer(*x as i64)
            }
            (_, v) => v.clone(),
        };
        table.insert(last.to_string(), new);
        Ok(())
    }
}

/// The value of `[system] machines` that asks for the rule-made classical machine table
/// instead of a file (`excite_sim::MachineTable::classical_default`).
pub const CLASSICAL_DEFAULT: &str = "classical-default";

/// The keys whose values are paths, relative to the file that holds them
/// (`[system] machines` except [`CLASSICAL_DEFAULT`]).
pub const PATH_KEYS: [[&str; 2]; 4] = [
    ["system", "network"],
    ["system", "machines"],
    ["system", "controls"],
    ["system", "devices"],
];

/// Where the keys of a merged design come from (empty for a design without `extends`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Origin {
    /// The design file, then its parent, the parent's parent, … (empty: one file).
    pub files: Vec<PathBuf>,
    /// Per key path: the index in `files` of the file whose value it is, or None for a
    /// table merged from several files. A key not listed is held by its closest listed
    /// ancestor.
    holders: BTreeMap<Vec<String>, Option<usize>>,
}

impl Origin {
    /// The index in [`Origin::files`] of the file holding `key` (a dotted key as in the
    /// messages, `case[0].name`, `system.efd_limits`); None when no one file holds it (a
    /// merged table, a missing key) or the design is one file.
    pub fn holder(&self, key: &str) -> Option<usize> {
        let path: Vec<String> = key
            .split('.')
            .filter(|k| !k.is_empty())
            .map(|k| k.split('[').next().unwrap_or(k).to_string())
            .collect();
        (1..=path.len())
            .rev()
            .find_map(|n| self.holders.get(&path[..n]))
            .copied()
            .flatten()
    }
}

/// Whether `name` is usable as one path component (it names a folder: `runs/<design>/…`,
/// `reports/<design>`): 1–64 characters, no `/`, `\\` or control character, not `.` or
/// `..`, not starting with `.` (a hidden folder) or `-` (an option). A recording further
/// needs an entity-path part, which the viewer checks.
pub fn path_component(name: &str) -> Result<(), String> {
    if name.is_empty() || name.chars().count() > 64 {
        return Err("must be 1 to 64 characters long".into());
    }
    if name.trim() != name {
        return Err("must not start or end with white space (it names a folder)".into());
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
        let text = read(path, None)?;
        let doc: toml::Table = toml::from_str(&text).map_err(|e| toml_error(path, e))?;
        let (spec, origin) = if doc.contains_key("extends") {
            let (doc, origin) = layers(path, &mut Vec::new(), None)?;
            let spec = doc
                .try_into()
                .map_err(|e| merged_toml_error(path, &origin, e))?;
            (spec, origin)
        } else {
            // One file: typed from its text, so an error shows its line.
            let spec = toml::from_str(&text).map_err(|e| toml_error(path, e))?;
            (spec, Origin::default())
        };
        let file = DesignFile {
            path: path.to_path_buf(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            spec,
            origin,
            settings: Vec::new(),
        };
        file.validate()?;
        Ok(file)
    }

    /// [`Self::load`] with the `--set` overrides applied in order (none: the file as it
    /// is). An override the design's parser or validation refuses is an error naming it.
    pub fn load_with(path: &Path, settings: &[Setting]) -> Result<Self, Error> {
        let file = Self::load(path)?;
        if settings.is_empty() {
            return Ok(file);
        }
        let mut doc = Self::merged_table(path)?;
        for s in settings {
            s.apply(&mut doc)?;
        }
        let named = |e: String| {
            let list: Vec<String> = settings.iter().map(Setting::describe).collect();
            Error::Input(format!(
                "{} with --set {}: {e}",
                path.display(),
                list.join(" --set ")
            ))
        };
        let spec = toml::Value::Table(doc)
            .try_into()
            .map_err(|e: toml::de::Error| {
                named(e.to_string().trim_end().replace("\nin `", " in `"))
            })?;
        let out = DesignFile {
            spec,
            settings: settings.to_vec(),
            ..file
        };
        out.validate().map_err(|e| named(e.to_string()))?;
        Ok(out)
    }

    /// The design's effective TOML document: [`Self::merged_table`] with this file's
    /// `--set` overrides applied (what its typed `spec` was read from).
    pub fn effective_table(&self) -> Result<toml::Table, Error> {
        let mut doc = Self::merged_table(&self.path)?;
        for s in &self.settings {
            s.apply(&mut doc)?;
        }
        Ok(doc)
    }

    /// The design's TOML document: the file merged with what it extends (paths relative
    /// to `path`'s folder, `extends` removed; see the module documentation), untyped.
    pub fn merged_table(path: &Path) -> Result<toml::Table, Error> {
        Ok(layers(path, &mut Vec::new(), None)?.0)
    }

    /// Amend `table` (the design's machine table) by `[system] controls`, if given
    /// (`excite_sim::ControlsTable::apply`, with `[system] efd_limits`), then by
    /// `[system] devices` (`excite_sim::DeviceTable::apply`).
    pub fn apply_controls(&self, table: &mut excite_sim::MachineTable) -> Result<(), Error> {
        self.apply_controls_table(table)?;
        let Some(devices) = &self.spec.system.devices else {
            return Ok(());
        };
        excite_sim::DeviceTable::read(&self.resolve(devices))
            .and_then(|d| d.apply(table))
            .map_err(|e| self.input_at("system.devices", format!("[system] devices: {e}")))
    }

    fn apply_controls_table(&self, table: &mut excite_sim::MachineTable) -> Result<(), Error> {
        let system = &self.spec.system;
        let Some(controls) = &system.controls else {
            return Ok(());
        };
        let limits = (system.efd_limits[0], system.efd_limits[1]);
        excite_sim::ControlsTable::read(&self.resolve(controls))
            .and_then(|c| c.apply(table, limits))
            .map_err(|e| self.input_at("system.controls", format!("[system] controls: {e}")))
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
        s.criteria
            .validate(s.system.frequency_hz)
            .map_err(|e| match &e {
                excite_sim::SimError::InvalidSetting { key, .. } => {
                    self.input_at(key, format!("[criteria] {e}"))
                }
                _ => self.input_at("criteria", format!("[criteria] {e}")),
            })?;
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
            let sim_err =
                |e: excite_sim::SimError| self.input_at("control", format!("[control] {e}"));
            control.validate().map_err(sim_err)?;
            // Feedback linearization of Δω yields the chain of three integrators.
            let model = s.plant.model().map_err(|e| self.spec_error(e))?;
            excite_control::fbl::check_chain(&model).map_err(sim_err)?;
        }
        if let Some(cmpc) = &s.cmpc {
            // vc_max is judged against the constraint sets in force (this list or
            // `--constraints`) when a cmpc variant is made (`Study::variant`): here its
            // value only, with the `vc` set assumed.
            let mut own = cmpc.clone();
            if !own.constraints.is_empty() && !own.constraints.contains(&Constraint::Vc) {
                own.constraints.push(Constraint::Vc);
            }
            own.vc_max = own.vc_max.or(Some(1.0));
            own.validate()
                .map_err(|e| self.input_at("cmpc", format!("[cmpc] {e}")))?;
        }
        Ok(())
    }

    /// Turn a semantic error of a section into a message naming the file that holds the
    /// key (this file, or the one it inherits the key from).
    pub fn spec_error(&self, e: excite_design::spec::SpecError) -> Error {
        let key = e.key.clone();
        self.input_at(&key, e)
    }

    /// Bad input at the dotted `key`, named by the file that holds it ([`Origin`]).
    pub fn input_at(&self, key: &str, message: impl std::fmt::Display) -> Error {
        Error::Input(located(&self.path, &self.origin, key, message))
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

/// `message` prefixed by the file holding `key`: this design file, or — with the design
/// merged from several — the parent it inherits the key from, or this file with its
/// parents when no one file holds the key (a merged table, a missing key).
fn located(path: &Path, origin: &Origin, key: &str, message: impl std::fmt::Display) -> String {
    if origin.files.len() < 2 {
        return format!("{}: {message}", path.display());
    }
    match origin.holder(key) {
        Some(0) => format!("{}: {message}", path.display()),
        Some(i) => format!(
            "{}: {message} (inherited by {} through `extends`)",
            origin.files[i].display(),
            path.display()
        ),
        None => {
            let parents: Vec<String> = origin.files[1..]
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            format!(
                "{} (merged with {}): {message}",
                path.display(),
                parents.join(", ")
            )
        }
    }
}

fn read(path: &Path, referrer: Option<(&Path, &str)>) -> Result<String, Error> {
    let text = read_text(path, referrer)?;
    // A lone CR ends no TOML line: the parser would quote the whole file as line 1.
    if let Some(line) = excite_grid::lone_cr_line(&text) {
        return Err(Error::Input(format!(
            "{}:{line}: a carriage return (CR) alone ends this line (classic Mac line ends): \
             save the design file with LF or CR LF line ends",
            path.display()
        )));
    }
    Ok(text)
}

fn read_text(path: &Path, referrer: Option<(&Path, &str)>) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|e| {
        Error::Input(match referrer {
            None => format!("{}: cannot read design file: {e}", path.display()),
            Some((child, extends)) => format!(
                "{}: extends = {extends:?}: cannot read design file {}: {e}",
                child.display(),
                path.display()
            ),
        })
    })
}

fn toml_error(path: &Path, e: toml::de::Error) -> Error {
    // A data file given where the design belongs is named as what it is, not judged as
    // TOML at its first comma.
    let ext = path
        .extension()
        .map(|x| x.to_string_lossy().to_ascii_lowercase());
    let what = match ext.as_deref() {
        Some("csv") => Some(
            "a table (CSV): machine and controls tables are named by the \
                             design's [system] machines and controls",
        ),
        Some("m") => Some(
            "a MATPOWER case: it is named by the design's [system] network \
                           (`excite powerflow` reads it alone)",
        ),
        Some("json") => Some("a JSON file (a result?)"),
        Some("rrd") => Some("a Rerun recording (`excite view` opens it)"),
        _ => None,
    };
    if let Some(what) = what {
        return Error::Input(format!(
            "{}: expected a design file (TOML, `.toml`); this is {what} (the TOML reader \
             stopped at: {})",
            path.display(),
            e.message()
        ));
    }
    Error::Input(format!("{}: {}", path.display(), e.to_string().trim_end()))
}

/// A typing error of the merged document, named by the file holding the key. The toml
/// crate gives the key path only in its message (`… in `a.b``, no span in a merged
/// document); an unknown key is the path plus the field it names.
fn merged_toml_error(path: &Path, origin: &Origin, e: toml::de::Error) -> Error {
    let text = e.to_string();
    let keys = text
        .trim_end()
        .rsplit_once("\nin `")
        .and_then(|(_, k)| k.strip_suffix('`'));
    let message = e.message();
    let field = message
        .strip_prefix("unknown field `")
        .and_then(|f| f.split_once('`'))
        .map(|(f, _)| f);
    let key = [keys, field]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>()
        .join(".");
    let at = keys.map(|k| format!(" in `{k}`")).unwrap_or_default();
    Error::Input(located(path, origin, &key, format!("{message}{at}")))
}

/// The document of the design file `path` merged with what it extends, and where its
/// keys come from. `stack`: the files being read (canonical, as given), for cycles;
/// `referrer`: the file extending this one and its `extends` value, for messages.
fn layers(
    path: &Path,
    stack: &mut Vec<(PathBuf, PathBuf)>,
    referrer: Option<(&Path, &str)>,
) -> Result<(toml::Table, Origin), Error> {
    let text = read(path, referrer)?;
    let canonical = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    if let Some(k) = stack.iter().position(|(c, _)| *c == canonical) {
        let chain: Vec<String> = stack[k..]
            .iter()
            .map(|(_, p)| p.display().to_string())
            .chain(std::iter::once(path.display().to_string()))
            .collect();
        let (child, extends) = referrer.expect("a file on the stack is reached through extends");
        return Err(Error::Input(format!(
            "{}: extends = {extends:?}: the design files extend each other in a cycle: {}",
            child.display(),
            chain.join(" → ")
        )));
    }
    let mut doc: toml::Table = toml::from_str(&text).map_err(|e| toml_error(path, e))?;
    let extends = match doc.remove("extends") {
        None => {
            let holders = doc.keys().map(|k| (vec![k.clone()], Some(0))).collect();
            let origin = Origin {
                files: vec![path.to_path_buf()],
                holders,
            };
            return Ok((doc, origin));
        }
        Some(toml::Value::String(s)) => s,
        Some(other) => {
            return Err(Error::Input(format!(
                "{}: extends = {other}: must be a string, the path of the parent design file \
                 (relative to this one)",
                path.display()
            )));
        }
    };
    let dir = path.parent().unwrap_or(Path::new(""));
    stack.push((canonical, path.to_path_buf()));
    let (mut merged, parent) = layers(&dir.join(&extends), stack, Some((path, &extends)))?;
    stack.pop();
    // The parent's paths, relative to its folder, made relative to this file's.
    let prefix = Path::new(&extends).parent().unwrap_or(Path::new(""));
    if !prefix.as_os_str().is_empty() {
        for [section, key] in PATH_KEYS {
            if let Some(toml::Value::Table(t)) = merged.get_mut(section)
                && let Some(toml::Value::String(p)) = t.get_mut(key)
                && p != CLASSICAL_DEFAULT
            {
                *p = prefix.join(&*p).to_string_lossy().into_owned();
            }
        }
    }
    let mut origin = Origin {
        files: std::iter::once(path.to_path_buf())
            .chain(parent.files)
            .collect(),
        holders: parent
            .holders
            .into_iter()
            .map(|(k, h)| (k, h.map(|i| i + 1)))
            .collect(),
    };
    merge(&mut merged, doc, &mut Vec::new(), &mut origin.holders);
    Ok((merged, origin))
}

/// Merge `over` (the extending file's own keys, file 0 of the origin) into `base`: tables
/// key by key, recursively, any other value replaced; `holders` follows.
fn merge(
    base: &mut toml::Table,
    over: toml::Table,
    at: &mut Vec<String>,
    holders: &mut BTreeMap<Vec<String>, Option<usize>>,
) {
    for (k, v) in over {
        at.push(k.clone());
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => {
                // A table one file held: its keys are now held one by one.
                if let Some(Some(i)) = holders.get(at.as_slice()).copied() {
                    for bk in b.keys() {
                        let mut p = at.clone();
                        p.push(bk.clone());
                        holders.entry(p).or_insert(Some(i));
                    }
                }
                holders.insert(at.clone(), None);
                merge(b, o, at, holders);
            }
            (_, v) => {
                holders.retain(|p, _| !p.starts_with(at));
                holders.insert(at.clone(), Some(0));
                base.insert(k, v);
            }
        }
        at.pop();
    }
}
