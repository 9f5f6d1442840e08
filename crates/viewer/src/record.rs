//! Plain data of what is logged: runs ([`RunRecord`]) and designs ([`DesignRecord`]).
//!
//! The records borrow or own their numbers ([`Series`] is a `Cow`), so a record built from
//! a finished trajectory costs no copy, and derived series (e.g. angles relative to the
//! centre of inertia) can be owned. Every record is validated before anything is logged
//! ([`RunRecord::validate`], [`DesignRecord::validate`]).
//!
//! Units: time in s, angles in rad, speeds in rad/s, voltages and powers in pu on the
//! 100 MVA system base, line flows in MW, poles in 1/s.

use std::borrow::Cow;
use std::collections::HashSet;

use crate::ViewerError;
use crate::paths::{Signal, check_part};

/// A sampled series, borrowed or owned.
pub type Series<'a> = Cow<'a, [f64]>;

/// What the logged rotor angle `delta` is measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AngleReference {
    /// δ_k − δ_COI, δ_COI = Σ H_j δ_j / Σ H_j (what the viewer should show: without
    /// governors the absolute angles drift with the system frequency).
    #[default]
    CentreOfInertia,
    /// The absolute angle in the network frame.
    Absolute,
}

impl AngleReference {
    /// Symbol used in legends.
    pub fn symbol(self) -> &'static str {
        match self {
            AngleReference::CentreOfInertia => "δ−δ_COI",
            AngleReference::Absolute => "δ",
        }
    }
}

/// Sampled signals of one machine, one value per row of [`RunRecord::t`].
#[derive(Debug, Clone, PartialEq)]
pub struct MachineSeries<'a> {
    /// Machine name (`G3`), an entity-path part.
    pub name: String,
    /// Rotor angle \[rad\], see [`RunRecord::angle_reference`].
    pub delta: Series<'a>,
    /// Speed deviation Δω = ω − ω0 \[rad/s\].
    pub dw: Series<'a>,
    /// Terminal voltage magnitude Vt \[pu\].
    pub vt: Series<'a>,
    /// Field voltage Efd \[pu\].
    pub efd: Series<'a>,
    /// Supplementary excitation input Vc \[pu\].
    pub vc: Series<'a>,
    /// Electrical power Pe \[pu\].
    pub pe: Series<'a>,
}

impl MachineSeries<'_> {
    /// The samples of one signal.
    pub fn signal(&self, s: Signal) -> &[f64] {
        match s {
            Signal::Delta => &self.delta,
            Signal::Dw => &self.dw,
            Signal::Vt => &self.vt,
            Signal::Efd => &self.efd,
            Signal::Vc => &self.vc,
            Signal::Pe => &self.pe,
        }
    }
}

/// Active power through a monitored line, one value per row of [`RunRecord::t`].
#[derive(Debug, Clone, PartialEq)]
pub struct LineSeries<'a> {
    /// From bus (the side where the power is measured).
    pub from: u32,
    /// To bus.
    pub to: u32,
    /// Active power into the line at `from` \[MW\].
    pub p_mw: Series<'a>,
}

/// Severity of an event entry in the text log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventLevel {
    /// A scheduled network change (fault applied, cleared, line switched).
    Info,
    /// Something worth attention (e.g. a field limit reached).
    Warn,
    /// A loss of synchronism or a failed integration.
    Error,
}

impl EventLevel {
    /// Rerun's text-log level string.
    pub fn as_rerun(self) -> &'static str {
        match self {
            EventLevel::Info => "INFO",
            EventLevel::Warn => "WARN",
            EventLevel::Error => "ERROR",
        }
    }
}

/// An instant worth marking, logged as a text-log entry at its time.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRecord {
    /// Time \[s\].
    pub t: f64,
    pub level: EventLevel,
    /// Text (e.g. `fault on at bus 32`).
    pub text: String,
}

/// Per-step QP diagnostics of the constrained MPC of one machine: one entry per solve
/// instant `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct QpStepSeries<'a> {
    /// Machine name (`G3`).
    pub machine: String,
    /// Solve instants \[s\], non-decreasing.
    pub t: Series<'a>,
    /// Wall time of each solve \[s\] (logged in ms).
    pub solve_time_s: Series<'a>,
    /// Interior-point iterations.
    pub iterations: Cow<'a, [u32]>,
    /// Active limit rows at the solution.
    pub active: Cow<'a, [usize]>,
    /// Largest slack max(σ_v, σ_r) \[pu\] (0 when every limit holds).
    pub slack: Series<'a>,
    /// Whether the analytic law (clipped) replaced the QP at that step.
    pub fallback: Cow<'a, [bool]>,
    /// Efd(tᵢ) \[pu\] as predicted at tᵢ₋₁ (NaN where not predicted).
    pub efd_pred: Series<'a>,
}

