//! The multimachine plant: machines, exciters and the reduced network, with equations
//! generic over the scalar (f64 or dual numbers) and an f64 path with the field limits.
//!
//! State vector (pu on the system base, rad, rad/s): one contiguous block per machine
//! in G-order, `[δ, Δω, (E'_q), (E'_d), (Efd)]` — the machine model's states
//! ([`crate::machine::MachineModel::states`]) followed by the field voltage of its
//! exciter if that exciter is a first-order field ([`crate::device::type2`],
//! [`crate::device::Device::FIRST_ORDER_FIELD`]) on a machine with a field winding; then
//! the states of every other device component ([`crate::device`]: DC1A, SEXS, TGOV1,
//! PSS1A), device by device in G-order. A DC1A's Efd is its own state (`G1.efd`).
//! [`StateLayout`] gives the indices.
//!
//! The plant matches no device kind: each machine's field voltage is its exciter's output
//! and its mechanical power its governor's, through the [`crate::device::Device`] trait
//! (no exciter: the equilibrium's Efd held constant; no governor: Pm0).
//!
//! Right-hand side (f(x) + g(x)·Vc, affine in the control inputs Vc):
//! 1. E'_k = (E'_d + j E'_q)·e^{j(δ − π/2)} for every machine;
//! 2. I = Y_red·E', V_t = M_t·E' (the active [`NetworkPhase`]);
//! 3. I_d + j I_q = I·e^{−j(δ − π/2)}, Pe = E'_d I_d + E'_q I_q, Qe = E'_q I_d − E'_d I_q,
//!    Vt = |V_t|;
//! 4. per machine: the stabilizer's Vs, the exciter's derivatives and output Efd (e.g.
//!    the Type-II: TA dEfd/dt = −Efd + KA (Vref + Vc + Vs − Vt)), the governor's Pm, then the machine's derivatives ([`crate::machine`]) with Efd and
//!    Pm: a governor adds ω0/(2H)·(Pm − Pm0) to dΔω/dt (the machine's own Pm is Pm0).

use num_complex::Complex64;

use crate::device::{
    DeviceData, DeviceInput, DeviceModel, Equilibrium, FirstOrderField, LimitState, Role,
};
use crate::machine::{Machine, MachineKind, MachineModel, RotorFrame, Scalar, Stator};
use crate::network::NetworkPhase;
pub use crate::network::NetworkSolution;
use crate::{MachineData, SimError};

/// Largest |I_model − I_powerflow| [pu] accepted at initialisation.
pub const INIT_CURRENT_TOLERANCE: f64 = 1e-8;
pub use crate::state::INIT_DERIVATIVE_TOLERANCE;

/// Measured quantities of one machine (what a controller reads), pu on the system base.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Measurement {
    /// Rotor angle δ [rad].
    pub delta: f64,
    /// Rotor speed ω [rad/s].
    pub omega: f64,
    /// Speed deviation Δω = ω − ω0 [rad/s].
    pub dw: f64,
    /// q-axis transient EMF E'_q [pu].
    pub e_q_prime: f64,
    /// d-axis transient EMF E'_d [pu].
    pub e_d_prime: f64,
    /// Field voltage Efd [pu] (classical model: the constant |E'|).
    pub efd: f64,
    /// d-axis stator current I_d [pu].
    pub i_d: f64,
    /// q-axis stator current I_q [pu].
    pub i_q: f64,
    /// Electrical power Pe [pu].
    pub p_e: f64,
    /// Reactive power at the internal EMF, Qe = E'_q I_d − E'_d I_q [pu]; the terminal
    /// reactive power is Qe − x'_d·(I_d² + I_q²).
    pub q_e: f64,
    /// Terminal-bus voltage magnitude Vt [pu].
    pub v_t: f64,
}

/// Indices of one machine's states in the plant state vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MachineSlots {
    /// Index of δ (the block starts here).
    pub delta: usize,
    /// Index of Δω.
    pub dw: usize,
    /// Index of E'_q (models with a field winding).
    pub e_q_prime: Option<usize>,
    /// Index of E'_d (two-axis model).
    pub e_d_prime: Option<usize>,
    /// Index of Efd (machines with an exciter).
    pub efd: Option<usize>,
    /// Number of machine-model states (without Efd).
    pub n_machine: usize,
}

/// Workspace of [`PlantModel::terminal_voltage_rates`].
#[derive(Debug, Clone)]
pub struct VtRates {
    dx: Vec<f64>,
    vc: Vec<f64>,
    sol: NetworkSolution<f64>,
    xd: Vec<num_dual::Dual64>,
    sol_d: NetworkSolution<num_dual::Dual64>,
}

