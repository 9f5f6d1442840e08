//! What every model's equations are written over: the scalar (f64 or a dual number) and
//! the declaration of a state. Machines and devices both use them, so this module
//! depends on neither (no import cycle machine → machine_table → device → machine).

use num_dual::DualNum;

/// The scalar of the generic model equations: `f64` or a (nested) dual number of
/// `num-dual` (forward-mode automatic differentiation).
pub trait Scalar: DualNum<Primitive = f64> + Copy + 'static {}
impl<T: DualNum<Primitive = f64> + Copy + 'static> Scalar for T {}

/// A state variable: its short name (used as `G<k>.<name>`) and unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateDef {
    pub name: &'static str,
    pub unit: &'static str,
}

/// Largest |dx/dt| accepted at the initial equilibrium (every model's initialisation is
/// held to it; re-exported as `model::INIT_DERIVATIVE_TOLERANCE`).
pub const INIT_DERIVATIVE_TOLERANCE: f64 = 1e-9;
