//! IEEEST, PSS/E's IEEE stabilizing model (IEEE committee report 1981, PSS type 1 with a
//! torsional filter).
//!
//! Input u by the code ICS: 1 speed deviation Δω/ω0 [pu], 3 electrical power Pe on the
//! machine base [pu], 5 terminal voltage Vt [pu] (2 bus frequency, 4 accelerating power
//! and 6 dVt/dt need inputs devices do not read: refused; so is a remote bus IB ≠ 0):
//! - filter (1 + A5·s + A6·s²)/((1 + A1·s + A2·s²)(1 + A3·s + A4·s²)), realised in the
//!   controllable canonical form of its actual order n ≤ 4 (the degree of the
//!   denominator; the numerator's must not exceed it);
//! - lead-lags (1 + sT1)/(1 + sT2), (1 + sT3)/(1 + sT4) (a zero pair: bypassed);
//! - washout KS·sT5/(1 + sT6): T6·dXW/dt = KS·y − XW, VSS' = (T5/T6)(KS·y − XW)
//!   (T6 > 0; T5 > 0 — PSS/E's T5 = 0, a lag KS/(1 + sT6), has a non-zero output at rest
//!   for a power or voltage input, which the exciters' initialisation with Vs0 = 0 cannot
//!   take: refused);
//! - VSS = min(max(VSS', LSMIN), LSMAX) (a clamp);
//! - output cut: Vs = VSS while VCL < Vt < VCU, else 0 (VCU = 0 or VCL = 0: that side
//!   unused; a clamp limit on Vt whose held modes give 0).
//!
//! Initialisation at u0 (0, Pe0 or Vt0): the filter at rest (first state u0), the
//! lead-lags at u0, XW = KS·u0, so Vs0 = 0 (LSMIN < 0 < LSMAX; Vt0 inside the cut).
//! States: `f1` … `fn`, [`x1`, `x2` (lead-lags with a lag)], `xw`.

use super::blocks::{LeadLag, check_all, ordered, refuse_if};
use super::ieeeg1::BASE_RATIO;
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// A stabilizer's input signal (PSS/E's ICS codes that devices can read).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StabInput {
    /// Code 0 (ST2CUT): no input.
    None,
    /// 1: speed deviation Δω/ω0 [pu].
    Speed,
    /// 3: electrical power on the machine base [pu].
    Power,
    /// 5: terminal voltage [pu].
    Voltage,
}

