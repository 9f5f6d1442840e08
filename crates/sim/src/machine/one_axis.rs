//! One-axis (flux-decay) machine model: the two-axis model without a q-axis transient
//! circuit (T'_qo = 0), Sauer & Pai §6.1.
//!
//! States `[δ, Δω, E'_q]`, E'_d ≡ 0:
//! - dδ/dt = Δω,  dΔω/dt = [−D Δω + ω0 (Pm − Pe)] / (2H);
//! - T'_do dE'_q/dt = −E'_q − (x_d − x'_d) I_d + Efd;  Pe = E'_q I_q.
//!
//! q-axis reactance: with E'_d ≡ 0 the stator gives V_d = x'_d I_q, so the q axis is
//! placed with x_q := x'_d (δ = arg(V + j x'_d I)); then E' = V + j x'_d I lies on the
//! q axis exactly and the initialisation is exact (NOTES "One-axis machines"). The
//! tabulated x_q is not used by this model.

use super::{
    DELTA, DW, E_Q_PRIME, MachineFamily, MachineKind, MachineModel, RotorFrame, Scalar, StateDef,
    Stator, swing,
};
use super::{MachineData, MachineParam, data};

const STATES: [StateDef; 3] = [DELTA, DW, E_Q_PRIME];

/// One-axis machine.
#[derive(Debug, Clone, PartialEq)]
pub struct OneAxis {
    data: MachineData,
    pm: f64,
}

impl MachineFamily for OneAxis {
    const NAME: &'static str = "one-axis";
    const DOC: &'static str = "One-axis (flux-decay) model; states δ, Δω, E'_q; E'_d ≡ 0.";
    const PARAMS: &'static [MachineParam] = &[data::X_D, data::X_D_PRIME, data::T_DO_PRIME];
    /// x'_d ≤ x_d.
    fn check(data: &MachineData) -> Result<(), (&'static str, String)> {
        data::check_transient_d(data)
    }
    fn new(data: MachineData) -> Self {
        OneAxis { data, pm: 0.0 }
    }
}

impl MachineModel for OneAxis {
    fn data(&self) -> &MachineData {
        &self.data
    }
    fn kind(&self) -> MachineKind {
        MachineKind::OneAxis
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
        self.data.x_d_prime
    }
    fn initialize(&mut self, rotor: &RotorFrame, x: &mut [f64]) {
        x[0] = rotor.delta;
        x[1] = 0.0;
        x[2] = rotor.e_q;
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
        (T::from(0.0), x[2])
    }
    #[inline]
    fn derivatives<T: Scalar>(&self, x: &[T], st: &Stator<T>, efd: T, omega0: f64, dx: &mut [T]) {
        let m = &self.data;
        swing(m, self.pm, x, st.p_e, omega0, dx);
        dx[2] = (efd - x[2] - st.i_d * (m.x_d - m.x_d_prime)) * (1.0 / m.t_do_prime);
    }
}
