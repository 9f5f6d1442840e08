//! ESST3A, PSS/E's IEEE type ST3A static exciter (IEEE Std 421.5-1992 §7.3): a
//! compound-source rectifier with an inner field-voltage loop.
//!
//! With Vt the terminal voltage [pu], Vs the stabilizer signal [pu]:
//! - sensor 1/(1 + sTR) (TR = 0: Vm = Vt); VI = min(max(Vref + Vs − Vm, VIMIN), VIMAX);
//! - lead-lag (1 + sTC)/(1 + sTB) (TB = TC = 0: bypassed): y;
//! - regulator KA/(1 + sTA), non-windup VRMIN ≤ VR ≤ VRMAX (TA = 0: VR = KA·y clamped);
//! - inner loop TM·dVM/dt = KM·(VR − VG) − VM, non-windup VMMIN ≤ VM ≤ VMMAX,
//!   VG = min(KG·Efd, VGMAX);
//! - power source VE = |KP·e^{jθP}·Vt + j(KI + KP·e^{jθP}·XL)·It| (phasors, θP in
//!   degrees), IN = KC·IFD/VE, FEX = FEX(IN) (the rectifier regulation curve:
//!   1 − 0.577·IN up to 0.433, √(0.75 − IN²) up to 0.75, 1.732·(1 − IN) up to 1, then 0),
//!   VB = min(VE·FEX, VBMAX);
//! - Efd = VB·VM.
//!
//! Devices read Vt's magnitude only ([`DeviceInput`]): with KI = 0, XL = 0 and KC = 0,
//! VE = KP·Vt and FEX = 1 need nothing more, and that is what [`Device`] runs; data with
//! KI, XL or KC ≠ 0 (ANDES's IEEE 14 records) are refused, naming the parameter, until the
//! device input carries the terminal current phasor and the field current. The full
//! power-source law is [`Esst3a::source_voltage`] and [`fex`].
//! Initialisation: VB0 = min(VE0·FEX0, VBMAX) > 0, VM0 = Efd0/VB0 ∈ [VMMIN, VMMAX],
//! VG0 = min(KG·Efd0, VGMAX), VR0 = VM0/KM + VG0 ∈ [VRMIN, VRMAX], y0 = VR0/KA = VI0 ∈
//! [VIMIN, VIMAX], Vref = Vt0 + VI0.
//! States: [`vm_s` (TR > 0)], [`xll` (TB > 0)], [`vr` (TA > 0)], `vm` [pu]. Limits: VI,
//! VR, VM, VB, VG.

use super::blocks::{LeadLag, check_all, ordered, refuse_if};
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// ESST3A parameters (PSS/E's order and names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esst3aParams {
    pub t_r: f64,
    pub vi_max: f64,
    pub vi_min: f64,
    pub k_m: f64,
    pub t_c: f64,
    pub t_b: f64,
    pub k_a: f64,
    pub t_a: f64,
    pub vr_max: f64,
    pub vr_min: f64,
    pub k_g: f64,
    pub k_p: f64,
    pub k_i: f64,
    pub vb_max: f64,
    pub k_c: f64,
    pub x_l: f64,
    pub vg_max: f64,
    /// θP [degrees].
    pub theta_p: f64,
    pub t_m: f64,
    pub vm_max: f64,
    pub vm_min: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// Declared parameters (PSS/E's CON order).
