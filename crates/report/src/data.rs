//! The report's input: plain numbers with units, no dependence on the engines.
//!
//! The workbench fills a [`Report`] from the design results (`excite-design`) and the runs
//! (`excite-sim`); this crate only reads it. Units: time in s, angles in rad (converted to
//! degrees for display), Δω = ω − ω0 in rad/s, voltages in pu, powers in MW, poles in 1/s.
//! [`Report::validate`] checks the shape of everything before a single file is written.

use crate::error::ReportError;

/// A dense real matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    pub rows: usize,
    pub cols: usize,
    /// `rows · cols` entries, row by row.
    pub data: Vec<f64>,
}

impl Matrix {
    /// A matrix from its rows (all of one length).
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Self, ReportError> {
        let cols = rows.first().map_or(0, Vec::len);
        if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
            return Err(ReportError::invalid(
                "matrix",
                format!("row {i} has {} entries, row 0 has {cols}", r.len()),
            ));
        }
        Ok(Matrix {
            rows: rows.len(),
            cols,
            data: rows.concat(),
        })
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    fn validate(&self, what: &str) -> Result<(), ReportError> {
        if self.data.len() != self.rows * self.cols {
            return Err(ReportError::invalid(
                what,
                format!(
                    "{} entries for a {}×{} matrix",
                    self.data.len(),
                    self.rows,
                    self.cols
                ),
            ));
        }
        check_finite(what, &self.data)
    }
}

/// A closed-loop pole λ = re + j·im [1/s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pole {
    pub re: f64,
    pub im: f64,
}

impl Pole {
    /// Natural frequency ωn = |λ| [rad/s].
    pub fn omega_n(&self) -> f64 {
        self.re.hypot(self.im)
    }
    /// Damping ratio ζ = −Re λ / |λ| (0 for the pole at the origin).
    pub fn zeta(&self) -> f64 {
        let w = self.omega_n();
        if w > 0.0 { -self.re / w } else { 0.0 }
    }
    /// Damped frequency of oscillation f = |Im λ| / 2π [Hz].
    pub fn freq_hz(&self) -> f64 {
        self.im.abs() / (2.0 * std::f64::consts::PI)
    }
}

/// One row of the design-parameter table. `value` is formatted by the caller from the
/// design data (never typed by hand).
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    pub name: String,
    pub value: String,
    pub unit: String,
    pub meaning: String,
}

/// Sampled Laguerre functions l₁(τ) … l_N(τ) of one input's basis.
#[derive(Debug, Clone, PartialEq)]
pub struct LaguerreCurves {
    /// Legend title, e.g. `input 1`.
    pub label: String,
    /// Pole p [1/s].
    pub p: f64,
    /// τ samples [s] (increasing), typically covering [0, Tp].
    pub tau: Vec<f64>,
    /// l_i(τ) [1/√s], one vector per function, each as long as `tau`.
    pub l: Vec<Vec<f64>>,
}

/// The gain design: parameters, the Laguerre MPC data and gains, the LQR gain, and the
/// closed-loop poles of both designs.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignData {
    pub parameters: Vec<Parameter>,
    /// L(0) of each input's basis (label, entries).
    pub l0: Vec<(String, Vec<f64>)>,
    /// Ω (ΣN × ΣN).
    pub omega: Matrix,
    /// Ψ (ΣN × (n+q)).
    pub psi: Matrix,
    /// K_mpc (m × (n+q)) of u̇ = −K_mpc X on the augmented state.
    pub k_mpc: Matrix,
    /// Names of the augmented states X (the columns of Ψ and K_mpc).
    pub mpc_states: Vec<String>,
    /// K_lqr (m × n) of u = −K_lqr x on the plant state.
    pub k_lqr: Matrix,
    /// Names of the plant states x (the columns of K_lqr).
    pub lqr_states: Vec<String>,
    /// Poles of A − B K_mpc (augmented model).
    pub mpc_poles: Vec<Pole>,
    /// Poles of Am − Bm K_lqr.
    pub lqr_poles: Vec<Pole>,
    /// The Laguerre functions of each input.
    pub laguerre: Vec<LaguerreCurves>,
    /// Further facts about the design computation (label, value), e.g. the Riccati
    /// residual.
    pub notes: Vec<(String, String)>,
}

