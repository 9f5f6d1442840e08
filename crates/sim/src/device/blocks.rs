//! Small blocks shared by the PSS/E device models (PSS/E Program Application Guide,
//! vol. II, conventions of the model library): declared-parameter checks, the quadratic
//! exciter saturation through two points, and lead-lags whose time constants may be 0
//! (a bypassed block).

use super::{Param, param_error};
use crate::SimError;
use crate::state::Scalar;

/// Check `values` against their declarations `params` (same order).
pub fn check_all(
    machine: &str,
    device: &'static str,
    params: &[Param],
    values: &[f64],
) -> Result<(), SimError> {
    for (spec, &v) in params.iter().zip(values) {
        spec.check(machine, device, v)?;
    }
    Ok(())
}

/// `Err` naming `name = value` with `reason`, when `bad`.
pub fn refuse_if(
    bad: bool,
    machine: &str,
    device: &'static str,
    name: &'static str,
    value: f64,
    reason: &str,
) -> Result<(), SimError> {
    if bad {
        Err(param_error(machine, device, name, value, reason))
    } else {
        Ok(())
    }
}

/// `lo < hi`, else an error naming the lower bound `lo_name`.
pub fn ordered(
    machine: &str,
    device: &'static str,
    lo_name: &'static str,
    lo: f64,
    hi_name: &'static str,
    hi: f64,
) -> Result<(), SimError> {
    refuse_if(
        lo >= hi,
        machine,
        device,
        lo_name,
        lo,
        &format!("must be < {hi_name} = {hi}"),
    )
}

/// A lead-lag (1 + s·T_lead)/(1 + s·T_lag) that T_lag = T_lead = 0 bypasses (PSS/E:
/// a zero time constant removes its block); T_lag = 0 with T_lead > 0 (an improper
/// block) is refused by [`LeadLag::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeadLag {
    /// T_lead / T_lag (0 bypassed).
    pub ratio: f64,
    /// T_lag [s] (0: bypassed, no state).
    pub t_lag: f64,
}

impl LeadLag {
    /// The block of (T_lead, T_lag), named by the lag's parameter name in errors.
    pub fn new(
        machine: &str,
        device: &'static str,
        lead_name: &'static str,
        t_lead: f64,
        lag_name: &'static str,
        t_lag: f64,
    ) -> Result<LeadLag, SimError> {
        refuse_if(
            t_lag == 0.0 && t_lead != 0.0,
            machine,
            device,
            lead_name,
            t_lead,
            &format!("must be 0 when {lag_name} = 0 (a lead without a lag)"),
        )?;
        Ok(LeadLag {
            ratio: if t_lag > 0.0 { t_lead / t_lag } else { 0.0 },
            t_lag,
        })
    }
    /// Whether the block has a state.
    pub fn has_state(&self) -> bool {
        self.t_lag > 0.0
    }
    /// Output for input u and state x (T_lag·dx/dt = u − x; y = x + (T_lead/T_lag)(u − x)).
    #[inline]
    pub fn output<T: Scalar>(&self, x: Option<T>, u: T) -> T {
        match x {
            Some(x) => x + (u - x) * self.ratio,
            None => u,
        }
    }
    /// dx/dt for input u and state x.
    #[inline]
    pub fn rate<T: Scalar>(&self, x: T, u: T) -> T {
        (u - x) * (1.0 / self.t_lag)
    }
}

/// PSS/E's quadratic exciter saturation SE(E)·E = B·(E − A)² for E > A, 0 below,
/// through the two points SE(E1) = SE1, SE(E2) = SE2:
/// a = √(SE1·E1/(SE2·E2)), A = E2 − (E1 − E2)/(a − 1), B = SE2·E2·(a − 1)²/(E1 − E2)².
///
/// SE1 = 0 (with any SE2, E1 = SE1 = 0 in particular, as the Kundur records carry for "no
/// saturation"): no saturation — one point defines no quadratic (ANDES likewise sets
/// B = 0 when SE1 = 0). SE1 > 0 with SE2 = 0 is refused (ANDES would replace E2, SE2 by
/// E2 + 2, SE2 + 2: a substitution we do not make).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    pub a: f64,
    pub b: f64,
}

impl Saturation {
    /// None.
    pub const NONE: Saturation = Saturation { a: 0.0, b: 0.0 };

    /// The curve through (E1, SE1), (E2, SE2); `Err` names `SE(E2)`.
    pub fn from_points(
        machine: &str,
        device: &'static str,
        [e1, se1, e2, se2]: [f64; 4],
    ) -> Result<Saturation, SimError> {
        if se1 == 0.0 {
            return Ok(Saturation::NONE);
        }
        let bad = |reason: String| param_error(machine, device, "SE(E2)", se2, &reason);
        if se2 == 0.0 || e1 <= 0.0 || e2 <= 0.0 || e1 == e2 {
            return Err(bad(format!(
                "the saturation points (E1, SE(E1)) = ({e1}, {se1}), (E2, SE(E2)) = ({e2}, {se2}) \
                 define no curve B·(E − A)²: with SE(E1) > 0 both SE and both E must be > 0 and \
                 E1 ≠ E2"
            )));
        }
        let a = (se1 * e1 / (se2 * e2)).sqrt();
        if (a - 1.0).abs() < 1e-12 {
            return Err(bad(
                "SE(E1)·E1 = SE(E2)·E2: the two points define no curve B·(E − A)²".into(),
            ));
        }
        Ok(Saturation {
            a: e2 - (e1 - e2) / (a - 1.0),
            b: se2 * e2 * (a - 1.0).powi(2) / (e1 - e2).powi(2),
        })
    }

    /// SE(E)·E [pu].
    #[inline]
    pub fn eval<T: Scalar>(&self, e: T) -> T {
        if self.b > 0.0 && e.re() > self.a {
            let d = e - self.a;
            d * d * self.b
        } else {
            T::from(0.0)
        }
    }
}
