//! The published decentralized Lie derivatives of h = Δω (the paper's expressions), from
//! the controlled machine's local measurements only.
//!
//! With α = ω0/(2H), β = D/(2H), γ = α/T'_do (ω0 the synchronous speed [rad/s], H [s],
//! D [pu/(rad/s)], T'_do [s]) and the machine's measured Δω [rad/s], Pe, Qe, Id, Iq, Efd
//! [pu] (Qe = E'_q I_d − E'_d I_q at the internal EMF, as in [`Measurement::q_e`]):
//!
//! ```text
//! L_f Δω      = −β Δω + α (Pm − Pe)                                             (P1)
//! L_f² Δω     = α Qe Δω + β² Δω − α β Pm + (α β + γ) Pe − γ Efd Iq              (P2)
//! L_g L_f² Δω = −γ Iq KA/TA                                                     (P3)
//! L_f³ Δω     = [α Δω Pe − (α β + γ) Qe − γ Efd Id]·f1 + (α Qe + β²)·f2
//!             + [α Δω Id + (α β + γ) Iq]·f3 + [−α Δω Iq + (α β + γ) Id]·f4 − γ Iq·f5  (P4)
//! ```
//!
//! where f1 … f5 are δ̇, Δω̇, Ė'_q, Ė'_d, Ėfd of that machine with Vc = 0 ([`LocalDrift`]).
//!
//! These are approximations of the exact derivatives ([`super::lie_exact`]): (P2) is what
//! one gets from Ṗe ≈ Ė'_q I_q + Ė'_d I_d − Δω Qe (stator currents fixed in the network
//! frame, only rotated by δ) together with x_d = x_q and T'_qo = T'_do, and (P3) neglects
//! ∂I/∂E'_q. (P2) is not zero at the pre-fault equilibrium, where it equals
//! γ (E'_q I_q + E'_d I_d − Efd I_q) — hence the deviation form used by the controller
//! ([`super::fbl`]). Note also that differentiating (P2) under the same approximation
//! (İ_q = −δ̇ I_d) gives **+**γ Efd I_d in the f1 coefficient of (P4); the published sign
//! (−) is implemented here as published, and the difference to the exact L_f³ Δω is part
//! of the run diagnostics.

use excite_sim::FirstOrderField;
use excite_sim::machine::{MachineModel, Stator};
use excite_sim::model::{Measurement, PlantModel};

/// The constants of the paper's expressions for one machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperParams {
    /// α = ω0/(2H) [rad/s per pu power per s].
    pub alpha: f64,
    /// β = D/(2H) [1/s].
    pub beta: f64,
    /// γ = α/T'_do.
    pub gamma: f64,
    /// Mechanical power Pm [pu].
    pub p_m: f64,
    /// Exciter gain over time constant KA/TA [1/s].
    pub ka_over_ta: f64,
}

impl PaperParams {
    /// From the machine data: ω0 [rad/s], H [s], D, T'_do [s], Pm [pu], KA, TA [s].
    pub fn new(omega0: f64, h: f64, d: f64, t_do_prime: f64, p_m: f64, k_a: f64, t_a: f64) -> Self {
        let alpha = omega0 / (2.0 * h);
        PaperParams {
            alpha,
            beta: d / (2.0 * h),
            gamma: alpha / t_do_prime,
            p_m,
            ka_over_ta: k_a / t_a,
        }
    }

    /// The constants of machine `k` of a plant; None if it has no exciter (or no field
    /// winding), i.e. cannot be controlled through Vc.
    pub fn of_machine(model: &PlantModel, k: usize) -> Option<Self> {
        let m = model.machine(k);
        let e: &FirstOrderField = model.first_order_field(k)?;
        let d = m.data();
        Some(PaperParams::new(
            model.omega0(),
            d.h,
            d.d,
            d.t_do_prime,
            m.mechanical_power(),
            e.k_a,
            e.t_a,
        ))
    }
}

/// The local drift of one machine: its state derivatives with Vc = 0 (and without the
/// field limit), f1 … f5 of (P4).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LocalDrift {
    /// f1 = δ̇ = Δω [rad/s].
    pub d_delta: f64,
    /// f2 = Δω̇ [rad/s²].
    pub d_dw: f64,
    /// f3 = Ė'_q [pu/s].
    pub d_e_q_prime: f64,
    /// f4 = Ė'_d [pu/s] (0 for a one-axis machine).
    pub d_e_d_prime: f64,
    /// f5 = Ėfd [pu/s] with Vc = 0.
    pub d_efd: f64,
}

/// f1 … f5 of machine `k` from its own states (the block `x[δ..]` of the plant state) and
/// its measured stator quantities, with the machine's and the exciter's model equations
/// and Vc = 0. Local quantities only. Machines without exciter get d_efd = 0.
pub fn local_drift(model: &PlantModel, k: usize, x: &[f64], meas: &Measurement) -> LocalDrift {
    let s = model.layout().machines[k];
    let m = model.machine(k);
    let stator = Stator {
        i_d: meas.i_d,
        i_q: meas.i_q,
        p_e: meas.p_e,
    };
    // Two-axis block: [δ, Δω, E'_q, E'_d]; one-axis: [δ, Δω, E'_q].
    let mut dx = [0.0; 4];
    let block = &x[s.delta..s.delta + s.n_machine];
    m.derivatives(
        block,
        &stator,
        meas.efd,
        model.omega0(),
        &mut dx[..s.n_machine],
    );
    let d_efd = model
        .first_order_field(k)
        .map_or(0.0, |e| e.derivative(meas.efd, meas.v_t, 0.0));
    LocalDrift {
        d_delta: dx[0],
        d_dw: dx[1],
        d_e_q_prime: s.e_q_prime.map_or(0.0, |_| dx[2]),
        d_e_d_prime: s.e_d_prime.map_or(0.0, |_| dx[3]),
        d_efd,
    }
}

/// The paper's Lie derivatives of h = Δω for one machine.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PaperLie {
    /// L_f Δω (P1) [rad/s²].
    pub lf1: f64,
    /// L_f² Δω (P2) [rad/s³].
    pub lf2: f64,
    /// L_f³ Δω (P4) [rad/s⁴].
    pub lf3: f64,
    /// L_g L_f² Δω (P3) [rad/s³ per pu of Vc].
    pub lglf2: f64,
}

/// Evaluate (P1)–(P4) for one machine from its measurements and local drift. Δω in the
/// expressions is the measured speed deviation from the synchronous speed ω0.
pub fn paper_lie(p: &PaperParams, m: &Measurement, f: &LocalDrift) -> PaperLie {
    let (a, b, g) = (p.alpha, p.beta, p.gamma);
    let dw = m.dw;
    let ab_g = a * b + g;
    let lf1 = -b * dw + a * (p.p_m - m.p_e);
    let lf2 = a * m.q_e * dw + b * b * dw - a * b * p.p_m + ab_g * m.p_e - g * m.efd * m.i_q;
    let lglf2 = -g * m.i_q * p.ka_over_ta;
    let lf3 = (a * dw * m.p_e - ab_g * m.q_e - g * m.efd * m.i_d) * f.d_delta
        + (a * m.q_e + b * b) * f.d_dw
        + (a * dw * m.i_d + ab_g * m.i_q) * f.d_e_q_prime
        + (-a * dw * m.i_q + ab_g * m.i_d) * f.d_e_d_prime
        - g * m.i_q * f.d_efd;
    PaperLie {
        lf1,
        lf2,
        lf3,
        lglf2,
    }
}
