//! Scenarios: timed disturbances (of the network and of the plant), monitored lines and
//! the run horizon.
//!
//! A disturbance is switched on at `t_on` and off (fault cleared, line reclosed, step
//! removed) at `t_off`, or stays on to the end of the run. The run is split into
//! disturbance phases at the union of all switching times; each phase's set of active
//! disturbances gets one [`crate::NetworkPhase`] — its reduced network and the plant's
//! step inputs — computed once before the integration.

use excite_grid::{Complex64, Network};

/// A disturbance: of the network (`excite-grid`'s faults and openings) or of the plant.
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance {
    /// A fault or a branch opening.
    Network(excite_grid::Disturbance),
    /// A load step ΔP + jΔQ [pu on the system base] drawn at `bus`, as a constant
    /// admittance at the bus's pre-disturbance voltage V0: ΔY = (ΔP − jΔQ)/|V0|²
    /// (the loads' own model, constant impedance).
    LoadStep { bus: u32, p: f64, q: f64 },
    /// A step ΔPm [pu] of the mechanical power on machine `machine`'s shaft (added to a
    /// governor's output where there is one).
    PmStep { machine: String, dp: f64 },
    /// A step ΔVref [pu] of machine `machine`'s exciter voltage reference (its summing
    /// junction, with Vc and Vs).
    VrefStep { machine: String, dv: f64 },
    /// Machine `machine` is disconnected (its breaker opens): it injects nothing, its
    /// states are frozen where the trip found them, and it leaves the stability criteria,
    /// the centre of inertia and the loss-of-synchronism detection. `t_off`, if given,
    /// is not a reconnection: a trip is permanent (refused).
    GeneratorTrip { machine: String },
}

impl From<excite_grid::Disturbance> for Disturbance {
    fn from(d: excite_grid::Disturbance) -> Self {
        Disturbance::Network(d)
    }
}

impl Disturbance {
    /// The network's part, if it is a network disturbance.
    pub fn network(&self) -> Option<&excite_grid::Disturbance> {
        match self {
            Disturbance::Network(d) => Some(d),
            _ => None,
        }
    }
}

use crate::SimError;
use crate::error::readable_value;

/// A disturbance with its switching times [s].
#[derive(Debug, Clone, PartialEq)]
pub struct TimedDisturbance {
    pub disturbance: Disturbance,
    /// Time it is applied [s], 0 ≤ t_on < t_end.
    pub t_on: f64,
    /// Time it is removed [s] (None: never), t_on < t_off ≤ t_end.
    pub t_off: Option<f64>,
}

/// A scenario on a given system.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (e.g. `case1`).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Disturbances.
    pub disturbances: Vec<TimedDisturbance>,
    /// Lines whose active power is reported, as (from, to) external bus numbers; the
    /// power is measured into the line at `from`.
    pub monitored_lines: Vec<(u32, u32)>,
    /// End of the run [s] (the run starts at 0 at the pre-disturbance equilibrium).
    pub t_end: f64,
}

/// One switching of the network: at `t` the network becomes phase `phase`.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseSwitch {
    pub t: f64,
    pub phase: usize,
    /// What happens, e.g. `fault at bus 32 applied`.
    pub label: String,
}

/// The disturbance phases of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct PhasePlan {
    /// Per phase, the indices of the active disturbances (phase 0: none).
    pub active: Vec<Vec<usize>>,
    /// Switchings in time order.
    pub switches: Vec<PhaseSwitch>,
}

/// A short description of a disturbance.
pub fn describe(d: &Disturbance) -> String {
    match d {
        Disturbance::Network(n) => describe_network(n),
        Disturbance::LoadStep { bus, p, q } => {
            format!("load step {p} + j{q} pu at bus {bus}")
        }
        Disturbance::PmStep { machine, dp } => format!("Pm step {dp} pu on {machine}"),
        Disturbance::VrefStep { machine, dv } => format!("Vref step {dv} pu on {machine}"),
        Disturbance::GeneratorTrip { machine } => format!("trip of {machine}"),
    }
}

/// A short description of a network disturbance.
pub fn describe_network(d: &excite_grid::Disturbance) -> String {
    use excite_grid::Disturbance;
    let z = |z: &Complex64| {
        if *z == Complex64::new(0.0, 0.0) {
            String::new()
        } else {
            format!(" through z = {} + j{} pu", z.re, z.im)
        }
    };
    match d {
        Disturbance::BusFault { bus, z: zf } => format!("fault at bus {bus}{}", z(zf)),
        Disturbance::LineFault {
            from,
            to,
            fraction,
            z: zf,
        } => format!(
            "fault on line {from}-{to} at {fraction} of its length{}",
            z(zf)
        ),
        Disturbance::BranchOpen { from, to } => format!("line {from}-{to}"),
        Disturbance::Shunt { bus, y } => format!("shunt {} + j{} pu at bus {bus}", y.re, y.im),
        Disturbance::GeneratorTrip { generator } => format!("generator {}", generator + 1),
    }
}