/// What a run will hold, known before its data from the plant model and the scenario:
/// its entities, not their values. Announced with [`crate::Sink::announce`], it lets a
/// sink write everything that does not depend on the trajectory (series styles, the
/// layout) while the simulator runs. [`crate::run_plan`] builds it from a
/// `Simulation`; [`RunRecord::plan`] is the plan a record's data lays out.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunPlan {
    /// Case name (`case1`), an entity-path part.
    pub case: String,
    /// Run label (controller or variant), an entity-path part.
    pub controller: String,
    /// What `delta` will be measured against (it names the δ legends).
    pub angle_reference: AngleReference,
    /// Machines (G-order).
    pub machines: Vec<String>,
    /// Whether field-limit lines will be drawn.
    pub efd_limits: bool,
    /// Monitored lines (from, to).
    pub lines: Vec<(u32, u32)>,
    /// Machines with QP diagnostics.
    pub qp_machines: Vec<String>,
    /// Whether the run will have events (e.g. network switchings).
    pub events: bool,
    /// Whether the run will have a summary.
    pub summary: bool,
}

impl RunPlan {
    /// `case/controller`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.case, self.controller)
    }

    /// Check the plan: names usable as entity-path parts and unique.
    pub fn validate(&self) -> Result<(), ViewerError> {
        check_part("case", &self.case)?;
        check_part("controller", &self.controller)?;
        let run = self.label();
        for (what, names) in [("machines", &self.machines), ("qp", &self.qp_machines)] {
            let mut seen = HashSet::new();
            for m in names {
                check_part(&format!("run {run}: {what} name"), m)?;
                if !seen.insert(m.as_str()) {
                    return Err(ViewerError::Duplicate {
                        field: format!("run {run}: {what}"),
                        value: m.clone(),
                    });
                }
            }
        }
        let mut lines = HashSet::new();
        for &(a, b) in &self.lines {
            if !lines.insert((a, b)) {
                return Err(ViewerError::Duplicate {
                    field: format!("run {run}: lines"),
                    value: format!("{a}-{b}"),
                });
            }
        }
        Ok(())
    }
}

/// One run (one case, one controller), or one block of consecutive rows of it.
///
/// A sink may receive a run in several blocks (streaming while the simulator runs): each
/// block appends its rows; a block must not start before the previous one of the same
/// (case, controller) ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord<'a> {
    /// Case name (`case1`), an entity-path part.
    pub case: String,
    /// Controller name (`avr`, `lqr`, `mpc`, `cmpc`), an entity-path part.
    pub controller: String,
    /// Time of every row \[s\], non-decreasing (two equal times at a network event: the
    /// left and the right limit).
    pub t: Series<'a>,
    /// What `delta` is measured against.
    pub angle_reference: AngleReference,
    /// Field-voltage limits [Efd_min, Efd_max] of the exciters \[pu\], drawn as two
    /// constant lines in the Efd plots (None: no exciter with limits).
    pub efd_limits: Option<(f64, f64)>,
    /// Machines (G-order).
    pub machines: Vec<MachineSeries<'a>>,
    /// Monitored lines.
    pub lines: Vec<LineSeries<'a>>,
    /// Events of this block.
    pub events: Vec<EventRecord>,
    /// QP diagnostics per controlled machine (constrained MPC only; empty otherwise).
    pub qp: Vec<QpStepSeries<'a>>,
    /// Run summary (markdown), shown next to the plots.
    pub summary: Option<String>,
    /// The local stability samples of this block (`excite run --local-stability`;
    /// empty otherwise).
    pub local_stability: Vec<LocalStabilityRecord>,
}

/// One local-stability sample ([`excite_sim::LocalStability`]): logged as the series
/// `…/local_stability/max_re_lambda` [1/s] and a text line naming the participating
/// states.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalStabilityRecord {
    /// Time \[s\].
    pub t: f64,
    /// max Re λ of the closed-loop Jacobian \[1/s\].
    pub max_re: f64,
    /// `λ = a ± bj; G3.e_q_prime 0.42, …`.
    pub text: String,
}

