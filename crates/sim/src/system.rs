//! A power system ready for simulation: network, machine table matched to the network's
//! generators, power flow and the network reduction behind each machine model's source reactance.

use excite_grid::{
    Complex64, Disturbance, Network, NetworkReduction, PowerFlowOptions, PowerFlowSolution,
    solve_power_flow,
};

use crate::loads::LoadModel;
use crate::machine::MachineModel;
use crate::model::{ModelOptions, PlantModel, TerminalPoint};
use crate::network::algebraic::AlgebraicPhase;
use crate::network::{MonitoredLine, NetworkPhase};
use crate::scenario::{PhaseSwitch, Scenario};
use crate::{MachineTable, SimError};

/// How the network equations are formulated (`[network] formulation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NetworkFormulation {
    /// Kron-reduced to the machines' internal nodes (loads must be constant impedances).
    #[default]
    Reduced,
    /// The node voltages as algebraic unknowns ([`crate::network::algebraic`]).
    Algebraic,
}

impl NetworkFormulation {
    /// Name in design files.
    pub fn as_str(self) -> &'static str {
        match self {
            NetworkFormulation::Reduced => "reduced",
            NetworkFormulation::Algebraic => "algebraic",
        }
    }
}

/// The network formulation and the load model of a system.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NetworkModel {
    pub formulation: NetworkFormulation,
    /// The model of every load not in `buses`.
    pub loads: LoadModel,
    /// Per-bus load models ([`crate::load_table`]), which replace `loads` at their bus.
    pub buses: crate::load_table::LoadTable,
}

impl NetworkModel {
    /// Check the model: the load model's settings, and that the reduced formulation gets
    /// constant-impedance loads only (its network is linear).
    pub fn validate(&self) -> Result<(), SimError> {
        self.loads.validate()?;
        self.buses.validate()?;
        if self.formulation == NetworkFormulation::Reduced && !self.is_impedance() {
            return Err(SimError::InvalidSetting {
                key: "network.formulation".into(),
                value: "reduced".into(),
                reason: "the reduced network takes every load as a constant impedance; \
                         voltage-dependent loads ([loads] other than kp = kq = 2, or a load \
                         table with such a bus) need formulation = \"algebraic\""
                    .into(),
            });
        }
        Ok(())
    }

    /// Whether every load is a constant impedance (the uniform model and every bus's).
    pub fn is_impedance(&self) -> bool {
        self.loads.is_impedance() && self.buses.is_impedance()
    }

    /// The load model at the bus with id `bus`.
    pub fn load_at(&self, bus: u32) -> &LoadModel {
        self.buses.get(bus).unwrap_or(&self.loads)
    }
}

/// A network with its machines at the power-flow operating point.
#[derive(Debug, Clone)]
pub struct PowerSystem {
    /// The network.
    pub network: Network,
    /// The machine table (its row order is the G-order of every output).
    pub machines: MachineTable,
    /// Model options.
    pub options: ModelOptions,
    /// The power flow the machines are initialised from.
    pub power_flow: PowerFlowSolution,
    /// The network formulation and load model of its phases.
    pub network_model: NetworkModel,
    /// Per machine: index of its generator in `network.gens`.
    gen_index: Vec<usize>,
    /// Per machine: its column in the reduced network (in-service generators in order).
    red_column: Vec<usize>,
    /// Per machine: dense index of its terminal bus.
    terminal_bus: Vec<usize>,
    reduction: NetworkReduction,
}

