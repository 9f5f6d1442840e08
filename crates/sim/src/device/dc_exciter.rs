//! The PSS/E DC-commutator exciters (IEEEX1, EXDC2, IEEET1, ESDC1A, ESDC2A share one block
//! diagram; PSS/E PAG vol. II, IEEE Std 421.5 DC1/DC2): one implementation, each model a
//! marker ([`DcModel`]) with its name, data layout and regulator limits.
//!
//! With Vt the terminal voltage [pu], Vs the stabilizer signal [pu]:
//! - sensor 1/(1 + sTR): TR·dVm/dt = Vt − Vm (TR = 0: Vm = Vt);
//! - error e = Vref + Vs − Vm − VF, rate feedback VF = sKF/(1 + sTF1)·Efd:
//!   TF1·dXF/dt = Efd − XF, VF = (KF/TF1)(Efd − XF);
//! - lead-lag (1 + sTC)/(1 + sTB) (TB = TC = 0: bypassed);
//! - regulator KA/(1 + sTA), non-windup VRMIN ≤ VR ≤ VRMAX (IEEEX1, IEEET1, ESDC1A) or
//!   VRMIN·Vt ≤ VR ≤ VRMAX·Vt (EXDC2, ESDC2A: the DC2 type, supplied from the terminal), the
//!   sliding mode of [`super::limiter`] at a moving bound;
//! - exciter TE·dEfd/dt = VR − KE·Efd − SE(Efd)·Efd ([`Saturation`]), Efd not limited.
//!
//! PSS/E conventions kept: KE = 0 means "KE computed so that VR0 = 0"
//! (KE = −SE(Efd0)·Efd0/Efd0); SWITCH must be 0 (its other uses are not modelled).
//! Initialisation: VR0 = (KE + SE(Efd0))·Efd0 inside its limits, XF0 = Efd0,
//! XLL0 = VR0/KA, Vm0 = Vt0, Vref = Vt0 + VR0/KA.
//! States: [`vm` (TR > 0)], [`xll` (TB > 0)], `vr`, `efd`, `xf` [pu]. One limit: VR.

use std::marker::PhantomData;

use super::blocks::{LeadLag, Saturation, check_all, ordered, refuse_if};
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// How the regulator limits are applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DcLimits {
    /// VRMIN ≤ VR ≤ VRMAX.
    Constant,
    /// VRMIN·Vt ≤ VR ≤ VRMAX·Vt.
    TerminalVoltage,
}

/// One of the DC exciter models: name, data layout and limits.
pub trait DcModel: std::fmt::Debug + Clone + PartialEq {
    const NAME: &'static str;
    const LIMITS: DcLimits;
    /// The device table's (and DYR's) parameters, in PSS/E's order.
    const TABLE: &'static [Param];
    /// The parameters from the values of [`Self::TABLE`].
    fn params(v: &[f64]) -> DcExciterParams;
}

/// DC exciter parameters (PSS/E names; Efd in pu of the machine's field base).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcExciterParams {
    /// Sensor time constant TR [s] (0: none).
    pub t_r: f64,
    /// Regulator gain KA [pu/pu] (> 0) and time constant TA [s] (> 0).
    pub k_a: f64,
    pub t_a: f64,
    /// Lead-lag lag TB and lead TC [s] (0: bypassed).
    pub t_b: f64,
    pub t_c: f64,
    /// Regulator limits VRMAX > VRMIN [pu] (per unit of Vt for EXDC2).
    pub vr_max: f64,
    pub vr_min: f64,
    /// Exciter constant KE [pu] (0: computed so that VR0 = 0) and time constant TE [s].
    pub k_e: f64,
    pub t_e: f64,
    /// Rate feedback gain KF [pu] and time constant TF1 [s] (> 0).
    pub k_f: f64,
    pub t_f: f64,
    /// PSS/E's SWITCH (must be 0).
    pub switch: f64,
    /// Saturation points (E1, SE(E1)), (E2, SE(E2)).
    pub e1: f64,
    pub se1: f64,
    pub e2: f64,
    pub se2: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// The DC1/DC2 layout of IEEEX1, EXDC2 and ESDC1A (PSS/E's CON order).
