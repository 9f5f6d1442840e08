//! Simulation results as data — the sampled trajectory and the run summary — and their
//! CSV/JSON writers (kept apart, so a viewer or a report can consume the data directly).

use std::io::{BufWriter, Write};

use serde::Serialize;

use crate::metrics::MachineMetrics;

/// Sampled signals of one machine (one value per row of [`Trajectory::t`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MachineSeries {
    /// Machine name (`G3`).
    pub name: String,
    /// Rotor angle δ [rad] (absolute, network frame).
    pub delta: Vec<f64>,
    /// Rotor speed ω [rad/s].
    pub omega: Vec<f64>,
    /// Speed deviation Δω = ω − ω0 [rad/s].
    pub dw: Vec<f64>,
    /// Terminal voltage magnitude [pu].
    pub vt: Vec<f64>,
    /// Field voltage Efd [pu].
    pub efd: Vec<f64>,
    /// Supplementary control input Vc [pu].
    pub vc: Vec<f64>,
    /// Electrical power [pu].
    pub pe: Vec<f64>,
    /// Reactive power at the internal EMF [pu].
    pub qe: Vec<f64>,
    /// Transient EMFs [pu].
    pub e_q_prime: Vec<f64>,
    pub e_d_prime: Vec<f64>,
}

/// Active power through a monitored line.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LineSeries {
    pub from: u32,
    pub to: u32,
    /// Active power into the line at `from` [MW] (0 while the line is open).
    pub p_mw: Vec<f64>,
}

/// What an event mark is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The network changed (fault applied or cleared, line opened or reclosed).
    Network,
    /// A machine's angle relative to the centre of inertia passed π.
    LossOfSynchronism,
}

/// An instant worth marking on a plot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventMark {
    pub t: f64,
    pub kind: EventKind,
    pub label: String,
}

/// The sampled trajectory of a run.
///
/// Rows: every multiple of the output interval, plus two rows at each network event (the
/// left limit in the old network and the right limit in the new one, same time), plus the
/// final instant of the run. The full plant and controller states of every row are kept
/// too (row-major), for post-processing that needs more than the named signals.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Trajectory {
    /// Time [s].
    pub t: Vec<f64>,
    /// Machines in G-order.
    pub machines: Vec<MachineSeries>,
    /// Monitored lines.
    pub lines: Vec<LineSeries>,
    /// Network events and losses of synchronism.
    pub events: Vec<EventMark>,
    /// Plant states per row (row-major, `n_plant_states` per row).
    #[serde(skip)]
    pub plant_states: Vec<f64>,
    /// Number of plant states per row.
    pub n_plant_states: usize,
    /// Controller states per row (row-major, `n_controller_states` per row).
    #[serde(skip)]
    pub controller_states: Vec<f64>,
    /// Number of controller states per row.
    pub n_controller_states: usize,
    /// The run's index of row 0: 0 for a whole trajectory, the number of rows handed
    /// on and dropped before for the tail a streamed run keeps
    /// ([`crate::Simulation::run_streamed`]). Indices of `t` and the series are local.
    #[serde(skip)]
    pub first_row: usize,
    /// The local stability along the run ([`crate::SimSettings::local_stability_dt`]),
    /// one sample per Δt_ls in row order; None when it was not recorded. Never dropped
    /// by a streamed run (a sample is a few numbers, one per Δt_ls).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub local_stability: Option<Vec<LocalStability>>,
}