impl StabInput {
    /// The input of code `ics` read from the bus `ib` (0: the machine's); `zero_ok`: code 0
    /// is allowed. `Err` names `ics_name` or `ib_name`.
    pub fn from_code(
        machine: &str,
        device: &'static str,
        (ics_name, ics): (&'static str, f64),
        (ib_name, ib): (&'static str, f64),
        zero_ok: bool,
    ) -> Result<StabInput, SimError> {
        let input = match ics {
            0.0 if zero_ok => StabInput::None,
            1.0 => StabInput::Speed,
            3.0 => StabInput::Power,
            5.0 => StabInput::Voltage,
            _ => {
                return Err(super::param_error(
                    machine,
                    device,
                    ics_name,
                    ics,
                    "the input code must be 1 (speed deviation), 3 (electrical power) or 5 \
                     (terminal voltage): 2 (bus frequency), 4 (accelerating power) and 6 \
                     (dVt/dt) need inputs devices do not read yet",
                ));
            }
        };
        refuse_if(
            ib != 0.0 && input != StabInput::None,
            machine,
            device,
            ib_name,
            ib,
            "must be 0: a remote bus's signal is not an input of devices",
        )?;
        Ok(input)
    }

    /// The signal [pu] (`base_ratio` = MBASE/SBASE converts Pe to the machine base).
    #[inline]
    pub fn signal<T: Scalar>(self, input: &DeviceInput<T>, omega0: f64, base_ratio: f64) -> T {
        match self {
            StabInput::None => T::from(0.0),
            StabInput::Speed => input.dw * (1.0 / omega0),
            StabInput::Power => input.p_e * (1.0 / base_ratio),
            StabInput::Voltage => input.v_t,
        }
    }

    /// Its value at the equilibrium.
    pub fn at_rest(self, eq: &Equilibrium, base_ratio: f64) -> f64 {
        match self {
            StabInput::None | StabInput::Speed => 0.0,
            StabInput::Power => eq.p_m / base_ratio,
            StabInput::Voltage => eq.v_t,
        }
    }
}

/// The output cut on Vt: (lower, upper), ±∞ for an unused side.
pub fn cut_bounds(vcl: f64, vcu: f64, offset: f64) -> (f64, f64) {
    let lo = if vcl == 0.0 {
        f64::NEG_INFINITY
    } else {
        vcl + offset
    };
    let hi = if vcu == 0.0 {
        f64::INFINITY
    } else {
        vcu + offset
    };
    (lo, hi)
}

/// IEEEST parameters: PSS/E's ICONs and CONs, then the base ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IeeestParams {
    /// Input code ICS and remote bus IB.
    pub ics: f64,
    pub ib: f64,
    /// Filter coefficients A1 … A6 [s, s²].
    pub a: [f64; 6],
    /// T1 … T6 [s].
    pub t: [f64; 6],
    /// Gain KS [pu/pu].
    pub ks: f64,
    /// Output limits LSMAX > 0 > LSMIN [pu].
    pub ls_max: f64,
    pub ls_min: f64,
    /// Cut-off voltages VCU, VCL [pu] (0: unused).
    pub vcu: f64,
    pub vcl: f64,
    /// MBASE/SBASE.
    pub base_ratio: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// Declared parameters (PSS/E's order), then MBASE/SBASE.
pub const PARAMS: [Param; 20] = [
    p("ICS", "", Range::NonNegative),
    p("IB", "", Range::NonNegative),
    p("A1", "s", Range::NonNegative),
    p("A2", "s²", Range::NonNegative),
    p("A3", "s", Range::NonNegative),
    p("A4", "s²", Range::NonNegative),
    p("A5", "s", Range::NonNegative),
    p("A6", "s²", Range::NonNegative),
    p("T1", "s", Range::NonNegative),
    p("T2", "s", Range::NonNegative),
    p("T3", "s", Range::NonNegative),
    p("T4", "s", Range::NonNegative),
    p("T5", "s", Range::Positive),
    p("T6", "s", Range::Positive),
    p("KS", "pu/pu", Range::Any),
    p("LSMAX", "pu", Range::Any),
    p("LSMIN", "pu", Range::Any),
    p("VCU", "pu", Range::NonNegative),
    p("VCL", "pu", Range::NonNegative),
    BASE_RATIO,
];

/// A proper rational filter N(s)/D(s) of order n ≤ 4 with N(0) = D(0) = 1, in the
/// controllable canonical form: z_i' = z_{i+1} (i < n − 1),
/// z_{n−1}' = (u − Σ d_i z_i)/d_n, y = Σ (ν_i − ν_n d_i/d_n) z_i + (ν_n/d_n)·u.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filter {
    pub order: usize,
    /// D's coefficients d_0 … d_4 (d_0 = 1).
    pub den: [f64; 5],
    /// N's coefficients ν_0 … ν_4.
    pub num: [f64; 5],
}

impl Filter {
    /// (1 + A5 s + A6 s²)/((1 + A1 s + A2 s²)(1 + A3 s + A4 s²)); `Err` names A6 or A5
    /// when the numerator's degree exceeds the denominator's.
    pub fn ieeest(machine: &str, a: &[f64; 6]) -> Result<Filter, SimError> {
        let [a1, a2, a3, a4, a5, a6] = *a;
        let den = [1.0, a1 + a3, a2 + a4 + a1 * a3, a1 * a4 + a2 * a3, a2 * a4];
        let num = [1.0, a5, a6, 0.0, 0.0];
        let order = (0..5).rev().find(|&i| den[i] != 0.0).unwrap_or(0);
        let deg_num = (0..5).rev().find(|&i| num[i] != 0.0).unwrap_or(0);
        let (name, v) = if a6 > 0.0 { ("A6", a6) } else { ("A5", a5) };
        refuse_if(
            deg_num > order,
            machine,
            Ieeest::NAME,
            name,
            v,
            &format!(
                "the filter's numerator has degree {deg_num}, above its denominator's {order} \
                 (an improper filter)"
            ),
        )?;
        Ok(Filter { order, den, num })
    }

    /// (output, z_{n−1}'), the derivatives of the others being z_{i+1}.
    #[inline]
    pub fn eval<T: Scalar>(&self, z: &[T], u: T) -> (T, T) {
        let n = self.order;
        if n == 0 {
            return (u, T::from(0.0));
        }
        let dn = self.den[n];
        let mut acc = u;
        let mut y = u * (self.num[n] / dn);
        for ((&zi, d), nu) in z[..n].iter().zip(&self.den).zip(&self.num) {
            acc -= zi * *d;
            y += zi * (nu - self.num[n] * d / dn);
        }
        (y, acc * (1.0 / dn))
    }
}

/// An initialised IEEEST.
#[derive(Debug, Clone, PartialEq)]
pub struct Ieeest {
    pub params: IeeestParams,
    pub input: StabInput,
    pub filter: Filter,
    pub lead_lags: [LeadLag; 2],
    /// Cut bounds on Vt (±∞ unused).
    pub cut: (f64, f64),
    /// ω0 [rad/s].
    pub omega0: f64,
    states: Vec<StateDef>,
    /// First filter state (n consecutive).
    f0: usize,
    ll: [Option<usize>; 2],
    xw: usize,
}

const LS: usize = 0;
const CUT: usize = 1;

impl IeeestParams {
    fn values(&self) -> [f64; 20] {
        let (a, t) = (self.a, self.t);
        [
            self.ics,
            self.ib,
            a[0],
            a[1],
            a[2],
            a[3],
            a[4],
            a[5],
            t[0],
            t[1],
            t[2],
            t[3],
            t[4],
            t[5],
            self.ks,
            self.ls_max,
            self.ls_min,
            self.vcu,
            self.vcl,
            self.base_ratio,
        ]
    }

