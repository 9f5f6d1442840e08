//! ST2CUT, PSS/E's dual-input stabilizer with an output cut.
//!
//! Inputs u1, u2 by the codes ICS1, ICS2 (0 none, 1 speed deviation Δω/ω0 [pu], 3
//! electrical power on the machine base [pu], 5 terminal voltage [pu]; 2, 4, 6 and remote
//! buses need inputs devices do not read: refused, see [`super::ieeest::StabInput`]):
//! - transducers K1/(1 + sT1)·u1, K2/(1 + sT2)·u2 (a zero time constant: the gain alone);
//! - washout sT3/(1 + sT4) of their sum: T4·dXW/dt = s − XW, y = (T3/T4)(s − XW)
//!   (T4 > 0; T3 > 0 — T3 = 0 would make the block a lag with a non-zero output at rest:
//!   refused, as IEEEST's T5);
//! - lead-lags (1 + sT5)/(1 + sT6), (1 + sT7)/(1 + sT8), (1 + sT9)/(1 + sT10)
//!   (a zero pair: bypassed);
//! - VSS = min(max(·, LSMIN), LSMAX) (a clamp);
//! - output cut: Vs = VSS while VCL + Vt0 < Vt < VCU + Vt0, else 0 (PSS/E draws the cut
//!   relative to the initial voltage, as ANDES's ST2CUT does — unlike IEEEST's absolute
//!   VCU, VCL; 0: that side unused).
//!
//! Initialisation at u1_0, u2_0: the transducers at K·u0, XW at their sum, the lead-lags
//! at 0, so Vs0 = 0 (LSMIN < 0 < LSMAX).
//! States: [`l1`, `l2` (transducers with a lag)], `xw`, [`x5`, `x7`, `x9` (lead-lags
//! with a lag)].

use super::blocks::{LeadLag, check_all, refuse_if};
use super::ieeeg1::BASE_RATIO;
use super::ieeest::{StabInput, cut_bounds};
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// ST2CUT parameters: PSS/E's ICONs and CONs, then the base ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct St2cutParams {
    /// Input codes and remote buses of the two inputs.
    pub ics1: f64,
    pub ib1: f64,
    pub ics2: f64,
    pub ib2: f64,
    /// Transducer gains K1, K2 [pu/pu].
    pub k1: f64,
    pub k2: f64,
    /// T1 … T10 [s].
    pub t: [f64; 10],
    /// Output limits LSMAX > 0 > LSMIN [pu].
    pub ls_max: f64,
    pub ls_min: f64,
    /// Cut-off voltages relative to Vt0, VCU, VCL [pu] (0: unused).
    pub vcu: f64,
    pub vcl: f64,
    /// MBASE/SBASE.
    pub base_ratio: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// Declared parameters (PSS/E's order), then MBASE/SBASE.
pub const PARAMS: [Param; 21] = [
    p("ICS1", "", Range::NonNegative),
    p("IB1", "", Range::NonNegative),
    p("ICS2", "", Range::NonNegative),
    p("IB2", "", Range::NonNegative),
    p("K1", "pu/pu", Range::Any),
    p("K2", "pu/pu", Range::Any),
    p("T1", "s", Range::NonNegative),
    p("T2", "s", Range::NonNegative),
    p("T3", "s", Range::Positive),
    p("T4", "s", Range::Positive),
    p("T5", "s", Range::NonNegative),
    p("T6", "s", Range::NonNegative),
    p("T7", "s", Range::NonNegative),
    p("T8", "s", Range::NonNegative),
    p("T9", "s", Range::NonNegative),
    p("T10", "s", Range::NonNegative),
    p("LSMAX", "pu", Range::Any),
    p("LSMIN", "pu", Range::Any),
    p("VCU", "pu", Range::Any),
    p("VCL", "pu", Range::Any),
    BASE_RATIO,
];

/// An initialised ST2CUT.
#[derive(Debug, Clone, PartialEq)]
pub struct St2cut {
    pub params: St2cutParams,
    pub inputs: [StabInput; 2],
    pub lead_lags: [LeadLag; 3],
    /// Cut bounds on Vt (±∞ unused).
    pub cut: (f64, f64),
    /// ω0 [rad/s].
    pub omega0: f64,
    states: Vec<StateDef>,
    tr: [Option<usize>; 2],
    xw: usize,
    ll: [Option<usize>; 3],
}

const LS: usize = 0;
const CUT: usize = 1;

impl St2cutParams {
    fn values(&self) -> [f64; 21] {
        let t = self.t;
        [
            self.ics1,
            self.ib1,
            self.ics2,
            self.ib2,
            self.k1,
            self.k2,
            t[0],
            t[1],
            t[2],
            t[3],
            t[4],
            t[5],
            t[6],
            t[7],
            t[8],
            t[9],
            self.ls_max,
            self.ls_min,
            self.vcu,
            self.vcl,
            self.base_ratio,
        ]
    }