/// A disturbance interval of a case (for shading the figures).
#[derive(Debug, Clone, PartialEq)]
pub struct EventSpan {
    /// Onset [s].
    pub t_on: f64,
    /// Removal [s] (None: permanent).
    pub t_off: Option<f64>,
    /// What happens, e.g. `bolted fault at bus 32`.
    pub label: String,
}

/// A scenario of the design.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseData {
    pub name: String,
    pub description: String,
    /// End of the runs [s].
    pub t_end: f64,
    pub events: Vec<EventSpan>,
}

impl CaseData {
    /// Onset of the first disturbance [s] (None without disturbance).
    pub fn t_first_event(&self) -> Option<f64> {
        self.events.iter().map(|e| e.t_on).reduce(f64::min)
    }
}

/// Who produced a run: the key (`avr`, `lqr`, `mpc`, `cmpc`, …) picks the colour, the
/// label (`FBL-MPC`) is what readers see.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ControllerInfo {
    pub key: String,
    pub label: String,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Reached its end with every machine in synchronism.
    Stable,
    /// Some machine's |δ − δ_COI| reached π: every such machine with its first time [s].
    LostSynchronism { lost: Vec<(String, f64)> },
    /// A stability criterion other than the loss of synchronism was violated first
    /// (`excite_sim::criteria`): its name, the verdict in words (e.g. `frequency of G1
    /// below 57.8 Hz at 12.34 s`) and when [s].
    Violated {
        criterion: String,
        text: String,
        t: f64,
    },
    /// The integration failed at time `t` [s].
    IntegrationFailed { t: f64, reason: String },
    /// The run could not be set up (e.g. the controller refused the operating point).
    NotRun { reason: String },
}

impl Outcome {
    /// Whether the run completed with every machine in synchronism.
    pub fn is_stable(&self) -> bool {
        matches!(self, Outcome::Stable)
    }

    /// Short verdict for tables.
    pub fn verdict(&self) -> String {
        match self {
            Outcome::Stable => "stable".into(),
            Outcome::LostSynchronism { lost } => {
                let t = lost.iter().map(|l| l.1).fold(f64::INFINITY, f64::min);
                let first: Vec<&str> = lost
                    .iter()
                    .filter(|l| l.1 == t)
                    .map(|l| l.0.as_str())
                    .collect();
                format!("unstable ({} at {t:.2} s)", first.join(", "))
            }
            Outcome::Violated { text, .. } => format!("unstable: {text}"),
            Outcome::IntegrationFailed { t, .. } => format!("failed at {t:.2} s"),
            Outcome::NotRun { .. } => "not run".into(),
        }
    }
}

/// A run whose centre-of-inertia frequency ends at least this far from nominal [Hz] says
/// so next to its verdict (a reporting threshold, not a criterion).
pub const OFF_NOMINAL_HZ: f64 = 0.1;

/// `; ends 0.63 Hz above nominal` for a final offset of at least [`OFF_NOMINAL_HZ`],
/// else empty.
pub fn off_nominal(final_offset_hz: Option<f64>) -> String {
    match final_offset_hz {
        Some(df) if df.abs() >= OFF_NOMINAL_HZ => format!(
            "; ends {:.2} Hz {} nominal",
            df.abs(),
            if df > 0.0 { "above" } else { "below" }
        ),
        _ => String::new(),
    }
}

/// Metrics of one machine in one run (definitions: `excite_sim::metrics`).
#[derive(Debug, Clone, PartialEq)]
pub struct MachineMetrics {
    pub name: String,
    /// Largest excursion of δ − δ_COI from its pre-disturbance value [rad].
    pub max_swing_rad: f64,
    /// Largest |Δω| after the disturbance onset [rad/s].
    pub peak_dw: f64,
    /// Δω settling time (2 % band about the final value) [s]; None: not settled.
    pub settling_time_s: Option<f64>,
    /// Smallest terminal voltage [pu].
    pub min_vt: f64,
    /// Time the exciter is held at a field limit [s].
    pub time_at_field_limit_s: f64,
    /// Time with Efd within 1e-3 pu of a field limit, held or not [s].
    pub time_near_field_limit_s: f64,
    /// ∫ Vc² dt [pu²·s].
    pub vc_sq_integral: f64,
}

/// Sampled signals of one machine (as long as [`Traces::t`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MachineTrace {
    pub name: String,
    /// Rotor angle relative to the centre of inertia δ − δ_COI [rad].
    pub delta_coi: Vec<f64>,
    /// Δω = ω − ω0 [rad/s].
    pub dw: Vec<f64>,
    /// Terminal voltage [pu].
    pub vt: Vec<f64>,
    /// Field voltage Efd [pu].
    pub efd: Vec<f64>,
    /// Supplementary excitation input Vc [pu].
    pub vc: Vec<f64>,
    /// Electrical power Pe [pu].
    pub pe: Vec<f64>,
}

