//! IEEEX1, PSS/E's 1979 IEEE type 1 (DC1) exciter: the DC exciter of
//! [`super::dc_exciter`] with constant regulator limits VRMIN ≤ VR ≤ VRMAX.
//!
//! Difference from ANDES's IEEEX1 (followed here: PSS/E): ANDES scales the regulator
//! limits by the terminal voltage (VRMAX·Vt), which is the DC2 type's (PSS/E's EXDC2).

use super::Param;
use super::dc_exciter::{DC_TABLE, DcExciter, DcExciterParams, DcLimits, DcModel};

/// The IEEEX1 marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeex1Model;

impl DcModel for Ieeex1Model {
    const NAME: &'static str = "IEEEX1";
    const LIMITS: DcLimits = DcLimits::Constant;
    const TABLE: &'static [Param] = &DC_TABLE;
    fn params(v: &[f64]) -> DcExciterParams {
        DcExciterParams::from_dc_table(v)
    }
}

/// An initialised IEEEX1.
pub type Ieeex1 = DcExciter<Ieeex1Model>;
