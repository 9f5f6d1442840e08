//! EXST1, PSS/E's IEEE type ST1 static (potential-source, controlled-rectifier) exciter.
//!
//! With Vt the terminal voltage [pu], Vs the stabilizer signal [pu]:
//! - sensor 1/(1 + sTR) (TR = 0: Vm = Vt);
//! - error e = Vref + Vs − Vm − VF, rate feedback VF = sKF/(1 + sTF)·Efd:
//!   TF·dXF/dt = Efd − XF, VF = (KF/TF)(Efd − XF);
//! - VI = min(max(e, VIMIN), VIMAX) (a clamp);
//! - lead-lag (1 + sTC)/(1 + sTB) (TB = TC = 0: bypassed): y;
//! - regulator TA·dVA/dt = KA·y − VA;
//! - Efd = min(max(VA, Vt·VRMIN), Vt·VRMAX − KC·IFD) (a clamp of the output).
//!
//! Readings of the PSS/E diagram (ANDES differs): the output limits are proportional to
//! Vt (ANDES: VRMIN, VRMAX − KC·XadIfd, not scaled) and the rate feedback takes the
//! limited Efd (ANDES: the regulator output before the limit). The limit acts on the
//! output: VA itself is not held (a windup output limit, as drawn).
//! KC > 0 needs the field current IFD, which devices do not read ([`DeviceInput`]):
//! refused; TA > 0 (TA = 0, an algebraic regulator, refused).
//! Initialisation: VA0 = Efd0 ∈ [Vt0·VRMIN, Vt0·VRMAX], y0 = Efd0/KA = VI0 ∈ [VIMIN,
//! VIMAX], XLL0 = y0, XF0 = Efd0, Vref = Vt0 + y0.
//! States: [`vm` (TR > 0)], [`xll` (TB > 0)], `va`, `xf` [pu]. Limits: VI (clamp), Efd
//! (clamp).

use super::blocks::{LeadLag, check_all, ordered, refuse_if};
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// EXST1 parameters (PSS/E's order and names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exst1Params {
    /// Sensor time constant TR [s] (0: none).
    pub t_r: f64,
    /// Error limits VIMAX > VIMIN [pu].
    pub vi_max: f64,
    pub vi_min: f64,
    /// Lead TC and lag TB [s] (0: bypassed).
    pub t_c: f64,
    pub t_b: f64,
    /// Regulator gain KA [pu/pu] and time constant TA [s].
    pub k_a: f64,
    pub t_a: f64,
    /// Output limits per unit of Vt: VRMAX > VRMIN.
    pub vr_max: f64,
    pub vr_min: f64,
    /// Rectifier loading factor KC [pu] (must be 0: no IFD input).
    pub k_c: f64,
    /// Rate feedback gain KF [pu] and time constant TF [s] (> 0).
    pub k_f: f64,
    pub t_f: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// Declared parameters (PSS/E's CON order).
pub const PARAMS: [Param; 12] = [
    p("TR", "s", Range::NonNegative),
    p("VIMAX", "pu", Range::Any),
    p("VIMIN", "pu", Range::Any),
    p("TC", "s", Range::NonNegative),
    p("TB", "s", Range::NonNegative),
    p("KA", "pu/pu", Range::Positive),
    p("TA", "s", Range::Positive),
    p("VRMAX", "pu", Range::Any),
    p("VRMIN", "pu", Range::Any),
    p("KC", "pu", Range::NonNegative),
    p("KF", "pu", Range::NonNegative),
    p("TF", "s", Range::Positive),
];

impl Exst1Params {
    fn values(&self) -> [f64; 12] {
        [
            self.t_r,
            self.vi_max,
            self.vi_min,
            self.t_c,
            self.t_b,
            self.k_a,
            self.t_a,
            self.vr_max,
            self.vr_min,
            self.k_c,
            self.k_f,
            self.t_f,
        ]
    }

    /// Check every parameter and the rules between them; the lead-lag.
    pub fn validate(&self, machine: &str) -> Result<LeadLag, SimError> {
        let n = Exst1::NAME;
        check_all(machine, n, &PARAMS, &self.values())?;
        ordered(machine, n, "VIMIN", self.vi_min, "VIMAX", self.vi_max)?;
        ordered(machine, n, "VRMIN", self.vr_min, "VRMAX", self.vr_max)?;
        refuse_if(
            self.k_c != 0.0,
            machine,
            n,
            "KC",
            self.k_c,
            "must be 0: the limit Vt·VRMAX − KC·IFD needs the field current IFD, which \
             devices do not read yet",
        )?;
        LeadLag::new(machine, n, "TC", self.t_c, "TB", self.t_b)
    }
}

/// An initialised EXST1.
#[derive(Debug, Clone, PartialEq)]
pub struct Exst1 {
    pub params: Exst1Params,
    pub lead_lag: LeadLag,
    /// Voltage reference Vref [pu].
    pub v_ref: f64,
    states: Vec<StateDef>,
    vm: Option<usize>,
    xll: Option<usize>,
    va: usize,
    xf: usize,
}

