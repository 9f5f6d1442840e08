//! IEEE DC1A-type exciter (IEEE Std 421.5-2016, §5.1), as in the IEEE 39-bus benchmark
//! data; rate feedback from Efd, regulator limits scaled by the terminal voltage.
//!
//! With Vt the terminal voltage [pu], Vs the stabilizer signal [pu]:
//! - sensor (TR > 0): TR·dVm/dt = Vt − Vm; TR = 0: Vm = Vt;
//! - rate feedback: VF = (KF/TF)(Efd − XF), TF·dXF/dt = Efd − XF;
//! - error e = Vref + Vs − Vm − VF; lead-lag (1 + sTC)/(1 + sTB) (TB > 0):
//!   TB·dXLL/dt = e − XLL, y = (TC/TB)(e − XLL) + XLL; TB = 0: y = e (then TC = 0);
//! - regulator: TA·dVR/dt = KA·y − VR, non-windup VRMIN·Vt ≤ VR ≤ VRMAX·Vt; held at a
//!   moving bound b = VRMAX·Vt, VR follows it while KA·y ≥ b + TA·db/dt (the sliding
//!   mode of [`super::limiter`]);
//! - exciter: TE·dEfd/dt = VR − KE·Efd − SE(Efd)·Efd, Efd not limited;
//! - saturation through (E1, SE1), (E2, SE2): SE(Efd)·Efd = B·(Efd − A)² for Efd > A,
//!   else 0, with a = √(SE1·E1/(SE2·E2)), A = E2 − (E1 − E2)/(a − 1),
//!   B = SE2·E2·(a − 1)²/(E1 − E2)²; SE1 = SE2 = 0: no saturation.
//!
//! Initialisation: VR0 = KE·Efd0 + SE(Efd0)·Efd0, XF0 = Efd0, XLL0 = VR0/KA, Vm0 = Vt0,
//! Vref = Vt0 + VR0/KA; VR0 must lie inside its limits.
//! States: [`vm` (TR > 0)], [`xll` (TB > 0)], `vr`, `efd`, `xf` [pu]. One limit: VR.

use super::{
    Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param, Range, Role,
    param_error,
};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// DC1A parameters (pu on the machine's field base as tabulated, time constants in s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dc1aParams {
    /// Sensor time constant TR [s] (≥ 0; 0: no sensor lag).
    pub t_r: f64,
    /// Regulator gain KA [pu/pu] (> 0).
    pub k_a: f64,
    /// Regulator time constant TA [s] (> 0).
    pub t_a: f64,
    /// Lead-lag lag time constant TB [s] (≥ 0; 0: bypassed).
    pub t_b: f64,
    /// Lead-lag lead time constant TC [s] (≥ 0; 0 when TB = 0).
    pub t_c: f64,
    /// Exciter constant KE [pu] (any sign: negative = self-excited).
    pub k_e: f64,
    /// Exciter time constant TE [s] (> 0).
    pub t_e: f64,
    /// Rate-feedback gain KF [pu] (≥ 0).
    pub k_f: f64,
    /// Rate-feedback time constant TF [s] (> 0).
    pub t_f: f64,
    /// Regulator limits per unit of Vt: VRMIN·Vt ≤ VR ≤ VRMAX·Vt (VRMIN < VRMAX).
    pub vr_min: f64,
    pub vr_max: f64,
    /// Saturation points: SE(E1) = SE1, SE(E2) = SE2 (E1 ≠ E2 > 0, SE ≥ 0).
    pub e1: f64,
    pub se1: f64,
    pub e2: f64,
    pub se2: f64,
}

/// Declared parameters (name as in the data, unit, range).
pub const PARAMS: [Param; 15] = [
    Param {
        name: "TR",
        unit: "s",
        range: Range::NonNegative,
    },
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
    Param {
        name: "TB",
        unit: "s",
        range: Range::NonNegative,
    },
    Param {
        name: "TC",
        unit: "s",
        range: Range::NonNegative,
    },
    Param {
        name: "KE",
        unit: "pu",
        range: Range::Any,
    },
    Param {
        name: "TE",
        unit: "s",
        range: Range::Positive,
    },
    Param {
        name: "KF",
        unit: "pu",
        range: Range::NonNegative,
    },
    Param {
        name: "TF",
        unit: "s",
        range: Range::Positive,
    },
    Param {
        name: "VRMIN",
        unit: "pu",
        range: Range::Any,
    },
    Param {
        name: "VRMAX",
        unit: "pu",
        range: Range::Any,
    },
    Param {
        name: "E1",
        unit: "pu",
        range: Range::Positive,
    },
    Param {
        name: "SE1",
        unit: "pu",
        range: Range::NonNegative,
    },
    Param {
        name: "E2",
        unit: "pu",
        range: Range::Positive,
    },
    Param {
        name: "SE2",
        unit: "pu",
        range: Range::NonNegative,
    },
];

