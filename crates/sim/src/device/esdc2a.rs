//! ESDC2A, PSS/E's IEEE Std 421.5-2005 DC2A exciter: the DC exciter of
//! [`super::dc_exciter`] with regulator limits proportional to the terminal voltage,
//! VRMIN·Vt ≤ VR ≤ VRMAX·Vt — EXDC2's diagram and data layout (the 2005 standard's
//! `exclim` lower limit on Efd is not part of PSS/E's model).

use super::Param;
use super::dc_exciter::{DC_TABLE, DcExciter, DcExciterParams, DcLimits, DcModel};

/// The ESDC2A marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esdc2aModel;

impl DcModel for Esdc2aModel {
    const NAME: &'static str = "ESDC2A";
    const LIMITS: DcLimits = DcLimits::TerminalVoltage;
    const TABLE: &'static [Param] = &DC_TABLE;
    fn params(v: &[f64]) -> DcExciterParams {
        DcExciterParams::from_dc_table(v)
    }
}

/// An initialised ESDC2A.
pub type Esdc2a = DcExciter<Esdc2aModel>;