/// Active power through a monitored line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineTrace {
    pub from: u32,
    pub to: u32,
    /// Into the line at `from` [MW] (0 while open).
    pub p_mw: Vec<f64>,
}

/// The sampled signals of a run.
///
/// `t` is non-decreasing; a network event appears as two rows at the same time (left and
/// right limit), which the figures draw as a vertical jump.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Traces {
    pub t: Vec<f64>,
    pub machines: Vec<MachineTrace>,
    pub lines: Vec<LineTrace>,
}

impl Traces {
    /// A machine's signals by name.
    pub fn machine(&self, name: &str) -> Option<&MachineTrace> {
        self.machines.iter().find(|m| m.name == name)
    }
    /// A line's flow by its ends (either order).
    pub fn line(&self, from: u32, to: u32) -> Option<&LineTrace> {
        self.lines
            .iter()
            .find(|l| (l.from, l.to) == (from, to) || (l.from, l.to) == (to, from))
    }

    fn validate(&self, what: &str) -> Result<(), ReportError> {
        let n = self.t.len();
        if self.t.windows(2).any(|w| w[1] < w[0]) {
            return Err(ReportError::invalid(what, "time is not non-decreasing"));
        }
        check_finite(&format!("{what} t"), &self.t)?;
        for m in &self.machines {
            for (sig, v) in [
                ("delta_coi", &m.delta_coi),
                ("dw", &m.dw),
                ("vt", &m.vt),
                ("efd", &m.efd),
                ("vc", &m.vc),
                ("pe", &m.pe),
            ] {
                if v.len() != n {
                    return Err(ReportError::invalid(
                        what,
                        format!("{}.{sig} has {} samples, t has {n}", m.name, v.len()),
                    ));
                }
            }
        }
        for l in &self.lines {
            if l.p_mw.len() != n {
                return Err(ReportError::invalid(
                    what,
                    format!(
                        "line {}-{} has {} samples, t has {n}",
                        l.from,
                        l.to,
                        l.p_mw.len()
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Statistics of the quadratic programs of a constrained MPC over a run (one QP per
/// sample instant, posed for `machines` jointly or for one machine).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QpStats {
    /// The machines the QP covers (e.g. `G3, G4`).
    pub machines: String,
    /// Sample instants at which the QP was posed.
    pub solves: u64,
    /// Calls of the interior-point solver (the other instants: the unconstrained optimum
    /// met every limit), when reported.
    pub solver_calls: Option<u64>,
    /// Instants answered by a warm-started active set certified by its KKT conditions
    /// (neither the unconstrained optimum nor the solver), when reported.
    pub warm_starts: Option<u64>,
    /// Instants where the clipped analytic law replaced the QP.
    pub fallbacks: u64,
    /// Solves in which a limit had to be violated (a slack was active).
    pub slack_used: u64,
    /// Mean interior-point iterations per solver call, when reported.
    pub iterations_mean: Option<f64>,
    /// Median, 99th percentile and largest solve time [s], when measured.
    pub solve_median_s: Option<f64>,
    pub solve_p99_s: Option<f64>,
    pub solve_max_s: Option<f64>,
    /// Total time in the QP over the run [s], when measured.
    pub total_s: Option<f64>,
    /// Instants at which the applied input was clipped to the limits, when reported.
    pub clipped: Option<u64>,
    /// Largest violation of a field-voltage limit by the applied input [pu], when reported.
    pub max_field_violation_pu: Option<f64>,
    /// The constraint sets (e.g. `field`), when reported.
    pub constraints: Option<String>,
    /// RMS of predicted − realised Efd one and five control periods ahead [pu] (the
    /// `field` set), when reported.
    pub efd_pred_rms: Option<(f64, f64)>,
}

/// One run: a case with a controller.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    pub case: String,
    pub controller: ControllerInfo,
    pub outcome: Outcome,
    /// Largest |δ_k − δ_COI| over every machine and time [rad] (None if not run).
    pub max_rel_angle_rad: Option<f64>,
    /// Metrics of the report's machines ([`Report::machines`]); empty if not run.
    pub metrics: Vec<MachineMetrics>,
    /// CPU time of the integration [s] (None if not run).
    pub cpu_s: Option<f64>,
    /// Accepted steps and right-hand-side evaluations of the integrator.
    pub steps: usize,
    pub rhs_evals: usize,
    /// The sampled signals (None if not run).
    pub traces: Option<Traces>,
    /// QP statistics (constrained MPC only).
    pub qp: Vec<QpStats>,
    /// Centre-of-inertia frequency offset at the end of the run [Hz] (None if not run).
    pub final_offset_hz: Option<f64>,
}

impl RunData {
    /// The verdict for tables, with the final frequency offset of a run that ends away
    /// from nominal ([`off_nominal`]).
    pub fn verdict(&self) -> String {
        format!(
            "{}{}",
            self.outcome.verdict(),
            off_nominal(self.final_offset_hz)
        )
    }

    /// A run that could not be set up.
    pub fn not_run(case: &str, controller: ControllerInfo, reason: String) -> Self {
        RunData {
            case: case.into(),
            controller,
            outcome: Outcome::NotRun { reason },
            final_offset_hz: None,
            max_rel_angle_rad: None,
            metrics: Vec::new(),
            cpu_s: None,
            steps: 0,
            rhs_evals: 0,
            traces: None,
            qp: Vec::new(),
        }
    }

    /// Metrics of a machine by name.
    pub fn metrics_of(&self, name: &str) -> Option<&MachineMetrics> {
        self.metrics.iter().find(|m| m.name == name)
    }
}

/// A Lie derivative compared in the approximation table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LieQuantity {
    /// L_f² Δω.
    Lf2,
    /// L_f³ Δω.
    Lf3,
    /// L_g L_f² Δω.
    LgLf2,
}

impl LieQuantity {
    /// Display name.
    pub fn symbol(self) -> &'static str {
        match self {
            LieQuantity::Lf2 => "L_f² Δω",
            LieQuantity::Lf3 => "L_f³ Δω",
            LieQuantity::LgLf2 => "L_g L_f² Δω",
        }
    }
}

/// The paper's decentralized Lie derivative against the exact one along a run.
#[derive(Debug, Clone, PartialEq)]
pub struct LieRow {
    pub case: String,
    pub controller: String,
    pub machine: String,
    pub quantity: LieQuantity,
    /// Time-RMS of paper − exact.
    pub rms_diff: f64,
    /// Largest |paper − exact|.
    pub max_diff: f64,
    /// Time-RMS of the exact value (the scale).
    pub rms_exact: f64,
}

/// Where the report came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Meta {
    /// Design name (the report's title).
    pub design: String,
    pub description: String,
    /// The design file as given on the command line.
    pub design_file: String,
    /// The exact command that regenerates the report.
    pub command: String,
    /// Software versions (name, version).
    pub versions: Vec<(String, String)>,
    /// Extra settings of this report (e.g. `--quick`), shown under the title.
    pub remarks: Vec<String>,
}

/// Everything a report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub meta: Meta,
    /// The power system and the simulation settings (label, value).
    pub system: Vec<(String, String)>,
    pub design: DesignData,
    pub cases: Vec<CaseData>,
    /// Controllers in display order.
    pub controllers: Vec<ControllerInfo>,
    /// Machines whose metrics and signals are shown (the controlled machines).
    pub machines: Vec<String>,
    /// Field-voltage limits [Efd_min, Efd_max] [pu], drawn on the Efd figures.
    pub efd_limits: (f64, f64),
    /// Monitored lines whose flow is plotted, `(from, to)`.
    pub lines: Vec<(u32, u32)>,
    pub runs: Vec<RunData>,
    /// The Lie-derivative approximation table (runs with the paper's source).
    pub lie: Vec<LieRow>,
    /// Small-signal modes of the pre-disturbance equilibrium with the AVRs alone (the
    /// eigenvalues of the plant's Jacobian with Im λ ≥ 0: one of each complex pair),
    /// least damped first; empty: not computed.
    pub modes: Vec<Pole>,
    /// Critical clearing times per fault location and controller, one table per
    /// criterion and horizon; empty: not computed.
    pub margins: Vec<MarginTable>,
    /// Monte Carlo robustness rows; empty: not computed.
    pub robustness: Vec<RobustRow>,
    /// The PSS baseline: the tuning of each stabilizer (None: not tuned).
    pub pss: Option<PssData>,
    /// Small-signal modes per controller (AVR, PSS, continuous FBL laws); empty: not
    /// computed.
    pub mode_sets: Vec<ModeSet>,
    /// Remarks of the modes section (e.g. a controller whose modes are not available).
    pub mode_notes: Vec<String>,
    /// Further testbeds run side by side with this one (None: none).
    pub testbeds: Option<TestbedTable>,
    /// The local stability along the runs of the FBL laws that lose (empty: none).
    pub local_stability: Vec<LocalStabilityData>,
    /// The controller keys of the main comparison, drawn in the case figures; the other
    /// variants get figures of their own (empty: every controller in the case figures).
    pub main_controllers: Vec<String>,
    /// The cases and their faults' CCTs under each load model (None: not computed).
    pub load_sensitivity: Option<LoadSensitivity>,
}

/// The design's cases and the CCTs at their fault locations under several load models
/// (rows: load model × controller).
#[derive(Debug, Clone, PartialEq)]
pub struct LoadSensitivity {
    /// The load models, e.g. `constant impedance (Z)`, with how each is simulated.
    pub models: Vec<String>,
    /// The case names (verdict columns).
    pub cases: Vec<String>,
    /// The CCT fault locations (the cases' faults, e.g. `bus:32`).
    pub faults: Vec<String>,
    /// CCT horizon after the onset [s] and the instability criteria in words.
    pub horizon_s: f64,
    pub criterion: String,
    pub rows: Vec<LoadSensitivityRow>,
    /// Notes (how the loads are converted at low voltage, the PSS's tuning).
    pub notes: Vec<String>,
}

/// One controller under one load model.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadSensitivityRow {
    /// Index into [`LoadSensitivity::models`].
    pub model: usize,
    pub controller: String,
    /// Per case: the outcome and the final COI frequency offset [Hz] (None: not run).
    pub verdicts: Vec<(Outcome, Option<f64>)>,
    /// Per fault location: the CCT.
    pub ccts: Vec<MarginCell>,
}

/// The local stability along one run (`excite run --local-stability`): at each sample,
/// the largest real part of the closed-loop Jacobian's eigenvalues (the angle reference
/// and frequency drift left out) and the states that participate most in it.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalStabilityData {
    pub case: String,
    pub controller: String,
    /// The run's verdict in words (the first criterion violated and when).
    pub verdict: String,
    /// When the verdict was decided: the first criterion violation [s].
    pub t_violation: Option<f64>,
    /// The interval between samples [s].
    pub dt: f64,
    /// Sample times [s].
    pub t: Vec<f64>,
    /// max Re λ [1/s] and Im λ [rad/s] of that mode, per sample.
    pub max_re: Vec<f64>,
    pub im: Vec<f64>,
    /// The top participating states (name, share) per sample.
    pub participation: Vec<Vec<(String, f64)>>,
}

