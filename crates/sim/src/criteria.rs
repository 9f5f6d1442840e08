//! Stability criteria of a run: what "stable" means, judged row by row on the output
//! rows as they are recorded ([`CriteriaAccumulator`], fed by
//! [`crate::metrics::MetricsAccumulator`], so that a run kept whole and a streamed run
//! get the same verdict).
//!
//! Each criterion gives a [`CriterionResult`] (`name`, `ok`, `t_violation` [s], `value`,
//! `limit`); a run is stable when its integration completed and every enabled criterion
//! is ok. The criteria and their defaults (`[criteria]` in a design file):
//! - **angle** (`[criteria.angle]`): `kind = "loss"` (default) is the simulator's
//!   loss-of-synchronism detection — a machine at |δ − δ_COI| = π from the centre of
//!   inertia of the machines still in step — which was the workbench's only criterion
//!   and stays the default, so verdicts do not change where frequency and voltage are
//!   fine; `"pairwise"`: max over pairs |δᵢ − δⱼ| ≥ `limit_deg`; `"coi"`:
//!   max |δᵢ − δ_COI| ≥ `limit_deg` (δ_COI of all machines). `limit_deg` = 180°.
//! - **frequency** (`[criteria.frequency]`): each machine's frequency ω/(2π) and the
//!   centre-of-inertia frequency Σ Hᵢ ωᵢ / (2π Σ Hᵢ) [Hz] stay within
//!   [`f_min_hz`, `f_max_hz`]; an excursion outside is a violation once it has lasted
//!   longer than `duration_s` without returning (0 s: at the first row outside).
//!   Defaults 57.8 and 61.8 Hz, 0 s: the frequency ride-through curve of NERC PRC-024
//!   (PRC-024-3 Attachment 1, Eastern Interconnection, 60 Hz) permits a generator's
//!   protection to trip it instantaneously at ≤ 57.8 Hz or ≥ 61.8 Hz; inside that band
//!   it must ride through for a time (between 57.8 and 59.5 Hz: 10^(1.7373 f − 100.116)
//!   s, about 2 s at 57.8 Hz), which `duration_s` can approximate. A 60-Hz default:
//!   a design whose nominal frequency lies outside the band is refused.
//! - **voltage** (`[criteria.voltage]`): every generator terminal voltage [pu] is at or
//!   above `v_min_pu` at every row from `t_recover_s` after the last network switching
//!   (the last clearing or trip) on: it has recovered within `t_recover_s` and stays
//!   above. Defaults 0.8 pu and 10 s: the transient voltage response of WECC's planning
//!   criterion (TPL-001-WECC-CRT-3, drafting rationale WECC-0100, 2015: load buses
//!   recover to at least 80 % of the pre-contingency voltage within 10 s; here of 1 pu,
//!   the terminals sitting at 0.98–1.06 pu before the fault). The trajectory holds the
//!   generator terminals only, so no other bus is monitored. With a horizon shorter than
//!   the last switching + `t_recover_s` (a 5-s CCT run) the criterion cannot be violated.
//! - **settling** (`[criteria.settling]`, off by default): every machine's Δω settles
//!   within the run (its 2 % settling time exists, [`crate::metrics::settling_time`]).
//!   Off because without governors and with D = 0 the speeds of a stable run settle to
//!   a common offset only slowly, and a 5-s CCT horizon cannot show it; a run that ends
//!   away from nominal is said by its final frequency offset instead
//!   ([`crate::RunSummary::final_frequency_offset_hz`]).

use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::error::readable_value;
use crate::trajectory::Trajectory;

/// The angle criterion's measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AngleKind {
    /// The simulator's loss of synchronism (π from the COI of the machines in step).
    Loss,
    /// max over pairs |δᵢ − δⱼ| ≥ the limit.
    Pairwise,
    /// max |δᵢ − δ_COI| ≥ the limit (COI of all machines).
    Coi,
}

/// `[criteria.angle]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AngleCriterion {
    pub enabled: bool,
    pub kind: AngleKind,
    /// Angle limit of `pairwise` and `coi` [°] (`loss` is always 180° from the COI).
    pub limit_deg: f64,
}

impl Default for AngleCriterion {
    fn default() -> Self {
        AngleCriterion {
            enabled: true,
            kind: AngleKind::Loss,
            limit_deg: 180.0,
        }
    }
}

