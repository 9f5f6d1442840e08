//! Device components of a machine: exciters, governors and power system stabilizers.
//!
//! Each device is one file with its parameters (declared with unit and range, checked
//! once, never replaced), its initialisation from the machine's equilibrium and its
//! equations, behind the [`Device`] trait. A new device is its file and one line of
//! [`devices!`] below: the plant reads its output through the trait (an exciter's Efd, a
//! governor's Pm, a stabilizer's Vs), and the device table (`crate::device_table`) reads
//! its parameters by the names it declares ([`Device::TABLE`]). The paper's first-order
//! Type-II exciter is one of them ([`type2`]): controllers that need its constants ask
//! any exciter for them ([`Device::first_order_field`]), and its field limit is the one
//! the controllers' anti-windup and the metrics watch ([`Device::field_limit`]).
//!
//! Evaluation order in the plant (no algebraic loops: every input is a state or a
//! network quantity): stabilizers (Vs from Δω or Pe), exciters (Efd from Vt and Vs),
//! governors (Pm from Δω); the machine then uses Efd and Pm.
//!
//! Units: pu on the 100 MVA system base, Δω in rad/s at the interface (devices that
//! work in per unit of speed divide by ω0 themselves), time constants in s.

pub mod blocks;
pub mod dc1a;
pub mod dc_exciter;
pub mod dyr;
pub mod esdc1a;
pub mod esdc2a;
pub mod esst1a;
pub mod esst3a;
pub mod exdc2;
pub mod exst1;
pub mod gast;
pub mod hygov;
pub mod ieeeg1;
pub mod ieeest;
pub mod ieeet1;
pub mod ieeex1;
pub mod limiter;
pub mod pss1a;
pub mod sexs;
pub mod st2cut;
pub mod tgov1;
pub mod type2;

pub use limiter::{LimitKind, LimitState, Limited, Limiter};
pub use type2::{FirstOrderField, Type2Params};

use crate::SimError;
use crate::state::{Scalar, StateDef};

/// What a device reads at an instant (pu on the system base).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceInput<T> {
    /// Terminal-voltage magnitude Vt [pu].
    pub v_t: T,
    /// Speed deviation Δω = ω − ω0 [rad/s].
    pub dw: T,
    /// Electrical power Pe [pu].
    pub p_e: T,
    /// Stabilizer signal Vs at the exciter's summing junction [pu] (0 without one).
    pub v_s: T,
    /// Rate of the terminal voltage dVt/dt [pu/s]: read only by limits whose bounds move
    /// with Vt ([`Device::limiter`]); the equations never use it (0 there).
    pub dv_t: T,
}

/// The machine's equilibrium a device initialises from (from the power flow).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Equilibrium {
    /// Field voltage Efd0 [pu].
    pub efd: f64,
    /// Terminal voltage Vt0 [pu].
    pub v_t: f64,
    /// Mechanical power Pm0 = Pe0 [pu].
    pub p_m: f64,
    /// Synchronous speed ω0 [rad/s].
    pub omega0: f64,
    /// The design's field-voltage limits [Efd_min, Efd_max] [pu] (`efd_limits`), for the
    /// exciters that take their limits from the design ([`type2`]).
    pub efd_limits: (f64, f64),
}

/// What a device's output drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Output: the field voltage Efd [pu].
    Exciter,
    /// Output: the mechanical power Pm [pu].
    Governor,
    /// Output: the stabilizing signal Vs [pu] at the exciter's summing junction.
    Stabilizer,
}

impl Role {
    /// Name in messages and design files.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Exciter => "exciter",
            Role::Governor => "governor",
            Role::Stabilizer => "stabilizer",
        }
    }
}

/// One declared parameter: name as in the data (e.g. `TA`), unit and admissible range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub unit: &'static str,
    pub range: Range,
}

/// Admissible values of a parameter (always finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Any finite value.
    Any,
    /// > 0.
    Positive,
    /// ≥ 0.
    NonNegative,
}