impl RunRecord<'_> {
    /// `case/controller`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.case, self.controller)
    }

    /// The entities this record lays out (what [`crate::Sink::announce`] would have been
    /// told in advance).
    pub fn plan(&self) -> RunPlan {
        RunPlan {
            case: self.case.clone(),
            controller: self.controller.clone(),
            angle_reference: self.angle_reference,
            machines: self.machines.iter().map(|m| m.name.clone()).collect(),
            efd_limits: self.efd_limits.is_some(),
            lines: self.lines.iter().map(|l| (l.from, l.to)).collect(),
            qp_machines: self.qp.iter().map(|q| q.machine.clone()).collect(),
            events: !self.events.is_empty(),
            summary: self.summary.is_some(),
        }
    }

    /// Check the record: names usable as entity-path parts and unique, one value per row
    /// in every series, finite values, non-decreasing times, valid field limits.
    pub fn validate(&self) -> Result<(), ViewerError> {
        check_part("case", &self.case)?;
        check_part("controller", &self.controller)?;
        let run = self.label();
        let t_field = format!("run {run}: t");
        check_times(&t_field, &self.t)?;
        let n = self.t.len();
        let mut names = HashSet::new();
        for m in &self.machines {
            check_part(&format!("run {run}: machine name"), &m.name)?;
            if !names.insert(m.name.as_str()) {
                return Err(ViewerError::Duplicate {
                    field: format!("run {run}: machines"),
                    value: m.name.clone(),
                });
            }
            for s in Signal::ALL {
                let field = format!("run {run}: {}.{}", m.name, s.name());
                check_series(&field, &t_field, m.signal(s), n)?;
            }
        }
        if let Some((min, max)) = self.efd_limits
            && !(min.is_finite() && max.is_finite() && min < max)
        {
            return Err(ViewerError::InvalidLimits {
                field: format!("run {run}: efd_limits"),
                min,
                max,
            });
        }
        let mut lines = HashSet::new();
        for l in &self.lines {
            let name = format!("{}-{}", l.from, l.to);
            if !lines.insert((l.from, l.to)) {
                return Err(ViewerError::Duplicate {
                    field: format!("run {run}: lines"),
                    value: name,
                });
            }
            check_series(
                &format!("run {run}: line {name}.p_mw"),
                &t_field,
                &l.p_mw,
                n,
            )?;
        }
        for (k, e) in self.events.iter().enumerate() {
            if !e.t.is_finite() {
                return Err(ViewerError::NonFinite {
                    field: format!("run {run}: events.t"),
                    index: k,
                    value: e.t,
                });
            }
        }
        let mut qp_names = HashSet::new();
        for q in &self.qp {
            check_part(&format!("run {run}: qp machine name"), &q.machine)?;
            if !qp_names.insert(q.machine.as_str()) {
                return Err(ViewerError::Duplicate {
                    field: format!("run {run}: qp"),
                    value: q.machine.clone(),
                });
            }
            let qt = format!("run {run}: qp.{}.t", q.machine);
            check_times(&qt, &q.t)?;
            let nq = q.t.len();
            check_series(
                &format!("run {run}: qp.{}.solve_time_s", q.machine),
                &qt,
                &q.solve_time_s,
                nq,
            )?;
            check_series(
                &format!("run {run}: qp.{}.slack", q.machine),
                &qt,
                &q.slack,
                nq,
            )?;
            for (what, len) in [
                ("iterations", q.iterations.len()),
                ("active", q.active.len()),
                ("fallback", q.fallback.len()),
                ("efd_pred", q.efd_pred.len()),
            ] {
                check_len(&format!("run {run}: qp.{}.{what}", q.machine), &qt, nq, len)?;
            }
        }
        Ok(())
    }
}

fn check_len(field: &str, against: &str, expected: usize, got: usize) -> Result<(), ViewerError> {
    if expected == got {
        Ok(())
    } else {
        Err(ViewerError::Length {
            field: field.to_string(),
            against: against.to_string(),
            expected,
            got,
        })
    }
}

fn check_finite(field: &str, v: &[f64]) -> Result<(), ViewerError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(index) => Err(ViewerError::NonFinite {
            field: field.to_string(),
            index,
            value: v[index],
        }),
    }
}