/// `[criteria.frequency]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrequencyCriterion {
    pub enabled: bool,
    /// Lowest admissible frequency [Hz].
    pub f_min_hz: f64,
    /// Highest admissible frequency [Hz].
    pub f_max_hz: f64,
    /// How long an excursion outside the band is tolerated [s].
    pub duration_s: f64,
}

impl Default for FrequencyCriterion {
    fn default() -> Self {
        FrequencyCriterion {
            enabled: true,
            f_min_hz: 57.8,
            f_max_hz: 61.8,
            duration_s: 0.0,
        }
    }
}

/// `[criteria.voltage]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoltageCriterion {
    pub enabled: bool,
    /// Lowest admissible terminal voltage after the recovery [pu].
    pub v_min_pu: f64,
    /// Time after the last network switching by which the voltage must have recovered
    /// [s].
    pub t_recover_s: f64,
}

impl Default for VoltageCriterion {
    fn default() -> Self {
        VoltageCriterion {
            enabled: true,
            v_min_pu: 0.8,
            t_recover_s: 10.0,
        }
    }
}

/// `[criteria.settling]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettlingCriterion {
    pub enabled: bool,
}

/// `[criteria]`: the stability criteria of a run (see the module documentation).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Criteria {
    pub angle: AngleCriterion,
    pub frequency: FrequencyCriterion,
    pub voltage: VoltageCriterion,
    pub settling: SettlingCriterion,
}

/// The criteria's names, in the order of a summary's `criteria`.
pub const NAMES: [&str; 4] = ["angle", "frequency", "voltage", "settling"];

fn invalid(key: &str, value: f64, reason: &str) -> SimError {
    SimError::InvalidSetting {
        key: format!("criteria.{key}"),
        value: value.to_string(),
        reason: reason.into(),
    }
}

impl Criteria {
    /// Only the angle criterion (of `kind` at `limit_deg` [°]), as the workbench judged
    /// before frequency and voltage were criteria.
    pub fn angle_only(kind: AngleKind, limit_deg: f64) -> Self {
        let mut c = Criteria {
            angle: AngleCriterion {
                enabled: true,
                kind,
                limit_deg,
            },
            ..Criteria::default()
        };
        c.frequency.enabled = false;
        c.voltage.enabled = false;
        c
    }

    /// Whether the criterion `name` (one of [`NAMES`]) is enabled.
    pub fn enabled(&self, name: &str) -> bool {
        match name {
            "angle" => self.angle.enabled,
            "frequency" => self.frequency.enabled,
            "voltage" => self.voltage.enabled,
            "settling" => self.settling.enabled,
            _ => false,
        }
    }

    /// Enable exactly the criteria named (each one of [`NAMES`]).
    pub fn set_enabled(&mut self, names: &[&str]) {
        self.angle.enabled = names.contains(&"angle");
        self.frequency.enabled = names.contains(&"frequency");
        self.voltage.enabled = names.contains(&"voltage");
        self.settling.enabled = names.contains(&"settling");
    }

    /// Check every setting against the nominal frequency `f0_hz` [Hz]; keys named as in
    /// `[criteria]`.
    pub fn validate(&self, f0_hz: f64) -> Result<(), SimError> {
        let a = &self.angle;
        if !(a.limit_deg > 0.0 && a.limit_deg <= 3600.0) {
            return Err(invalid(
                "angle.limit_deg",
                a.limit_deg,
                "the angle limit must be in (0, 3600]°",
            ));
        }
        if a.kind == AngleKind::Loss && a.limit_deg != 180.0 {
            return Err(invalid(
                "angle.limit_deg",
                a.limit_deg,
                "kind = \"loss\" is the loss of synchronism at 180° from the COI; a \
                 limit needs kind = \"pairwise\" or \"coi\"",
            ));
        }
        let f = &self.frequency;
        if !(f.f_min_hz.is_finite() && f.f_min_hz > 0.0 && f.f_min_hz < f0_hz) {
            return Err(invalid(
                "frequency.f_min_hz",
                f.f_min_hz,
                &format!(
                    "must be a frequency in (0, {}) Hz, below the nominal frequency (the \
                     default 57.8 Hz is a 60-Hz limit)",
                    readable_value(f0_hz)
                ),
            ));
        }
        if !(f.f_max_hz.is_finite() && f.f_max_hz > f0_hz) {
            return Err(invalid(
                "frequency.f_max_hz",
                f.f_max_hz,
                &format!(
                    "must be a finite frequency above the nominal {} Hz (the default 61.8 \
                     Hz is a 60-Hz limit)",
                    readable_value(f0_hz)
                ),
            ));
        }
        if !(f.duration_s.is_finite() && f.duration_s >= 0.0) {
            return Err(invalid(
                "frequency.duration_s",
                f.duration_s,
                "must be a finite time ≥ 0 s",
            ));
        }
        let v = &self.voltage;
        if !(v.v_min_pu.is_finite() && v.v_min_pu >= 0.0 && v.v_min_pu < 10.0) {
            return Err(invalid(
                "voltage.v_min_pu",
                v.v_min_pu,
                "must be a voltage in [0, 10) pu",
            ));
        }
        if !(v.t_recover_s.is_finite() && v.t_recover_s >= 0.0) {
            return Err(invalid(
                "voltage.t_recover_s",
                v.t_recover_s,
                "must be a finite time ≥ 0 s",
            ));
        }
        Ok(())
    }
}