/// The PSS1A tuning of one machine (phase compensation of the GEP at its local mode,
/// gain to a damping target).
#[derive(Debug, Clone, PartialEq)]
pub struct PssRow {
    pub machine: String,
    /// The local mode without this PSS.
    pub mode_before: Pole,
    /// Participation of the machine's speed in it.
    pub participation: f64,
    /// ∠GEP(jω_m) [deg] and |GEP(jω_m)| [pu/pu].
    pub gep_phase_deg: f64,
    pub gep_gain: f64,
    /// Phase supplied by the two lead-lags at ω_m [deg].
    pub compensation_deg: f64,
    /// Gain K [pu/pu], washout Tw and lead-lag time constants [s], output limits [pu].
    pub k: f64,
    pub t_w: f64,
    pub t1: f64,
    pub t2: f64,
    pub t3: f64,
    pub t4: f64,
    pub vs_min: f64,
    pub vs_max: f64,
    /// The local mode with the PSS at the tuned gain.
    pub mode_after: Pole,
    /// Whether the damping target was reached.
    pub target_reached: bool,
    /// (f [Hz], ∠GEP [deg], ∠(PSS·GEP) [deg]), f increasing.
    pub phase_curve: Vec<(f64, f64, f64)>,
}

/// The PSS baseline: every stabilizer's tuning and the settings used.
#[derive(Debug, Clone, PartialEq)]
pub struct PssData {
    pub rows: Vec<PssRow>,
    /// Damping-ratio target of the local modes.
    pub zeta_target: f64,
    /// Washout time constant Tw [s].
    pub t_w: f64,
    /// Output limits [VSMIN, VSMAX] [pu].
    pub limits: (f64, f64),
    /// Largest gain tried [pu/pu].
    pub k_max: f64,
}