/// Plausible magnitudes of device parameters, beyond any device in service (a value
/// outside is a typo or a unit slip, refused rather than failing later as an
/// equilibrium residual of 1e284): time constants [s] are 0 where the range allows it,
/// else within this range.
pub const TIME_CONSTANT_RANGE: (f64, f64) = (1e-4, 1e4);
/// |gain| [pu/pu] at most this.
pub const GAIN_MAX: f64 = 1e6;
/// |value| [pu] of a limit or a saturation point at most this.
pub const PU_MAX: f64 = 1e4;

impl Param {
    /// Check `value` against the declared range and the plausible magnitude of its unit
    /// ([`TIME_CONSTANT_RANGE`], [`GAIN_MAX`], [`PU_MAX`]); the error names the machine,
    /// device, parameter, value and the rule.
    pub fn check(&self, machine: &str, device: &'static str, value: f64) -> Result<f64, SimError> {
        let ok = value.is_finite()
            && match self.range {
                Range::Any => true,
                Range::Positive => value > 0.0,
                Range::NonNegative => value >= 0.0,
            };
        let (lo, hi) = TIME_CONSTANT_RANGE;
        let plausible = match self.unit {
            "s" => value == 0.0 || (lo..=hi).contains(&value),
            "pu/pu" => value.abs() <= GAIN_MAX,
            _ => value.abs() <= PU_MAX,
        };
        if ok && !plausible {
            let rule = match self.unit {
                "s" => format!("a time constant must be 0 or within [{lo:e}, {hi:e}] s"),
                "pu/pu" => format!("a gain must be at most {GAIN_MAX:e} in magnitude"),
                u => format!("must be at most {PU_MAX:e} {u} in magnitude"),
            };
            return Err(param_error(
                machine,
                device,
                self.name,
                value,
                &format!("{rule} (outside any device in service: a typo or a unit slip?)"),
            ));
        }
        if ok {
            Ok(value)
        } else {
            let rule = match self.range {
                Range::Any => "must be a finite number",
                Range::Positive => "must be a finite number > 0",
                Range::NonNegative => "must be a finite number ≥ 0",
            };
            Err(param_error(
                machine,
                device,
                self.name,
                value,
                &format!("{rule} [{}]", self.unit),
            ))
        }
    }
}

/// A device parameter error.
pub fn param_error(
    machine: &str,
    device: &'static str,
    name: &'static str,
    value: f64,
    reason: &str,
) -> SimError {
    SimError::DeviceParameter {
        machine: machine.into(),
        device,
        parameter: name,
        value,
        reason: reason.into(),
    }
}

/// A device model: equations scalar-generic (f64 or dual numbers for Jacobians and Lie
/// derivatives), limits as hybrid modes ([`Limiter`]).
pub trait Device: Sized {
    /// Its parameters.
    type Params;
    /// Model name as in the data (`DC1A`).
    const NAME: &'static str;
    /// What its output drives.
    const ROLE: Role;
    /// The parameters a device table gives it ([`crate::device_table`]), by name, unit
    /// and range, in the order [`Device::from_table`] takes them.
    const TABLE: &'static [Param];
    /// An exciter that answers [`Device::first_order_field`]: its one state (the field
    /// voltage) is placed in its machine's block of the state vector, after the machine
    /// model's states — the fourth state of the FBL chain [δ, Δω, E'_q, (E'_d), Efd] —
    /// instead of after all machines; a machine model without a field winding keeps its
    /// EMF constant and leaves such an exciter out (its data describe the exciter of the
    /// models with a field winding) rather than refusing it.
    const FIRST_ORDER_FIELD: bool = false;

    /// Its parameters from the values of [`Device::TABLE`], in that order (each already
    /// checked against its declaration); `Err` names the rule a combination breaks.
    fn from_table(machine: &str, values: &[f64]) -> Result<Self::Params, SimError>;

