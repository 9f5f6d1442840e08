//! The full gain design of a design file: the Laguerre MPC, the LQR comparator and the
//! closed-loop analysis of both, shared by `excite gains`, `excite report` and the examples.

use excite_design::{
    ClosedLoop, LinearModel, LqrGains, MpcDesign, MpcGains, analyse, design_mpc, lqr,
};
use nalgebra::DMatrix;

use crate::Error;
use crate::design_file::DesignFile;

/// Everything the gain design computes for one design file.
#[derive(Debug)]
pub struct GainDesign {
    pub model: LinearModel,
    pub mpc_design: MpcDesign,
    pub mpc: MpcGains,
    pub mpc_cl: ClosedLoop,
    pub lqr_q: DMatrix<f64>,
    pub lqr_r: DMatrix<f64>,
    pub lqr: LqrGains,
    pub lqr_cl: ClosedLoop,
}

/// How far apart the MPC's weights may be: max |Q| / min r at most this, and the
/// horizon's tracking term of Ω at least its inverse against R (beyond, rounding decides
/// Ω or K_mpc, not the design).
pub const WEIGHT_SPAN: f64 = 1e12;

/// The full gain design of a loaded file: bad sections are input errors naming the file,
/// numerical failures runtime errors.
pub fn compute(file: &DesignFile) -> Result<GainDesign, Error> {
    let spec = &file.spec;
    let model = spec.plant.model().map_err(|e| file.spec_error(e))?;
    let mpc_design = spec.mpc.design(&model).map_err(|e| file.spec_error(e))?;
    let (lqr_q, lqr_r) = spec.lqr.weights(&model).map_err(|e| file.spec_error(e))?;
    let runtime = |what: &str, e: excite_design::DesignError| {
        Error::Runtime(format!("{}: {what}: {e}", file.path.display()))
    };
    let q_max = mpc_design.q.amax();
    let r_min = mpc_design.r.iter().copied().fold(f64::INFINITY, f64::min);
    let r_max = mpc_design.r.iter().copied().fold(0.0, f64::max);
    let mpc = design_mpc(&model, &mpc_design).map_err(|e| match e {
        // Name what sets Ω: the weights, when they are that far apart (or overflow), else
        // the Laguerre pole and terms over the horizon.
        excite_design::DesignError::Numerical(m)
            if m.contains('Ω') && (q_max / r_min > WEIGHT_SPAN || (q_max / r_min).is_nan()) =>
        {
            Error::Input(format!(
                "{}: [mpc] q (q_scale = {}, max |Q| = {q_max:e}) against r = {:?}: {m} — \
                 the weights are {:e} apart; keep max |Q| / min r within about \
                 {WEIGHT_SPAN:e}",
                file.path.display(),
                spec.mpc
                    .q_scale
                    .map_or("—".into(), excite_sim::error::readable_value),
                spec.mpc.r,
                q_max / r_min
            ))
        }
        excite_design::DesignError::Numerical(m) if m.contains('Ω') => {
            let m_ = &spec.mpc;
            let ptp: Vec<String> = m_.p.iter().map(|p| format!("{:e}", p * m_.tp)).collect();
            Error::Input(format!(
                "{}: [mpc] p = {:?} 1/s, n = {:?}, tp = {} s: {m} — the Laguerre functions \
                 decay over 1/p while Ω integrates them over the horizon, so p·tp = [{}] \
                 far from 1 (or many terms) leaves Ω singular to rounding; choose p·tp \
                 between about 0.1 and 100",
                file.path.display(),
                m_.p,
                m_.n,
                m_.tp,
                ptp.join(", ")
            ))
        }
        e => runtime("MPC design", e),
    })?;
    // The horizon's tracking term ∫φQφᵀ of Ω against the input-rate weight R: when it is
    // negligible (a vanishing horizon or Laguerre pole, a vanishing Q), Ω ≈ R and
    // K_mpc = L₀Ω⁻¹Ψ is numerically zero — a design without control, refused.
    let mut tracking = mpc.omega.clone();
    let mut off = 0;
    for (basis, &r) in mpc.bases.iter().zip(&mpc_design.r) {
        for i in off..off + basis.n {
            tracking[(i, i)] -= r;
        }
        off += basis.n;
    }
    let share = tracking.amax() / r_max;
    if share < 1.0 / WEIGHT_SPAN || share.is_nan() {
        let m_ = &spec.mpc;
        return Err(Error::Input(format!(
            "{}: [mpc] tp = {} s, p = {:?} 1/s, q_scale = {}, r = {:?}: over the horizon the \
             tracking term of Ω is {share:e} of the input-rate weight R, so K_mpc is \
             numerically zero (max |K_mpc| = {:e}): no control. Lengthen tp, raise p, \
             q_scale (or [mpc] q), or lower r",
            file.path.display(),
            excite_sim::error::readable_value(m_.tp),
            m_.p,
            m_.q_scale
                .map_or("—".into(), excite_sim::error::readable_value),
            m_.r,
            mpc.k_mpc.amax()
        )));
    }
    let mpc_cl = analyse(&mpc.a, &mpc.b, &mpc.k_mpc).map_err(|e| runtime("MPC poles", e))?;
    let lqr = lqr(&model.am, &model.bm, &lqr_q, &lqr_r).map_err(|e| match e {
        // (Am, Bm) passed the stabilizability test when the file was read: a Riccati
        // failure is the scaling of the weights.
        excite_design::DesignError::Riccati(m) => {
            // Largest entries (a Frobenius norm would under- or overflow at 1e±300).
            let (nq, nr) = (lqr_q.amax(), lqr_r.amax());
            Error::Input(format!(
                "{}: [lqr] r = {:?} (max |R| = {nr:e}, max |Q| = {nq:e}): the Riccati equation has \
                 no numerical solution ({m}); (Am, Bm) is stabilizable, so the weights are \
                 too badly scaled: keep max |R| / max |Q| = {:e} within about 1e-12 … 1e12",
                file.path.display(),
                spec.lqr.r,
                nr / nq
            ))
        }
        e => runtime("LQR design", e),
    })?;
    let lqr_cl = analyse(&model.am, &model.bm, &lqr.k).map_err(|e| runtime("LQR poles", e))?;
    Ok(GainDesign {
        model,
        mpc_design,
        mpc,
        mpc_cl,
        lqr_q,
        lqr_r,
        lqr,
        lqr_cl,
    })
}
