//! HYGOV, PSS/E's hydro turbine-governor (a PI governor with transient droop, a gate
//! servo and a non-elastic water column).
//!
//! In PSS/E's per unit on the machine base (power) with ω_dev = Δω/ω0 [pu]:
//! - filter Tf·de/dt = Nref − ω_dev − R·c − e (R the permanent droop);
//! - governor (1 + sTr)/(r·Tr·s) on e: the desired gate c = e/r + ∫e/(r·Tr), written with
//!   c as the state: dc/dt = (de/dt)/r + e/(r·Tr), clamped to |dc/dt| ≤ VELM, and c
//!   non-windup within GMIN ≤ c ≤ GMAX (PSS/E's velocity and position limits on c);
//! - gate servo Tg·dg/dt = c − g;
//! - water column h = (q/g)², TW·dq/dt = 1 − h;
//! - Pm [pu on the system base] = (MBASE/SBASE)·(At·h·(q − qNL) − Dturb·g·ω_dev).
//!
//! ANDES differs: its integral path is ∫e (the 1/(r·Tr) factor dropped) and its limits
//! act on the integrator's state rather than on c.
//! Initialisation: h = 1, q0 = g0 = c0 = Pm0/((MBASE/SBASE)·At) + qNL ∈ [GMIN, GMAX],
//! e0 = 0, Nref = R·c0.
//! States: `e`, `c`, `g`, `q` [pu]. Limits: dc/dt (clamp), c (lag).

use super::blocks::{check_all, ordered};
use super::ieeeg1::BASE_RATIO;
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// HYGOV parameters (PSS/E's order, machine base), then MBASE/SBASE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HygovParams {
    /// Permanent droop R and temporary droop r [pu] (r > 0).
    pub r_perm: f64,
    pub r_temp: f64,
    /// Governor time constant Tr, filter Tf, servo Tg [s] (> 0).
    pub t_r: f64,
    pub t_f: f64,
    pub t_g: f64,
    /// Gate velocity limit VELM [pu/s] (> 0) and gate limits GMAX > GMIN [pu].
    pub velm: f64,
    pub g_max: f64,
    pub g_min: f64,
    /// Water inertia time TW [s] (> 0), turbine gain At (> 0), damping Dturb, no-load
    /// flow qNL [pu].
    pub t_w: f64,
    pub a_t: f64,
    pub d_turb: f64,
    pub q_nl: f64,
    /// MBASE/SBASE.
    pub base_ratio: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// Declared parameters (PSS/E's CON order), then MBASE/SBASE.
pub const PARAMS: [Param; 13] = [
    p("R", "pu/pu", Range::NonNegative),
    p("r", "pu/pu", Range::Positive),
    p("Tr", "s", Range::Positive),
    p("Tf", "s", Range::Positive),
    p("Tg", "s", Range::Positive),
    p("VELM", "pu/s", Range::Positive),
    p("GMAX", "pu", Range::Any),
    p("GMIN", "pu", Range::Any),
    p("TW", "s", Range::Positive),
    p("At", "pu/pu", Range::Positive),
    p("Dturb", "pu/pu", Range::NonNegative),
    p("qNL", "pu", Range::NonNegative),
    BASE_RATIO,
];

const STATES: [StateDef; 4] = [
    StateDef {
        name: "e",
        unit: "pu",
    },
    StateDef {
        name: "c",
        unit: "pu",
    },
    StateDef {
        name: "g",
        unit: "pu",
    },
    StateDef {
        name: "q",
        unit: "pu",
    },
];
const E: usize = 0;
const C: usize = 1;
const G: usize = 2;
const Q: usize = 3;
const RATE: usize = 0;
const GATE: usize = 1;

impl HygovParams {
    fn values(&self) -> [f64; 13] {
        [
            self.r_perm,
            self.r_temp,
            self.t_r,
            self.t_f,
            self.t_g,
            self.velm,
            self.g_max,
            self.g_min,
            self.t_w,
            self.a_t,
            self.d_turb,
            self.q_nl,
            self.base_ratio,
        ]
    }

