//! The paper's first-order IEEE Type-II exciter (`TYPE2`) with a non-windup field limit.
//!
//! TA·dEfd/dt = −Efd + KA·(Vref + Vc + Vs − Vt) — Vt the terminal-bus voltage magnitude
//! [pu], Vc the supplementary control input and Vs the stabilizer signal [pu] (both at
//! the summing junction, [`DeviceInput::v_s`]), Efd the field voltage [pu].
//!
//! Limit (IEEE Std 421.5-2016 annex E, non-windup lag, through [`super::limiter`]): the
//! state itself is held in [Efd_min, Efd_max], the design's `efd_limits`
//! ([`Equilibrium::efd_limits`]: every first-order exciter of a design has them). At the
//! upper limit dEfd/dt = 0 while the command u = KA·(Vref + Vc + Vs − Vt) is ≥ Efd_max;
//! the state leaves the limit as soon as u drops below it (no wind-up, no delay).
//!
//! Initialisation: Vref = Vt0 + Efd0/KA (dEfd/dt = 0 with Vc = Vs = 0); an Efd0 outside
//! [Efd_min, Efd_max] is [`SimError::InitialFieldOutOfLimits`]. State: `efd` [pu]. One
//! limit: Efd.
//!
//! Data: the machine table's `KA`, `TA_s` columns with `exciter = type2`
//! ([`crate::machine_table`]), a controls table's `FO1` row, or a device table's rows
//! `G3,TYPE2,KA,…` / `G3,TYPE2,TA,…`. It answers [`Device::first_order_field`] — the
//! relative-degree-3 chain of the FBL laws needs exactly this equation — and its state
//! sits in the machine's block of the state vector ([`Device::FIRST_ORDER_FIELD`]).

use super::{
    Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param, Range, Role,
};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// TYPE2 parameters as tabulated (the field limits come from the design).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Type2Params {
    /// Regulator gain KA [pu/pu] (> 0).
    pub k_a: f64,
    /// Time constant TA [s] (> 0).
    pub t_a: f64,
}

/// Declared parameters (name as in the data, unit, range).
pub const PARAMS: [Param; 2] = [
    Param {
        name: "KA",
        unit: "pu/pu",
        range: Range::Positive,
    },
    Param {
        name: "TA",
        unit: "s",
        range: Range::Positive,
    },
];

/// The constants of an initialised first-order field exciter
/// TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt), Efd_min ≤ Efd ≤ Efd_max: what the FBL laws,
/// the Lie derivatives and the CMPC's field constraint read
/// ([`Device::first_order_field`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderField {
    /// Regulator gain KA [pu/pu].
    pub k_a: f64,
    /// Time constant TA [s].
    pub t_a: f64,
    /// Voltage reference Vref [pu], from the initial equilibrium.
    pub v_ref: f64,
    /// Lower field-voltage limit [pu].
    pub efd_min: f64,
    /// Upper field-voltage limit [pu].
    pub efd_max: f64,
}

impl FirstOrderField {
    /// Commanded field voltage u = KA·(Vref + Vc − Vt) [pu] (before the lag and the
    /// limit); `v_c` is everything at the summing junction (Vc + Vs + ΔVref).
    #[inline]
    pub fn commanded<T: Scalar>(&self, v_t: T, v_c: T) -> T {
        (v_c - v_t + self.v_ref) * self.k_a
    }

    /// Unlimited derivative dEfd/dt = (u − Efd)/TA [pu/s].
    #[inline]
    pub fn derivative<T: Scalar>(&self, efd: T, v_t: T, v_c: T) -> T {
        (self.commanded(v_t, v_c) - efd) * (1.0 / self.t_a)
    }
}

/// An initialised TYPE2 exciter.
#[derive(Debug, Clone, PartialEq)]
pub struct Type2 {
    pub field: FirstOrderField,
}

const STATES: [StateDef; 1] = [StateDef {
    name: "efd",
    unit: "pu",
}];

