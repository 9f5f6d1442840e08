//! IEEET1, PSS/E's 1968 IEEE type 1 exciter: the DC exciter of [`super::dc_exciter`]
//! without the lead-lag (TB = TC = 0) and with constant regulator limits
//! VRMIN ≤ VR ≤ VRMAX; its data name the rate-feedback time constant TF.

use super::dc_exciter::{DC_TABLE, DcExciter, DcExciterParams, DcLimits, DcModel};
use super::{Param, Range};

/// The IEEET1 marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeet1Model;

/// IEEET1's layout: DC_TABLE without TB, TC, with TF for TF1.
pub const TABLE: [Param; 14] = [
    DC_TABLE[0],
    DC_TABLE[1],
    DC_TABLE[2],
    DC_TABLE[5],
    DC_TABLE[6],
    DC_TABLE[7],
    DC_TABLE[8],
    DC_TABLE[9],
    Param {
        name: "TF",
        unit: "s",
        range: Range::Positive,
    },
    DC_TABLE[11],
    DC_TABLE[12],
    DC_TABLE[13],
    DC_TABLE[14],
    DC_TABLE[15],
];

impl DcModel for Ieeet1Model {
    const NAME: &'static str = "IEEET1";
    const LIMITS: DcLimits = DcLimits::Constant;
    const TABLE: &'static [Param] = &TABLE;
    fn params(v: &[f64]) -> DcExciterParams {
        let dc = [
            v[0], v[1], v[2], 0.0, 0.0, v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11],
            v[12], v[13],
        ];
        DcExciterParams::from_dc_table(&dc)
    }
}

/// An initialised IEEET1.
pub type Ieeet1 = DcExciter<Ieeet1Model>;