/// One small-signal mode with its classification and largest participations.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeRow {
    pub pole: Pole,
    /// E.g. `electromechanical`, `real`.
    pub kind: String,
    /// Largest participation factors (state name, p), descending.
    pub participation: Vec<(String, f64)>,
    /// `designed` / `zero dynamics or other` for the FBL laws' modes (None otherwise).
    pub origin: Option<String>,
}

/// The modes of the operating point with one controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSet {
    /// The controller's label (also the key of its figure file).
    pub controller: String,
    /// How the Jacobian was obtained, in words.
    pub method: String,
    /// Number of states linearized.
    pub n_states: usize,
    /// One per complex pair (Im λ > 0) and per real eigenvalue, least damped first.
    pub modes: Vec<ModeRow>,
}

/// The least damped oscillatory mode of a set (ω > 0, not a reference mode).
pub fn least_damped(modes: &[ModeRow]) -> Option<&ModeRow> {
    modes
        .iter()
        .filter(|m| m.pole.im > 1e-6 && m.kind != "reference")
        .min_by(|a, b| a.pole.zeta().total_cmp(&b.pole.zeta()))
}

/// One testbed of the side-by-side comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct TestbedInfo {
    /// The design's name.
    pub name: String,
    /// The design file as given.
    pub design_file: String,
    /// The least-damped mode with the AVRs alone (None: not computed, see `notes`).
    pub least_damped: Option<ModeRow>,
    /// The PSS tuning of the testbed (empty: not tuned, see `notes`).
    pub pss: Vec<PssRow>,
    /// Why something is missing.
    pub notes: Vec<String>,
}