fn check_series(field: &str, against: &str, v: &[f64], n: usize) -> Result<(), ViewerError> {
    check_len(field, against, n, v.len())?;
    check_finite(field, v)
}

/// Non-empty, finite, non-decreasing.
fn check_times(field: &str, t: &[f64]) -> Result<(), ViewerError> {
    if t.is_empty() {
        return Err(ViewerError::Empty {
            field: field.to_string(),
        });
    }
    check_finite(field, t)?;
    match t.windows(2).position(|w| w[1] < w[0]) {
        None => Ok(()),
        Some(k) => Err(ViewerError::TimeOrder {
            field: field.to_string(),
            index: k + 1,
            prev: t[k],
            next: t[k + 1],
        }),
    }
}

/// A dense matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    pub rows: usize,
    pub cols: usize,
    /// `rows · cols` values, row-major.
    pub data: Vec<f64>,
}

impl Matrix {
    /// Copy of a nalgebra matrix (nalgebra is column-major).
    pub fn from_dmatrix(m: &nalgebra::DMatrix<f64>) -> Self {
        let (rows, cols) = m.shape();
        let data = (0..rows)
            .flat_map(|i| (0..cols).map(move |j| (i, j)))
            .map(|(i, j)| m[(i, j)])
            .collect();
        Matrix { rows, cols, data }
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    fn validate(&self, field: &str) -> Result<(), ViewerError> {
        if self.rows * self.cols != self.data.len() || self.rows == 0 || self.cols == 0 {
            return Err(ViewerError::MatrixShape {
                field: field.to_string(),
                rows: self.rows,
                cols: self.cols,
                got: self.data.len(),
            });
        }
        check_finite(field, &self.data)
    }
}

/// A closed-loop pole λ = re + j·im \[1/s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolePoint {
    pub re: f64,
    pub im: f64,
}

impl PolePoint {
    /// Natural frequency ωn = |λ| \[rad/s\].
    pub fn omega_n(&self) -> f64 {
        self.re.hypot(self.im)
    }
    /// Damping ratio ζ = −Re λ / |λ| (0 at the origin).
    pub fn zeta(&self) -> f64 {
        let w = self.omega_n();
        if w > 0.0 { -self.re / w } else { 0.0 }
    }
}

/// The Laguerre functions of one input over the prediction horizon:
/// `l[i][k]` = l_{i+1}(τ_k) \[1/√s\].
#[derive(Debug, Clone, PartialEq)]
pub struct LaguerreSeries {
    /// Pole p \[1/s\].
    pub p: f64,
    /// Sample instants τ_k ∈ [0, Tp] \[s\], non-decreasing.
    pub tau: Vec<f64>,
    /// One row per function, one value per τ_k.
    pub l: Vec<Vec<f64>>,
}

/// Gain diagnostics of one design: the Laguerre CT-MPC and the LQR of the linearized
/// subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignRecord {
    /// Design name (for the summary).
    pub name: String,
    /// K_mpc (m × (n+q)) on the augmented state X = [ẋm; y]: u̇ = −K_mpc X.
    pub k_mpc: Matrix,
    /// K_lqr (m × n) on the plant state: u = −K_lqr xm.
    pub k_lqr: Matrix,
    /// Ω (ΣN × ΣN).
    pub omega: Matrix,
    /// Ψ (ΣN × (n+q)).
    pub psi: Matrix,
    /// Eigenvalues of A − B K_mpc (augmented model).
    pub poles_mpc: Vec<PolePoint>,
    /// Eigenvalues of Am − Bm K_lqr.
    pub poles_lqr: Vec<PolePoint>,
    /// Laguerre functions per input.
    pub laguerre: Vec<LaguerreSeries>,
    /// Prediction horizon Tp \[s\].
    pub tp: f64,
    /// Extra markdown appended to the design summary.
    pub notes: Option<String>,
}