impl Device for Type2 {
    type Params = Type2Params;
    const NAME: &'static str = "TYPE2";
    const ROLE: Role = Role::Exciter;
    const TABLE: &'static [Param] = &PARAMS;
    const FIRST_ORDER_FIELD: bool = true;

    fn from_table(_machine: &str, v: &[f64]) -> Result<Type2Params, SimError> {
        Ok(Type2Params {
            k_a: v[0],
            t_a: v[1],
        })
    }

    fn initialize(
        machine: &str,
        params: &Type2Params,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        // The tables check KA and TA against their declarations when they read them
        // (data set directly is taken as given: a huge KA is named by
        // [`Device::equilibrium_note`] instead).
        let (efd_min, efd_max) = eq.efd_limits;
        if !(efd_min..=efd_max).contains(&eq.efd) {
            return Err(SimError::InitialFieldOutOfLimits {
                machine: machine.to_string(),
                efd: eq.efd,
                efd_min,
                efd_max,
            });
        }
        let field = FirstOrderField {
            k_a: params.k_a,
            t_a: params.t_a,
            v_ref: eq.v_t + eq.efd / params.k_a,
            efd_min,
            efd_max,
        };
        Ok((Type2 { field }, vec![eq.efd]))
    }

    fn states(&self) -> &[StateDef] {
        &STATES
    }

    fn n_limits(&self) -> usize {
        1
    }

    #[inline]
    fn output<T: Scalar>(&self, x: &[T], _input: &DeviceInput<T>, _modes: &[LimitState]) -> T {
        x[0]
    }

    /// dEfd/dt = (u − Efd)/TA when free, 0 while held ([`Limited::lag`]).
    #[inline]
    fn derivatives<T: Scalar>(
        &self,
        x: &[T],
        input: &DeviceInput<T>,
        modes: &[LimitState],
        dx: &mut [T],
    ) {
        let u = self.field.commanded(input.v_t, input.v_s);
        dx[0] = Limited::lag(modes[0], x[0], u, self.field.t_a);
    }

    fn limiter(
        &self,
        _j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        _modes: &[LimitState],
    ) -> Limiter {
        let f = &self.field;
        Limiter {
            kind: LimitKind::Lag { state: 0 },
            x: x[0],
            u: f.commanded(input.v_t, input.v_s),
            lo: f.efd_min,
            hi: f.efd_max,
            release_lo: f.efd_min,
            release_hi: f.efd_max,
        }
    }

    fn field_state(&self) -> Option<usize> {
        Some(0)
    }

    fn field_limit(&self) -> Option<usize> {
        Some(0)
    }

    fn first_order_field(&self) -> Option<&FirstOrderField> {
        Some(&self.field)
    }

    /// Vref = Vt0 + Efd0/KA holds the equilibrium only to KA·ε (ε the f64 rounding): a
    /// gain far beyond any physical one (KA·ε > 1e-10) is named with its value.
    fn equilibrium_note(&self, machine: &str) -> Option<String> {
        let k_a = self.field.k_a;
        (k_a * f64::EPSILON > 1e-10).then(|| {
            format!(
                "; the exciter of {machine} has KA = {k_a:e} pu/pu (column KA of the machine \
                 table, or FO_KA of a controls table): Vref = Vt0 + Efd0/KA holds the \
                 equilibrium only to KA·ε = {:.1e} — a regulator gain that large is not \
                 physical (the benchmark's are 5 to 40)",
                k_a * f64::EPSILON
            )
        })
    }
}

impl super::DeviceData {
    /// The parameters of a TYPE2 device (None: another model) — for the machine table's
    /// `KA`, `TA_s` columns, which write it back.
    pub fn type2(&self) -> Option<&Type2Params> {
        match self {
            super::DeviceData::Type2(p) => Some(p),
            _ => None,
        }
    }
    /// [`Self::type2`], mutable (a perturbation of the data).
    pub fn type2_mut(&mut self) -> Option<&mut Type2Params> {
        match self {
            super::DeviceData::Type2(p) => Some(p),
            _ => None,
        }
    }
}