/// A cell of the testbed table: one case of one testbed with one controller.
#[derive(Debug, Clone, PartialEq)]
pub enum TestbedCell {
    Run {
        outcome: Outcome,
        /// Largest |δ_k − δ_COI| [rad] (None if not run).
        max_rel_angle_rad: Option<f64>,
        /// Longest Δω settling time of the testbed's reported machines [s] (None: some
        /// machine did not settle, or not run).
        settling_time_s: Option<f64>,
    },
    /// Not run on this testbed, with the reason.
    Absent(String),
}

/// Testbeds side by side: rows = controllers, columns = (testbed, case).
#[derive(Debug, Clone, PartialEq)]
pub struct TestbedTable {
    /// The testbeds; the first is the report's own.
    pub testbeds: Vec<TestbedInfo>,
    /// (index into `testbeds`, case name), in column order.
    pub columns: Vec<(usize, String)>,
    /// (controller label, a cell per column).
    pub rows: Vec<(String, Vec<TestbedCell>)>,
}

/// Critical clearing times of fault locations × controllers for one criterion and
/// horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginTable {
    /// The testbed (design name) where it is not the report's own design.
    pub testbed: Option<String>,
    /// E.g. `max |δᵢ − δⱼ| ≥ 180°`.
    pub criterion: String,
    /// Simulated time after the fault onset [s].
    pub horizon_s: f64,
    /// Fault locations (e.g. `line:16-17@0.5`), in table order.
    pub locations: Vec<String>,
    /// Controller keys (columns), in display order.
    pub controllers: Vec<String>,
    /// Per location, per controller: the CCT [s], or why there is none.
    pub cells: Vec<Vec<MarginCell>>,
}

/// What a margins table says in summary: over the faults where every controller has a
/// CCT, the median CCT [s] of each controller and at how many it is the longest.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginSummary {
    /// Faults bracketed by every controller.
    pub faults: usize,
    /// Per controller (table order): (key, median CCT [s], faults where its CCT is the
    /// longest — every controller tied at the longest counts).
    pub controllers: Vec<(String, f64, usize)>,
}

impl MarginTable {
    /// The summary of the table (None when no fault is bracketed by every controller).
    pub fn summary(&self) -> Option<MarginSummary> {
        let rows: Vec<Vec<f64>> = self
            .cells
            .iter()
            .filter_map(|row| {
                row.iter()
                    .map(|c| match c {
                        MarginCell::Cct(x) => Some(*x),
                        _ => None,
                    })
                    .collect::<Option<Vec<f64>>>()
            })
            .collect();
        if rows.is_empty() {
            return None;
        }
        let controllers = self
            .controllers
            .iter()
            .enumerate()
            .map(|(j, key)| {
                let mut v: Vec<f64> = rows.iter().map(|r| r[j]).collect();
                v.sort_by(f64::total_cmp);
                let n = v.len();
                let median = if n % 2 == 1 {
                    v[n / 2]
                } else {
                    0.5 * (v[n / 2 - 1] + v[n / 2])
                };
                let wins = rows.iter().filter(|r| r.iter().all(|&x| x <= r[j])).count();
                (key.clone(), median, wins)
            })
            .collect();
        Some(MarginSummary {
            faults: rows.len(),
            controllers,
        })
    }