impl DesignRecord {
    /// Check shapes and finiteness of every part.
    pub fn validate(&self) -> Result<(), ViewerError> {
        let d = format!("design {}", self.name);
        self.k_mpc.validate(&format!("{d}: k_mpc"))?;
        self.k_lqr.validate(&format!("{d}: k_lqr"))?;
        self.omega.validate(&format!("{d}: omega"))?;
        self.psi.validate(&format!("{d}: psi"))?;
        if self.omega.rows != self.omega.cols {
            return Err(ViewerError::MatrixShape {
                field: format!("{d}: omega (must be square)"),
                rows: self.omega.rows,
                cols: self.omega.cols,
                got: self.omega.data.len(),
            });
        }
        for (what, poles) in [
            ("poles_mpc", &self.poles_mpc),
            ("poles_lqr", &self.poles_lqr),
        ] {
            for (k, p) in poles.iter().enumerate() {
                for v in [p.re, p.im] {
                    if !v.is_finite() {
                        return Err(ViewerError::NonFinite {
                            field: format!("{d}: {what}"),
                            index: k,
                            value: v,
                        });
                    }
                }
            }
        }
        if !(self.tp.is_finite() && self.tp > 0.0) {
            return Err(ViewerError::NonFinite {
                field: format!("{d}: tp (must be finite and > 0)"),
                index: 0,
                value: self.tp,
            });
        }
        for (k, lag) in self.laguerre.iter().enumerate() {
            let f = format!("{d}: laguerre[{k}]");
            if !(lag.p.is_finite() && lag.p > 0.0) {
                return Err(ViewerError::NonFinite {
                    field: format!("{f}.p (must be finite and > 0)"),
                    index: 0,
                    value: lag.p,
                });
            }
            check_times(&format!("{f}.tau"), &lag.tau)?;
            if lag.l.is_empty() {
                return Err(ViewerError::Empty {
                    field: format!("{f}.l"),
                });
            }
            for (i, row) in lag.l.iter().enumerate() {
                check_series(
                    &format!("{f}.l[{i}]"),
                    &format!("{f}.tau"),
                    row,
                    lag.tau.len(),
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(n: usize) -> RunRecord<'static> {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.1).collect();
        let z = vec![0.0; n];
        RunRecord {
            case: "case1".into(),
            controller: "avr".into(),
            t: t.into(),
            angle_reference: AngleReference::CentreOfInertia,
            efd_limits: Some((-5.0, 5.0)),
            machines: vec![MachineSeries {
                name: "G3".into(),
                delta: z.clone().into(),
                dw: z.clone().into(),
                vt: z.clone().into(),
                efd: z.clone().into(),
                vc: z.clone().into(),
                pe: z.into(),
            }],
            lines: vec![],
            events: vec![],
            qp: vec![],
            summary: None,
            local_stability: vec![],
        }
    }

    #[test]
    fn bad_runs_are_rejected_with_the_field_named() {
        assert!(run(5).validate().is_ok());

        let mut r = run(5);
        r.machines[0].dw.to_mut().pop();
        let e = r.validate().unwrap_err().to_string();
        assert_eq!(
            e,
            "run case1/avr: G3.dw: expected 5 values (one per row of run case1/avr: t), got 4"
        );

        let mut r = run(5);
        r.machines[0].vt.to_mut()[2] = f64::NAN;
        let e = r.validate().unwrap_err().to_string();
        assert_eq!(e, "run case1/avr: G3.vt[2] = NaN: values must be finite");

        let mut r = run(5);
        r.t.to_mut()[3] = 0.05;
        let e = r.validate().unwrap_err().to_string();
        assert!(
            e.starts_with("run case1/avr: t[3] = 0.05 s follows 0.2"),
            "{e}"
        );

        let mut r = run(5);
        r.efd_limits = Some((5.0, -5.0));
        assert!(matches!(
            r.validate(),
            Err(ViewerError::InvalidLimits { .. })
        ));

        let mut r = run(5);
        r.controller = "fbl/mpc".into();
        assert!(matches!(r.validate(), Err(ViewerError::InvalidName { .. })));

        let mut r = run(5);
        let dup = r.machines[0].clone();
        r.machines.push(dup);
        assert!(matches!(r.validate(), Err(ViewerError::Duplicate { .. })));

        assert!(matches!(run(0).validate(), Err(ViewerError::Empty { .. })));
    }

    #[test]
    fn matrix_from_nalgebra_is_row_major() {
        let m = nalgebra::DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let r = Matrix::from_dmatrix(&m);
        assert_eq!(r.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(r.get(1, 0), 4.0);
    }

    #[test]
    fn pole_damping() {
        let p = PolePoint { re: -1.0, im: 1.0 };
        assert!((p.zeta() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
        assert!((p.omega_n() - 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(PolePoint { re: 0.0, im: 0.0 }.zeta(), 0.0);
    }
}