impl VtRates {
    /// A workspace for `model`.
    pub fn new(model: &PlantModel) -> Self {
        let (n, m) = (model.n_states(), model.n_machines());
        VtRates {
            dx: vec![0.0; n],
            vc: vec![0.0; m],
            sol: NetworkSolution::new(m),
            xd: vec![num_dual::Dual64::from(0.0); n],
            sol_d: NetworkSolution::new(m),
        }
    }
}

/// A device component attached to a machine, with its place in the state vector and in
/// the vector of device limit modes.
#[derive(Debug, Clone, PartialEq)]
pub struct AttachedDevice {
    /// The machine (G-order index).
    pub machine: usize,
    /// The initialised device.
    pub model: DeviceModel,
    /// Index of its first state in the plant state vector.
    pub offset: usize,
    /// Index of its first limit in the device limit modes.
    pub limits: usize,
}

impl AttachedDevice {
    /// Its states in the plant state vector.
    #[inline]
    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.model.states().len()
    }
    /// Its limit modes in the device limit modes.
    #[inline]
    pub fn limit_range(&self) -> std::ops::Range<usize> {
        self.limits..self.limits + self.model.n_limits()
    }
}

/// Per machine: its devices by role (indices into [`PlantModel::devices`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MachineDevices {
    pub exciter: Option<usize>,
    pub governor: Option<usize>,
    pub stabilizer: Option<usize>,
}

/// Layout of the plant state vector.
#[derive(Debug, Clone, PartialEq)]
pub struct StateLayout {
    /// Per machine, in G-order.
    pub machines: Vec<MachineSlots>,
    names: Vec<String>,
    units: Vec<&'static str>,
}

impl StateLayout {
    /// Number of plant states.
    pub fn len(&self) -> usize {
        self.names.len()
    }
    /// Whether there are no states.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
    /// Name of state k, `G<k>.<state>` (e.g. `G3.e_q_prime`).
    pub fn name(&self, k: usize) -> &str {
        &self.names[k]
    }
    /// Unit of state k.
    pub fn unit(&self, k: usize) -> &'static str {
        self.units[k]
    }
}

/// Model choices for [`PlantModel::initialize`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelOptions {
    /// Machine model of every machine (two-axis machines with T'_qo = 0 are one-axis).
    pub kind: MachineKind,
    /// Synchronous speed ω0 [rad/s].
    pub omega0: f64,
    /// Field-voltage limits [Efd_min, Efd_max] of every exciter [pu].
    pub efd_limits: (f64, f64),
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            kind: MachineKind::TwoAxis,
            omega0: 2.0 * std::f64::consts::PI * 60.0,
            efd_limits: (-5.0, 5.0),
        }
    }
}

impl ModelOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |key: &str, value: String, reason: &str| SimError::InvalidSetting {
            key: key.into(),
            value,
            reason: reason.into(),
        };
        if !(self.omega0.is_finite() && self.omega0 > 0.0) {
            return Err(bad("omega0", self.omega0.to_string(), "must be > 0"));
        }
        let (lo, hi) = self.efd_limits;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(bad(
                "efd_limits",
                format!("[{lo}, {hi}]"),
                "must be two finite numbers with min < max",
            ));
        }
        Ok(())
    }
}

/// The machine's terminal operating point from the power flow (network frame, pu).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalPoint {
    /// Terminal-bus voltage phasor.
    pub v: Complex64,
    /// Complex power delivered by the machine, Pg + j Qg.
    pub s: Complex64,
}

/// The multimachine plant.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantModel {
    omega0: f64,
    machines: Vec<Machine>,
    /// Constant field voltage of machines without exciter (classical: |E'|).
    efd_fixed: Vec<f64>,
    /// Device components, in state order.
    devices: Vec<AttachedDevice>,
    /// Per machine: its devices by role.
    machine_devices: Vec<MachineDevices>,
    /// Per machine: mechanical power at the operating point Pm0 [pu].
    p_m0: Vec<f64>,
    /// All device limits free (for the scalar-generic path).
    free_modes: Vec<LimitState>,
    layout: StateLayout,
    phases: Vec<NetworkPhase>,
    active: usize,
    h_total: f64,
}