    /// `on `ieee39-controls`` for a further testbed, empty for the report's own.
    pub fn testbed_words(&self) -> String {
        self.testbed
            .as_ref()
            .map_or(String::new(), |t| format!(" on `{t}`"))
    }
}

/// One CCT search's outcome.
#[derive(Debug, Clone, PartialEq)]
pub enum MarginCell {
    Cct(f64),
    /// Stable at every duration up to this [s].
    StableUpTo(f64),
    /// Unstable at every duration down to this [s].
    UnstableFrom(f64),
    NonMonotone,
    /// Not simulated, with the reason (e.g. the clearing islands a generator).
    Skipped(String),
}

/// The robustness of one controller at one fault.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustRow {
    pub fault: String,
    pub controller: String,
    /// E.g. `H=±20%, xd_p=±20%, load=±10%; 8 samples, seed 1`.
    pub perturbation: String,
    pub samples: usize,
    pub skipped: usize,
    pub stable_at_s: f64,
    pub stable_share: f64,
    pub cct_median_s: Option<f64>,
    pub cct_p5_s: Option<f64>,
    pub cct_p95_s: Option<f64>,
    pub criterion: String,
    pub horizon_s: f64,
}

impl Report {
    /// The run of `case` with controller `key`.
    pub fn run(&self, case: &str, key: &str) -> Option<&RunData> {
        self.runs
            .iter()
            .find(|r| r.case == case && r.controller.key == key)
    }

    /// The runs of a case in controller display order.
    pub fn runs_of(&self, case: &str) -> Vec<&RunData> {
        self.controllers
            .iter()
            .filter_map(|c| self.run(case, &c.key))
            .collect()
    }