/// The closed loop linearized at one row of a run: the eigenvalue of the largest real
/// part of its Jacobian ∂F/∂[x; xc] (the simulator's right-hand side in the network
/// phase and field-limit modes in force at the row, by central differences,
/// [`crate::simulator::FD_STEP`]) and the states that participate most in it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LocalStability {
    /// Time of the row [s].
    pub t: f64,
    /// The run's index of the row (as [`Trajectory::first_row`] counts).
    pub row: usize,
    /// max Re λ over the modes but the angle reference and frequency drift (|λ| below
    /// [`crate::analysis::REFERENCE_TOLERANCE`]) [1/s].
    pub max_re: f64,
    /// Im λ of that mode (≥ 0: one of a complex pair) [rad/s].
    pub im: f64,
    /// Its largest participation factors, largest first (state name, share of 1); empty
    /// when the Jacobian had no eigendecomposition (eigenvalues only).
    pub participation: Vec<(String, f64)>,
}

impl Trajectory {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// The run's index one past the newest row (`first_row + len()`): the number of rows
    /// recorded so far.
    pub fn end_row(&self) -> usize {
        self.first_row + self.len()
    }
    /// Drop the oldest `n` rows (every series and state; events stay), advancing
    /// `first_row`: what a streamed run does once its observers have taken them.
    pub fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len());
        self.t.drain(..n);
        for m in &mut self.machines {
            for s in [
                &mut m.delta,
                &mut m.omega,
                &mut m.dw,
                &mut m.vt,
                &mut m.efd,
                &mut m.vc,
                &mut m.pe,
                &mut m.qe,
                &mut m.e_q_prime,
                &mut m.e_d_prime,
            ] {
                s.drain(..n);
            }
        }
        for l in &mut self.lines {
            l.p_mw.drain(..n);
        }
        self.plant_states.drain(..n * self.n_plant_states);
        self.controller_states.drain(..n * self.n_controller_states);
        self.first_row += n;
    }
    /// Plant state of row k.
    pub fn plant_state(&self, k: usize) -> &[f64] {
        &self.plant_states[k * self.n_plant_states..(k + 1) * self.n_plant_states]
    }
    /// Controller state of row k.
    pub fn controller_state(&self, k: usize) -> &[f64] {
        let n = self.n_controller_states;
        &self.controller_states[k * n..(k + 1) * n]
    }
    /// A copy of rows `rows` (every series and state), without events: a block of a
    /// trajectory still being recorded (see [`crate::RowObserver`]). Panics if `rows` is
    /// out of bounds.
    pub fn rows(&self, rows: std::ops::Range<usize>) -> Trajectory {
        let r = || rows.clone();
        let (np, nc) = (self.n_plant_states, self.n_controller_states);
        Trajectory {
            t: self.t[r()].to_vec(),
            machines: self
                .machines
                .iter()
                .map(|m| MachineSeries {
                    name: m.name.clone(),
                    delta: m.delta[r()].to_vec(),
                    omega: m.omega[r()].to_vec(),
                    dw: m.dw[r()].to_vec(),
                    vt: m.vt[r()].to_vec(),
                    efd: m.efd[r()].to_vec(),
                    vc: m.vc[r()].to_vec(),
                    pe: m.pe[r()].to_vec(),
                    qe: m.qe[r()].to_vec(),
                    e_q_prime: m.e_q_prime[r()].to_vec(),
                    e_d_prime: m.e_d_prime[r()].to_vec(),
                })
                .collect(),
            lines: self
                .lines
                .iter()
                .map(|l| LineSeries {
                    from: l.from,
                    to: l.to,
                    p_mw: l.p_mw[r()].to_vec(),
                })
                .collect(),
            events: Vec::new(),
            plant_states: self.plant_states[rows.start * np..rows.end * np].to_vec(),
            n_plant_states: np,
            controller_states: self.controller_states[rows.start * nc..rows.end * nc].to_vec(),
            n_controller_states: nc,
            first_row: self.first_row + rows.start,
            local_stability: self.local_stability.as_ref().map(|ls| {
                let run_rows = self.first_row + rows.start..self.first_row + rows.end;
                ls.iter()
                    .filter(|s| run_rows.contains(&s.row))
                    .cloned()
                    .collect()
            }),
        }
    }
    /// Machine series by name.
    pub fn machine(&self, name: &str) -> Option<&MachineSeries> {
        self.machines.iter().find(|m| m.name == name)
    }

    /// Write the CSV: header `t`, then `G<k>.<signal>` for delta (rad), omega (rad/s),
    /// dw (rad/s), vt, efd, vc, pe, qe (pu) per machine, then `line.<A>-<B>.p_mw`, then —
    /// when the run recorded its local stability — `max_re_lambda` [1/s]
    /// ([`LocalStability::max_re`]), empty on the rows between two samples.
    ///
    /// Every value is written in the shortest form that parses back to the identical
    /// `f64` (Ryū, Adams 2018, via the `ryu` crate: `0.01`, `-1.2345e-5`, `1e300`,
    /// `-0.0`; non-finite values as `NaN`, `inf`, `-inf`, as `std` prints them), about
    /// three times faster than `std`'s shortest `{}` (`examples/bench_csv.rs`). The output
    /// is buffered here (64 KiB), so `w` need not be.
    pub fn write_csv<W: Write>(&self, w: W) -> std::io::Result<()> {
        let mut w = BufWriter::with_capacity(1 << 16, w);
        self.write_csv_header(&mut w)?;
        self.write_csv_rows(&mut w, 0..self.len())?;
        w.flush()
    }

    /// The CSV's header line ([`Self::write_csv`]), to `w` unbuffered.
    pub fn write_csv_header<W: Write>(&self, w: &mut W) -> std::io::Result<()> {
        const SIGNALS: [&str; 8] = ["delta", "omega", "dw", "vt", "efd", "vc", "pe", "qe"];
        w.write_all(b"t")?;
        for m in &self.machines {
            for s in SIGNALS {
                write!(w, ",{}.{s}", m.name)?;
            }
        }
        for l in &self.lines {
            write!(w, ",line.{}-{}.p_mw", l.from, l.to)?;
        }
        if self.local_stability.is_some() {
            w.write_all(b",max_re_lambda")?;
        }
        w.write_all(b"\n")
    }

    /// The CSV lines of rows `rows` (local indices; [`Self::write_csv`]), to `w`
    /// unbuffered (a streamed run writes its rows block by block this way).
    pub fn write_csv_rows<W: Write>(
        &self,
        w: &mut W,
        rows: std::ops::Range<usize>,
    ) -> std::io::Result<()> {
        let mut num = ryu::Buffer::new();
        let mut row = Vec::with_capacity(32 * (1 + 8 * self.machines.len() + self.lines.len()));
        for k in rows {
            row.clear();
            row.extend_from_slice(num.format(self.t[k]).as_bytes());
            for m in &self.machines {
                for v in [
                    m.delta[k], m.omega[k], m.dw[k], m.vt[k], m.efd[k], m.vc[k], m.pe[k], m.qe[k],
                ] {
                    row.push(b',');
                    row.extend_from_slice(num.format(v).as_bytes());
                }
            }
            for l in &self.lines {
                row.push(b',');
                row.extend_from_slice(num.format(l.p_mw[k]).as_bytes());
            }
            if let Some(ls) = &self.local_stability {
                row.push(b',');
                let run_row = self.first_row + k;
                if let Ok(i) = ls.binary_search_by_key(&run_row, |s| s.row) {
                    row.extend_from_slice(num.format(ls[i].max_re).as_bytes());
                }
            }
            row.push(b'\n');
            w.write_all(&row)?;
        }
        Ok(())
    }
}

