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
    let mpc = design_mpc(&model, &mpc_design).map_err(|e| match e {
        // Name what sets Ω: the Laguerre pole and terms over the horizon.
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
