//! IEEEG1, PSS/E's IEEE type 1 speed-governing model (IEEE committee report 1973, steam
//! turbine with up to four stages).
//!
//! In PSS/E's per unit on the machine base (power) with ω_dev = Δω/ω0 [pu]:
//! - speed relay K(1 + sT2)/(1 + sT1) on ω_dev (T1 = T2 = 0: the gain K):
//!   T1·dX1/dt = ω_dev − X1, y1 = K·(X1 + (T2/T1)(ω_dev − X1));
//! - gate rate v = (P0 − y1 − GV)/T3, clamped to UC ≤ v ≤ UO;
//! - gate position dGV/dt = v, non-windup PMIN ≤ GV ≤ PMAX (held at a limit while v
//!   pushes beyond it);
//! - turbine stages 1/(1 + sT4), 1/(1 + sT5), 1/(1 + sT6), 1/(1 + sT7) in cascade (a zero
//!   time constant passes its input): y4 … y7;
//! - PMECH_HP = K1·y4 + K3·y5 + K5·y6 + K7·y7, PMECH_LP = K2·y4 + K4·y5 + K6·y6 + K8·y7;
//! - Pm [pu on the system base] = (MBASE/SBASE)·PMECH_HP.
//!
//! The low-pressure output drives a second machine (JBUS, M) in PSS/E: not modelled, so
//! JBUS ≠ 0 and any K2, K4, K6, K8 ≠ 0 are refused (a device drives one machine).
//! ANDES differs: it normalises K1 … K8 to sum to 1 (not done here: PSS/E does not).
//! Initialisation: GV0 = P0 = Pm0/((MBASE/SBASE)·(K1 + K3 + K5 + K7)) ∈ [PMIN, PMAX],
//! X1 = 0, every stage at GV0.
//! States: [`relay` (T1 > 0)], `gv`, [`stage4` … `stage7` (T4 … T7 > 0)] (names unique
//! among a machine's devices). Limits: v (clamp), GV (lag).

use super::blocks::{LeadLag, check_all, ordered, refuse_if};
use super::{Device, DeviceInput, Equilibrium, LimitKind, LimitState, Limited, Limiter, Param};
use super::{Range, Role};
use crate::SimError;
use crate::state::{Scalar, StateDef};

/// IEEEG1 parameters: PSS/E's (machine base), then the base ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeeg1Params {
    /// ICONs: the second machine's bus JBUS and id M (both must be 0).
    pub jbus: f64,
    pub m: f64,
    /// Gain K = 1/R [pu power / pu speed, machine base].
    pub k: f64,
    /// Lag T1, lead T2, servo T3 (> 0) [s].
    pub t1: f64,
    pub t2: f64,
    pub t3: f64,
    /// Gate rate limits UO > 0 > UC [pu/s].
    pub u_o: f64,
    pub u_c: f64,
    /// Gate limits PMAX > PMIN [pu, machine base].
    pub p_max: f64,
    pub p_min: f64,
    /// Stage time constants T4 … T7 [s] (0: no lag) and fractions K1 … K8.
    pub t4: f64,
    pub k1: f64,
    pub k2: f64,
    pub t5: f64,
    pub k3: f64,
    pub k4: f64,
    pub t6: f64,
    pub k5: f64,
    pub k6: f64,
    pub t7: f64,
    pub k7: f64,
    pub k8: f64,
    /// MBASE/SBASE: the machine's MVA base over the system base.
    pub base_ratio: f64,
}

const fn p(name: &'static str, unit: &'static str, range: Range) -> Param {
    Param { name, unit, range }
}

/// The base ratio's declaration (governors and stabilizers whose data are on MBASE).
pub const BASE_RATIO: Param = p("MBASE/SBASE", "", Range::Positive);

