//! Laguerre-function continuous-time MPC (L. Wang), LQR and closed-loop analysis.
pub mod spec;