impl PlantModel {
    /// Build the plant and its initial equilibrium.
    ///
    /// `phases[0]` is the pre-disturbance network, `op[k]` machine k's power-flow terminal
    /// point. Per machine (NOTES "Initialisation"): I = conj(S/V); δ = arg(V + j x_q I);
    /// E' = V + j x'_d I rotated into dq. The reduced network must reproduce every I to
    /// [`INIT_CURRENT_TOLERANCE`]; then, with the model's own currents, Pm = Pe,
    /// Efd = E'_q + (x_d − x'_d) I_d, Vref = Vt + Efd/KA. An Efd outside the limits, or
    /// any |dx/dt| above [`INIT_DERIVATIVE_TOLERANCE`], is an error.
    pub fn initialize(
        data: &[MachineData],
        options: &ModelOptions,
        phases: Vec<NetworkPhase>,
        op: &[TerminalPoint],
    ) -> Result<(PlantModel, Vec<f64>), SimError> {
        options.validate()?;
        let n = data.len();
        if op.len() != n {
            return Err(SimError::Dimension {
                what: "terminal operating points".into(),
                expected: n,
                got: op.len(),
            });
        }
        if phases.is_empty() {
            return Err(SimError::Dimension {
                what: "network phases".into(),
                expected: 1,
                got: 0,
            });
        }
        for p in &phases {
            if p.n_machines() != n {
                return Err(SimError::Dimension {
                    what: "machines in a network phase".into(),
                    expected: n,
                    got: p.n_machines(),
                });
            }
        }
        let machines: Vec<Machine> = data
            .iter()
            .map(|d| Machine::new(d.clone(), d.model.unwrap_or(options.kind)))
            .collect();
        // The machine models' states first (the devices are laid out once initialised,
        // below): the network solution of the operating point needs only these.
        let mut slots = Vec::with_capacity(n);
        let mut base = 0;
        for m in &machines {
            let kinds = m.states();
            let find = |name: &str| kinds.iter().position(|s| s.name == name).map(|k| base + k);
            slots.push(MachineSlots {
                delta: base,
                dw: base + 1,
                e_q_prime: find("e_q_prime"),
                e_d_prime: find("e_d_prime"),
                efd: None,
                n_machine: kinds.len(),
            });
            base += kinds.len();
        }
        let layout = StateLayout {
            machines: slots,
            names: Vec::new(),
            units: Vec::new(),
        };
        let mut model = PlantModel {
            omega0: options.omega0,
            h_total: data.iter().map(|d| d.h).sum(),
            machines,
            efd_fixed: vec![0.0; n],
            devices: Vec::new(),
            machine_devices: vec![MachineDevices::default(); n],
            p_m0: vec![0.0; n],
            free_modes: Vec::new(),
            layout,
            phases,
            active: 0,
        };

        // Rotor placement from the power flow.
        let mut xm = vec![0.0; base];
        let mut i_pf = Vec::with_capacity(n);
        for (k, p) in op.iter().enumerate() {
            let i = (p.s / p.v).conj();
            i_pf.push(i);
            let m = &mut model.machines[k];
            let rotor = RotorFrame::place(p.v, i, m.x_q_init(), m.source_reactance());
            let s = model.layout.machines[k];
            m.initialize(&rotor, &mut xm[s.delta..s.delta + s.n_machine]);
            if m.kind() == MachineKind::Classical {
                model.efd_fixed[k] = rotor.e_d.hypot(rotor.e_q);
            }
        }
        // Consistency of the reduced network with the power flow.
        let mut sol = NetworkSolution::<f64>::new(n);
        model.solve_network(&xm, &mut sol);
        for k in 0..n {
            let mismatch = (Complex64::new(sol.i_re[k], sol.i_im[k]) - i_pf[k]).norm();
            if mismatch.is_nan() || mismatch > INIT_CURRENT_TOLERANCE {
                return Err(SimError::InitialCurrentMismatch {
                    machine: data[k].name.clone(),
                    mismatch,
                    limit: INIT_CURRENT_TOLERANCE,
                });
            }
        }
        // Operating-point constants from the model's own network solution; every device
        // initialised at its machine's equilibrium.
        let mut initialised = Vec::with_capacity(n);
        for k in 0..n {
            let s = model.layout.machines[k];
            model.machines[k].set_mechanical_power(sol.p_e[k]);
            model.p_m0[k] = sol.p_e[k];
            let efd0 = model.machines[k]
                .equilibrium_field_voltage(&xm[s.delta..s.delta + s.n_machine], sol.i_d[k]);
            if let Some(efd0) = efd0 {
                model.efd_fixed[k] = efd0;
            }
            let eq = Equilibrium {
                efd: efd0.unwrap_or(0.0),
                v_t: sol.v_t[k],
                p_m: sol.p_e[k],
                omega0: options.omega0,
                efd_limits: options.efd_limits,
            };
            initialised.push(model.initialize_devices(k, efd0.is_some(), &eq)?);
        }
        model.lay_out(&xm, initialised)
    }