    /// Check every parameter and the rules between them; input, filter, lead-lags.
    pub fn validate(&self, machine: &str) -> Result<(StabInput, Filter, [LeadLag; 2]), SimError> {
        let n = Ieeest::NAME;
        check_all(machine, n, &PARAMS, &self.values())?;
        let input = StabInput::from_code(machine, n, ("ICS", self.ics), ("IB", self.ib), false)?;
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
        if self.vcl != 0.0 && self.vcu != 0.0 {
            ordered(machine, n, "VCL", self.vcl, "VCU", self.vcu)?;
        }
        let filter = Filter::ieeest(machine, &self.a)?;
        let t = self.t;
        let ll1 = LeadLag::new(machine, n, "T1", t[0], "T2", t[1])?;
        let ll2 = LeadLag::new(machine, n, "T3", t[2], "T4", t[3])?;
        Ok((input, filter, [ll1, ll2]))
    }
}

impl Ieeest {
    /// (filter output/last rate, lead-lag inputs, KS·y, VSS before its clamp).
    #[inline]
    fn chain<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>) -> ([T; 2], T, [T; 2], T) {
        let p = &self.params;
        let u = self.input.signal(input, self.omega0, p.base_ratio);
        let n = self.filter.order;
        let (yf, zlast) = self.filter.eval(&x[self.f0..self.f0 + n], u);
        let in1 = yf;
        let y1 = self.lead_lags[0].output(self.ll[0].map(|i| x[i]), in1);
        let y2 = self.lead_lags[1].output(self.ll[1].map(|i| x[i]), y1);
        let v = y2 * p.ks;
        let vss = (v - x[self.xw]) * (p.t[4] / p.t[5]);
        ([yf, zlast], v, [in1, y1], vss)
    }
}

impl Device for Ieeest {
    type Params = IeeestParams;
    const NAME: &'static str = "IEEEST";
    const ROLE: Role = Role::Stabilizer;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<IeeestParams, SimError> {
        Ok(IeeestParams {
            ics: v[0],
            ib: v[1],
            a: [v[2], v[3], v[4], v[5], v[6], v[7]],
            t: [v[8], v[9], v[10], v[11], v[12], v[13]],
            ks: v[14],
            ls_max: v[15],
            ls_min: v[16],
            vcu: v[17],
            vcl: v[18],
            base_ratio: v[19],
        })
    }

    fn initialize(
        machine: &str,
        params: &IeeestParams,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let (input, filter, lead_lags) = params.validate(machine)?;
        let cut = cut_bounds(params.vcl, params.vcu, 0.0);
        if !(eq.v_t > cut.0 && eq.v_t < cut.1) {
            return Err(SimError::DeviceInit {
                machine: machine.into(),
                device: Self::NAME.into(),
                reason: format!(
                    "the initial terminal voltage Vt0 = {:.6} pu is outside the output window \
                     (VCL, VCU) = ({}, {}) pu: the stabilizer would start cut off",
                    eq.v_t, params.vcl, params.vcu
                ),
            });
        }
        let u0 = input.at_rest(eq, params.base_ratio);
        let mut states = Vec::new();
        let mut x0 = Vec::new();
        let mut slot = |name: &'static str, v: f64| {
            states.push(StateDef { name, unit: "pu" });
            x0.push(v);
            x0.len() - 1
        };
        let names = ["f1", "f2", "f3", "f4"];
        let mut f0 = 0;
        for (i, name) in names.iter().enumerate().take(filter.order) {
            let k = slot(name, if i == 0 { u0 } else { 0.0 });
            if i == 0 {
                f0 = k;
            }
        }
        let ll = [
            lead_lags[0].has_state().then(|| slot("x1", u0)),
            lead_lags[1].has_state().then(|| slot("x2", u0)),
        ];
        let xw = slot("xw", params.ks * u0);
        let d = Ieeest {
            params: *params,
            input,
            filter,
            lead_lags,
            cut,
            omega0: eq.omega0,
            states,
            f0,
            ll,
            xw,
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
        let ([_, zlast], v, ins, _) = self.chain(x, input);
        let n = self.filter.order;
        for i in 0..n {
            dx[self.f0 + i] = if i + 1 < n { x[self.f0 + i + 1] } else { zlast };
        }
        for ((ll, block), u) in self.ll.iter().zip(&self.lead_lags).zip(ins) {
            if let Some(i) = *ll {
                dx[i] = block.rate(x[i], u);
            }
        }
        dx[self.xw] = (v - x[self.xw]) * (1.0 / self.params.t[5]);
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