/// Declared parameters: PSS/E's ICONs and CONs in order, then MBASE/SBASE.
pub const PARAMS: [Param; 23] = [
    p("JBUS", "", Range::NonNegative),
    p("M", "", Range::NonNegative),
    p("K", "pu/pu", Range::NonNegative),
    p("T1", "s", Range::NonNegative),
    p("T2", "s", Range::NonNegative),
    p("T3", "s", Range::Positive),
    p("Uo", "pu/s", Range::Positive),
    p("Uc", "pu/s", Range::Any),
    p("PMAX", "pu", Range::Any),
    p("PMIN", "pu", Range::Any),
    p("T4", "s", Range::NonNegative),
    p("K1", "", Range::NonNegative),
    p("K2", "", Range::NonNegative),
    p("T5", "s", Range::NonNegative),
    p("K3", "", Range::NonNegative),
    p("K4", "", Range::NonNegative),
    p("T6", "s", Range::NonNegative),
    p("K5", "", Range::NonNegative),
    p("K6", "", Range::NonNegative),
    p("T7", "s", Range::NonNegative),
    p("K7", "", Range::NonNegative),
    p("K8", "", Range::NonNegative),
    BASE_RATIO,
];

impl Ieeeg1Params {
    fn values(&self) -> [f64; 23] {
        [
            self.jbus,
            self.m,
            self.k,
            self.t1,
            self.t2,
            self.t3,
            self.u_o,
            self.u_c,
            self.p_max,
            self.p_min,
            self.t4,
            self.k1,
            self.k2,
            self.t5,
            self.k3,
            self.k4,
            self.t6,
            self.k5,
            self.k6,
            self.t7,
            self.k7,
            self.k8,
            self.base_ratio,
        ]
    }

    /// The stage time constants T4 … T7 and HP fractions K1, K3, K5, K7.
    pub fn stages(&self) -> ([f64; 4], [f64; 4]) {
        (
            [self.t4, self.t5, self.t6, self.t7],
            [self.k1, self.k3, self.k5, self.k7],
        )
    }

    /// Check every parameter and the rules between them; the speed relay.
    pub fn validate(&self, machine: &str) -> Result<LeadLag, SimError> {
        let n = Ieeeg1::NAME;
        check_all(machine, n, &PARAMS, &self.values())?;
        ordered(machine, n, "PMIN", self.p_min, "PMAX", self.p_max)?;
        refuse_if(
            self.u_c >= 0.0,
            machine,
            n,
            "Uc",
            self.u_c,
            "must be < 0 (the gate at rest, rate 0, inside UC < 0 < UO)",
        )?;
        let two = "must be 0: the low-pressure output drives a second machine, not modelled";
        refuse_if(self.jbus != 0.0, machine, n, "JBUS", self.jbus, two)?;
        for (name, v) in [
            ("K2", self.k2),
            ("K4", self.k4),
            ("K6", self.k6),
            ("K8", self.k8),
        ] {
            refuse_if(v != 0.0, machine, n, name, v, two)?;
        }
        let hp = self.k1 + self.k3 + self.k5 + self.k7;
        refuse_if(
            hp <= 0.0,
            machine,
            n,
            "K7",
            self.k7,
            "K1 + K3 + K5 + K7 must be > 0 (no power reaches the machine)",
        )?;
        LeadLag::new(machine, n, "T2", self.t2, "T1", self.t1)
    }
}

/// An initialised IEEEG1.
#[derive(Debug, Clone, PartialEq)]
pub struct Ieeeg1 {
    pub params: Ieeeg1Params,
    pub relay: LeadLag,
    /// Load reference P0 = GV0 [pu, machine base].
    pub p0: f64,
    /// ω0 [rad/s].
    pub omega0: f64,
    states: Vec<StateDef>,
    x1: Option<usize>,
    gv: usize,
    /// The stage states (None: bypassed).
    stage: [Option<usize>; 4],
}

const RATE: usize = 0;
const GATE: usize = 1;

impl Ieeeg1 {
    /// (ω_dev, the gate rate before its clamp, GV in `mode`).
    #[inline]
    fn gate<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, gate: LimitState) -> (T, T, T) {
        let p = &self.params;
        let w = input.dw * (1.0 / self.omega0);
        let y1 = self.relay.output(self.x1.map(|i| x[i]), w) * p.k;
        let gv = Limited::value(gate, x[self.gv], T::from(p.p_min), T::from(p.p_max));
        (w, (-y1 - gv + self.p0) * (1.0 / p.t3), gv)
    }
}

impl Device for Ieeeg1 {
    type Params = Ieeeg1Params;
    const NAME: &'static str = "IEEEG1";
    const ROLE: Role = Role::Governor;
    const TABLE: &'static [Param] = &PARAMS;