pub const DC_TABLE: [Param; 16] = [
    p("TR", "s", Range::NonNegative),
    p("KA", "pu/pu", Range::Positive),
    p("TA", "s", Range::Positive),
    p("TB", "s", Range::NonNegative),
    p("TC", "s", Range::NonNegative),
    p("VRMAX", "pu", Range::Any),
    p("VRMIN", "pu", Range::Any),
    p("KE", "pu", Range::Any),
    p("TE", "s", Range::Positive),
    p("KF", "pu", Range::NonNegative),
    p("TF1", "s", Range::Positive),
    p("SWITCH", "", Range::Any),
    p("E1", "pu", Range::NonNegative),
    p("SE(E1)", "pu", Range::NonNegative),
    p("E2", "pu", Range::NonNegative),
    p("SE(E2)", "pu", Range::NonNegative),
];

impl DcExciterParams {
    /// From values in [`DC_TABLE`]'s order.
    pub fn from_dc_table(v: &[f64]) -> DcExciterParams {
        DcExciterParams {
            t_r: v[0],
            k_a: v[1],
            t_a: v[2],
            t_b: v[3],
            t_c: v[4],
            vr_max: v[5],
            vr_min: v[6],
            k_e: v[7],
            t_e: v[8],
            k_f: v[9],
            t_f: v[10],
            switch: v[11],
            e1: v[12],
            se1: v[13],
            e2: v[14],
            se2: v[15],
        }
    }

    fn values(&self) -> [f64; 16] {
        [
            self.t_r,
            self.k_a,
            self.t_a,
            self.t_b,
            self.t_c,
            self.vr_max,
            self.vr_min,
            self.k_e,
            self.t_e,
            self.k_f,
            self.t_f,
            self.switch,
            self.e1,
            self.se1,
            self.e2,
            self.se2,
        ]
    }

    /// Check every parameter and the rules between them; the lead-lag and saturation.
    pub fn validate(
        &self,
        machine: &str,
        name: &'static str,
    ) -> Result<(LeadLag, Saturation), SimError> {
        check_all(machine, name, &DC_TABLE, &self.values())?;
        ordered(machine, name, "VRMIN", self.vr_min, "VRMAX", self.vr_max)?;
        refuse_if(
            self.switch != 0.0,
            machine,
            name,
            "SWITCH",
            self.switch,
            "must be 0 (PSS/E's other SWITCH settings are not modelled)",
        )?;
        let ll = LeadLag::new(machine, name, "TC", self.t_c, "TB", self.t_b)?;
        let sat = Saturation::from_points(machine, name, [self.e1, self.se1, self.e2, self.se2])?;
        Ok((ll, sat))
    }
}

/// An initialised DC exciter of model `M`.
#[derive(Debug, Clone, PartialEq)]
pub struct DcExciter<M: DcModel> {
    pub params: DcExciterParams,
    pub lead_lag: LeadLag,
    pub saturation: Saturation,
    /// KE in force (the data's, or computed when it is 0).
    pub k_e: f64,
    /// Voltage reference Vref [pu].
    pub v_ref: f64,
    states: Vec<StateDef>,
    vm: Option<usize>,
    xll: Option<usize>,
    vr: usize,
    efd: usize,
    xf: usize,
    model: PhantomData<M>,
}

impl<M: DcModel> DcExciter<M> {
    /// Index of VR in the block.
    pub fn vr_index(&self) -> usize {
        self.vr
    }

    #[inline]
    fn vr_bounds<T: Scalar>(&self, v_t: T) -> (T, T) {
        let p = &self.params;
        match M::LIMITS {
            DcLimits::Constant => (T::from(p.vr_min), T::from(p.vr_max)),
            DcLimits::TerminalVoltage => (v_t * p.vr_min, v_t * p.vr_max),
        }
    }

