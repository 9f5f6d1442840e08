//! ESST1A, PSS/E's IEEE Std 421.5 ST1A static (potential-source, controlled-rectifier)
//! exciter.
//!
//! With Vt the terminal voltage [pu], Vs the stabilizer signal [pu]:
//! - sensor 1/(1 + sTR) (TR = 0: Vm = Vt);
//! - error e = Vref − Vm − VF (+ Vs when VOS = 1), rate feedback VF = sKF/(1 + sTF)·Efd;
//! - VI = min(max(e, VIMIN), VIMAX);
//! - lead-lags (1 + sTC)/(1 + sTB), (1 + sTC1)/(1 + sTB1) (zero pairs: bypassed): y;
//! - regulator TA·dVA/dt = KA·y − VA, non-windup VAMIN ≤ VA ≤ VAMAX (TA > 0);
//! - VA (+ Vs when VOS = 2); the under-excitation limiter's HV gate (UEL = 2, 3) and the
//!   over-excitation limiter's LV gate take no signal (no limiter models): they pass VA;
//! - field-current limit −KLR·max(IFD − ILR, 0) and the output limits
//!   Vt·VRMIN ≤ Efd ≤ Vt·VRMAX − KC·IFD (a clamp): KLR and KC must be 0, since devices do
//!   not read IFD ([`DeviceInput`]).
//!
//! Initialisation: Efd0 = VA0 ∈ [VAMIN, VAMAX] ∩ [Vt0·VRMIN, Vt0·VRMAX], y0 = VA0/KA =
//! VI0 ∈ [VIMIN, VIMAX], the lead-lags at y0, XF0 = Efd0, Vref = Vt0 + y0.
//! States: [`vm` (TR > 0)], [`xll1` (TB > 0)], [`xll2` (TB1 > 0)], `va`, `xf` [pu].
//! Limits: VI (clamp), VA (lag), Efd (clamp).

use super::blocks::{LeadLag, check_all, ordered, refuse_if};
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// ESST1A parameters (PSS/E's ICONs UEL, VOS, then CONs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esst1aParams {
    /// UEL input code (1, 2, 3; no limiter signal whichever) and stabilizer connection VOS
    /// (1: at the error, 2: at the regulator output).
    pub uel: f64,
    pub vos: f64,
    pub t_r: f64,
    pub vi_max: f64,
    pub vi_min: f64,
    pub t_c: f64,
    pub t_b: f64,
    pub t_c1: f64,
    pub t_b1: f64,
    pub k_a: f64,
    pub t_a: f64,
    pub va_max: f64,
    pub va_min: f64,
    pub vr_max: f64,
    pub vr_min: f64,
    pub k_c: f64,
    pub k_f: f64,
    pub t_f: f64,
    pub k_lr: f64,
    pub i_lr: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// Declared parameters (PSS/E's order).
pub const PARAMS: [Param; 20] = [
    p("UEL", "", Range::NonNegative),
    p("VOS", "", Range::NonNegative),
    p("TR", "s", Range::NonNegative),
    p("VIMAX", "pu", Range::Any),
    p("VIMIN", "pu", Range::Any),
    p("TC", "s", Range::NonNegative),
    p("TB", "s", Range::NonNegative),
    p("TC1", "s", Range::NonNegative),
    p("TB1", "s", Range::NonNegative),
    p("KA", "pu/pu", Range::Positive),
    p("TA", "s", Range::Positive),
    p("VAMAX", "pu", Range::Any),
    p("VAMIN", "pu", Range::Any),
    p("VRMAX", "pu", Range::Any),
    p("VRMIN", "pu", Range::Any),
    p("KC", "pu", Range::NonNegative),
    p("KF", "pu", Range::NonNegative),
    p("TF", "s", Range::Positive),
    p("KLR", "pu", Range::NonNegative),
    p("ILR", "pu", Range::Any),
];

const VI: usize = 0;
const VA: usize = 1;
const EFD: usize = 2;

impl Esst1aParams {
    fn values(&self) -> [f64; 20] {
        [
            self.uel,
            self.vos,
            self.t_r,
            self.vi_max,
            self.vi_min,
            self.t_c,
            self.t_b,
            self.t_c1,
            self.t_b1,
            self.k_a,
            self.t_a,
            self.va_max,
            self.va_min,
            self.vr_max,
            self.vr_min,
            self.k_c,
            self.k_f,
            self.t_f,
            self.k_lr,
            self.i_lr,
        ]
    }

    /// Check every parameter and the rules between them; the two lead-lags.
    pub fn validate(&self, machine: &str) -> Result<[LeadLag; 2], SimError> {
        let n = Esst1a::NAME;
        check_all(machine, n, &PARAMS, &self.values())?;
        refuse_if(
            ![1.0, 2.0, 3.0].contains(&self.uel),
            machine,
            n,
            "UEL",
            self.uel,
            "must be 1, 2 or 3 (PSS/E's UEL input codes)",
        )?;
        refuse_if(
            ![1.0, 2.0].contains(&self.vos),
            machine,
            n,
            "VOS",
            self.vos,
            "must be 1 (stabilizer at the error) or 2 (at the regulator output)",
        )?;
        ordered(machine, n, "VIMIN", self.vi_min, "VIMAX", self.vi_max)?;
        ordered(machine, n, "VAMIN", self.va_min, "VAMAX", self.va_max)?;
        ordered(machine, n, "VRMIN", self.vr_min, "VRMAX", self.vr_max)?;
        let ifd = "must be 0: it needs the field current IFD, which devices do not read yet";
        refuse_if(self.k_c != 0.0, machine, n, "KC", self.k_c, ifd)?;
        refuse_if(self.k_lr != 0.0, machine, n, "KLR", self.k_lr, ifd)?;
        Ok([
            LeadLag::new(machine, n, "TC", self.t_c, "TB", self.t_b)?,
            LeadLag::new(machine, n, "TC1", self.t_c1, "TB1", self.t_b1)?,
        ])
    }
}