    /// Check shapes and values before anything is written.
    pub fn validate(&self) -> Result<(), ReportError> {
        let d = &self.design;
        d.omega.validate("Ω")?;
        d.psi.validate("Ψ")?;
        d.k_mpc.validate("K_mpc")?;
        d.k_lqr.validate("K_lqr")?;
        if d.k_mpc.cols != d.mpc_states.len() {
            return Err(ReportError::invalid(
                "K_mpc",
                format!(
                    "{} columns but {} augmented state names",
                    d.k_mpc.cols,
                    d.mpc_states.len()
                ),
            ));
        }
        if d.k_lqr.cols != d.lqr_states.len() {
            return Err(ReportError::invalid(
                "K_lqr",
                format!(
                    "{} columns but {} plant state names",
                    d.k_lqr.cols,
                    d.lqr_states.len()
                ),
            ));
        }
        for (what, poles) in [("MPC poles", &d.mpc_poles), ("LQR poles", &d.lqr_poles)] {
            if poles
                .iter()
                .any(|p| !(p.re.is_finite() && p.im.is_finite()))
            {
                return Err(ReportError::invalid(what, "non-finite pole"));
            }
        }
        for c in &d.laguerre {
            if c.tau.len() < 2 || c.l.iter().any(|l| l.len() != c.tau.len()) {
                return Err(ReportError::invalid(
                    format!("Laguerre curves `{}`", c.label),
                    "need ≥ 2 samples of τ and every l_i as long as τ",
                ));
            }
            check_finite("Laguerre τ", &c.tau)?;
            for l in &c.l {
                check_finite("Laguerre l_i", l)?;
            }
        }
        let (lo, hi) = self.efd_limits;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(ReportError::invalid(
                "field-voltage limits",
                format!("[{lo}, {hi}] is not an interval"),
            ));
        }
        if self.machines.is_empty() {
            return Err(ReportError::invalid("machines", "no machine to report"));
        }
        let mut names = std::collections::HashSet::new();
        for c in &self.cases {
            if !names.insert(c.name.as_str()) {
                return Err(ReportError::invalid(
                    "cases",
                    format!("duplicate case `{}`", c.name),
                ));
            }
            if !is_file_name(&c.name) {
                return Err(ReportError::invalid(
                    "cases",
                    format!("case name `{}` is not usable as a file name", c.name),
                ));
            }
        }
        for c in &self.controllers {
            if !is_file_name(&c.key) {
                return Err(ReportError::invalid(
                    "controllers",
                    format!("controller key `{}` is not usable as a file name", c.key),
                ));
            }
        }
        if let Some(p) = &self.pss {
            for r in &p.rows {
                if r.phase_curve
                    .iter()
                    .any(|c| !(c.0.is_finite() && c.1.is_finite() && c.2.is_finite()))
                {
                    return Err(ReportError::invalid(
                        format!("PSS phase curve of {}", r.machine),
                        "non-finite point",
                    ));
                }
            }
        }
        for s in &self.mode_sets {
            if !is_file_name(&s.controller) {
                return Err(ReportError::invalid(
                    "mode sets",
                    format!("controller `{}` is not usable as a file name", s.controller),
                ));
            }
        }
        if let Some(t) = &self.testbeds {
            for (label, cells) in &t.rows {
                if cells.len() != t.columns.len() {
                    return Err(ReportError::invalid(
                        "testbed table",
                        format!(
                            "row `{label}` has {} cells for {} columns",
                            cells.len(),
                            t.columns.len()
                        ),
                    ));
                }
            }
            if t.columns.iter().any(|(i, _)| *i >= t.testbeds.len()) {
                return Err(ReportError::invalid(
                    "testbed table",
                    "column of an unknown testbed",
                ));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for r in &self.runs {
            let what = format!("run {} / {}", r.case, r.controller.key);
            if !self.cases.iter().any(|c| c.name == r.case) {
                return Err(ReportError::invalid(what, "unknown case"));
            }
            if !self.controllers.contains(&r.controller) {
                return Err(ReportError::invalid(what, "unknown controller"));
            }
            if !seen.insert((r.case.as_str(), r.controller.key.as_str())) {
                return Err(ReportError::invalid(what, "duplicate run"));
            }
            if matches!(r.outcome, Outcome::NotRun { .. }) {
                continue;
            }
            for m in &self.machines {
                if r.metrics_of(m).is_none() {
                    return Err(ReportError::invalid(&what, format!("no metrics of {m}")));
                }
            }
            let Some(tr) = &r.traces else {
                return Err(ReportError::invalid(what, "a completed run without traces"));
            };
            tr.validate(&what)?;
            for m in &self.machines {
                if tr.machine(m).is_none() {
                    return Err(ReportError::invalid(&what, format!("no signals of {m}")));
                }
            }
        }
        Ok(())
    }
}

/// Letters, digits, `_`, `-` and `.` (not leading): safe as a file or folder name.
fn is_file_name(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with('.')
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

fn check_finite(what: &str, v: &[f64]) -> Result<(), ReportError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(k) => Err(ReportError::invalid(
            what,
            format!("entry {k} is {} (not finite)", v[k]),
        )),
        None => Ok(()),
    }
}

#[cfg(test)]
mod margin_tests {
    use super::*;

    #[test]
    fn margin_summary_medians_and_wins_over_the_faults_every_controller_brackets() {
        let c = MarginCell::Cct;
        let t = MarginTable {
            testbed: Some("tb".into()),
            criterion: "x".into(),
            horizon_s: 5.0,
            locations: vec!["a".into(), "b".into(), "c".into(), "d".into()],
            controllers: vec!["avr".into(), "pss".into()],
            cells: vec![
                vec![c(0.20), c(0.25)],
                vec![c(0.30), c(0.10)],
                // Not bracketed by every controller: left out.
                vec![c(0.90), MarginCell::StableUpTo(1.0)],
                vec![c(0.40), c(0.40)],
            ],
        };
        let s = t.summary().unwrap();
        assert_eq!(s.faults, 3);
        // avr: 0.20, 0.30, 0.40 → 0.30; pss: 0.10, 0.25, 0.40 → 0.25. Longest: avr at
        // b and d (tied), pss at a and d.
        assert_eq!(
            s.controllers,
            vec![("avr".into(), 0.30, 2), ("pss".into(), 0.25, 2)]
        );
        assert_eq!(t.testbed_words(), " on `tb`");
        let none = MarginTable {
            cells: vec![vec![c(0.2), MarginCell::NonMonotone]],
            ..t
        };
        assert_eq!(none.summary(), None);
    }
}