    /// (regulator input KA·y, the lead-lag's input e, VR in `mode`).
    #[inline]
    fn signals<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, mode: LimitState) -> (T, T, T) {
        let p = &self.params;
        let vm = self.vm.map_or(input.v_t, |i| x[i]);
        let vf = (x[self.efd] - x[self.xf]) * (p.k_f / p.t_f);
        let e = input.v_s - vm - vf + self.v_ref;
        let y = self.lead_lag.output(self.xll.map(|i| x[i]), e);
        let (lo, hi) = self.vr_bounds(input.v_t);
        (y * p.k_a, e, Limited::value(mode, x[self.vr], lo, hi))
    }
}

impl<M: DcModel> Device for DcExciter<M> {
    type Params = DcExciterParams;
    const NAME: &'static str = M::NAME;
    const ROLE: Role = Role::Exciter;
    const TABLE: &'static [Param] = M::TABLE;

    fn from_table(_machine: &str, v: &[f64]) -> Result<DcExciterParams, SimError> {
        Ok(M::params(v))
    }

    fn initialize(
        machine: &str,
        params: &DcExciterParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let (lead_lag, saturation) = params.validate(machine, M::NAME)?;
        let p = params;
        let k_e = if p.k_e == 0.0 && eq.efd != 0.0 {
            -saturation.eval(eq.efd) / eq.efd
        } else {
            p.k_e
        };
        let vr0 = k_e * eq.efd + saturation.eval(eq.efd);
        let scale = match M::LIMITS {
            DcLimits::Constant => 1.0,
            DcLimits::TerminalVoltage => eq.v_t,
        };
        let (lo, hi) = (p.vr_min * scale, p.vr_max * scale);
        if !(lo..=hi).contains(&vr0) {
            return Err(SimError::DeviceInit {
                machine: machine.into(),
                device: M::NAME.into(),
                reason: format!(
                    "initial regulator output VR0 = (KE + SE(Efd0))·Efd0 = {vr0:.6} pu \
                     (Efd0 = {:.6} pu) is outside its limits [{lo:.6}, {hi:.6}] pu",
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
        let xll = lead_lag.has_state().then(|| slot("xll", vr0 / p.k_a));
        let vr = slot("vr", vr0);
        let efd = slot("efd", eq.efd);
        let xf = slot("xf", eq.efd);
        let d = DcExciter {
            params: *p,
            lead_lag,
            saturation,
            k_e,
            v_ref: eq.v_t + vr0 / p.k_a,
            states,
            vm,
            xll,
            vr,
            efd,
            xf,
            model: PhantomData,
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
            dx[i] = self.lead_lag.rate(x[i], e);
        }
        dx[self.vr] = Limited::lag(modes[0], x[self.vr], u, p.t_a);
        let efd = x[self.efd];
        dx[self.efd] = (vr - efd * self.k_e - self.saturation.eval(efd)) * (1.0 / p.t_e);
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
        let p = &self.params;
        // A bound VRMAX·Vt moves: held, VR follows it while u ≥ b + TA·db/dt.
        let (rlo, rhi) = match M::LIMITS {
            DcLimits::Constant => (lo, hi),
            DcLimits::TerminalVoltage => (
                lo + p.t_a * p.vr_min * input.dv_t,
                hi + p.t_a * p.vr_max * input.dv_t,
            ),
        };
        Limiter {
            kind: LimitKind::Lag { state: self.vr },
            x: x[self.vr],
            u,
            lo,
            hi,
            release_lo: rlo,
            release_hi: rhi,
        }
    }

    fn field_state(&self) -> Option<usize> {
        Some(self.efd)
    }

    fn moving_bounds(&self) -> bool {
        M::LIMITS == DcLimits::TerminalVoltage
    }
}