    fn from_table(_machine: &str, v: &[f64]) -> Result<Ieeeg1Params, SimError> {
        Ok(Ieeeg1Params {
            jbus: v[0],
            m: v[1],
            k: v[2],
            t1: v[3],
            t2: v[4],
            t3: v[5],
            u_o: v[6],
            u_c: v[7],
            p_max: v[8],
            p_min: v[9],
            t4: v[10],
            k1: v[11],
            k2: v[12],
            t5: v[13],
            k3: v[14],
            k4: v[15],
            t6: v[16],
            k5: v[17],
            k6: v[18],
            t7: v[19],
            k7: v[20],
            k8: v[21],
            base_ratio: v[22],
        })
    }

    fn initialize(
        machine: &str,
        params: &Ieeeg1Params,
        eq: &Equilibrium,
    ) -> Result<(Self, Vec<f64>), SimError> {
        let relay = params.validate(machine)?;
        let p = params;
        let (ts, ks) = p.stages();
        let gv0 = eq.p_m / p.base_ratio / ks.iter().sum::<f64>();
        if !(p.p_min..=p.p_max).contains(&gv0) {
            return Err(SimError::DeviceInit {
                machine: machine.into(),
                device: Self::NAME.into(),
                reason: format!(
                    "the initial gate GV0 = Pm0/((MBASE/SBASE)·(K1 + K3 + K5 + K7)) = {gv0:.6} pu \
                     (Pm0 = {:.6} pu on the system base) is outside [PMIN, PMAX] = [{}, {}] pu",
                    eq.p_m, p.p_min, p.p_max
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
        let x1 = relay.has_state().then(|| slot("relay", 0.0));
        let gv = slot("gv", gv0);
        let names = ["stage4", "stage5", "stage6", "stage7"];
        let mut stage = [None; 4];
        for i in 0..4 {
            stage[i] = (ts[i] > 0.0).then(|| slot(names[i], gv0));
        }
        let g = Ieeeg1 {
            params: *p,
            relay,
            p0: gv0,
            omega0: eq.omega0,
            states,
            x1,
            gv,
            stage,
        };
        Ok((g, x0))
    }

    fn states(&self) -> &[StateDef] {
        &self.states
    }

    fn n_limits(&self) -> usize {
        2
    }

    #[inline]
    fn output<T: Scalar>(&self, x: &[T], input: &DeviceInput<T>, modes: &[LimitState]) -> T {
        let (_, ks) = self.params.stages();
        let (_, _, mut y) = self.gate(x, input, modes[GATE]);
        let mut pm = T::from(0.0);
        for (stage, k) in self.stage.iter().zip(ks) {
            if let Some(s) = *stage {
                y = x[s];
            }
            pm += y * k;
        }
        pm * self.params.base_ratio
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
        let (ts, _) = p.stages();
        let (w, v, gv) = self.gate(x, input, modes[GATE]);
        if let Some(i) = self.x1 {
            dx[i] = self.relay.rate(x[i], w);
        }
        let v = Limited::clamp(modes[RATE], v, p.u_c, p.u_o);
        // The gate as a lag of unit time constant toward GV + v: dGV/dt = v, 0 while held.
        dx[self.gv] = Limited::lag(modes[GATE], x[self.gv], x[self.gv] + v, 1.0);
        let mut y = gv;
        for (stage, t) in self.stage.iter().zip(ts) {
            if let Some(s) = *stage {
                dx[s] = (y - x[s]) * (1.0 / t);
                y = x[s];
            }
        }
    }

    fn limiter(
        &self,
        j: usize,
        x: &[f64],
        input: &DeviceInput<f64>,
        modes: &[LimitState],
    ) -> Limiter {
        let p = &self.params;
        let (_, v, _) = self.gate(x, input, modes[GATE]);
        if j == RATE {
            Limiter {
                kind: LimitKind::Clamp,
                x: v,
                u: v,
                lo: p.u_c,
                hi: p.u_o,
                release_lo: p.u_c,
                release_hi: p.u_o,
            }
        } else {
            // Held at a gate limit while the clamped rate pushes beyond it: u = GV + v.
            let v = Limited::clamp(modes[RATE], v, p.u_c, p.u_o);
            Limiter {
                kind: LimitKind::Lag { state: self.gv },
                x: x[self.gv],
                u: x[self.gv] + v,
                lo: p.p_min,
                hi: p.p_max,
                release_lo: p.p_min,
                release_hi: p.p_max,
            }
        }
    }
}