impl PowerSystem {
    /// Match the machine table to the network's in-service generators (every row to a
    /// generator and every generator to a row: the k-th row at a bus in table order is
    /// the k-th in-service generator at that bus in the case's order, so a bus with
    /// several generators has several machines, each its own source at the bus), solve the power flow with the
    /// given slack bus and prepare the network reduction (generators behind j·x'_d, loads
    /// as constant admittances at the power-flow voltages).
    pub fn new(
        network: Network,
        machines: MachineTable,
        slack: Option<u32>,
        options: ModelOptions,
    ) -> Result<Self, SimError> {
        options.validate()?;
        let mismatch = |reason: String| SimError::MachineMatch {
            file: machines.source.clone(),
            reason,
        };
        // The in-service generators of each bus, in `network.gens` order; the k-th machine
        // row at a bus (table order) is the k-th of them.
        let mut gens_at: std::collections::HashMap<u32, Vec<usize>> =
            std::collections::HashMap::new();
        for (g, gen_) in network.gens.iter().enumerate() {
            if gen_.in_service {
                gens_at.entry(gen_.bus).or_default().push(g);
            }
        }
        let mut rows_at: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
        let mut gen_index = Vec::with_capacity(machines.machines.len());
        let mut terminal_bus = Vec::with_capacity(machines.machines.len());
        for m in &machines.machines {
            let at_bus = gens_at.get(&m.bus).map_or(&[][..], |v| v.as_slice());
            let k = rows_at.entry(m.bus).or_insert(0);
            match at_bus.get(*k) {
                Some(&g) => gen_index.push(g),
                None if at_bus.is_empty() => {
                    return Err(mismatch(format!(
                        "machine {} is at bus {}, which has no in-service generator in network `{}`",
                        m.name, m.bus, network.name
                    )));
                }
                None => {
                    return Err(mismatch(format!(
                        "machine {} is machine row {} at bus {}, which has only {} in-service \
                         generator(s) in network `{}` (one machine row per generator, in the \
                         order of the case's generator table)",
                        m.name,
                        *k + 1,
                        m.bus,
                        at_bus.len(),
                        network.name
                    )));
                }
            }
            *k += 1;
            terminal_bus.push(network.bus_index(m.bus).ok_or_else(|| {
                mismatch(format!(
                    "machine {}: bus {} is not in the network",
                    m.name, m.bus
                ))
            })?);
        }
        let mut machine_of_gen = vec![usize::MAX; network.gens.len()];
        for (k, &g) in gen_index.iter().enumerate() {
            machine_of_gen[g] = k;
        }
        for (g, gen_) in network.gens.iter().enumerate() {
            if gen_.in_service && machine_of_gen[g] == usize::MAX {
                let n = gens_at[&gen_.bus].len();
                let rows = rows_at.get(&gen_.bus).copied().unwrap_or(0);
                return Err(mismatch(format!(
                    "the in-service generator at bus {} of network `{}` (generator {} of {} \
                     there) has no machine row ({} row(s) at that bus)",
                    gen_.bus,
                    network.name,
                    gens_at[&gen_.bus].iter().position(|&i| i == g).unwrap_or(0) + 1,
                    n,
                    rows
                )));
            }
        }
        // Reduced-network columns: in-service generators in `network.gens` order.
        let mut column_of_gen = vec![usize::MAX; network.gens.len()];
        let mut x_internal = Vec::new();
        for (g, gen_) in network.gens.iter().enumerate() {
            if gen_.in_service {
                column_of_gen[g] = x_internal.len();
                let k = machine_of_gen[g];
                // The machine model's own source reactance (x'_d of the transient
                // models): the network meets each machine where its model says.
                let data = &machines.machines[k];
                let model = crate::Machine::new(data.clone(), data.model.unwrap_or(options.kind));
                x_internal.push(model.source_reactance());
            }
        }
        let red_column = gen_index.iter().map(|&g| column_of_gen[g]).collect();

        let pf_options = PowerFlowOptions {
            slack,
            ..PowerFlowOptions::default()
        };
        let power_flow = solve_power_flow(&network, &pf_options).map_err(|e| SimError::Grid {
            context: format!("power flow of `{}`", network.name),
            source: e,
        })?;
        if !power_flow.converged {
            return Err(SimError::Grid {
                context: format!("power flow of `{}`", network.name),
                source: excite_grid::GridError::Diverged {
                    iterations: power_flow.iterations,
                    mismatch: power_flow.max_mismatch,
                },
            });
        }
        let reduction = NetworkReduction::new(&network, &power_flow, &x_internal).map_err(|e| {
            SimError::Grid {
                context: format!("network reduction of `{}`", network.name),
                source: e,
            }
        })?;
        Ok(PowerSystem {
            network,
            machines,
            options,
            power_flow,
            network_model: NetworkModel::default(),
            gen_index,
            red_column,
            terminal_bus,
            reduction,
        })
    }

    /// The same system with another network formulation and load model (checked).
    pub fn with_network_model(mut self, model: NetworkModel) -> Result<Self, SimError> {
        model.validate()?;
        model.buses.check_buses(&self.network)?;
        self.network_model = model;
        Ok(self)
    }

    /// Each machine's terminal voltage and delivered power from the power flow (pu).
    pub fn terminal_points(&self) -> Vec<TerminalPoint> {
        let v = self.power_flow.v();
        self.gen_index
            .iter()
            .zip(&self.terminal_bus)
            .map(|(&g, &b)| TerminalPoint {
                v: v[b],
                s: Complex64::new(self.power_flow.pg[g], self.power_flow.qg[g]),
            })
            .collect()
    }

    /// The monitored line `from`-`to` (either orientation of the branch).
    pub fn monitored_line(&self, from: u32, to: u32) -> Result<MonitoredLine, SimError> {
        let net = &self.network;
        let k = net
            .branch_index(from, to)
            .ok_or_else(|| SimError::InvalidSetting {
                key: "monitored_lines".into(),
                value: format!("[{from}, {to}]"),
                reason: format!("no branch {from}-{to} in network `{}`", net.name),
            })?;
        Ok(MonitoredLine {
            from,
            to,
            branch_index: k,
            branch: net.branches[k].clone(),
            from_bus: net.bus_index(from).expect("branch ends are buses"),
            to_bus: net.bus_index(to).expect("branch ends are buses"),
        })
    }