/// The numerical outcome of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SimStatus {
    /// The run reached its end time.
    Completed,
    /// Stopped at the first loss of synchronism (`stop_on_loss`).
    StoppedAtLoss { t: f64 },
    /// Stopped at the row where a stability criterion was violated
    /// (`stop_on_violation`: the verdict was decided).
    StoppedAtViolation { t: f64 },
    /// The adaptive step size collapsed.
    StepSizeTooSmall { t: f64, h: f64 },
    /// A non-finite value appeared in the right-hand side.
    NonFinite { t: f64 },
    /// The step budget was exhausted.
    MaxSteps { t: f64 },
    /// The network equations had no solution at t (the algebraic formulation with
    /// voltage-dependent loads: the loads ask for more than the network can deliver);
    /// `bus` is where the voltage was still moving most, at |V| = `v` [pu].
    VoltageCollapse { t: f64, bus: u32, v: f64 },
    /// The solution left the physical range at t: `quantity` of machine `machine`
    /// (G-order index) reached `value` ([`crate::simulator::DIVERGENCE_VT`] for `v_t`
    /// [pu], ω0 for `dw` [rad/s]). The run stops there.
    Diverged {
        t: f64,
        quantity: &'static str,
        machine: usize,
        value: f64,
    },
}

impl SimStatus {
    /// Whether the integration itself failed (as opposed to completing or stopping on
    /// purpose).
    pub fn failed(&self) -> bool {
        !matches!(
            self,
            SimStatus::Completed
                | SimStatus::StoppedAtLoss { .. }
                | SimStatus::StoppedAtViolation { .. }
        )
    }