/// Limit indices.
const VI: usize = 0;
const EFD: usize = 1;

impl Exst1 {
    /// Efd's bounds at Vt.
    #[inline]
    fn efd_bounds<T: Scalar>(&self, v_t: T) -> (T, T) {
        (v_t * self.params.vr_min, v_t * self.params.vr_max)
    }

    /// The unlimited error e.
    #[inline]
    fn error<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, efd: T) -> T {
        let p = &self.params;
        let vm = self.vm.map_or(input.v_t, |i| x[i]);
        let vf = (efd - x[self.xf]) * (p.k_f / p.t_f);
        input.v_s - vm - vf + self.v_ref
    }

    /// Efd in mode `mode` and its unlimited value VA.
    #[inline]
    fn efd<T: Scalar>(&self, x: &[T], v_t: T, mode: LimitState) -> T {
        let (lo, hi) = self.efd_bounds(v_t);
        Limited::value(mode, x[self.va], lo, hi)
    }
}

impl Device for Exst1 {
    type Params = Exst1Params;
    const NAME: &'static str = "EXST1";
    const ROLE: Role = Role::Exciter;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<Exst1Params, SimError> {
        Ok(Exst1Params {
            t_r: v[0],
            vi_max: v[1],
            vi_min: v[2],
            t_c: v[3],
            t_b: v[4],
            k_a: v[5],
            t_a: v[6],
            vr_max: v[7],
            vr_min: v[8],
            k_c: v[9],
            k_f: v[10],
            t_f: v[11],
        })
    }

    fn initialize(
        machine: &str,
        params: &Exst1Params,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let lead_lag = params.validate(machine)?;
        let p = params;
        let fail = |reason: String| SimError::DeviceInit {
            machine: machine.into(),
            device: Self::NAME.into(),
            reason,
        };
        let (lo, hi) = (p.vr_min * eq.v_t, p.vr_max * eq.v_t);
        if !(lo..=hi).contains(&eq.efd) {
            return Err(fail(format!(
                "the initial field voltage Efd0 = {:.6} pu is outside [VRMIN·Vt0, VRMAX·Vt0] = \
                 [{lo:.6}, {hi:.6}] pu",
                eq.efd
            )));
        }
        let y0 = eq.efd / p.k_a;
        if !(p.vi_min..=p.vi_max).contains(&y0) {
            return Err(fail(format!(
                "the initial error VI0 = Efd0/KA = {y0:.6} pu is outside [VIMIN, VIMAX] = [{}, {}] pu",
                p.vi_min, p.vi_max
            )));
        }
        let mut states = Vec::new();
        let mut x0 = Vec::new();
        let mut slot = |name: &'static str, v: f64| {
            states.push(StateDef { name, unit: "pu" });
            x0.push(v);
            x0.len() - 1
        };
        let vm = (p.t_r > 0.0).then(|| slot("vm", eq.v_t));
        let xll = lead_lag.has_state().then(|| slot("xll", y0));
        let va = slot("va", eq.efd);
        let xf = slot("xf", eq.efd);
        let d = Exst1 {
            params: *p,
            lead_lag,
            v_ref: eq.v_t + y0,
            states,
            vm,
            xll,
            va,
            xf,
        };
        Ok((d, x0))
    }

    fn states(&self) -> &[StateDef] {
        &self.states
    }

    fn n_limits(&self) -> usize {
        2
    }

    #[inline]
    fn output<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, modes: &[LimitState]) -> T {
        self.efd(x, input.v_t, modes[EFD])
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
        let efd = self.efd(x, input.v_t, modes[EFD]);
        let vi = Limited::clamp(modes[VI], self.error(x, input, efd), p.vi_min, p.vi_max);
        if let Some(i) = self.vm {
            dx[i] = (input.v_t - x[i]) * (1.0 / p.t_r);
        }
        let y = self.lead_lag.output(self.xll.map(|i| x[i]), vi);
        if let Some(i) = self.xll {
            dx[i] = self.lead_lag.rate(x[i], vi);
        }
        dx[self.va] = (y * p.k_a - x[self.va]) * (1.0 / p.t_a);
        dx[self.xf] = (efd - x[self.xf]) * (1.0 / p.t_f);
    }

    fn limiter(
        &self,
        j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        modes: &[LimitState],
    ) -> Limiter {
        let p = &self.params;
        let (u, lo, hi) = if j == VI {
            let efd = self.efd(x, input.v_t, modes[EFD]);
            (self.error(x, input, efd), p.vi_min, p.vi_max)
        } else {
            let (lo, hi) = self.efd_bounds(input.v_t);
            (x[self.va], lo, hi)
        };
        Limiter {
            kind: LimitKind::Clamp,
            x: u,
            u,
            lo,
            hi,
            release_lo: lo,
            release_hi: hi,
        }
    }
}