/// Saturation SE(Efd)·Efd = B·(Efd − A)² for Efd > A (B = 0: none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    pub a: f64,
    pub b: f64,
}

impl Saturation {
    /// SE(Efd)·Efd [pu].
    #[inline]
    pub fn eval<T: Scalar>(&self, efd: T) -> T {
        if self.b > 0.0 && efd.re() > self.a {
            let d = efd - self.a;
            d * d * self.b
        } else {
            T::from(0.0)
        }
    }
}

impl Dc1aParams {
    /// Check every parameter against its declaration and the rules between them; the
    /// saturation constants (A, B) of the two points.
    pub fn validate(&self, machine: &str) -> Result<Saturation, SimError> {
        let p = self;
        let name = Dc1a::NAME;
        let values = [
            p.t_r, p.k_a, p.t_a, p.t_b, p.t_c, p.k_e, p.t_e, p.k_f, p.t_f, p.vr_min, p.vr_max,
            p.e1, p.se1, p.e2, p.se2,
        ];
        for (spec, v) in PARAMS.iter().zip(values) {
            spec.check(machine, name, v)?;
        }
        if p.vr_min >= p.vr_max {
            return Err(param_error(
                machine,
                name,
                "VRMIN",
                p.vr_min,
                &format!("must be < VRMAX = {}", p.vr_max),
            ));
        }
        if p.t_b == 0.0 && p.t_c != 0.0 {
            return Err(param_error(
                machine,
                name,
                "TC",
                p.t_c,
                "must be 0 when TB = 0 (a lead without lag)",
            ));
        }
        saturation(p).map_err(|reason| param_error(machine, name, "SE2", p.se2, &reason))
    }
}

/// A, B of SE(Efd)·Efd = B (Efd − A)² through (E1, SE1), (E2, SE2).
fn saturation(p: &Dc1aParams) -> Result<Saturation, String> {
    if p.se1 == 0.0 && p.se2 == 0.0 {
        return Ok(Saturation { a: 0.0, b: 0.0 });
    }
    if p.se1 == 0.0 || p.se2 == 0.0 || p.e1 == p.e2 {
        return Err(format!(
            "the saturation points (E1, SE1) = ({}, {}), (E2, SE2) = ({}, {}) define no curve B·(Efd − A)²: \
             both SE must be > 0 (or both 0) and E1 ≠ E2",
            p.e1, p.se1, p.e2, p.se2
        ));
    }
    let a = (p.se1 * p.e1 / (p.se2 * p.e2)).sqrt();
    if (a - 1.0).abs() < 1e-12 {
        return Err("SE1·E1 = SE2·E2: the two points define no curve B·(Efd − A)²".into());
    }
    let big_a = p.e2 - (p.e1 - p.e2) / (a - 1.0);
    let b = p.se2 * p.e2 * (a - 1.0).powi(2) / (p.e1 - p.e2).powi(2);
    Ok(Saturation { a: big_a, b })
}

/// An initialised DC1A.
#[derive(Debug, Clone, PartialEq)]
pub struct Dc1a {
    pub params: Dc1aParams,
    pub saturation: Saturation,
    /// Voltage reference Vref [pu].
    pub v_ref: f64,
    states: Vec<StateDef>,
    vm: Option<usize>,
    xll: Option<usize>,
    vr: usize,
    efd: usize,
    xf: usize,
}

impl Dc1a {
    /// Index of Efd in the device block.
    pub fn efd_index(&self) -> usize {
        self.efd
    }
    /// Index of VR in the device block.
    pub fn vr_index(&self) -> usize {
        self.vr
    }

    /// VR's limits at Vt.
    #[inline]
    fn vr_bounds<T: Scalar>(&self, v_t: T) -> (T, T) {
        (v_t * self.params.vr_min, v_t * self.params.vr_max)
    }

    /// (regulator input KA·y, y's lead-lag derivative input e, VR's value) at x.
    #[inline]
    fn signals<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, mode: LimitState) -> (T, T, T) {
        let p = &self.params;
        let vm = self.vm.map_or(input.v_t, |i| x[i]);
        let vf = (x[self.efd] - x[self.xf]) * (p.k_f / p.t_f);
        let e = input.v_s - vm - vf + self.v_ref;
        let y = match self.xll {
            Some(i) => (e - x[i]) * (p.t_c / p.t_b) + x[i],
            None => e,
        };
        let (lo, hi) = self.vr_bounds(input.v_t);
        (y * p.k_a, e, Limited::value(mode, x[self.vr], lo, hi))
    }
}