/// The verdict of one criterion on a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriterionResult {
    /// `angle`, `frequency`, `voltage` or `settling`.
    pub name: &'static str,
    pub ok: bool,
    /// When the criterion was first violated [s] (None when ok).
    pub t_violation: Option<f64>,
    /// The value judged: at the violation, else the worst over the run — angle [°],
    /// frequency [Hz], voltage [pu], settling time [s] (None: a machine did not settle).
    pub value: Option<f64>,
    /// The limit it is judged against, in the same unit.
    pub limit: f64,
    /// The machine (or `COI`) the value is of, where one is.
    pub signal: Option<String>,
    /// The verdict in words, e.g. `frequency of G1 below 57.8 Hz at 12.34 s`.
    pub text: String,
}

/// The first violation among `results` (earliest `t_violation`; a violation without a
/// time, such as settling, after every timed one), if any.
pub fn first_violation(results: &[CriterionResult]) -> Option<&CriterionResult> {
    results.iter().filter(|r| !r.ok).min_by(|a, b| {
        let t = |r: &CriterionResult| r.t_violation.unwrap_or(f64::INFINITY);
        t(a).total_cmp(&t(b))
    })
}

/// What the run's simulator knows that the rows do not: its losses of synchronism.
#[derive(Debug, Clone, Copy)]
pub struct LossFacts<'a> {
    /// The first loss (time [s], machine), if any.
    pub first_loss: Option<(f64, &'a str)>,
    /// Largest |δ − δ_COI| over the run [rad].
    pub max_rel_angle_rad: f64,
}

/// The criteria judged row by row (see the module documentation).
#[derive(Debug, Clone)]
pub struct CriteriaAccumulator {
    c: Criteria,
    h: Vec<f64>,
    /// Nominal speed ω0 [rad/s].
    omega0: f64,
    /// Onset of the first disturbance [s] (rows before it are not judged).
    t0: f64,
    /// From when the voltage must be above its minimum [s].
    t_voltage: f64,
    names: Vec<String>,
    /// angle: first (t, value [rad], machine) at or beyond the limit; largest value.
    angle_hit: Option<(f64, f64, Option<usize>)>,
    angle_max: f64,
    /// frequency: per signal (machines, then the COI), the start of the excursion
    /// outside the band it is in.
    f_out_since: Vec<Option<f64>>,
    f_hit: Option<(f64, f64, usize)>,
    /// Lowest and highest frequency (value [Hz], signal).
    f_lo: (f64, usize),
    f_hi: (f64, usize),
    /// voltage: first (t, value, machine) below the minimum; lowest judged.
    v_hit: Option<(f64, f64, usize)>,
    v_lo: (f64, usize),
    /// COI speed deviation Σ H Δω / Σ H [rad/s] of the last row.
    last_coi_dw: f64,
    /// Per machine: tripped (not judged from then on; its inertia leaves the COI).
    out: Vec<bool>,
}

impl CriteriaAccumulator {
    /// An accumulator for the machines `names` of inertia `h` [s] (G-order), nominal
    /// speed `omega0` [rad/s], the first disturbance at `t0` [s] and the last network
    /// switching at `t_last_switch` [s].
    pub fn new(
        criteria: &Criteria,
        names: Vec<String>,
        h: &[f64],
        omega0: f64,
        t0: f64,
        t_last_switch: f64,
    ) -> Self {
        let n = h.len();
        CriteriaAccumulator {
            c: criteria.clone(),
            h: h.to_vec(),
            omega0,
            t0,
            t_voltage: t_last_switch + criteria.voltage.t_recover_s,
            names,
            angle_hit: None,
            angle_max: 0.0,
            f_out_since: vec![None; n + 1],
            f_hit: None,
            f_lo: (f64::INFINITY, 0),
            f_hi: (f64::NEG_INFINITY, 0),
            v_hit: None,
            v_lo: (f64::INFINITY, 0),
            last_coi_dw: 0.0,
            out: vec![false; n],
        }
    }

