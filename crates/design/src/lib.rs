//! Laguerre-function continuous-time MPC (L. Wang), LQR and closed-loop analysis for the
//! linearized subsystems of feedback-linearized excitation control.
//!
//! Problem data ([`LinearModel`], [`MpcDesign`]), the computations ([`design_mpc`],
//! [`lqr`], [`closed_loop_poles`]) and their results ([`MpcGains`], [`LqrGains`],
//! [`Pole`]) are kept apart. The constrained MPC ([`ConstrainedMpc`], module [`qp`])
//! solves the receding-horizon QP with exciter limits (and optional rate and state
//! constraints) by Clarabel. Units: time in s,
//! poles in 1/s, frequencies in rad/s.
pub mod analysis;
pub mod error;
pub mod expm;
pub mod integrals;
pub mod laguerre;
pub mod lqr;
pub mod model;
pub mod mpc;
pub mod qp;
pub mod spec;
pub mod weights;

pub use analysis::{ClosedLoop, Pole, Stability, analyse, closed_loop_poles, poles};
pub use error::{DesignError, QpField};
pub use laguerre::LaguerreBasis;
pub use lqr::{LqrGains, lqr};
pub use model::LinearModel;
pub use mpc::{MpcDesign, MpcGains, design_mpc};
pub use qp::{
    ConstrainedMpc, FallbackReason, QpMethod, QpOutcome, QpRows, QpSettings, QpStats, QpStatus,
    Spacing, StateRow,
};