    /// For a failed integration: when [s] and why, in words (a machine by its G-order
    /// number; [`RunSummary::failure`] names it).
    pub fn failure(&self) -> Option<(f64, String)> {
        self.failure_naming(|k| format!("machine {} (G-order)", k + 1))
    }

    /// [`SimStatus::failure`] with machine `k` (G-order index) called `name(k)`.
    pub fn failure_naming(&self, name: impl Fn(usize) -> String) -> Option<(f64, String)> {
        match *self {
            SimStatus::StepSizeTooSmall { t, h } => Some((
                t,
                format!("the step size collapsed (h = {h:e} s): the equations became too stiff or singular"),
            )),
            SimStatus::NonFinite { t } => Some((
                t,
                "a non-finite value appeared (the integration diverged; with rk4 try a smaller rk4_dt)"
                    .into(),
            )),
            SimStatus::MaxSteps { t } => Some((t, "the step budget was exhausted".into())),
            SimStatus::VoltageCollapse { t, bus, v } => Some((
                t,
                format!(
                    "voltage collapse: the network equations have no solution (the loads ask \
                     for more power than the network delivers; neither the chord iteration \
                     nor Newton's method converged, bus {bus} moving most{})",
                    if v.is_finite() {
                        format!(" at |V| = {v:.3} pu")
                    } else {
                        String::new()
                    }
                ),
            )),
            SimStatus::Diverged {
                t,
                quantity,
                machine,
                value,
            } => Some((
                t,
                format!(
                    "the solution diverged: {} of {} reached {value:.4e} {}, outside the \
                     physical range",
                    match quantity {
                        "v_t" => "the terminal voltage |Vt|",
                        "dw" => "the speed deviation |Δω|",
                        q => q,
                    },
                    name(machine),
                    if quantity == "v_t" { "pu" } else { "rad/s" },
                ),
            )),
            SimStatus::Completed
            | SimStatus::StoppedAtLoss { .. }
            | SimStatus::StoppedAtViolation { .. } => None,
        }
    }
}

/// A machine's loss of synchronism.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LossRecord {
    pub machine: String,
    /// First time |δ − δ_COI| reached π [s].
    pub t: f64,
}

