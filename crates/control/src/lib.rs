//! Excitation control laws on the excite plant (`excite-sim`'s [`Controller`] interface).
//!
//! - [`fbl`]: partial feedback linearization with Δω (or Δω + c·Δδ) as output
//!   (relative degree 3), the linearizing transform, the continuous FBL-LQR and
//!   analytic Laguerre FBL-MPC;
//! - [`cmpc`]: the sampled laws, the constrained MPC (a QP on Clarabel through
//!   `excite-design`) and its constraint sets;
//! - [`lie_paper`], [`lie_exact`]: the paper's Lie derivatives and the exact ones by
//!   automatic differentiation of the plant;
//! - [`diagnostics`]: the FBL laws' typed diagnostics (a [`excite_sim::Diagnostics`]
//!   record in the run summary) and the QP log;
//! - [`tuning`]: the PSS1A baseline tuned by GEP phase compensation (a plant device).
//!
//! The plant crate knows no QP solver and no law: everything here is reached through the
//! generic [`Controller`] trait and [`excite_sim::ControllerDiagnostics::get`].
//!
//! [`Controller`]: excite_sim::Controller

pub mod cmpc;
pub mod diagnostics;
pub mod fbl;
pub mod lie_exact;
pub mod lie_paper;
pub mod tuning;

pub use diagnostics::{FblDiagnostics, FblDiagnosticsExt};