pub const PARAMS: [Param; 21] = [
    p("TR", "s", Range::NonNegative),
    p("VIMAX", "pu", Range::Any),
    p("VIMIN", "pu", Range::Any),
    p("KM", "pu/pu", Range::Positive),
    p("TC", "s", Range::NonNegative),
    p("TB", "s", Range::NonNegative),
    p("KA", "pu/pu", Range::Positive),
    p("TA", "s", Range::NonNegative),
    p("VRMAX", "pu", Range::Any),
    p("VRMIN", "pu", Range::Any),
    p("KG", "pu/pu", Range::NonNegative),
    p("KP", "pu/pu", Range::Positive),
    p("KI", "pu/pu", Range::NonNegative),
    p("VBMAX", "pu", Range::Positive),
    p("KC", "pu", Range::NonNegative),
    p("XL", "pu", Range::NonNegative),
    p("VGMAX", "pu", Range::Positive),
    p("THETAP", "deg", Range::Any),
    p("TM", "s", Range::Positive),
    p("VMMAX", "pu", Range::Any),
    p("VMMIN", "pu", Range::Any),
];

/// The rectifier regulation function FEX(IN) (IEEE Std 421.5 annex D).
#[inline]
pub fn fex<T: Scalar>(i_n: T) -> T {
    let v = i_n.re();
    if v <= 0.0 {
        T::from(1.0)
    } else if v <= 0.433 {
        T::from(1.0) - i_n * 0.577
    } else if v <= 0.75 {
        (T::from(0.75) - i_n * i_n).sqrt()
    } else if v <= 1.0 {
        (T::from(1.0) - i_n) * 1.732
    } else {
        T::from(0.0)
    }
}

impl Esst3aParams {
    fn values(&self) -> [f64; 21] {
        [
            self.t_r,
            self.vi_max,
            self.vi_min,
            self.k_m,
            self.t_c,
            self.t_b,
            self.k_a,
            self.t_a,
            self.vr_max,
            self.vr_min,
            self.k_g,
            self.k_p,
            self.k_i,
            self.vb_max,
            self.k_c,
            self.x_l,
            self.vg_max,
            self.theta_p,
            self.t_m,
            self.vm_max,
            self.vm_min,
        ]
    }

    /// Check every parameter and the rules between them; the lead-lag.
    pub fn validate(&self, machine: &str) -> Result<LeadLag, SimError> {
        let n = Esst3a::NAME;
        check_all(machine, n, &PARAMS, &self.values())?;
        ordered(machine, n, "VIMIN", self.vi_min, "VIMAX", self.vi_max)?;
        ordered(machine, n, "VRMIN", self.vr_min, "VRMAX", self.vr_max)?;
        ordered(machine, n, "VMMIN", self.vm_min, "VMMAX", self.vm_max)?;
        let needs = |term: &str, input: &str| {
            format!(
                "must be 0: {term} needs the {input}, which devices do not read yet (only |Vt|)"
            )
        };
        let it = "terminal current phasor It";
        refuse_if(
            self.k_i != 0.0,
            machine,
            n,
            "KI",
            self.k_i,
            &needs("the source term j·KI·It", it),
        )?;
        refuse_if(
            self.x_l != 0.0,
            machine,
            n,
            "XL",
            self.x_l,
            &needs("the source term j·KP·XL·It", it),
        )?;
        refuse_if(
            self.k_c != 0.0,
            machine,
            n,
            "KC",
            self.k_c,
            &needs("the rectifier loading IN = KC·IFD/VE", "field current IFD"),
        )?;
        LeadLag::new(machine, n, "TC", self.t_c, "TB", self.t_b)
    }
}

/// An initialised ESST3A.
#[derive(Debug, Clone, PartialEq)]
pub struct Esst3a {
    pub params: Esst3aParams,
    pub lead_lag: LeadLag,
    /// Voltage reference Vref [pu].
    pub v_ref: f64,
    states: Vec<StateDef>,
    vs: Option<usize>,
    xll: Option<usize>,
    vr: Option<usize>,
    vm: usize,
}

/// Limit indices.
const VI: usize = 0;
const VR: usize = 1;
const VM: usize = 2;
const VB: usize = 3;
const VG: usize = 4;