    /// The states of every machine block — the machine model's, then those of an exciter
    /// that is a first-order field ([`crate::device::Device::FIRST_ORDER_FIELD`]) — then
    /// every other device, machine by machine in data order; the initial state from the
    /// machine states `xm` and each device's own. Checks the equilibrium.
    fn lay_out(
        mut self,
        xm: &[f64],
        initialised: Vec<Vec<(bool, DeviceModel, Vec<f64>)>>,
    ) -> Result<(PlantModel, Vec<f64>), SimError> {
        let n = self.machines.len();
        let mut x = Vec::with_capacity(xm.len());
        let mut later = Vec::new();
        for (k, devices) in initialised.into_iter().enumerate() {
            let old = self.layout.machines[k];
            let base = x.len();
            let shift = |i: usize| i - old.delta + base;
            let m = &self.machines[k];
            for st in m.states() {
                self.layout
                    .names
                    .push(format!("{}.{}", m.data().name, st.name));
                self.layout.units.push(st.unit);
            }
            x.extend_from_slice(&xm[old.delta..old.delta + old.n_machine]);
            self.layout.machines[k] = MachineSlots {
                delta: base,
                dw: shift(old.dw),
                e_q_prime: old.e_q_prime.map(shift),
                e_d_prime: old.e_d_prime.map(shift),
                efd: None,
                n_machine: old.n_machine,
            };
            for (in_block, model, x0) in devices {
                if in_block {
                    self.attach(k, model, &x0, &mut x)?;
                } else {
                    later.push((k, model, x0));
                }
            }
        }
        for (k, model, x0) in later {
            self.attach(k, model, &x0, &mut x)?;
        }
        self.free_modes = vec![LimitState::Free; self.n_device_limits()];
        // Every derivative must vanish.
        let vc = vec![0.0; n];
        let mut dx = vec![0.0; x.len()];
        let mut sol = NetworkSolution::<f64>::new(n);
        self.solve_network(&x, &mut sol);
        self.derivatives(&x, &sol, &vc, &mut dx);
        if let Some((k, d)) = dx
            .iter()
            .enumerate()
            .map(|(k, d)| (k, d.abs()))
            .find(|(_, d)| d.is_nan() || *d >= INIT_DERIVATIVE_TOLERANCE)
        {
            return Err(SimError::NotAnEquilibrium {
                state: self.layout.name(k).to_string(),
                derivative: d,
                limit: INIT_DERIVATIVE_TOLERANCE,
                cause: self.equilibrium_cause(k),
            });
        }
        Ok((self, x))
    }

    /// Initialise machine k's devices at `eq`: per device, whether its states go in the
    /// machine's block, the device and its initial states. At most one device per role;
    /// an exciter needs a machine model with a field winding (one without keeps its EMF
    /// constant and leaves out a first-order field exciter: its data describe the
    /// exciter of the models with a field winding).
    fn initialize_devices(
        &self,
        k: usize,
        field_winding: bool,
        eq: &Equilibrium,
    ) -> Result<Vec<(bool, DeviceModel, Vec<f64>)>, SimError> {
        let data = self.machines[k].data();
        let refuse = |device: &DeviceData, reason: String| SimError::DeviceInit {
            machine: data.name.clone(),
            device: device.name().into(),
            reason,
        };
        let mut out: Vec<(bool, DeviceModel, Vec<f64>)> = Vec::new();
        for d in &data.devices {
            if let Some((_, other, _)) = out.iter().find(|(_, o, _)| o.role() == d.role()) {
                return Err(refuse(
                    d,
                    format!(
                        "the machine already has {} {} ({}); one {} per machine",
                        if d.role() == Role::Exciter { "an" } else { "a" },
                        d.role().as_str(),
                        other.name(),
                        d.role().as_str()
                    ),
                ));
            }
            if d.role() == Role::Exciter && !field_winding {
                if d.first_order_field() {
                    continue;
                }
                return Err(refuse(
                    d,
                    format!(
                        "the {} machine model has no field winding for an exciter",
                        self.machines[k].kind().as_str()
                    ),
                ));
            }
            let (model, x0) = d.initialize(&data.name, eq)?;
            let in_block = d.role() == Role::Exciter && d.first_order_field();
            out.push((in_block, model, x0));
        }
        Ok(out)
    }