/// An initialised ESST1A.
#[derive(Debug, Clone, PartialEq)]
pub struct Esst1a {
    pub params: Esst1aParams,
    pub lead_lags: [LeadLag; 2],
    /// Voltage reference Vref [pu].
    pub v_ref: f64,
    states: Vec<StateDef>,
    vm: Option<usize>,
    ll: [Option<usize>; 2],
    va: usize,
    xf: usize,
}

impl Esst1a {
    /// (unlimited error, Efd's input VA (+ Vs), Efd in `modes`).
    #[inline]
    fn signals<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, m: &[LimitState]) -> [T; 3] {
        let p = &self.params;
        let va = Limited::value(m[VA], x[self.va], T::from(p.va_min), T::from(p.va_max));
        let (vs_err, vs_out) = if p.vos == 1.0 {
            (input.v_s, T::from(0.0))
        } else {
            (T::from(0.0), input.v_s)
        };
        let efd_in = va + vs_out;
        let efd = Limited::value(m[EFD], efd_in, input.v_t * p.vr_min, input.v_t * p.vr_max);
        let vm = self.vm.map_or(input.v_t, |i| x[i]);
        let vf = (efd - x[self.xf]) * (p.k_f / p.t_f);
        [vs_err - vm - vf + self.v_ref, efd_in, efd]
    }

    /// The lead-lags' inputs and KA·y for VI.
    #[inline]
    fn regulator<T: Scalar>(&self, x: &[T], vi: T) -> ([T; 2], T) {
        let y1 = self.lead_lags[0].output(self.ll[0].map(|i| x[i]), vi);
        let y2 = self.lead_lags[1].output(self.ll[1].map(|i| x[i]), y1);
        ([vi, y1], y2 * self.params.k_a)
    }
}

impl Device for Esst1a {
    type Params = Esst1aParams;
    const NAME: &'static str = "ESST1A";
    const ROLE: Role = Role::Exciter;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<Esst1aParams, SimError> {
        Ok(Esst1aParams {
            uel: v[0],
            vos: v[1],
            t_r: v[2],
            vi_max: v[3],
            vi_min: v[4],
            t_c: v[5],
            t_b: v[6],
            t_c1: v[7],
            t_b1: v[8],
            k_a: v[9],
            t_a: v[10],
            va_max: v[11],
            va_min: v[12],
            vr_max: v[13],
            vr_min: v[14],
            k_c: v[15],
            k_f: v[16],
            t_f: v[17],
            k_lr: v[18],
            i_lr: v[19],
        })
    }

    fn initialize(
        machine: &str,
        params: &Esst1aParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let lead_lags = params.validate(machine)?;
        let p = params;
        let fail = |reason: String| SimError::DeviceInit {
            machine: machine.into(),
            device: Self::NAME.into(),
            reason,
        };
        let (lo, hi) = (
            p.va_min.max(p.vr_min * eq.v_t),
            p.va_max.min(p.vr_max * eq.v_t),
        );
        if !(lo..=hi).contains(&eq.efd) {
            return Err(fail(format!(
                "the initial field voltage Efd0 = VA0 = {:.6} pu is outside [VAMIN, VAMAX] ∩ \
                 [VRMIN·Vt0, VRMAX·Vt0] = [{lo:.6}, {hi:.6}] pu",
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
        let ll = [
            lead_lags[0].has_state().then(|| slot("xll1", y0)),
            lead_lags[1].has_state().then(|| slot("xll2", y0)),
        ];
        let va = slot("va", eq.efd);
        let xf = slot("xf", eq.efd);
        let d = Esst1a {
            params: *p,
            lead_lags,
            v_ref: eq.v_t + y0,
            states,
            vm,
            ll,
            va,
            xf,
        };
        Ok((d, x0))
    }

    fn states(&self) -> &[StateDef] {
        &self.states
    }

    fn n_limits(&self) -> usize {
        3
    }

    #[inline]
    fn output<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, modes: &[LimitState]) -> T {
        self.signals(x, input, modes)[2]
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
        let [e, _, efd] = self.signals(x, input, modes);
        let vi = Limited::clamp(modes[VI], e, p.vi_min, p.vi_max);
        let (ins, ka_y) = self.regulator(x, vi);
        if let Some(i) = self.vm {
            dx[i] = (input.v_t - x[i]) * (1.0 / p.t_r);
        }
        for ((ll, block), u) in self.ll.iter().zip(&self.lead_lags).zip(ins) {
            if let Some(i) = *ll {
                dx[i] = block.rate(x[i], u);
            }
        }
        dx[self.va] = Limited::lag(modes[VA], x[self.va], ka_y, p.t_a);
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
        let [e, efd_in, _] = self.signals(x, input, modes);
        let clamp = |u: f64, lo: f64, hi: f64| Limiter {
            kind: LimitKind::Clamp,
            x: u,
            u,
            lo,
            hi,
            release_lo: lo,
            release_hi: hi,
        };
        match j {
            VI => clamp(e, p.vi_min, p.vi_max),
            VA => {
                let vi = Limited::clamp(modes[VI], e, p.vi_min, p.vi_max);
                let (_, ka_y) = self.regulator(x, vi);
                Limiter {
                    kind: LimitKind::Lag { state: self.va },
                    x: x[self.va],
                    u: ka_y,
                    lo: p.va_min,
                    hi: p.va_max,
                    release_lo: p.va_min,
                    release_hi: p.va_max,
                }
            }
            _ => clamp(efd_in, input.v_t * p.vr_min, input.v_t * p.vr_max),
        }
    }
}
