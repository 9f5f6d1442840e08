//! EXDC2, PSS/E's IEEE type DC2 exciter: the DC exciter of [`super::dc_exciter`] with
//! regulator limits proportional to the terminal voltage, VRMIN·Vt ≤ VR ≤ VRMAX·Vt
//! (IEEE Std 421.5 DC2A: the regulator is supplied from the generator terminals).
//!
//! Differences from ANDES's EXDC2 (followed here: PSS/E): ANDES applies constant limits
//! VRMIN ≤ VR ≤ VRMAX and multiplies the output by the speed (Efd = ω·VP); PSS/E's EXDC2
//! does neither.

use super::Param;
use super::dc_exciter::{DC_TABLE, DcExciter, DcExciterParams, DcLimits, DcModel};

/// The EXDC2 marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exdc2Model;

impl DcModel for Exdc2Model {
    const NAME: &'static str = "EXDC2";
    const LIMITS: DcLimits = DcLimits::TerminalVoltage;
    const TABLE: &'static [Param] = &DC_TABLE;
    fn params(v: &[f64]) -> DcExciterParams {
        DcExciterParams::from_dc_table(v)
    }
}

/// An initialised EXDC2.
pub type Exdc2 = DcExciter<Exdc2Model>;