    /// Check every parameter and GMIN < GMAX.
    pub fn validate(&self, machine: &str) -> Result<(), SimError> {
        check_all(machine, Hygov::NAME, &PARAMS, &self.values())?;
        ordered(machine, Hygov::NAME, "GMIN", self.g_min, "GMAX", self.g_max)
    }
}

/// An initialised HYGOV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hygov {
    pub params: HygovParams,
    /// Speed reference Nref = R·c0 [pu].
    pub n_ref: f64,
    /// ω0 [rad/s].
    pub omega0: f64,
}

impl Hygov {
    /// (ω_dev, de/dt, dc/dt before its clamp, c in `gate`).
    #[inline]
    fn governor<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, gate: LimitState) -> [T; 4] {
        let p = &self.params;
        let w = input.dw * (1.0 / self.omega0);
        let c = Limited::value(gate, x[C], T::from(p.g_min), T::from(p.g_max));
        let de = (-w - c * p.r_perm - x[E] + self.n_ref) * (1.0 / p.t_f);
        let dc = de * (1.0 / p.r_temp) + x[E] * (1.0 / (p.r_temp * p.t_r));
        [w, de, dc, c]
    }
}

impl Device for Hygov {
    type Params = HygovParams;
    const NAME: &'static str = "HYGOV";
    const ROLE: Role = Role::Governor;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<HygovParams, SimError> {
        Ok(HygovParams {
            r_perm: v[0],
            r_temp: v[1],
            t_r: v[2],
            t_f: v[3],
            t_g: v[4],
            velm: v[5],
            g_max: v[6],
            g_min: v[7],
            t_w: v[8],
            a_t: v[9],
            d_turb: v[10],
            q_nl: v[11],
            base_ratio: v[12],
        })
    }

    fn initialize(
        machine: &str,
        params: &HygovParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        params.validate(machine)?;
        let p = params;
        let q0 = eq.p_m / p.base_ratio / p.a_t + p.q_nl;
        if !(p.g_min..=p.g_max).contains(&q0) || q0 <= 0.0 {
            return Err(SimError::DeviceInit {
                machine: machine.into(),
                device: Self::NAME.into(),
                reason: format!(
                    "the initial gate c0 = Pm0/((MBASE/SBASE)·At) + qNL = {q0:.6} pu is outside \
                     [GMIN, GMAX] = [{}, {}] pu (or not > 0)",
                    p.g_min, p.g_max
                ),
            });
        }
        let g = Hygov {
            params: *p,
            n_ref: p.r_perm * q0,
            omega0: eq.omega0,
        };
        Ok((g, vec![0.0, q0, q0, q0]))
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
        let r = x[Q] / x[G];
        let h = r * r;
        (h * (x[Q] - p.q_nl) * p.a_t - x[G] * w * p.d_turb) * p.base_ratio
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
        let [_, de, dc, c] = self.governor(x, input, modes[GATE]);
        let dc = Limited::clamp(modes[RATE], dc, -p.velm, p.velm);
        dx[E] = de;
        // c as a lag of unit time constant toward c + dc/dt: dc/dt, 0 while held.
        dx[C] = Limited::lag(modes[GATE], x[C], x[C] + dc, 1.0);
        dx[G] = (c - x[G]) * (1.0 / p.t_g);
        let r = x[Q] / x[G];
        dx[Q] = (T::from(1.0) - r * r) * (1.0 / p.t_w);
    }

    fn limiter(
        &self,
        j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        modes: &[LimitState],
    ) -> Limiter {
        let p = &self.params;
        let [_, _, dc, _] = self.governor(x, input, modes[GATE]);
        if j == RATE {
            Limiter {
                kind: LimitKind::Clamp,
                x: dc,
                u: dc,
                lo: -p.velm,
                hi: p.velm,
                release_lo: -p.velm,
                release_hi: p.velm,
            }
        } else {
            let dc = Limited::clamp(modes[RATE], dc, -p.velm, p.velm);
            Limiter {
                kind: LimitKind::Lag { state: C },
                x: x[C],
                u: x[C] + dc,
                lo: p.g_min,
                hi: p.g_max,
                release_lo: p.g_min,
                release_hi: p.g_max,
            }
        }
    }
}