    /// Append an initialised device of machine k to the layout, its states to x.
    fn attach(
        &mut self,
        k: usize,
        model: DeviceModel,
        x0: &[f64],
        x: &mut Vec<f64>,
    ) -> Result<(), SimError> {
        let machine = self.machines[k].data().name.clone();
        let refuse = |reason: String| SimError::DeviceInit {
            machine: machine.clone(),
            device: model.name().into(),
            reason,
        };
        let offset = x.len();
        for st in model.states() {
            let name = format!("{machine}.{}", st.name);
            if self.layout.names.contains(&name) {
                return Err(refuse(format!("state `{name}` is defined twice")));
            }
            self.layout.names.push(name);
            self.layout.units.push(st.unit);
        }
        x.extend_from_slice(x0);
        let limits = self.n_device_limits();
        if model.role() == Role::Exciter {
            // The machine's field voltage is the exciter's output state.
            let Some(i) = model.field_state() else {
                return Err(refuse(
                    "an exciter device must keep its field voltage as a state \
                     (Device::field_state)"
                        .into(),
                ));
            };
            self.layout.machines[k].efd = Some(offset + i);
        }
        let index = self.devices.len();
        let slot = match model.role() {
            Role::Exciter => &mut self.machine_devices[k].exciter,
            Role::Governor => &mut self.machine_devices[k].governor,
            Role::Stabilizer => &mut self.machine_devices[k].stabilizer,
        };
        *slot = Some(index);
        self.devices.push(AttachedDevice {
            machine: k,
            model,
            offset,
            limits,
        });
        Ok(())
    }

    /// The device components, in state order.
    pub fn devices(&self) -> &[AttachedDevice] {
        &self.devices
    }
    /// Machine k's devices by role.
    pub fn machine_devices(&self, k: usize) -> MachineDevices {
        self.machine_devices[k]
    }
    /// Number of device limits (the length of the device limit modes).
    pub fn n_device_limits(&self) -> usize {
        self.devices
            .last()
            .map_or(0, |d| d.limits + d.model.n_limits())
    }
    /// Mechanical power of machine k at the operating point Pm0 [pu].
    pub fn p_m0(&self, k: usize) -> f64 {
        self.p_m0[k]
    }

    /// The inputs machine k's devices read, with stabilizer signal `v_s`.
    #[inline]
    fn device_input<T: Scalar>(
        &self,
        k: usize,
        x: &[T],
        sol: &NetworkSolution<T>,
        v_s: T,
    ) -> DeviceInput<T> {
        DeviceInput {
            v_t: sol.v_t[k],
            dw: x[self.layout.machines[k].dw],
            p_e: sol.p_e[k],
            v_s,
            dv_t: T::from(0.0),
        }
    }

    /// Stabilizer signal Vs of machine k [pu] (0 without a stabilizer) in the device
    /// limit modes `dev_modes`.
    #[inline]
    pub fn stabilizer_signal<T: Scalar>(
        &self,
        k: usize,
        x: &[T],
        sol: &NetworkSolution<T>,
        dev_modes: &[LimitState],
    ) -> T {
        match self.machine_devices[k].stabilizer {
            Some(i) => {
                let d = &self.devices[i];
                let input = self.device_input(k, x, sol, T::from(0.0));
                d.model
                    .output(&x[d.range()], &input, &dev_modes[d.limit_range()])
            }
            None => T::from(0.0),
        }
    }

    /// The signals of device limit `j` at x (for guards and switchings): the device it
    /// belongs to, its limit index within the device, and the limiter.
    /// `dv_t[k]` is machine k's dVt/dt ([`Self::terminal_voltage_rates`]; only limits
    /// whose bounds move with Vt read it); `vc` the control inputs (an exciter's
    /// summing junction takes machine k's).
    pub fn device_limiter(
        &self,
        j: usize,
        x: &[f64],
        sol: &NetworkSolution<f64>,
        dev_modes: &[LimitState],
        dv_t: &[f64],
        vc: &[f64],
    ) -> (usize, crate::device::Limiter) {
        let i = self
            .devices
            .partition_point(|d| d.limits + d.model.n_limits() <= j);
        let d = &self.devices[i];
        let k = d.machine;
        let v_s = if d.model.role() == Role::Exciter {
            self.stabilizer_signal(k, x, sol, dev_modes) + vc[k] + self.phase().vref_step[k]
        } else {
            0.0
        };
        let input = DeviceInput {
            dv_t: dv_t[k],
            ..self.device_input(k, x, sol, v_s)
        };
        let lim = d.model.limiter(
            j - d.limits,
            &x[d.range()],
            &input,
            &dev_modes[d.limit_range()],
        );
        (i, lim)
    }

    /// Whether any device limit has a bound that moves with the terminal voltage (then
    /// its guards need [`Self::terminal_voltage_rates`]).
    pub fn has_moving_bounds(&self) -> bool {
        self.devices.iter().any(|d| d.model.moving_bounds())
    }

