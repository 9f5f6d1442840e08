//! Two-axis machine model (Sauer & Pai §6.1, with x'_q := x'_d and Rs = 0).
//!
//! States `[δ, Δω, E'_q, E'_d]`:
//! - dδ/dt = Δω,  dΔω/dt = [−D Δω + ω0 (Pm − Pe)] / (2H);
//! - T'_do dE'_q/dt = −E'_q − (x_d − x'_d) I_d + Efd;
//! - T'_qo dE'_d/dt = −E'_d + (x_q − x'_q) I_q  with x'_q := x'_d;
//! - Pe = E'_q I_q + E'_d I_d (Qe = E'_q I_d − E'_d I_q at the internal EMF).
//!
//! Initialisation: δ = arg(V + j x_q I) places the q axis so that E'_d = (x_q − x'_d) I_q
//! holds at the power-flow point, i.e. dE'_d/dt = 0.

use super::{
    DELTA, DW, E_D_PRIME, E_Q_PRIME, MachineFamily, MachineKind, MachineModel, RotorFrame, Scalar,
    StateDef, Stator, swing,
};
use super::{MachineData, MachineParam, data};

const STATES: [StateDef; 4] = [DELTA, DW, E_Q_PRIME, E_D_PRIME];

/// x_q: places the q axis (δ = arg(V + j x_q I)) and drives E'_d.
const X_Q: MachineParam = MachineParam {
    column: "xq",
    unit: "pu",
    range: data::X_RANGE,
    zero: false,
    default: None,
    doc: "the synchronous reactance x_q",
    get: |m| m.x_q,
    set: |m, v| m.x_q = v,
};
/// x'_q as tabulated (the model takes x'_q := x'_d: read, checked, not used).
const X_Q_PRIME: MachineParam = MachineParam {
    column: "xq_p",
    unit: "pu",
    range: data::X_RANGE,
    zero: false,
    default: None,
    doc: "the transient reactance x'_q (tabulated; the models take x'_q := x'_d)",
    get: |m| m.x_q_prime,
    set: |m, v| m.x_q_prime = v,
};
/// T'_qo: 0 is a machine without a q-axis circuit (then one-axis, [`super::Machine::new`]).
const T_QO_PRIME: MachineParam = MachineParam {
    column: "Tqo_p_s",
    unit: "s",
    range: data::T_RANGE,
    zero: true,
    default: Some(0.0),
    doc: "the time constant T'_qo (0: no q-axis circuit)",
    get: |m| m.t_qo_prime,
    set: |m, v| m.t_qo_prime = v,
};

/// Two-axis machine.
#[derive(Debug, Clone, PartialEq)]
pub struct TwoAxis {
    data: MachineData,
    pm: f64,
}

impl MachineFamily for TwoAxis {
    const NAME: &'static str = "two-axis";
    const DOC: &'static str = "Two-axis model; states δ, Δω, E'_q, E'_d (x'_q := x'_d).";
    const PARAMS: &'static [MachineParam] = &[
        data::X_D,
        data::X_D_PRIME,
        X_Q,
        X_Q_PRIME,
        data::T_DO_PRIME,
        T_QO_PRIME,
    ];
    /// x'_d ≤ x_d, and x_q ≥ x'_q := x'_d when the q-axis circuit is there (T'_qo > 0).
    fn check(data: &MachineData) -> Result<(), (&'static str, String)> {
        data::check_transient_d(data)?;
        if data.t_qo_prime > 0.0 && data.x_d_prime > data.x_q {
            return Err((
                "xq",
                format!(
                    "x_q must be ≥ x'_q := x'_d = {} for a two-axis machine",
                    data.x_d_prime
                ),
            ));
        }
        Ok(())
    }
    fn new(data: MachineData) -> Self {
        TwoAxis { data, pm: 0.0 }
    }
}

impl MachineModel for TwoAxis {
    fn data(&self) -> &MachineData {
        &self.data
    }
    fn kind(&self) -> MachineKind {
        MachineKind::TwoAxis
    }
    fn states(&self) -> &'static [StateDef] {
        &STATES
    }
    fn has_field_winding(&self) -> bool {
        true
    }
    fn source_reactance(&self) -> f64 {
        self.data.x_d_prime
    }
    fn x_q_init(&self) -> f64 {
        self.data.x_q
    }
    fn initialize(&mut self, rotor: &RotorFrame, x: &mut [f64]) {
        x[0] = rotor.delta;
        x[1] = 0.0;
        x[2] = rotor.e_q;
        x[3] = rotor.e_d;
    }
    fn equilibrium_field_voltage(&self, x: &[f64], i_d: f64) -> Option<f64> {
        Some(x[2] + (self.data.x_d - self.data.x_d_prime) * i_d)
    }
    fn mechanical_power(&self) -> f64 {
        self.pm
    }
    fn set_mechanical_power(&mut self, pm: f64) {
        self.pm = pm;
    }
    #[inline]
    fn emf<T: Scalar>(&self, x: &[T]) -> (T, T) {
        (x[3], x[2])
    }
    #[inline]
    fn derivatives<T: Scalar>(&self, x: &[T], st: &Stator<T>, efd: T, omega0: f64, dx: &mut [T]) {
        let m = &self.data;
        swing(m, self.pm, x, st.p_e, omega0, dx);
        dx[2] = (efd - x[2] - st.i_d * (m.x_d - m.x_d_prime)) * (1.0 / m.t_do_prime);
        dx[3] = (st.i_q * (m.x_q - m.x_d_prime) - x[3]) * (1.0 / m.t_qo_prime);
    }
}