    /// The network phase with the given disturbances active, in the system's formulation.
    pub fn phase(
        &self,
        disturbances: &[Disturbance],
        monitored: &[MonitoredLine],
    ) -> Result<NetworkPhase, SimError> {
        let grid_error = |e| SimError::Grid {
            context: format!(
                "network `{}` with {}",
                self.network.name,
                if disturbances.is_empty() {
                    "no disturbance".to_string()
                } else {
                    disturbances
                        .iter()
                        .map(crate::scenario::describe_network)
                        .collect::<Vec<_>>()
                        .join(" and ")
                }
            ),
            source: e,
        };
        if self.network_model.formulation == NetworkFormulation::Algebraic {
            let pn = self
                .reduction
                .phase_network(disturbances)
                .map_err(grid_error)?;
            let base = self.network.base_mva;
            let loads = self
                .network
                .buses
                .iter()
                .enumerate()
                .filter(|(_, b)| b.pd != 0.0 || b.qd != 0.0 || b.pi != 0.0 || b.qi != 0.0)
                .map(|(i, b)| {
                    // The bus's whole load at its power-flow voltage (a RAW's constant-
                    // current part included, as in the reduced network's admittance),
                    // characterised by [loads].
                    let vm = self.power_flow.vm[i];
                    let s0 = Complex64::new(b.pd + b.pi * vm, b.qd + b.qi * vm) / base;
                    (i, self.network_model.load_at(b.id).bus_load(s0, vm))
                })
                .collect();
            let ids = self.network.buses.iter().map(|b| b.id).collect();
            let phase = AlgebraicPhase::new(&pn, &self.red_column, ids, loads)?;
            let lines = monitored
                .iter()
                .map(|l| (l.clone(), pn.branch_in_service[l.branch_index]))
                .collect();
            return Ok(NetworkPhase::algebraic(phase, lines, base));
        }
        let red = self.reduction.reduce(disturbances).map_err(grid_error)?;
        Ok(NetworkPhase::from_reduced(
            &red,
            &self.red_column,
            &self.terminal_bus,
            monitored,
            self.network.base_mva,
        ))
    }

    /// Build the plant for a scenario: its network phases (computed once), the initial
    /// equilibrium and the switching schedule.
    pub fn plant(
        &self,
        scenario: &Scenario,
    ) -> Result<(PlantModel, Vec<f64>, Vec<PhaseSwitch>), SimError> {
        scenario.validate(&self.network)?;
        let monitored = scenario
            .monitored_lines
            .iter()
            .map(|&(a, b)| self.monitored_line(a, b))
            .collect::<Result<Vec<_>, _>>()?;
        let plan = scenario.phases();
        // The machine each plant step names, by its one name.
        let machine_of = |k: usize, name: &str| {
            self.machines
                .machines
                .iter()
                .position(|m| m.name == name)
                .ok_or_else(|| SimError::InvalidScenario {
                    scenario: scenario.name.clone(),
                    key: format!("disturbance[{k}].machine"),
                    value: name.to_string(),
                    reason: format!("no such machine in {}", self.machines.source),
                })
        };
        let phases = plan
            .active
            .iter()
            .map(|set| {
                let n = self.machines.machines.len();
                let (mut pm_step, mut vref_step) = (vec![0.0; n], vec![0.0; n]);
                let mut tripped = vec![false; n];
                let mut ds: Vec<Disturbance> = Vec::new();
                for &k in set {
                    match &scenario.disturbances[k].disturbance {
                        crate::scenario::Disturbance::Network(d) => ds.push(d.clone()),
                        crate::scenario::Disturbance::LoadStep { bus, p, q } => {
                            let i = self.network.bus_index(*bus).expect("validated");
                            let v2 = self.power_flow.vm[i].powi(2);
                            ds.push(Disturbance::Shunt {
                                bus: *bus,
                                y: Complex64::new(*p, -*q) / v2,
                            });
                        }
                        crate::scenario::Disturbance::PmStep { machine, dp } => {
                            pm_step[machine_of(k, machine)?] += dp;
                        }
                        crate::scenario::Disturbance::VrefStep { machine, dv } => {
                            vref_step[machine_of(k, machine)?] += dv;
                        }
                        crate::scenario::Disturbance::GeneratorTrip { machine } => {
                            let m = machine_of(k, machine)?;
                            tripped[m] = true;
                            ds.push(Disturbance::GeneratorTrip {
                                generator: self.gen_index[m],
                            });
                        }
                    }
                }
                for (m, g) in self.gen_index.iter().enumerate() {
                    // A trip given as a network disturbance trips its machine too.
                    if ds.contains(&Disturbance::GeneratorTrip { generator: *g }) {
                        tripped[m] = true;
                    }
                }
                let mut phase = self.phase(&ds, &monitored)?.with_steps(pm_step, vref_step);
                phase.tripped = tripped;
                Ok(phase)
            })
            .collect::<Result<Vec<_>, SimError>>()?;
        let (model, x0) = PlantModel::initialize(
            &self.machines.machines,
            &self.options,
            phases,
            &self.terminal_points(),
        )?;
        Ok((model, x0, plan.switches))
    }
}
