//! ESDC1A, PSS/E's IEEE Std 421.5-2005 DC1A exciter: the DC exciter of
//! [`super::dc_exciter`] with constant regulator limits VRMIN ≤ VR ≤ VRMAX, IEEEX1's
//! diagram and data layout (PSS/E's ESDC1A adds no block to it; the 2005 standard's
//! ambiguous lower limit on Efd, `exclim`, is not part of PSS/E's model).
//!
//! Not the benchmark DC1A of [`super::dc1a`] (the IEEE 39-bus data's variant, with
//! limits × Vt and its own table order).

use super::Param;
use super::dc_exciter::{DC_TABLE, DcExciter, DcExciterParams, DcLimits, DcModel};

/// The ESDC1A marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esdc1aModel;

impl DcModel for Esdc1aModel {
    const NAME: &'static str = "ESDC1A";
    const LIMITS: DcLimits = DcLimits::Constant;
    const TABLE: &'static [Param] = &DC_TABLE;
    fn params(v: &[f64]) -> DcExciterParams {
        DcExciterParams::from_dc_table(v)
    }
}

/// An initialised ESDC1A.
pub type Esdc1a = DcExciter<Esdc1aModel>;