impl Scenario {
    /// A scenario without disturbances (a flat run).
    pub fn flat(name: &str, t_end: f64) -> Self {
        Scenario {
            name: name.into(),
            description: "no disturbance".into(),
            disturbances: Vec::new(),
            monitored_lines: Vec::new(),
            t_end,
        }
    }

    fn error(&self, key: String, value: String, reason: String) -> SimError {
        SimError::InvalidScenario {
            scenario: self.name.clone(),
            key,
            value,
            reason,
        }
    }

    /// Check times and references against the network (buses and branches exist).
    pub fn validate(&self, net: &Network) -> Result<(), SimError> {
        if !(self.t_end.is_finite() && self.t_end > 0.0) {
            return Err(self.error("t_end".into(), self.t_end.to_string(), "must be > 0".into()));
        }
        let branch_in_service = |from: u32, to: u32| {
            net.branch_index(from, to)
                .map(|k| net.branches[k].in_service)
                .unwrap_or(false)
        };
        for (k, d) in self.disturbances.iter().enumerate() {
            let key = |f: &str| format!("disturbance[{k}].{f}");
            if !(d.t_on.is_finite() && d.t_on >= 0.0 && d.t_on < self.t_end) {
                return Err(self.error(
                    key("t_on"),
                    d.t_on.to_string(),
                    format!("outside the run [0, {}) s", readable_value(self.t_end)),
                ));
            }
            if let Some(t_off) = d.t_off {
                if !(t_off.is_finite() && t_off > d.t_on) {
                    return Err(self.error(
                        key("t_off"),
                        t_off.to_string(),
                        format!("must be after t_on = {}", d.t_on),
                    ));
                }
                if t_off > self.t_end {
                    return Err(self.error(
                        key("t_off"),
                        t_off.to_string(),
                        format!("outside the run (t_end = {} s)", readable_value(self.t_end)),
                    ));
                }
            }
            let check_z = |z: &Complex64| {
                if !(z.re.is_finite() && z.im.is_finite() && z.re >= 0.0) {
                    return Err(self.error(
                        key("z"),
                        format!("[{}, {}]", z.re, z.im),
                        "fault impedance must be finite with r ≥ 0".into(),
                    ));
                }
                Ok(())
            };
            use excite_grid::Disturbance as N;
            let finite = |name: &str, v: f64| {
                if v.is_finite() {
                    Ok(())
                } else {
                    Err(self.error(key(name), v.to_string(), "must be a finite number".into()))
                }
            };
            let no_bus = |bus: &u32| {
                net.bus_index(*bus).is_none().then(|| {
                    self.error(
                        key("bus"),
                        bus.to_string(),
                        format!("no such bus in network `{}`", net.name),
                    )
                })
            };
            let network = match &d.disturbance {
                Disturbance::Network(n) => n,
                Disturbance::LoadStep { bus, p, q } => {
                    if let Some(e) = no_bus(bus) {
                        return Err(e);
                    }
                    finite("p", *p)?;
                    finite("q", *q)?;
                    continue;
                }
                Disturbance::PmStep { dp, .. } => {
                    finite("dp", *dp)?;
                    continue;
                }
                Disturbance::VrefStep { dv, .. } => {
                    finite("dv", *dv)?;
                    continue;
                }
                Disturbance::GeneratorTrip { .. } => {
                    if let Some(t_off) = d.t_off {
                        return Err(self.error(
                            key("t_off"),
                            t_off.to_string(),
                            "a generator trip is permanent; a reconnection would need the \
                             machine resynchronised (not modelled)"
                                .into(),
                        ));
                    }
                    continue;
                }
            };
            match network {
                N::Shunt { bus, y } => {
                    if let Some(e) = no_bus(bus) {
                        return Err(e);
                    }
                    finite("y", y.re)?;
                    finite("y", y.im)?;
                }
                N::BusFault { bus, z } => {
                    if net.bus_index(*bus).is_none() {
                        return Err(self.error(
                            key("bus"),
                            bus.to_string(),
                            format!("no such bus in network `{}`", net.name),
                        ));
                    }
                    check_z(z)?;
                }
                N::LineFault {
                    from,
                    to,
                    fraction,
                    z,
                } => {
                    if !branch_in_service(*from, *to) {
                        return Err(self.error(
                            key("line"),
                            format!("[{from}, {to}]"),
                            format!("no in-service branch {from}-{to} in network `{}`", net.name),
                        ));
                    }
                    if !(*fraction > 0.0 && *fraction < 1.0) {
                        return Err(self.error(
                            key("fraction"),
                            fraction.to_string(),
                            "must lie strictly between 0 and 1 (use a bus fault at an end)".into(),
                        ));
                    }
                    check_z(z)?;
                    for &(a, b) in &self.monitored_lines {
                        if (a, b) == (*from, *to) || (b, a) == (*from, *to) {
                            return Err(self.error(
                                "monitored_lines".into(),
                                format!("[{a}, {b}]"),
                                "the monitored line is the faulted one; its flow through the \
                                 fault point is not reported — monitor another line"
                                    .into(),
                            ));
                        }
                    }
                }
                N::GeneratorTrip { generator } => {
                    if !net.gens.get(*generator).is_some_and(|g| g.in_service) {
                        return Err(self.error(
                            key("gen"),
                            (generator + 1).to_string(),
                            format!(
                                "no in-service generator {} in network `{}`",
                                generator + 1,
                                net.name
                            ),
                        ));
                    }
                }
                N::BranchOpen { from, to } => {
                    if !branch_in_service(*from, *to) {
                        return Err(self.error(
                            key("line"),
                            format!("[{from}, {to}]"),
                            format!("no in-service branch {from}-{to} in network `{}`", net.name),
                        ));
                    }
                }
            }
        }
        for (k, &(a, b)) in self.monitored_lines.iter().enumerate() {
            if net.branch_index(a, b).is_none() {
                return Err(self.error(
                    format!("monitored_lines[{k}]"),
                    format!("[{a}, {b}]"),
                    format!("no branch {a}-{b} in network `{}`", net.name),
                ));
            }
        }
        Ok(())
    }

