//! Synchronous-machine models behind one trait.
//!
//! Conventions (Sauer & Pai): pu on the system base (100 MVA), stator resistance 0,
//! ω in rad/s with ω0 = 2π·f0, δ in rad (position of the q axis in the network frame),
//! network phasor = (d + j q)·e^{j(δ − π/2)}. Every model neglects transient saliency
//! (x'_q := x'_d), so the stator is the constant-in-the-network-frame EMF
//! E' = (E'_d + j E'_q)·e^{j(δ − π/2)} behind j·x'_d — the Norton source the reduced
//! network (`excite-grid`) is built for.
//!
//! The mechanical state of every model is `[δ, Δω]` with Δω = ω − ω0 (rad/s), the
//! speed deviation (stored instead of ω itself so that the integrator's relative error
//! control acts on the deviation, not on 377 rad/s); the swing equation is
//! dδ/dt = Δω,  dΔω/dt = [−D·Δω + ω0·(Pm − Pe)] / (2H).

mod classical;
mod data;
mod one_axis;
mod two_axis;

pub use classical::Classical;
pub use data::{
    D_MAX, DAMPING_RATE_MAX, H_RANGE, MachineData, MachineParam, SWING_PARAMS, T_RANGE, X_RANGE,
};
pub use one_axis::OneAxis;
pub use two_axis::TwoAxis;

use num_complex::Complex64;

pub use crate::state::{Scalar, StateDef};

/// Mechanical states shared by every model.
pub(crate) const DELTA: StateDef = StateDef {
    name: "delta",
    unit: "rad",
};
pub(crate) const DW: StateDef = StateDef {
    name: "dw",
    unit: "rad/s",
};
pub(crate) const E_Q_PRIME: StateDef = StateDef {
    name: "e_q_prime",
    unit: "pu",
};
pub(crate) const E_D_PRIME: StateDef = StateDef {
    name: "e_d_prime",
    unit: "pu",
};

/// Stator quantities of one machine in its own dq frame (from the network solution).
#[derive(Debug, Clone, Copy)]
pub struct Stator<T> {
    /// d-axis current I_d [pu].
    pub i_d: T,
    /// q-axis current I_q [pu].
    pub i_q: T,
    /// Electrical power Pe = E'_d I_d + E'_q I_q [pu].
    pub p_e: T,
}

/// The machine's operating point in its dq frame, from the terminal voltage and current.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorFrame {
    /// Rotor angle δ [rad].
    pub delta: f64,
    pub v_d: f64,
    pub v_q: f64,
    pub i_d: f64,
    pub i_q: f64,
    /// E' = V + j x'_d I rotated into dq.
    pub e_d: f64,
    pub e_q: f64,
}

impl RotorFrame {
    /// Place the rotor from the terminal voltage V and the stator current I (network
    /// frame, pu): δ = arg(V + j x_q I) (NOTES "Initialisation" step 2), then rotate V, I
    /// and the EMF behind the source reactance, E' = V + j x_s I (x_s =
    /// [`MachineModel::source_reactance`]), by e^{−j(δ − π/2)}.
    pub fn place(v: Complex64, i: Complex64, x_q: f64, x_source: f64) -> Self {
        let j = Complex64::i();
        let delta = (v + j * x_q * i).arg();
        let rot = Complex64::from_polar(1.0, -(delta - std::f64::consts::FRAC_PI_2));
        let vdq = v * rot;
        let idq = i * rot;
        let edq = (v + j * x_source * i) * rot;
        RotorFrame {
            delta,
            v_d: vdq.re,
            v_q: vdq.im,
            i_d: idq.re,
            i_q: idq.im,
            e_d: edq.re,
            e_q: edq.im,
        }
    }
}

