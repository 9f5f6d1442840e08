//! GAST, PSS/E's gas turbine-governor model (Rowen's simplified single-shaft turbine).
//!
//! In PSS/E's per unit on the machine base (power) with ω_dev = Δω/ω0 [pu]:
//! - demand Pd = Pref − ω_dev/R;
//! - low-value gate with the temperature limit: u = min(Pd, AT + KT·(AT − X3));
//! - fuel valve T1·dX1/dt = u − X1, non-windup VMIN ≤ X1 ≤ VMAX;
//! - turbine T2·dX2/dt = X1 − X2; exhaust temperature T3·dX3/dt = X2 − X3;
//! - Pm [pu on the system base] = (MBASE/SBASE)·(X2 − Dturb·ω_dev).
//!
//! The gate is a hybrid mode: a clamp of Pd at the moving bound AT + KT·(AT − X3) (held:
//! the temperature limit selects the valve's input).
//! Initialisation: X1 = X2 = X3 = Pref = Pm0/(MBASE/SBASE) ∈ [VMIN, VMAX], at or below AT
//! (the temperature limit not in force at rest).
//! States: `valve` (X1), `turbine` (X2), `exhaust` (X3) [pu]. Limits: the gate (clamp), the
//! valve (lag).

use super::blocks::{check_all, ordered};
use super::ieeeg1::BASE_RATIO;
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// GAST parameters (PSS/E's order, machine base), then MBASE/SBASE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GastParams {
    /// Droop R [pu speed / pu power] (> 0).
    pub r: f64,
    /// Valve T1, turbine T2 and exhaust-temperature T3 time constants [s] (> 0).
    pub t1: f64,
    pub t2: f64,
    pub t3: f64,
    /// Ambient temperature load limit AT [pu] and its gain KT.
    pub a_t: f64,
    pub k_t: f64,
    /// Valve limits VMAX > VMIN [pu].
    pub v_max: f64,
    pub v_min: f64,
    /// Turbine damping Dturb [pu power / pu speed].
    pub d_turb: f64,
    /// MBASE/SBASE.
    pub base_ratio: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// Declared parameters (PSS/E's CON order), then MBASE/SBASE.
pub const PARAMS: [Param; 10] = [
    p("R", "pu/pu", Range::Positive),
    p("T1", "s", Range::Positive),
    p("T2", "s", Range::Positive),
    p("T3", "s", Range::Positive),
    p("AT", "pu", Range::Any),
    p("KT", "pu/pu", Range::NonNegative),
    p("VMAX", "pu", Range::Any),
    p("VMIN", "pu", Range::Any),
    p("Dturb", "pu/pu", Range::NonNegative),
    BASE_RATIO,
];

const STATES: [StateDef; 3] = [
    StateDef {
        name: "valve",
        unit: "pu",
    },
    StateDef {
        name: "turbine",
        unit: "pu",
    },
    StateDef {
        name: "exhaust",
        unit: "pu",
    },
];

const GATE: usize = 0;
const VALVE: usize = 1;

impl GastParams {
    fn values(&self) -> [f64; 10] {
        [
            self.r,
            self.t1,
            self.t2,
            self.t3,
            self.a_t,
            self.k_t,
            self.v_max,
            self.v_min,
            self.d_turb,
            self.base_ratio,
        ]
    }

    /// Check every parameter and VMIN < VMAX.
    pub fn validate(&self, machine: &str) -> Result<(), SimError> {
        check_all(machine, Gast::NAME, &PARAMS, &self.values())?;
        ordered(machine, Gast::NAME, "VMIN", self.v_min, "VMAX", self.v_max)
    }
}

/// An initialised GAST.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gast {
    pub params: GastParams,
    /// Load reference Pref [pu, machine base].
    pub p_ref: f64,
    /// ω0 [rad/s].
    pub omega0: f64,
}

impl Gast {
    /// (ω_dev, the demand Pd, the temperature limit AT + KT·(AT − X3)).
    #[inline]
    fn gate<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>) -> (T, T, T) {
        let p = &self.params;
        let w = input.dw * (1.0 / self.omega0);
        let pd = w * (-1.0 / p.r) + self.p_ref;
        let lim = (T::from(p.a_t) - x[2]) * p.k_t + p.a_t;
        (w, pd, lim)
    }
}

impl Device for Gast {
    type Params = GastParams;
    const NAME: &'static str = "GAST";
    const ROLE: Role = Role::Governor;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<GastParams, SimError> {
        Ok(GastParams {
            r: v[0],
            t1: v[1],
            t2: v[2],
            t3: v[3],
            a_t: v[4],
            k_t: v[5],
            v_max: v[6],
            v_min: v[7],
            d_turb: v[8],
            base_ratio: v[9],
        })
    }

    fn initialize(
        machine: &str,
        params: &GastParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        params.validate(machine)?;
        let p = params;
        let pm0 = eq.p_m / p.base_ratio;
        let fail = |reason: String| SimError::DeviceInit {
            machine: machine.into(),
            device: Self::NAME.into(),
            reason,
        };
        if !(p.v_min..=p.v_max).contains(&pm0) {
            return Err(fail(format!(
                "the initial valve X1 = Pm0/(MBASE/SBASE) = {pm0:.6} pu is outside [VMIN, VMAX] = \
                 [{}, {}] pu",
                p.v_min, p.v_max
            )));
        }
        if pm0 > p.a_t {
            return Err(fail(format!(
                "the initial power Pm0/(MBASE/SBASE) = {pm0:.6} pu is above the temperature \
                 limit AT = {} pu: the load limit would be in force at rest",
                p.a_t
            )));
        }
        let g = Gast {
            params: *p,
            p_ref: pm0,
            omega0: eq.omega0,
        };
        Ok((g, vec![pm0; 3]))
    }

    fn states(&self) -> &[StateDef] {
        &STATES
    }

    fn n_limits(&self) -> usize {
        2
    }

    #[inline]
    fn output<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, _modes: &[LimitState]) -> T {
        let p = &self.params;
        let w = input.dw * (1.0 / self.omega0);
        (x[1] - w * p.d_turb) * p.base_ratio
    }

    #[inline]
    fn derivatives<T: Scalar>(
        &self,
        x: &[T],
        input: &DeviceInput<T>,
        modes: &[LimitState],
        dx: &mut [T],
    ) {
        let p = &self.params;
        let (_, pd, lim) = self.gate(x, input);
        let u = Limited::value(modes[GATE], pd, T::from(f64::NEG_INFINITY), lim);
        let x1 = Limited::value(modes[VALVE], x[0], T::from(p.v_min), T::from(p.v_max));
        dx[0] = Limited::lag(modes[VALVE], x[0], u, p.t1);
        dx[1] = (x1 - x[1]) * (1.0 / p.t2);
        dx[2] = (x[1] - x[2]) * (1.0 / p.t3);
    }

    fn limiter(
        &self,
        j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        modes: &[LimitState],
    ) -> Limiter {
        let p = &self.params;
        let (_, pd, lim) = self.gate(x, input);
        if j == GATE {
            Limiter {
                kind: LimitKind::Clamp,
                x: pd,
                u: pd,
                lo: f64::NEG_INFINITY,
                hi: lim,
                release_lo: f64::NEG_INFINITY,
                release_hi: lim,
            }
        } else {
            let u = Limited::value(modes[GATE], pd, f64::NEG_INFINITY, lim);
            Limiter {
                kind: LimitKind::Lag { state: 0 },
                x: x[0],
                u,
                lo: p.v_min,
                hi: p.v_max,
                release_lo: p.v_min,
                release_hi: p.v_max,
            }
        }
    }
}