    /// dVt/dt of every machine at x [pu/s]: the directional derivative of |V_t| along
    /// the state's rate, by one dual-number network solution. Vt depends on δ, E'_q and
    /// E'_d only, whose rates do not depend on Vc or on any limit mode, so the drift with
    /// Vc = 0 and free limits gives it exactly. Allocation-free with `ws`.
    pub fn terminal_voltage_rates(&self, x: &[f64], ws: &mut VtRates, out: &mut [f64]) {
        self.solve_network(x, &mut ws.sol);
        self.derivatives(x, &ws.sol, &ws.vc, &mut ws.dx);
        if !self.phase().is_linear() {
            // The algebraic network with voltage-dependent loads (f64 only): central
            // differences along the rate, h = 1e-6 s of it (error O(h²)).
            let h = 1e-6;
            let xs: Vec<f64> = x.iter().zip(&ws.dx).map(|(a, d)| a + h * d).collect();
            self.solve_network(&xs, &mut ws.sol);
            let plus: Vec<f64> = ws.sol.v_t.clone();
            let xs: Vec<f64> = x.iter().zip(&ws.dx).map(|(a, d)| a - h * d).collect();
            self.solve_network(&xs, &mut ws.sol);
            for (k, o) in out.iter_mut().enumerate() {
                *o = (plus[k] - ws.sol.v_t[k]) / (2.0 * h);
            }
            return;
        }
        for (i, xd) in ws.xd.iter_mut().enumerate() {
            *xd = num_dual::Dual64::new(x[i], ws.dx[i]);
        }
        self.solve_network(&ws.xd, &mut ws.sol_d);
        for (k, o) in out.iter_mut().enumerate() {
            *o = ws.sol_d.v_t[k].eps;
        }
    }

    /// What in the data may keep state k from its equilibrium, for the message of
    /// [`SimError::NotAnEquilibrium`]: the note of the device that holds state k
    /// ([`crate::device::Device::equilibrium_note`]), or nothing.
    pub(crate) fn equilibrium_cause(&self, k: usize) -> String {
        self.devices
            .iter()
            .find(|d| d.range().contains(&k))
            .and_then(|d| {
                d.model
                    .equilibrium_note(&self.machines[d.machine].data().name)
            })
            .unwrap_or_default()
    }

    /// Whether the plant equations can be differentiated through dual numbers: every
    /// phase linear in the EMFs (false for the algebraic formulation with
    /// voltage-dependent loads, which is solved on f64 only).
    pub fn differentiable(&self) -> bool {
        self.phases.iter().all(|p| p.is_linear())
    }

    /// An error naming `what` (a computation by automatic differentiation) if the plant
    /// is not [`Self::differentiable`].
    pub fn require_differentiable(&self, what: &str) -> Result<(), SimError> {
        if self.differentiable() {
            return Ok(());
        }
        Err(SimError::InvalidSetting {
            key: "loads".into(),
            value: "voltage-dependent loads on the algebraic network".into(),
            reason: format!(
                "{what} need the plant differentiated through dual numbers, and the \
                 algebraic network with voltage-dependent loads is solved on f64 only (no \
                 implicit differentiation of the network solution yet); use constant-impedance \
                 loads (kp = kq = 2) or the paper's Lie derivatives (lie = \"paper\")"
            ),
        })
    }

    /// Synchronous speed ω0 [rad/s].
    pub fn omega0(&self) -> f64 {
        self.omega0
    }
    /// Number of machines.
    pub fn n_machines(&self) -> usize {
        self.machines.len()
    }
    /// Number of plant states.
    pub fn n_states(&self) -> usize {
        self.layout.len()
    }
    /// The state layout.
    pub fn layout(&self) -> &StateLayout {
        &self.layout
    }
    /// Machine k (G-order).
    pub fn machine(&self, k: usize) -> &Machine {
        &self.machines[k]
    }
    /// Index of a machine by name.
    pub fn machine_index(&self, name: &str) -> Option<usize> {
        self.machines.iter().position(|m| m.data().name == name)
    }
    /// Machine names in G-order.
    pub fn machine_names(&self) -> Vec<String> {
        self.machines
            .iter()
            .map(|m| m.data().name.clone())
            .collect()
    }
    /// The constants of machine k's exciter if it is a first-order field exciter
    /// ([`crate::device::Device::first_order_field`]; None: no exciter, or another one).
    pub fn first_order_field(&self, k: usize) -> Option<&FirstOrderField> {
        let i = self.machine_devices[k].exciter?;
        self.devices[i].model.first_order_field()
    }

    /// [`Self::first_order_field`] of machine k, or an error for `who` (a control law)
    /// saying why machine k cannot be controlled through it: no exciter, or an exciter
    /// (named) that is not a first-order field exciter.
    pub fn require_first_order_field(
        &self,
        k: usize,
        who: &str,
    ) -> Result<&FirstOrderField, SimError> {
        if let Some(f) = self.first_order_field(k) {
            return Ok(f);
        }
        let name = &self.machines[k].data().name;
        let message = match self.machine_devices[k].exciter {
            None => format!("machine {name} has no exciter: Vc cannot act on it"),
            Some(i) => format!(
                "machine {name}'s exciter is a {}, not a first-order field exciter \
                 TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt): the FBL chain (relative degree 3) \
                 needs that equation (give the machine a TYPE2 exciter: the machine table's \
                 KA, TA_s with exciter = type2, or FO1 in a controls table)",
                self.devices[i].model.name()
            ),
        };
        Err(SimError::Controller {
            controller: who.into(),
            message,
        })
    }