/// Counters, verdict and metrics of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub case: String,
    /// Controller name.
    pub controller: String,
    /// Numerical outcome.
    pub status: SimStatus,
    /// The integration completed and every enabled stability criterion is ok
    /// ([`crate::criteria`]; by default: no machine lost synchronism, frequencies within
    /// [57.8, 61.8] Hz, terminal voltages recovered).
    pub stable: bool,
    /// The verdict of each enabled criterion (angle, frequency, voltage, settling).
    pub criteria: Vec<crate::criteria::CriterionResult>,
    /// Centre-of-inertia frequency offset at the end of the run, Σ H Δω / (2π Σ H) [Hz]
    /// (without governors a run may end away from nominal whatever its angles do).
    pub final_frequency_offset_hz: f64,
    /// First loss of synchronism [s] (None if none).
    pub t_loss: Option<f64>,
    /// Every machine that lost synchronism, with its time.
    pub lost: Vec<LossRecord>,
    /// Largest |δ_k − δ_COI| over machines and time [rad] (COI of all machines; sampled
    /// at every output row and step end).
    pub max_rel_angle_rad: f64,
    /// Time the run reached [s].
    pub t_final: f64,
    /// Wall-clock time of the integration [s] (set-up excluded).
    pub wall_s: f64,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected_steps: usize,
    /// Right-hand-side evaluations by the integrator.
    pub rhs_evals: usize,
    /// Further evaluations of the network and the controller (output rows, switching
    /// functions, event location).
    pub aux_evals: usize,
    /// Switchings of field-limit modes.
    pub limit_switches: usize,
    /// Integrator description.
    pub integrator: String,
    /// Per-machine metrics (G-order).
    pub machines: Vec<MachineMetrics>,
    /// Controller diagnostics.
    pub controller_diagnostics: crate::control::ControllerDiagnostics,
}

/// A run whose centre-of-inertia frequency ends at least this far from nominal [Hz]
/// says so in its verdict line (a reporting threshold, not a criterion).
pub const OFF_NOMINAL_HZ: f64 = 0.1;

impl RunSummary {
    /// For a failed integration: when [s] and why, in words, machines by name.
    pub fn failure(&self) -> Option<(f64, String)> {
        self.status.failure_naming(|k| match self.machines.get(k) {
            Some(m) => m.name.clone(),
            None => format!("machine {} (G-order)", k + 1),
        })
    }

    /// The summary as JSON (`summary.json`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("summary serializes")
    }

    /// One line for humans.
    pub fn one_line(&self) -> String {
        let verdict = match (self.stable, self.t_loss, self.status) {
            (_, _, s) if s.failed() => match self.failure() {
                Some((t, why)) => format!("INTEGRATION FAILED at t = {t:.4} s: {why}"),
                None => format!("integration failed: {s:?}"),
            },
            (true, _, _) => "stable".to_string(),
            // A criterion other than the angle's was violated first.
            (false, _, _)
                if crate::criteria::first_violation(&self.criteria)
                    .is_some_and(|c| c.name != "angle" || self.lost.is_empty()) =>
            {
                let c = crate::criteria::first_violation(&self.criteria).expect("checked");
                format!("UNSTABLE: {}", c.text)
            }
            (false, Some(t), _) => {
                let first: Vec<&str> = self
                    .lost
                    .iter()
                    .filter(|l| l.t == t)
                    .map(|l| l.machine.as_str())
                    .collect();
                let later = self.lost.len() - first.len();
                format!(
                    "UNSTABLE: {} lost synchronism at t = {t:.4} s{}",
                    first.join(", "),
                    if later > 0 {
                        format!(" ({later} more machine(s) later)")
                    } else {
                        String::new()
                    }
                )
            }
            (false, None, s) => format!("integration failed: {s:?}"),
        };
        let df = self.final_frequency_offset_hz;
        let verdict = if df.abs() >= OFF_NOMINAL_HZ && !self.status.failed() {
            format!(
                "{verdict}; ends {:.2} Hz {} nominal",
                df.abs(),
                if df > 0.0 { "above" } else { "below" }
            )
        } else {
            verdict
        };
        format!(
            "{} / {}: {verdict}; max |δ−δ_COI| = {:.2}°; {} steps ({} rejected), {} rhs evals, {:.2} ms",
            self.case,
            self.controller,
            self.max_rel_angle_rad.to_degrees(),
            self.steps,
            self.rejected_steps,
            self.rhs_evals,
            self.wall_s * 1e3
        )
    }
}