    /// Validate `params` and initialise at the machine's equilibrium: the device and its
    /// initial states, at which every derivative is 0 with the output equal to the
    /// equilibrium's Efd (exciters) or Pm (governors), or 0 (stabilizers).
    fn initialize(
        machine: &str,
        params: &Self::Params,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError>;
    /// Its states, in the order of its block.
    fn states(&self) -> &[StateDef];
    /// Number of limits (each a hybrid mode with two guards).
    fn n_limits(&self) -> usize;
    /// Output (Efd, Pm or Vs) at the device state `x` in the limit modes `modes`.
    fn output<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, modes: &[LimitState]) -> T;
    /// Derivatives of the device state in the limit modes `modes`.
    fn derivatives<T: Scalar>(
        &self,
        x: &[T],
        input: &DeviceInput<T>,
        modes: &[LimitState],
        dx: &mut [T],
    );
    /// The signals of limit `j` (for its guards, settling and switching).
    fn limiter(
        &self,
        j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        modes: &[LimitState],
    ) -> Limiter;
    /// An exciter whose output is one of its states: that state's index in the block
    /// (the machine's field voltage in the state layout, watched by controllers and
    /// metrics). None: the output is computed ([`Device::output`]).
    fn field_state(&self) -> Option<usize> {
        None
    }
    /// Whether a limit's bounds move with the terminal voltage (its guards then need
    /// dVt/dt, [`DeviceInput::dv_t`]).
    fn moving_bounds(&self) -> bool {
        false
    }
    /// An exciter whose limit `j` holds the field voltage itself (a non-windup limit on
    /// [`Device::field_state`]): the limit mode controllers see as the machine's field
    /// limit ([`crate::PlantView::limits`]) and the metrics time. None: no such limit.
    fn field_limit(&self) -> Option<usize> {
        None
    }
    /// A first-order field exciter TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt) answers with
    /// its constants (the FBL laws' relative-degree-3 chain needs exactly that equation);
    /// any other device with None, and the FBL laws refuse its machine.
    fn first_order_field(&self) -> Option<&FirstOrderField> {
        None
    }
    /// What in the device's data may keep its states from the equilibrium (a gain so
    /// large that Vref's rounding leaves a residual), for the message of
    /// [`SimError::NotAnEquilibrium`] on one of its states: `"; …"`, or None.
    fn equilibrium_note(&self, _machine: &str) -> Option<String> {
        None
    }
}