/// The signals of one evaluation.
struct Signals<T> {
    /// Unlimited error and its clamp's input.
    e: T,
    vi: T,
    /// KA·y (the regulator's input).
    ka_y: T,
    vr: T,
    /// VE·FEX (VB's input) and VB.
    vb_in: T,
    efd: T,
    /// KG·Efd (VG's input) and VG.
    kg_efd: T,
    vg: T,
}

impl Esst3a {
    /// VE = |KP·e^{jθP}·Vt + j(KI + KP·e^{jθP}·XL)·It| for phasors Vt = (re, im),
    /// It = (re, im) on the machine's base, in any common frame.
    pub fn source_voltage<T: Scalar>(p: &Esst3aParams, vt: (T, T), it: (T, T)) -> T {
        let th = p.theta_p.to_radians();
        let (kr, ki) = (p.k_p * th.cos(), p.k_p * th.sin());
        // a = kp·Vt; c = j(KI + kp·XL) = (−ki·XL) + j(KI + kr·XL); b = c·It.
        let ar = vt.0 * kr - vt.1 * ki;
        let ai = vt.0 * ki + vt.1 * kr;
        let (cr, ci) = (-ki * p.x_l, p.k_i + kr * p.x_l);
        let br = it.0 * cr - it.1 * ci;
        let bi = it.0 * ci + it.1 * cr;
        let (re, im) = (ar + br, ai + bi);
        (re * re + im * im).sqrt()
    }

    #[inline]
    fn signals<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, m: &[LimitState]) -> Signals<T> {
        let p = &self.params;
        let vmeas = self.vs.map_or(input.v_t, |i| x[i]);
        let e = input.v_s - vmeas + self.v_ref;
        let vi = Limited::clamp(m[VI], e, p.vi_min, p.vi_max);
        let y = self.lead_lag.output(self.xll.map(|i| x[i]), vi);
        let ka_y = y * p.k_a;
        let vr = match self.vr {
            Some(i) => Limited::value(m[VR], x[i], T::from(p.vr_min), T::from(p.vr_max)),
            None => Limited::clamp(m[VR], ka_y, p.vr_min, p.vr_max),
        };
        // KI = XL = KC = 0 (validated): VE = KP·|Vt|, FEX = 1.
        let vb_in = input.v_t * p.k_p * fex(T::from(0.0));
        let vb = Limited::clamp(m[VB], vb_in, f64::NEG_INFINITY, p.vb_max);
        let vm = Limited::value(m[VM], x[self.vm], T::from(p.vm_min), T::from(p.vm_max));
        let efd = vb * vm;
        let kg_efd = efd * p.k_g;
        let vg = Limited::clamp(m[VG], kg_efd, f64::NEG_INFINITY, p.vg_max);
        Signals {
            e,
            vi,
            ka_y,
            vr,
            vb_in,
            efd,
            kg_efd,
            vg,
        }
    }
}

impl Device for Esst3a {
    type Params = Esst3aParams;
    const NAME: &'static str = "ESST3A";
    const ROLE: Role = Role::Exciter;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<Esst3aParams, SimError> {
        Ok(Esst3aParams {
            t_r: v[0],
            vi_max: v[1],
            vi_min: v[2],
            k_m: v[3],
            t_c: v[4],
            t_b: v[5],
            k_a: v[6],
            t_a: v[7],
            vr_max: v[8],
            vr_min: v[9],
            k_g: v[10],
            k_p: v[11],
            k_i: v[12],
            vb_max: v[13],
            k_c: v[14],
            x_l: v[15],
            vg_max: v[16],
            theta_p: v[17],
            t_m: v[18],
            vm_max: v[19],
            vm_min: v[20],
        })
    }

