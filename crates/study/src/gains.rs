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
    let mpc = design_mpc(&model, &mpc_design).map_err(|e| runtime("MPC design", e))?;
    let mpc_cl = analyse(&mpc.a, &mpc.b, &mpc.k_mpc).map_err(|e| runtime("MPC poles", e))?;
    let lqr = lqr(&model.am, &model.bm, &lqr_q, &lqr_r).map_err(|e| runtime("LQR design", e))?;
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