    /// The disturbance phases: one per distinct set of active disturbances.
    pub fn phases(&self) -> PhasePlan {
        let mut times: Vec<f64> = self
            .disturbances
            .iter()
            .flat_map(|d| std::iter::once(d.t_on).chain(d.t_off))
            .collect();
        times.sort_by(f64::total_cmp);
        times.dedup();
        let mut active: Vec<Vec<usize>> = vec![Vec::new()];
        let mut switches = Vec::new();
        for &t in &times {
            let set: Vec<usize> = (0..self.disturbances.len())
                .filter(|&k| {
                    let d = &self.disturbances[k];
                    d.t_on <= t && d.t_off.is_none_or(|off| t < off)
                })
                .collect();
            let phase = match active.iter().position(|s| *s == set) {
                Some(p) => p,
                None => {
                    active.push(set);
                    active.len() - 1
                }
            };
            let mut labels = Vec::new();
            for d in &self.disturbances {
                let what = describe(&d.disturbance);
                let open = matches!(
                    d.disturbance,
                    Disturbance::Network(excite_grid::Disturbance::BranchOpen { .. })
                );
                let step = matches!(
                    d.disturbance,
                    Disturbance::LoadStep { .. }
                        | Disturbance::PmStep { .. }
                        | Disturbance::VrefStep { .. }
                );
                if d.t_on == t {
                    labels.push(format!(
                        "{what} {}",
                        if open { "opened" } else { "applied" }
                    ));
                }
                if d.t_off == Some(t) {
                    labels.push(format!(
                        "{what} {}",
                        match (open, step) {
                            (true, _) => "reclosed",
                            (_, true) => "removed",
                            _ => "cleared",
                        }
                    ));
                }
            }
            switches.push(PhaseSwitch {
                t,
                phase,
                label: labels.join("; "),
            });
        }
        PhasePlan { active, switches }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(bus: u32, t_on: f64, t_off: Option<f64>) -> TimedDisturbance {
        TimedDisturbance {
            disturbance: excite_grid::Disturbance::BusFault {
                bus,
                z: Complex64::new(0.0, 0.0),
            }
            .into(),
            t_on,
            t_off,
        }
    }

    #[test]
    fn phases_from_the_union_of_switching_times() {
        let s = Scenario {
            name: "x".into(),
            description: String::new(),
            disturbances: vec![
                fault(1, 1.0, Some(1.2)),
                fault(2, 1.1, Some(1.2)),
                fault(3, 2.0, None),
            ],
            monitored_lines: vec![],
            t_end: 5.0,
        };
        let p = s.phases();
        let times: Vec<f64> = p.switches.iter().map(|w| w.t).collect();
        assert_eq!(times, vec![1.0, 1.1, 1.2, 2.0]);
        let sets: Vec<&Vec<usize>> = p.switches.iter().map(|w| &p.active[w.phase]).collect();
        assert_eq!(sets, vec![&vec![0], &vec![0, 1], &vec![], &vec![2]]);
        // Back to the pre-disturbance network at 1.2 s: phase 0 is reused.
        assert_eq!(p.switches[2].phase, 0);
        assert_eq!(
            p.switches[2].label,
            "fault at bus 1 cleared; fault at bus 2 cleared"
        );
    }
}