    /// Index in the device limit modes of machine k's field limit (the limit of its
    /// exciter that holds Efd itself, [`crate::device::Device::field_limit`]).
    pub fn field_limit(&self, k: usize) -> Option<usize> {
        let d = &self.devices[self.machine_devices[k].exciter?];
        d.model.field_limit().map(|j| d.limits + j)
    }
    /// Field voltage of machine k at state x.
    #[inline]
    pub fn efd<T: Scalar>(&self, k: usize, x: &[T]) -> T {
        match self.layout.machines[k].efd {
            Some(i) => x[i],
            None => T::from(self.efd_fixed[k]),
        }
    }
    /// All network phases (index 0: pre-disturbance).
    pub fn phases(&self) -> &[NetworkPhase] {
        &self.phases
    }
    /// The active phase's index.
    pub fn active_phase(&self) -> usize {
        self.active
    }
    /// The active network phase.
    pub fn phase(&self) -> &NetworkPhase {
        &self.phases[self.active]
    }
    /// Switch the active network phase (the simulator does this at events).
    pub fn set_active_phase(&mut self, k: usize) {
        assert!(k < self.phases.len(), "no network phase {k}");
        self.active = k;
    }
    /// Total inertia Σ H [s].
    pub fn h_total(&self) -> f64 {
        self.h_total
    }

    /// Centre-of-inertia angle δ_COI = Σ H_k δ_k / Σ H_k [rad] of the machines in service
    /// in the active phase.
    pub fn coi_angle(&self, x: &[f64]) -> f64 {
        let tripped = &self.phase().tripped;
        crate::metrics::coi(
            self.machines
                .iter()
                .zip(&self.layout.machines)
                .zip(tripped)
                .filter(|(_, out)| !**out)
                .map(|((m, s), _)| (m.data().h, x[s.delta])),
        )
    }

    /// Network solution at state x (scalar-generic, allocation-free).
    #[inline]
    pub fn solve_network<T: Scalar>(&self, x: &[T], sol: &mut NetworkSolution<T>) {
        for (k, (m, s)) in self.machines.iter().zip(&self.layout.machines).enumerate() {
            let (e_d, e_q) = m.emf(&x[s.delta..s.delta + s.n_machine]);
            let (sn, cs) = x[s.delta].sin_cos();
            sol.sin_delta[k] = sn;
            sol.cos_delta[k] = cs;
            sol.e_d[k] = e_d;
            sol.e_q[k] = e_q;
            sol.e_re[k] = e_d * sn + e_q * cs;
            sol.e_im[k] = e_q * sn - e_d * cs;
        }
        self.phases[self.active].solve(sol);
        for k in 0..self.machines.len() {
            let (sn, cs) = (sol.sin_delta[k], sol.cos_delta[k]);
            let (ir, ii) = (sol.i_re[k], sol.i_im[k]);
            let i_d = ir * sn - ii * cs;
            let i_q = ir * cs + ii * sn;
            sol.i_d[k] = i_d;
            sol.i_q[k] = i_q;
            sol.p_e[k] = sol.e_q[k] * i_q + sol.e_d[k] * i_d;
            sol.q_e[k] = sol.e_q[k] * i_d - sol.e_d[k] * i_q;
            let (vr, vi) = (sol.v_re[k], sol.v_im[k]);
            // |V| is not differentiable at V = 0 (a bolted fault at the terminal bus, where
            // V ≡ 0 in that phase): take the derivative 0 there instead of sqrt's 0/0.
            let v2 = vr * vr + vi * vi;
            sol.v_t[k] = if num_dual::DualStruct::re(&v2) > 0.0 {
                v2.sqrt()
            } else {
                T::from(0.0)
            };
        }
    }

    /// Derivatives without field limits and with every device limit free, given the
    /// network solution `sol` at `x` and the control inputs `vc` (one per machine;
    /// ignored without exciter).
    #[inline]
    pub fn derivatives<T: Scalar>(
        &self,
        x: &[T],
        sol: &NetworkSolution<T>,
        vc: &[T],
        dx: &mut [T],
    ) {
        self.derivatives_in(x, sol, vc, &self.free_modes, dx);
    }