/// The registration: one line per device model, `Variant(module::Type)`. Generates
/// [`DeviceData`] (the parameters of any device) and [`DeviceModel`] (an initialised
/// device) with their dispatch.
macro_rules! devices {
    ($($variant:ident($ty:ty)),* $(,)?) => {
        /// The parameters of one device of a machine.
        #[derive(Debug, Clone, PartialEq)]
        pub enum DeviceData {
            $($variant(<$ty as Device>::Params)),*
        }

        /// An initialised device.
        #[derive(Debug, Clone, PartialEq)]
        pub enum DeviceModel {
            $($variant($ty)),*
        }

        impl DeviceData {
            /// Model name (`DC1A`).
            pub fn name(&self) -> &'static str {
                match self { $(DeviceData::$variant(_) => <$ty as Device>::NAME),* }
            }
            /// Role of the device.
            pub fn role(&self) -> Role {
                match self { $(DeviceData::$variant(_) => <$ty as Device>::ROLE),* }
            }
            /// See [`Device::FIRST_ORDER_FIELD`].
            pub fn first_order_field(&self) -> bool {
                match self { $(DeviceData::$variant(_) => <$ty as Device>::FIRST_ORDER_FIELD),* }
            }
            /// Every registered model's name.
            pub const MODELS: &'static [&'static str] = &[$(<$ty as Device>::NAME),*];

            /// The parameters model `model` declares for a device table.
            pub fn table_params(model: &str) -> Option<&'static [Param]> {
                match model {
                    $(m if m == <$ty as Device>::NAME => Some(<$ty as Device>::TABLE),)*
                    _ => None,
                }
            }

            /// A device of model `model` from its table values (in the order of
            /// [`Self::table_params`], each checked against its declaration here).
            pub fn from_table(model: &str, machine: &str, values: &[f64])
                -> Option<Result<DeviceData, SimError>> {
                match model {
                    $(m if m == <$ty as Device>::NAME => Some((|| {
                        for (p, &v) in <$ty as Device>::TABLE.iter().zip(values) {
                            p.check(machine, <$ty as Device>::NAME, v)?;
                        }
                        <$ty as Device>::from_table(machine, values).map(DeviceData::$variant)
                    })()),)*
                    _ => None,
                }
            }

            /// Validate and initialise (see [`Device::initialize`]).
            pub fn initialize(&self, machine: &str, eq: &Equilibrium)
                -> Result<(DeviceModel, Vec<f64>), SimError> {
                match self {
                    $(DeviceData::$variant(p) => {
                        let (d, x) = <$ty as Device>::initialize(machine, p, eq)?;
                        Ok((DeviceModel::$variant(d), x))
                    })*
                }
            }
        }

        impl DeviceModel {
            /// Model name (`DC1A`).
            pub fn name(&self) -> &'static str {
                match self { $(DeviceModel::$variant(_) => <$ty as Device>::NAME),* }
            }
            /// Role of the device.
            pub fn role(&self) -> Role {
                match self { $(DeviceModel::$variant(_) => <$ty as Device>::ROLE),* }
            }
            /// See [`Device::states`].
            pub fn states(&self) -> &[StateDef] {
                match self { $(DeviceModel::$variant(d) => d.states()),* }
            }
            /// See [`Device::n_limits`].
            pub fn n_limits(&self) -> usize {
                match self { $(DeviceModel::$variant(d) => d.n_limits()),* }
            }
            /// See [`Device::output`].
            #[inline]
            pub fn output<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, modes: &[LimitState]) -> T {
                match self { $(DeviceModel::$variant(d) => d.output(x, input, modes)),* }
            }
            /// See [`Device::derivatives`].
            #[inline]
            pub fn derivatives<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, modes: &[LimitState], dx: &mut [T]) {
                match self { $(DeviceModel::$variant(d) => d.derivatives(x, input, modes, dx)),* }
            }
            /// See [`Device::limiter`].
            #[inline]
            pub fn limiter(&self, j: usize, x: &[f64], input: &DeviceInput<f64>, modes: &[LimitState]) -> Limiter {
                match self { $(DeviceModel::$variant(d) => d.limiter(j, x, input, modes)),* }
            }
            /// See [`Device::field_state`].
            pub fn field_state(&self) -> Option<usize> {
                match self { $(DeviceModel::$variant(d) => d.field_state()),* }
            }
            /// See [`Device::moving_bounds`].
            pub fn moving_bounds(&self) -> bool {
                match self { $(DeviceModel::$variant(d) => d.moving_bounds()),* }
            }
            /// See [`Device::field_limit`].
            pub fn field_limit(&self) -> Option<usize> {
                match self { $(DeviceModel::$variant(d) => d.field_limit()),* }
            }
            /// See [`Device::first_order_field`].
            pub fn first_order_field(&self) -> Option<&FirstOrderField> {
                match self { $(DeviceModel::$variant(d) => d.first_order_field()),* }
            }
            /// See [`Device::equilibrium_note`].
            pub fn equilibrium_note(&self, machine: &str) -> Option<String> {
                match self { $(DeviceModel::$variant(d) => d.equilibrium_note(machine)),* }
            }
        }
    };
}

devices!(
    Dc1a(dc1a::Dc1a),
    Tgov1(tgov1::Tgov1),
    Pss1a(pss1a::Pss1a),
    Sexs(sexs::Sexs),
    Type2(type2::Type2),
    Exdc2(exdc2::Exdc2),
    Ieeex1(ieeex1::Ieeex1),
    Exst1(exst1::Exst1),
    Esst3a(esst3a::Esst3a),
    Ieeeg1(ieeeg1::Ieeeg1),
    Ieeest(ieeest::Ieeest),
    St2cut(st2cut::St2cut),
    Hygov(hygov::Hygov),
    Gast(gast::Gast),
    Ieeet1(ieeet1::Ieeet1),
    Esdc1a(esdc1a::Esdc1a),
    Esdc2a(esdc2a::Esdc2a),
    Esst1a(esst1a::Esst1a),
);