/// The interface of a machine model.
///
/// A model owns its data and its operating-point constants (Pm, and for the classical
/// model the EMF). Its states form a contiguous block `x` of the plant state in the order
/// of [`MachineModel::states`]; the exciter's Efd (if any) is not part of that block.
pub trait MachineModel {
    /// The data the model was built from.
    fn data(&self) -> &MachineData;
    /// Which model.
    fn kind(&self) -> MachineKind;
    /// States of this model, in their order within the machine's block.
    fn states(&self) -> &'static [StateDef];
    /// Whether the model has a field winding (E'_q dynamics driven by Efd).
    fn has_field_winding(&self) -> bool;
    /// q-axis reactance used to place the q axis at initialisation (δ = arg(V + j x_q I)).
    fn x_q_init(&self) -> f64;
    /// The reactance behind which the model's EMF ([`MachineModel::emf`]) meets the
    /// network [pu, system base]: the model's Norton source is E'/(j·x) in parallel with
    /// 1/(j·x) at its terminal bus (stator resistance 0). The plant and the network
    /// reduction take it from here — no other code reads a machine's reactances. The
    /// transient models here: x'_d (x'_q := x'_d); a sub-transient model: x''_d.
    fn source_reactance(&self) -> f64;
    /// Write the initial states from the rotor placement.
    fn initialize(&mut self, rotor: &RotorFrame, x: &mut [f64]);
    /// Field voltage that makes dE'_q/dt = 0 at the state `x` with d-axis current `i_d`
    /// (None without a field winding): Efd = E'_q + (x_d − x'_d)·I_d.
    fn equilibrium_field_voltage(&self, x: &[f64], i_d: f64) -> Option<f64>;
    /// Mechanical power Pm [pu] (constant: no governor).
    fn mechanical_power(&self) -> f64;
    /// Set the mechanical power (at the initial equilibrium, Pm = Pe).
    fn set_mechanical_power(&mut self, pm: f64);
    /// Internal EMF in the machine's dq frame, (E'_d, E'_q) [pu].
    fn emf<T: Scalar>(&self, x: &[T]) -> (T, T);
    /// Time derivatives of the machine's block given the stator solution and the field
    /// voltage Efd [pu].
    fn derivatives<T: Scalar>(
        &self,
        x: &[T],
        stator: &Stator<T>,
        efd: T,
        omega0: f64,
        dx: &mut [T],
    );
}

/// Swing equation, shared by every model: writes dδ/dt and dΔω/dt into `dx[0..2]`.
#[inline]
pub(crate) fn swing<T: Scalar>(
    m: &MachineData,
    pm: f64,
    x: &[T],
    p_e: T,
    omega0: f64,
    dx: &mut [T],
) {
    let dw = x[1];
    dx[0] = dw;
    dx[1] = ((p_e * (-omega0)) + pm * omega0 - dw * m.d) * (0.5 / m.h);
}

/// A model in the registry ([`machines!`]): its name in design files and on the command
/// line, one line of documentation, its parameters and its constructor.
pub trait MachineFamily: MachineModel + Sized {
    /// Name in design files (`[system] machine_model`) and on the command line.
    const NAME: &'static str;
    /// One line: what the model is (states, what it neglects).
    const DOC: &'static str;
    /// The parameters it reads beyond the shaft's ([`SWING_PARAMS`]), declared once: the
    /// machine table reads and validates its columns from them ([`table_params`]).
    const PARAMS: &'static [MachineParam];
    /// The rules between its parameters (each already within its declared range):
    /// Err((column, reason)).
    fn check(_data: &MachineData) -> Result<(), (&'static str, String)> {
        Ok(())
    }
    /// The model of a machine, before [`MachineModel::initialize`].
    fn new(data: MachineData) -> Self;
}

/// The machine-model registry: one line per model generates [`MachineKind`] (its names,
/// parsing, documentation), the [`Machine`] enum (static dispatch, no `dyn`: the
/// equations stay generic over the scalar) and its [`MachineModel`] implementation. A new
/// model is its file with `impl MachineModel` and `impl MachineFamily`, plus its line here.
macro_rules! machines {
    ($($variant:ident($ty:ty)),* $(,)?) => {
        /// Which machine model (the registry's keys).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum MachineKind {
            $(
                #[doc = concat!("The `", stringify!($variant), "` model ([`", stringify!($ty), "`]).")]
                $variant
            ),*
        }

        impl MachineKind {
            /// Every registered model.
            pub const ALL: &'static [MachineKind] = &[$(MachineKind::$variant),*];

            /// Name as used in design files and on the command line.
            pub fn as_str(self) -> &'static str {
                match self { $(MachineKind::$variant => <$ty as MachineFamily>::NAME),* }
            }

            /// One line of documentation of the model.
            pub fn doc(self) -> &'static str {
                match self { $(MachineKind::$variant => <$ty as MachineFamily>::DOC),* }
            }

            /// The parameters the model reads: the shaft's, then its own.
            pub fn params(self) -> Vec<MachineParam> {
                let own = match self { $(MachineKind::$variant => <$ty as MachineFamily>::PARAMS),* };
                SWING_PARAMS.iter().chain(own).copied().collect()
            }

            /// The rules between the model's parameters ([`MachineFamily::check`]), after
            /// the shaft's ([`data::check_swing`]).
            pub fn check(self, data: &MachineData) -> Result<(), (&'static str, String)> {
                data::check_swing(data)?;
                match self { $(MachineKind::$variant => <$ty as MachineFamily>::check(data)),* }
            }

            /// The model named `name`; an unknown name is an error listing the models.
            pub fn parse(name: &str) -> Result<Self, String> {
                Self::ALL.iter().copied().find(|k| k.as_str() == name).ok_or_else(|| {
                    format!(
                        "unknown machine model `{name}`; the models are: {}",
                        Self::ALL.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(", ")
                    )
                })
            }
        }

        /// A machine of any registered model.
        #[derive(Debug, Clone, PartialEq)]
        pub enum Machine {
            $($variant($ty)),*
        }

        impl Machine {
            fn of_kind(data: MachineData, kind: MachineKind) -> Self {
                match kind { $(MachineKind::$variant => Machine::$variant(<$ty as MachineFamily>::new(data))),* }
            }
        }

        macro_rules! dispatch {
            ($self_:ident, $m:ident => $e:expr) => {
                match $self_ { $(Machine::$variant($m) => $e),* }
            };
        }
    };
}

