//! Classical machine model: a constant EMF |E'| behind x'_d (no field dynamics, no
//! exciter), for cross-checks with other tools and closed-form results.
//!
//! States `[δ, Δω]`: dδ/dt = Δω, dΔω/dt = [−D Δω + ω0 (Pm − Pe)] / (2H), Pe = E'_q I_q.
//! δ is the angle of the internal EMF E' = V + j x'_d I (the q axis is placed with
//! x_q := x'_d), so E'_d = 0 and E'_q = |E'| are constants of the run.

use super::{
    DELTA, DW, MachineFamily, MachineKind, MachineModel, RotorFrame, Scalar, StateDef, Stator,
    swing,
};
use super::{MachineData, MachineParam, data};

const STATES: [StateDef; 2] = [DELTA, DW];

/// Classical machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Classical {
    data: MachineData,
    pm: f64,
    e_d: f64,
    e_q: f64,
}

impl MachineFamily for Classical {
    const NAME: &'static str = "classical";
    const DOC: &'static str = "Constant EMF behind x'_d; states δ, Δω; no exciter.";
    const PARAMS: &'static [MachineParam] = &[data::X_D_PRIME];
    fn new(data: MachineData) -> Self {
        Classical {
            data,
            pm: 0.0,
            e_d: 0.0,
            e_q: 0.0,
        }
    }
}

impl Classical {
    /// The constant EMF magnitude |E'| [pu].
    pub fn emf_magnitude(&self) -> f64 {
        self.e_d.hypot(self.e_q)
    }
}

impl MachineModel for Classical {
    fn data(&self) -> &MachineData {
        &self.data
    }
    fn kind(&self) -> MachineKind {
        MachineKind::Classical
    }
    fn states(&self) -> &'static [StateDef] {
        &STATES
    }
    fn has_field_winding(&self) -> bool {
        false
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
        // E'_d is zero up to rounding with x_q := x'_d; keep the rotated values so that
        // E' reproduces the power-flow EMF to the last bit.
        self.e_d = rotor.e_d;
        self.e_q = rotor.e_q;
    }
    fn equilibrium_field_voltage(&self, _x: &[f64], _i_d: f64) -> Option<f64> {
        None
    }
    fn mechanical_power(&self) -> f64 {
        self.pm
    }
    fn set_mechanical_power(&mut self, pm: f64) {
        self.pm = pm;
    }
    #[inline]
    fn emf<T: Scalar>(&self, _x: &[T]) -> (T, T) {
        (T::from(self.e_d), T::from(self.e_q))
    }
    #[inline]
    fn derivatives<T: Scalar>(&self, x: &[T], st: &Stator<T>, _efd: T, omega0: f64, dx: &mut [T]) {
        swing(&self.data, self.pm, x, st.p_e, omega0, dx);
    }
}