    /// [`Self::derivatives`] with the device limits (the first-order exciters' field
    /// limits among them) in the modes `dev_modes`.
    #[inline]
    pub fn derivatives_in<T: Scalar>(
        &self,
        x: &[T],
        sol: &NetworkSolution<T>,
        vc: &[T],
        dev_modes: &[LimitState],
        dx: &mut [T],
    ) {
        let phase = self.phase();
        for (k, (m, s)) in self.machines.iter().zip(&self.layout.machines).enumerate() {
            let md = self.machine_devices[k];
            if phase.tripped[k] {
                // Disconnected: its states are frozen where the trip found them.
                let block = s.delta..s.delta + s.n_machine;
                dx[block].iter_mut().for_each(|d| *d = T::from(0.0));
                for i in [md.exciter, md.governor, md.stabilizer]
                    .into_iter()
                    .flatten()
                {
                    let r = self.devices[i].range();
                    dx[r].iter_mut().for_each(|d| *d = T::from(0.0));
                }
                continue;
            }
            // The exciter's summing junction: Vs, and the phase's Vref step.
            let v_s = self.stabilizer_signal(k, x, sol, dev_modes) + phase.vref_step[k];
            if let Some(i) = md.stabilizer {
                let d = &self.devices[i];
                let input = self.device_input(k, x, sol, T::from(0.0));
                let r = d.range();
                d.model.derivatives(
                    &x[r.clone()],
                    &input,
                    &dev_modes[d.limit_range()],
                    &mut dx[r],
                );
            }
            // An exciter device: the controller's Vc enters its summing junction with
            // the stabilizer's Vs, and the machine takes Efd from its output.
            let efd = match md.exciter {
                Some(i) => {
                    let d = &self.devices[i];
                    let input = self.device_input(k, x, sol, v_s + vc[k]);
                    let r = d.range();
                    let modes = &dev_modes[d.limit_range()];
                    d.model
                        .derivatives(&x[r.clone()], &input, modes, &mut dx[r.clone()]);
                    d.model.output(&x[r], &input, modes)
                }
                None => self.efd(k, x),
            };
            let st = Stator {
                i_d: sol.i_d[k],
                i_q: sol.i_q[k],
                p_e: sol.p_e[k],
            };
            let r = s.delta..s.delta + s.n_machine;
            m.derivatives(&x[r.clone()], &st, efd, self.omega0, &mut dx[r]);
            if phase.pm_step[k] != 0.0 {
                dx[s.dw] += T::from(phase.pm_step[k] * 0.5 * self.omega0 / m.data().h);
            }
            if let Some(i) = md.governor {
                let d = &self.devices[i];
                let input = self.device_input(k, x, sol, T::from(0.0));
                let r = d.range();
                let modes = &dev_modes[d.limit_range()];
                let p_m = d.model.output(&x[r.clone()], &input, modes);
                d.model
                    .derivatives(&x[r.clone()], &input, modes, &mut dx[r]);
                let h = m.data().h;
                dx[s.dw] += (p_m - self.p_m0[k]) * (0.5 * self.omega0 / h);
            }
        }
    }

    /// The plant right-hand side dx/dt = f(x) + g(x)·Vc without field limits, for any
    /// scalar (e.g. `num_dual::Dual64` for Lie derivatives). Allocates a workspace; use
    /// [`Self::rhs_generic_with`] in loops.
    pub fn rhs_generic<T: Scalar>(&self, x: &[T], vc: &[T], dx: &mut [T]) {
        let mut sol = NetworkSolution::new(self.machines.len());
        self.rhs_generic_with(x, vc, dx, &mut sol);
    }

    /// [`Self::rhs_generic`] with a caller-provided workspace (allocation-free).
    #[inline]
    pub fn rhs_generic_with<T: Scalar>(
        &self,
        x: &[T],
        vc: &[T],
        dx: &mut [T],
        sol: &mut NetworkSolution<T>,
    ) {
        self.solve_network(x, sol);
        self.derivatives(x, sol, vc, dx);
    }

    /// Measured quantities of every machine from a network solution at x.
    pub fn measure(&self, x: &[f64], sol: &NetworkSolution<f64>, out: &mut [Measurement]) {
        for (k, s) in self.layout.machines.iter().enumerate() {
            let dw = x[s.dw];
            out[k] = Measurement {
                delta: x[s.delta],
                omega: self.omega0 + dw,
                dw,
                e_q_prime: sol.e_q[k],
                e_d_prime: sol.e_d[k],
                efd: self.efd(k, x),
                i_d: sol.i_d[k],
                i_q: sol.i_q[k],
                p_e: sol.p_e[k],
                q_e: sol.q_e[k],
                v_t: sol.v_t[k],
            };
        }
    }
}