impl Device for Dc1a {
    type Params = Dc1aParams;
    const NAME: &'static str = "DC1A";
    const ROLE: Role = Role::Exciter;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<Dc1aParams, SimError> {
        Ok(Dc1aParams {
            t_r: v[0],
            k_a: v[1],
            t_a: v[2],
            t_b: v[3],
            t_c: v[4],
            k_e: v[5],
            t_e: v[6],
            k_f: v[7],
            t_f: v[8],
            vr_min: v[9],
            vr_max: v[10],
            e1: v[11],
            se1: v[12],
            e2: v[13],
            se2: v[14],
        })
    }

    fn field_state(&self) -> Option<usize> {
        Some(self.efd)
    }

    /// VR's limits are VRMIN·Vt and VRMAX·Vt.
    fn moving_bounds(&self) -> bool {
        true
    }

    /// Vref = Vt0 + VR0/KA, so TA·dVR/dt = KA·(Vref − Vt) − VR holds to KA·ε·Vt/TA:
    /// named when that reaches a tenth of the derivative tolerance.
    fn equilibrium_note(&self, machine: &str) -> Option<String> {
        let p = &self.params;
        let residual = p.k_a * f64::EPSILON / p.t_a;
        (residual >= 0.1 * crate::state::INIT_DERIVATIVE_TOLERANCE).then(|| {
            format!(
                "; the DC1A exciter of {machine} has KA = {:e} pu/pu (controls table column \
                 DC_KA) with TA = {} s: Vref = Vt0 + VR0/KA holds the regulator's \
                 equilibrium only to KA·ε/TA = {:.1e} pu/s — a regulator gain that \
                 large is not physical (the benchmark's DC_KA are near 10)",
                p.k_a, p.t_a, residual
            )
        })
    }

    fn initialize(
        machine: &str,
        params: &Dc1aParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let saturation = params.validate(machine)?;
        let p = params;
        let vr0 = p.k_e * eq.efd + saturation.eval(eq.efd);
        let (lo, hi) = (p.vr_min * eq.v_t, p.vr_max * eq.v_t);
        if !(lo..=hi).contains(&vr0) {
            return Err(SimError::DeviceInit {
                machine: machine.into(),
                device: Self::NAME.into(),
                reason: format!(
                    "initial regulator output VR0 = (KE + SE(Efd0))·Efd0 = {vr0:.6} pu (Efd0 = {:.6} pu) \
                     is outside its limits [VRMIN·Vt0, VRMAX·Vt0] = [{lo:.6}, {hi:.6}] pu",
                    eq.efd
                ),
            });
        }
        let mut states = Vec::new();
        let mut x0 = Vec::new();
        let mut slot = |name: &'static str, v: f64| {
            states.push(StateDef { name, unit: "pu" });
            x0.push(v);
            x0.len() - 1
        };
        let vm = (p.t_r > 0.0).then(|| slot("vm", eq.v_t));
        let xll = (p.t_b > 0.0).then(|| slot("xll", vr0 / p.k_a));
        let vr = slot("vr", vr0);
        let efd = slot("efd", eq.efd);
        let xf = slot("xf", eq.efd);
        let d = Dc1a {
            params: *p,
            saturation,
            v_ref: eq.v_t + vr0 / p.k_a,
            states,
            vm,
            xll,
            vr,
            efd,
            xf,
        };
        Ok((d, x0))
    }

    fn states(&self) -> &[StateDef] {
        &self.states
    }

    fn n_limits(&self) -> usize {
        1
    }

    #[inline]
    fn output<T: Scalar>(&self, x: &[T], _input: &DeviceInput<T>, _modes: &[LimitState]) -> T {
        x[self.efd]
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
        let (u, e, vr) = self.signals(x, input, modes[0]);
        if let Some(i) = self.vm {
            dx[i] = (input.v_t - x[i]) * (1.0 / p.t_r);
        }
        if let Some(i) = self.xll {
            dx[i] = (e - x[i]) * (1.0 / p.t_b);
        }
        dx[self.vr] = Limited::lag(modes[0], x[self.vr], u, p.t_a);
        let efd = x[self.efd];
        dx[self.efd] = (vr - efd * p.k_e - self.saturation.eval(efd)) * (1.0 / p.t_e);
        dx[self.xf] = (efd - x[self.xf]) * (1.0 / p.t_f);
    }

    fn limiter(
        &self,
        _j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        modes: &[LimitState],
    ) -> Limiter {
        let (u, _, _) = self.signals(x, input, modes[0]);
        let (lo, hi) = self.vr_bounds(input.v_t);
        // The bounds move with Vt: held, VR follows them while its free rate
        // (u − b)/TA would carry it beyond, i.e. while u is beyond b + TA·db/dt.
        let ta = self.params.t_a;
        Limiter {
            kind: LimitKind::Lag { state: self.vr },
            x: x[self.vr],
            u,
            lo,
            hi,
            release_lo: lo + ta * self.params.vr_min * input.dv_t,
            release_hi: hi + ta * self.params.vr_max * input.dv_t,
        }
    }
}