    /// Check every parameter and the rules between them; inputs and lead-lags.
    pub fn validate(&self, machine: &str) -> Result<([StabInput; 2], [LeadLag; 3]), SimError> {
        let n = St2cut::NAME;
        check_all(machine, n, &PARAMS, &self.values())?;
        let in1 = StabInput::from_code(machine, n, ("ICS1", self.ics1), ("IB1", self.ib1), true)?;
        let in2 = StabInput::from_code(machine, n, ("ICS2", self.ics2), ("IB2", self.ib2), true)?;
        refuse_if(
            self.ls_min >= 0.0,
            machine,
            n,
            "LSMIN",
            self.ls_min,
            "must be < 0 (Vs0 = 0 inside the limits)",
        )?;
        refuse_if(
            self.ls_max <= 0.0,
            machine,
            n,
            "LSMAX",
            self.ls_max,
            "must be > 0 (Vs0 = 0 inside the limits)",
        )?;
        refuse_if(
            self.vcu < 0.0,
            machine,
            n,
            "VCU",
            self.vcu,
            "must be ≥ 0 (relative to Vt0; 0: unused)",
        )?;
        refuse_if(
            self.vcl > 0.0,
            machine,
            n,
            "VCL",
            self.vcl,
            "must be ≤ 0 (relative to Vt0; 0: unused)",
        )?;
        let t = self.t;
        let ll = [
            LeadLag::new(machine, n, "T5", t[4], "T6", t[5])?,
            LeadLag::new(machine, n, "T7", t[6], "T8", t[7])?,
            LeadLag::new(machine, n, "T9", t[8], "T10", t[9])?,
        ];
        Ok(([in1, in2], ll))
    }
}

impl St2cut {
    /// (transducer inputs K·u, washout input s, lead-lag inputs, VSS before its clamp).
    #[inline]
    fn chain<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>) -> ([T; 2], T, [T; 3], T) {
        let p = &self.params;
        let ks = [p.k1, p.k2];
        let mut drive = [T::from(0.0); 2];
        let mut s = T::from(0.0);
        for k in 0..2 {
            drive[k] = self.inputs[k].signal(input, self.omega0, p.base_ratio) * ks[k];
            s += self.tr[k].map_or(drive[k], |i| x[i]);
        }
        let mut y = (s - x[self.xw]) * (p.t[2] / p.t[3]);
        let mut ins = [T::from(0.0); 3];
        for ((slot, ll), block) in ins.iter_mut().zip(&self.ll).zip(&self.lead_lags) {
            *slot = y;
            y = block.output(ll.map(|i| x[i]), y);
        }
        (drive, s, ins, y)
    }
}

impl Device for St2cut {
    type Params = St2cutParams;
    const NAME: &'static str = "ST2CUT";
    const ROLE: Role = Role::Stabilizer;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<St2cutParams, SimError> {
        let mut t = [0.0; 10];
        t.copy_from_slice(&v[6..16]);
        Ok(St2cutParams {
            ics1: v[0],
            ib1: v[1],
            ics2: v[2],
            ib2: v[3],
            k1: v[4],
            k2: v[5],
            t,
            ls_max: v[16],
            ls_min: v[17],
            vcu: v[18],
            vcl: v[19],
            base_ratio: v[20],
        })
    }

    fn initialize(
        machine: &str,
        params: &St2cutParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let (inputs, lead_lags) = params.validate(machine)?;
        let p = params;
        let d0 = [
            inputs[0].at_rest(eq, p.base_ratio) * p.k1,
            inputs[1].at_rest(eq, p.base_ratio) * p.k2,
        ];
        let mut states = Vec::new();
        let mut x0 = Vec::new();
        let mut slot = |name: &'static str, v: f64| {
            states.push(StateDef { name, unit: "pu" });
            x0.push(v);
            x0.len() - 1
        };
        let tr = [
            (p.t[0] > 0.0).then(|| slot("l1", d0[0])),
            (p.t[1] > 0.0).then(|| slot("l2", d0[1])),
        ];
        let xw = slot("xw", d0[0] + d0[1]);
        let names = ["x5", "x7", "x9"];
        let mut ll = [None; 3];
        for k in 0..3 {
            ll[k] = lead_lags[k].has_state().then(|| slot(names[k], 0.0));
        }
        let d = St2cut {
            params: *p,
            inputs,
            lead_lags,
            cut: cut_bounds(p.vcl, p.vcu, eq.v_t),
            omega0: eq.omega0,
            states,
            tr,
            xw,
            ll,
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
        if modes[CUT] != LimitState::Free {
            return T::from(0.0);
        }
        let (_, _, _, vss) = self.chain(x, input);
        Limited::clamp(modes[LS], vss, self.params.ls_min, self.params.ls_max)
    }

    #[inline]
    fn derivatives<T: Scalar>(
        &self,
        x: &[T],
        input: &DeviceInput<T>,
        _modes: &[LimitState],
        dx: &mut [T],
    ) {
        let p = &self.params;
        let (drive, s, ins, _) = self.chain(x, input);
        for ((tr, d), t) in self.tr.iter().zip(drive).zip(p.t) {
            if let Some(i) = *tr {
                dx[i] = (d - x[i]) * (1.0 / t);
            }
        }
        dx[self.xw] = (s - x[self.xw]) * (1.0 / p.t[3]);
        for ((ll, block), u) in self.ll.iter().zip(&self.lead_lags).zip(ins) {
            if let Some(i) = *ll {
                dx[i] = block.rate(x[i], u);
            }
        }
    }

    fn limiter(
        &self,
        j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        _modes: &[LimitState],
    ) -> Limiter {
        let (u, lo, hi) = if j == LS {
            let (_, _, _, vss) = self.chain(x, input);
            (vss, self.params.ls_min, self.params.ls_max)
        } else {
            (input.v_t, self.cut.0, self.cut.1)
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