    fn initialize(
        machine: &str,
        params: &Esst3aParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let lead_lag = params.validate(machine)?;
        let p = params;
        let fail = |reason: String| SimError::DeviceInit {
            machine: machine.into(),
            device: Self::NAME.into(),
            reason,
        };
        let inside = |what: &str, v: f64, lo: f64, hi: f64, names: &str| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(fail(format!(
                    "the initial {what} = {v:.6} pu is outside {names} = [{lo}, {hi}] pu \
                     (Efd0 = {:.6} pu, Vt0 = {:.6} pu)",
                    eq.efd, eq.v_t
                )))
            }
        };
        let vb0 = (p.k_p * eq.v_t).min(p.vb_max);
        let vm0 = eq.efd / vb0;
        inside(
            "inner-loop output VM0 = Efd0/VB0",
            vm0,
            p.vm_min,
            p.vm_max,
            "[VMMIN, VMMAX]",
        )?;
        let vg0 = (p.k_g * eq.efd).min(p.vg_max);
        let vr0 = vm0 / p.k_m + vg0;
        inside(
            "regulator output VR0 = VM0/KM + VG0",
            vr0,
            p.vr_min,
            p.vr_max,
            "[VRMIN, VRMAX]",
        )?;
        let y0 = vr0 / p.k_a;
        inside(
            "error VI0 = VR0/KA",
            y0,
            p.vi_min,
            p.vi_max,
            "[VIMIN, VIMAX]",
        )?;
        let mut states = Vec::new();
        let mut x0 = Vec::new();
        let mut slot = |name: &'static str, v: f64| {
            states.push(StateDef { name, unit: "pu" });
            x0.push(v);
            x0.len() - 1
        };
        let vs = (p.t_r > 0.0).then(|| slot("vm_s", eq.v_t));
        let xll = lead_lag.has_state().then(|| slot("xll", y0));
        let vr = (p.t_a > 0.0).then(|| slot("vr", vr0));
        let vm = slot("vm", vm0);
        let d = Esst3a {
            params: *p,
            lead_lag,
            v_ref: eq.v_t + y0,
            states,
            vs,
            xll,
            vr,
            vm,
        };
        Ok((d, x0))
    }

    fn states(&self) -> &[StateDef] {
        &self.states
    }

    fn n_limits(&self) -> usize {
        5
    }

    #[inline]
    fn output<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, modes: &[LimitState]) -> T {
        self.signals(x, input, modes).efd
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
        let s = self.signals(x, input, modes);
        if let Some(i) = self.vs {
            dx[i] = (input.v_t - x[i]) * (1.0 / p.t_r);
        }
        if let Some(i) = self.xll {
            dx[i] = self.lead_lag.rate(x[i], s.vi);
        }
        if let Some(i) = self.vr {
            dx[i] = Limited::lag(modes[VR], x[i], s.ka_y, p.t_a);
        }
        dx[self.vm] = Limited::lag(modes[VM], x[self.vm], (s.vr - s.vg) * p.k_m, p.t_m);
    }

    fn limiter(
        &self,
        j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        modes: &[LimitState],
    ) -> Limiter {
        let p = &self.params;
        let s = self.signals(x, input, modes);
        let clamp = |u: f64, lo: f64, hi: f64| Limiter {
            kind: LimitKind::Clamp,
            x: u,
            u,
            lo,
            hi,
            release_lo: lo,
            release_hi: hi,
        };
        let lag = |state: usize, u: f64, lo: f64, hi: f64| Limiter {
            kind: LimitKind::Lag { state },
            x: x[state],
            u,
            lo,
            hi,
            release_lo: lo,
            release_hi: hi,
        };
        match j {
            VI => clamp(s.e, p.vi_min, p.vi_max),
            VR => match self.vr {
                Some(i) => lag(i, s.ka_y, p.vr_min, p.vr_max),
                None => clamp(s.ka_y, p.vr_min, p.vr_max),
            },
            VM => lag(self.vm, (s.vr - s.vg) * p.k_m, p.vm_min, p.vm_max),
            VB => clamp(s.vb_in, f64::NEG_INFINITY, p.vb_max),
            _ => clamp(s.kg_efd, f64::NEG_INFINITY, p.vg_max),
        }
    }
}