machines!(Classical(Classical), OneAxis(OneAxis), TwoAxis(TwoAxis),);

/// The machine table's parameter columns: the shaft's, then every registered model's in
/// registry order, each column once (the model is chosen per design after the table is
/// read, so the table carries what any model reads).
pub fn table_params() -> Vec<MachineParam> {
    let mut out: Vec<MachineParam> = Vec::new();
    for k in MachineKind::ALL {
        for p in k.params() {
            if !out.iter().any(|q| q.column == p.column) {
                out.push(p);
            }
        }
    }
    out
}

/// Every registered model's rules on `data` ([`MachineKind::check`]; the table is read
/// before the model is chosen): the first broken one, Err((column, reason)).
pub fn check_all(data: &MachineData) -> Result<(), (&'static str, String)> {
    MachineKind::ALL.iter().try_for_each(|k| k.check(data))
}

impl std::fmt::Display for MachineKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for MachineKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        MachineKind::parse(s)
    }
}

impl<'de> serde::Deserialize<'de> for MachineKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        MachineKind::parse(&s).map_err(serde::de::Error::custom)
    }
}

impl Machine {
    /// Build the model of `kind` for a machine; a two-axis machine with T'_qo = 0 becomes
    /// one-axis (no q-axis transient circuit).
    pub fn new(data: MachineData, kind: MachineKind) -> Self {
        if kind == MachineKind::TwoAxis && data.t_qo_prime == 0.0 {
            return Machine::of_kind(data, MachineKind::OneAxis);
        }
        Machine::of_kind(data, kind)
    }
}

impl MachineModel for Machine {
    fn data(&self) -> &MachineData {
        dispatch!(self, m => m.data())
    }
    fn kind(&self) -> MachineKind {
        dispatch!(self, m => m.kind())
    }
    fn states(&self) -> &'static [StateDef] {
        dispatch!(self, m => m.states())
    }
    fn has_field_winding(&self) -> bool {
        dispatch!(self, m => m.has_field_winding())
    }
    fn x_q_init(&self) -> f64 {
        dispatch!(self, m => m.x_q_init())
    }
    fn source_reactance(&self) -> f64 {
        dispatch!(self, m => m.source_reactance())
    }
    fn initialize(&mut self, rotor: &RotorFrame, x: &mut [f64]) {
        dispatch!(self, m => m.initialize(rotor, x))
    }
    fn equilibrium_field_voltage(&self, x: &[f64], i_d: f64) -> Option<f64> {
        dispatch!(self, m => m.equilibrium_field_voltage(x, i_d))
    }
    fn mechanical_power(&self) -> f64 {
        dispatch!(self, m => m.mechanical_power())
    }
    fn set_mechanical_power(&mut self, pm: f64) {
        dispatch!(self, m => m.set_mechanical_power(pm))
    }
    #[inline]
    fn emf<T: Scalar>(&self, x: &[T]) -> (T, T) {
        dispatch!(self, m => m.emf(x))
    }
    #[inline]
    fn derivatives<T: Scalar>(
        &self,
        x: &[T],
        stator: &Stator<T>,
        efd: T,
        omega0: f64,
        dx: &mut [T],
    ) {
        dispatch!(self, m => m.derivatives(x, stator, efd, omega0, dx))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotor_placement_reproduces_stator_equations() {
        // V, I at an arbitrary operating point; x_q = 0.25, x'_d = 0.05.
        let v = Complex64::from_polar(1.02, 0.3);
        let i = Complex64::new(0.8, -0.2);
        let r = RotorFrame::place(v, i, 0.25, 0.05);
        // Stator (Rs = 0, x'_q = x'_d): V_d = E'_d + x'_d I_q, V_q = E'_q − x'_d I_d.
        assert!((r.v_d - (r.e_d + 0.05 * r.i_q)).abs() < 1e-14);
        assert!((r.v_q - (r.e_q - 0.05 * r.i_d)).abs() < 1e-14);
        // The q axis is aligned with V + j x_q I: V_d − x_q I_q = 0 (the steady-state
        // q-axis voltage equation of the two-axis model).
        assert!((r.v_d - 0.25 * r.i_q).abs() < 1e-14);
        // Power is frame invariant: P = V_d I_d + V_q I_q = Re(V conj I).
        let s = v * i.conj();
        assert!((r.v_d * r.i_d + r.v_q * r.i_q - s.re).abs() < 1e-14);
        assert!((r.v_q * r.i_d - r.v_d * r.i_q - s.im).abs() < 1e-14);
    }
}