    /// From the next row on, the machines with `tripped[k]` are disconnected: they are no
    /// longer judged and their inertia leaves the centre of inertia.
    pub fn set_tripped(&mut self, tripped: &[bool]) {
        for (k, &t) in tripped.iter().enumerate() {
            if t && !self.out[k] {
                self.out[k] = true;
                self.h[k] = 0.0;
                self.f_out_since[k] = None;
            }
        }
    }

    /// The criteria judged.
    pub fn criteria(&self) -> &Criteria {
        &self.c
    }

    fn signal_name(&self, i: usize) -> String {
        self.names
            .get(i)
            .cloned()
            .unwrap_or_else(|| "COI".to_string())
    }

    /// Take row `row` of `traj` (the rows of a run in order, each once).
    pub fn push(&mut self, traj: &Trajectory, row: usize) {
        let t = traj.t[row];
        let hs: f64 = self.h.iter().sum();
        let coi_dw = if hs > 0.0 {
            self.h
                .iter()
                .zip(&traj.machines)
                .map(|(h, m)| h * m.dw[row])
                .sum::<f64>()
                / hs
        } else {
            0.0
        };
        self.last_coi_dw = coi_dw;
        if t < self.t0 {
            return;
        }
        // Angle.
        if self.c.angle.kind != AngleKind::Loss {
            let (v, k) = match self.c.angle.kind {
                AngleKind::Pairwise => {
                    let (lo, hi) = traj
                        .machines
                        .iter()
                        .zip(&self.out)
                        .filter(|(_, out)| !**out)
                        .map(|(m, _)| m.delta[row])
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), a| {
                            (l.min(a), h.max(a))
                        });
                    (hi - lo, None)
                }
                _ => {
                    let coi = crate::metrics::coi_angle(traj, &self.h, row);
                    let (v, k) = traj
                        .machines
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| !self.out[*k])
                        .map(|(k, m)| ((m.delta[row] - coi).abs(), k))
                        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
                    (v, Some(k))
                }
            };
            self.angle_max = self.angle_max.max(v);
            if self.angle_hit.is_none() && v >= self.c.angle.limit_deg.to_radians() {
                self.angle_hit = Some((t, v, k));
            }
        }
        // Frequency of each machine, then of the COI.
        let (f_min, f_max) = (self.c.frequency.f_min_hz, self.c.frequency.f_max_hz);
        let two_pi = 2.0 * std::f64::consts::PI;
        let n = traj.machines.len();
        for i in 0..=n {
            if i < n && self.out[i] {
                continue;
            }
            let dw = if i < n {
                traj.machines[i].dw[row]
            } else {
                coi_dw
            };
            let f = (self.omega0 + dw) / two_pi;
            if f < self.f_lo.0 {
                self.f_lo = (f, i);
            }
            if f > self.f_hi.0 {
                self.f_hi = (f, i);
            }
            let outside = f < f_min || f > f_max;
            // An excursion outside is one on the same side: a jump across the band
            // starts anew.
            let since = &mut self.f_out_since[i];
            if outside {
                let start = *since.get_or_insert(t);
                if self.f_hit.is_none() && t - start >= self.c.frequency.duration_s {
                    self.f_hit = Some((t, f, i));
                }
            } else {
                *since = None;
            }
        }
        // Voltage.
        if t >= self.t_voltage {
            for (k, m) in traj.machines.iter().enumerate() {
                if self.out[k] {
                    continue;
                }
                let v = m.vt[row];
                if v < self.v_lo.0 {
                    self.v_lo = (v, k);
                }
                if self.v_hit.is_none() && v < self.c.voltage.v_min_pu {
                    self.v_hit = Some((t, v, k));
                }
            }
        }
    }

    /// The centre-of-inertia frequency offset of the last row taken, Σ H Δω / (2π Σ H)
    /// [Hz].
    pub fn final_frequency_offset_hz(&self) -> f64 {
        self.last_coi_dw / (2.0 * std::f64::consts::PI)
    }

    /// The verdict of every enabled criterion, in [`NAMES`] order. `loss` is what the
    /// simulator saw (for the `loss` angle criterion), `settling_s` the machines' 2 %
    /// settling times ([`crate::metrics::MachineMetrics::settling_time_s`]).
    pub fn results(&self, loss: LossFacts<'_>, settling_s: &[Option<f64>]) -> Vec<CriterionResult> {
        let mut out = Vec::new();
        if self.c.angle.enabled {
            out.push(match self.c.angle.kind {
                AngleKind::Loss => {
                    let value = Some(loss.max_rel_angle_rad.to_degrees());
                    match loss.first_loss {
                        Some((t, m)) => CriterionResult {
                            name: "angle",
                            ok: false,
                            t_violation: Some(t),
                            value: Some(180.0),
                            limit: 180.0,
                            signal: Some(m.to_string()),
                            text: format!("{m} lost synchronism at {t:.2} s"),
                        },
                        None => CriterionResult {
                            name: "angle",
                            ok: true,
                            t_violation: None,
                            value,
                            limit: 180.0,
                            signal: None,
                            text: "no machine lost synchronism".into(),
                        },
                    }
                }
                kind => {
                    let what = if kind == AngleKind::Pairwise {
                        "max |δᵢ − δⱼ|"
                    } else {
                        "max |δᵢ − δ_COI|"
                    };
                    let limit = self.c.angle.limit_deg;
                    match self.angle_hit {
                        Some((t, v, k)) => CriterionResult {
                            name: "angle",
                            ok: false,
                            t_violation: Some(t),
                            value: Some(v.to_degrees()),
                            limit,
                            signal: k.map(|k| self.signal_name(k)),
                            text: format!("{what} reached {limit}° at {t:.2} s"),
                        },
                        None => CriterionResult {
                            name: "angle",
                            ok: true,
                            t_violation: None,
                            value: Some(self.angle_max.to_degrees()),
                            limit,
                            signal: None,
                            text: format!("{what} below {limit}°"),
                        },
                    }
                }
            });
        }
        if self.c.frequency.enabled {
            let (f_min, f_max) = (self.c.frequency.f_min_hz, self.c.frequency.f_max_hz);
            out.push(match self.f_hit {
                Some((t, f, i)) => {
                    let (side, limit) = if f < f_min {
                        ("below", f_min)
                    } else {
                        ("above", f_max)
                    };
                    let name = self.signal_name(i);
                    let longer = if self.c.frequency.duration_s > 0.0 {
                        format!(" for {} s", self.c.frequency.duration_s)
                    } else {
                        String::new()
                    };
                    CriterionResult {
                        name: "frequency",
                        ok: false,
                        t_violation: Some(t),
                        value: Some(f),
                        limit,
                        signal: Some(name.clone()),
                        text: format!("frequency of {name} {side} {limit} Hz{longer} at {t:.2} s"),
                    }
                }
                None => {
                    // The extreme nearer its limit (relative to the band's half-widths).
                    let lo_margin = (self.f_lo.0 - f_min) / (f_max - f_min);
                    let hi_margin = (f_max - self.f_hi.0) / (f_max - f_min);
                    let ((f, i), limit) = if lo_margin <= hi_margin {
                        (self.f_lo, f_min)
                    } else {
                        (self.f_hi, f_max)
                    };
                    CriterionResult {
                        name: "frequency",
                        ok: true,
                        t_violation: None,
                        value: f.is_finite().then_some(f),
                        limit,
                        signal: f.is_finite().then(|| self.signal_name(i)),
                        text: format!("frequency within [{f_min}, {f_max}] Hz"),
                    }
                }
            });
        }
        if self.c.voltage.enabled {
            let vmin = self.c.voltage.v_min_pu;
            out.push(match self.v_hit {
                Some((t, v, k)) => {
                    let name = self.signal_name(k);
                    CriterionResult {
                        name: "voltage",
                        ok: false,
                        t_violation: Some(t),
                        value: Some(v),
                        limit: vmin,
                        signal: Some(name.clone()),
                        text: format!(
                            "terminal voltage of {name} below {vmin} pu at {t:.2} s (not \
                             recovered within {} s of the last switching)",
                            self.c.voltage.t_recover_s
                        ),
                    }
                }
                None => CriterionResult {
                    name: "voltage",
                    ok: true,
                    t_violation: None,
                    value: self.v_lo.0.is_finite().then_some(self.v_lo.0),
                    limit: vmin,
                    signal: self
                        .v_lo
                        .0
                        .is_finite()
                        .then(|| self.signal_name(self.v_lo.1)),
                    text: if self.v_lo.0.is_finite() {
                        format!("terminal voltages recovered above {vmin} pu")
                    } else {
                        format!(
                            "not judged: the run ends before {} s after the last switching",
                            self.c.voltage.t_recover_s
                        )
                    },
                },
            });
        }
        if self.c.settling.enabled {
            let unsettled = settling_s.iter().position(|s| s.is_none());
            let worst = settling_s.iter().flatten().copied().fold(0.0, f64::max);
            out.push(match unsettled {
                Some(k) => {
                    let name = self.signal_name(k);
                    CriterionResult {
                        name: "settling",
                        ok: false,
                        t_violation: None,
                        value: None,
                        limit: crate::metrics::SETTLING_BAND,
                        signal: Some(name.clone()),
                        text: format!("Δω of {name} did not settle within the run"),
                    }
                }
                None => CriterionResult {
                    name: "settling",
                    ok: true,
                    t_violation: None,
                    value: Some(worst),
                    limit: crate::metrics::SETTLING_BAND,
                    signal: None,
                    text: "every Δω settled".into(),
                },
            });
        }
        out
    }

    /// Whether some enabled criterion judged on the rows (angle by `pairwise` or `coi`,
    /// frequency, voltage) is already violated: the verdict of the run is decided.
    pub fn decided_unstable(&self) -> bool {
        (self.c.angle.enabled && self.angle_hit.is_some())
            || (self.c.frequency.enabled && self.f_hit.is_some())
            || (self.c.voltage.enabled && self.v_hit.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::MachineSeries;
    use std::f64::consts::PI;

    const W0: f64 = 2.0 * PI * 60.0;
    const H: [f64; 2] = [3.0, 5.0];

    /// Rows at t = k/100 s, k = 0..=n; per machine (Δω [rad/s], Vt [pu], δ [rad]) of t.
    fn traj(n: usize, sig: &dyn Fn(usize, f64) -> (f64, f64, f64)) -> Trajectory {
        let t: Vec<f64> = (0..=n).map(|k| k as f64 / 100.0).collect();
        let machines = (0..2)
            .map(|i| {
                let (mut dw, mut vt, mut delta) = (Vec::new(), Vec::new(), Vec::new());
                for &tk in &t {
                    let (a, b, c) = sig(i, tk);
                    dw.push(a);
                    vt.push(b);
                    delta.push(c);
                }
                MachineSeries {
                    name: format!("G{}", i + 1),
                    omega: dw.iter().map(|d| W0 + d).collect(),
                    dw,
                    vt,
                    delta,
                    ..Default::default()
                }
            })
            .collect();
        Trajectory {
            t,
            machines,
            ..Default::default()
        }
    }

    /// The criteria `c` on `tr` (first disturbance at 1 s, last switching at 1.1 s).
    fn judge(c: &Criteria, tr: &Trajectory) -> (Vec<CriterionResult>, CriteriaAccumulator) {
        let mut acc = CriteriaAccumulator::new(c, vec!["G1".into(), "G2".into()], &H, W0, 1.0, 1.1);
        for r in 0..tr.len() {
            acc.push(tr, r);
        }
        let loss = LossFacts {
            first_loss: None,
            max_rel_angle_rad: 0.0,
        };
        (acc.results(loss, &[Some(1.0), Some(2.0)]), acc)
    }

    fn get<'a>(r: &'a [CriterionResult], name: &str) -> &'a CriterionResult {
        r.iter().find(|c| c.name == name).unwrap()
    }

    /// G1's frequency dips to `f_dip` [Hz] over [2, 2 + len) s; everything else nominal.
    fn dip(f_dip: f64, len: f64) -> Trajectory {
        traj(600, &|i, t| {
            let dw = if i == 0 && (2.0..2.0 + len).contains(&t) {
                2.0 * PI * f_dip - W0
            } else {
                0.0
            };
            (dw, 1.0, 0.1 * i as f64)
        })
    }

    #[test]
    fn frequency_just_inside_and_just_outside_the_band() {
        let c = Criteria::default();
        let (r, _) = judge(&c, &dip(57.8 + 1e-6, 0.3));
        let f = get(&r, "frequency");
        assert!(f.ok, "{f:?}");
        // The worst frequency is reported with the limit it approaches.
        assert!(
            (f.value.unwrap() - (57.8 + 1e-6)).abs() < 1e-9 && f.limit == 57.8,
            "{f:?}"
        );
        let (r, _) = judge(&c, &dip(57.8 - 1e-6, 0.3));
        let f = get(&r, "frequency");
        assert!(!f.ok && f.t_violation == Some(2.0), "{f:?}");
        assert!((f.value.unwrap() - (57.8 - 1e-6)).abs() < 1e-9, "{f:?}");
        assert_eq!(f.text, "frequency of G1 below 57.8 Hz at 2.00 s");
        // Above the band, likewise.
        let (r, _) = judge(&c, &dip(61.8 + 1e-6, 0.3));
        let f = get(&r, "frequency");
        assert!(
            !f.ok && f.limit == 61.8 && f.text.contains("above 61.8 Hz"),
            "{f:?}"
        );
        let (r, _) = judge(&c, &dip(61.8 - 1e-6, 0.3));
        assert!(get(&r, "frequency").ok);
        // The other criteria are ok on this trajectory; settling is off by default.
        assert!(get(&r, "angle").ok && get(&r, "voltage").ok);
        assert_eq!(r.len(), 3);
    }

    #[test]
    fn a_frequency_excursion_is_tolerated_for_its_duration() {
        let mut c = Criteria::default();
        c.frequency.duration_s = 0.5;
        // Outside on the rows 2.00 … 2.49 s: 0.49 s after its start, within 0.5 s.
        let (r, _) = judge(&c, &dip(57.0, 0.495));
        assert!(get(&r, "frequency").ok, "{r:?}");
        // Outside on the rows 2.00 … 2.51 s: at 2.50 s it has lasted 0.5 s.
        let (r, _) = judge(&c, &dip(57.0, 0.515));
        let f = get(&r, "frequency");
        assert!(!f.ok && f.t_violation == Some(2.5), "{f:?}");
        assert_eq!(f.text, "frequency of G1 below 57.8 Hz for 0.5 s at 2.50 s");
        // Two short excursions do not add up.
        let two = traj(600, &|i, t| {
            let out = (2.0..2.3).contains(&t) || (2.4..2.7).contains(&t);
            let dw = if i == 0 && out {
                2.0 * PI * 57.0 - W0
            } else {
                0.0
            };
            (dw, 1.0, 0.0)
        });
        assert!(get(&judge(&c, &two).0, "frequency").ok);
    }

    /// Vt of G2 is 0.5 pu until `t_up`, then `v_after` (1 pu on G1 throughout), with a
    /// dip to `v_dip` at 3.0 s.
    fn voltage(t_up: f64, v_after: f64, v_dip: f64) -> Trajectory {
        traj(600, &|i, t| {
            let v = if i == 0 {
                1.0
            } else if t < t_up {
                0.5
            } else if (t - 3.0).abs() < 1e-9 {
                v_dip
            } else {
                v_after
            };
            (0.0, v, 0.0)
        })
    }

    #[test]
    fn voltage_recovers_within_t_recover_and_stays_above() {
        let mut c = Criteria::default();
        c.voltage.t_recover_s = 1.0; // judged from 1.1 + 1.0 = 2.1 s on
        // Recovered at 2.09 s to exactly the limit: ok.
        let (r, _) = judge(&c, &voltage(2.09, 0.8, 0.8));
        let v = get(&r, "voltage");
        assert!(
            v.ok && v.value == Some(0.8) && v.signal.as_deref() == Some("G2"),
            "{v:?}"
        );
        // Recovered only at 2.2 s: violated at the first row judged.
        let (r, _) = judge(&c, &voltage(2.2, 0.9, 0.9));
        let v = get(&r, "voltage");
        assert!(
            !v.ok && v.t_violation == Some(2.1) && v.value == Some(0.5),
            "{v:?}"
        );
        assert!(
            v.text
                .starts_with("terminal voltage of G2 below 0.8 pu at 2.10 s"),
            "{v:?}"
        );
        // Recovered, then a dip just below the limit at 3 s.
        let (r, _) = judge(&c, &voltage(2.0, 0.9, 0.8 - 1e-9));
        let v = get(&r, "voltage");
        assert!(!v.ok && v.t_violation == Some(3.0), "{v:?}");
        let (r, _) = judge(&c, &voltage(2.0, 0.9, 0.8 + 1e-9));
        assert!(get(&r, "voltage").ok);
    }

    #[test]
    fn pairwise_and_coi_angles_at_their_limits() {
        // G2 leads G1 by a(t), reaching `peak` [rad] at 3 s.
        let swing = |peak: f64| {
            traj(600, &move |i, t| {
                let a = peak * (-(t - 3.0).powi(2)).exp();
                (0.0, 1.0, if i == 1 { a } else { 0.0 })
            })
        };
        let c = Criteria::angle_only(AngleKind::Pairwise, 180.0);
        let (r, _) = judge(&c, &swing(PI - 1e-6));
        let a = get(&r, "angle");
        assert!(a.ok && (a.value.unwrap() - 180.0).abs() < 1e-3, "{a:?}");
        let (r, _) = judge(&c, &swing(PI + 1e-6));
        let a = get(&r, "angle");
        assert!(!a.ok && a.t_violation == Some(3.0), "{a:?}");
        assert_eq!(r.len(), 1, "angle only");
        // COI of H = (3, 5): G1 sits 5/8 of the pair's angle from it — the largest.
        let c = Criteria::angle_only(AngleKind::Coi, 90.0);
        let lim = 90f64.to_radians() * 8.0 / 5.0;
        let (r, _) = judge(&c, &swing(lim - 1e-6));
        assert!(get(&r, "angle").ok, "{r:?}");
        let (r, _) = judge(&c, &swing(lim + 1e-6));
        let a = get(&r, "angle");
        assert!(!a.ok && a.signal.as_deref() == Some("G1"), "{a:?}");
    }

    #[test]
    fn loss_settling_and_the_final_offset() {
        let mut c = Criteria::default();
        c.settling.enabled = true;
        // Constant Δω of (0.3, −0.1) rad/s: the COI offset (3·0.3 − 5·0.1)/8/(2π) Hz.
        let tr = traj(100, &|i, _| (if i == 0 { 0.3 } else { -0.1 }, 1.0, 0.0));
        let mut acc =
            CriteriaAccumulator::new(&c, vec!["G1".into(), "G2".into()], &H, W0, 0.0, 0.0);
        for r in 0..tr.len() {
            acc.push(&tr, r);
        }
        let want = (3.0 * 0.3 - 5.0 * 0.1) / 8.0 / (2.0 * PI);
        assert!((acc.final_frequency_offset_hz() - want).abs() < 1e-15);
        let loss = LossFacts {
            first_loss: Some((4.25, "G2")),
            max_rel_angle_rad: 4.0,
        };
        let r = acc.results(loss, &[Some(1.0), None]);
        let a = get(&r, "angle");
        assert!(!a.ok && a.t_violation == Some(4.25) && a.text == "G2 lost synchronism at 4.25 s");
        let s = get(&r, "settling");
        assert!(!s.ok && s.signal.as_deref() == Some("G2"), "{s:?}");
        assert_eq!(first_violation(&r).unwrap().name, "angle");
        let r = acc.results(
            LossFacts {
                first_loss: None,
                max_rel_angle_rad: 1.0,
            },
            &[Some(1.0), Some(3.0)],
        );
        assert!(r.iter().all(|c| c.ok), "{r:?}");
        assert_eq!(get(&r, "settling").value, Some(3.0));
    }

    #[test]
    fn settings_are_checked_naming_the_key() {
        let mut c = Criteria::default();
        assert!(c.validate(60.0).is_ok());
        // The 60-Hz defaults refuse a 50-Hz system.
        let e = c.validate(50.0).unwrap_err().to_string();
        assert!(
            e.contains("criteria.frequency.f_min_hz") && e.contains("57.8"),
            "{e}"
        );
        c.frequency.f_min_hz = 48.5;
        c.frequency.f_max_hz = 49.5;
        let e = c.validate(50.0).unwrap_err().to_string();
        assert!(
            e.contains("criteria.frequency.f_max_hz") && e.contains("49.5"),
            "{e}"
        );
        c.frequency.f_max_hz = 51.5;
        assert!(c.validate(50.0).is_ok());
        let mut c = Criteria::default();
        c.angle.limit_deg = 120.0;
        let e = c.validate(60.0).unwrap_err().to_string();
        assert!(
            e.contains("criteria.angle.limit_deg") && e.contains("120"),
            "{e}"
        );
        c.angle.kind = AngleKind::Coi;
        assert!(c.validate(60.0).is_ok());
        c.voltage.t_recover_s = -1.0;
        let e = c.validate(60.0).unwrap_err().to_string();
        assert!(e.contains("criteria.voltage.t_recover_s"), "{e}");
    }
}
