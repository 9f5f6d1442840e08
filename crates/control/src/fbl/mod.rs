//! Feedback-linearizing excitation control: FBL-LQR and the analytic (unconstrained)
//! Laguerre FBL-MPC, on the input–output linearization of h_i = ω_i − ω_ref (the
//! paper's output, `[control] output = "speed"`) or of h_i = Δω_i + c·Δδ_i
//! (`"speed_angle"`, [`FblOutput`]: the same relative degree 3 and decoupling matrix,
//! the rotor angle governed; exact Lie derivatives only). Below, h is either.
//!
//! # Coordinates and the linearizing input
//! For every controlled machine i (relative degree 3 from Vc to Δω):
//!
//! ```text
//! z̃_i = [h_i, L_f h_i, L_f² h_i],   ż̃_i,3 = L_f³ h_i + Σ_j L_{g_j} L_f² h_i · Vc_j,
//! Vc = D⁻¹ (ṽ − a),   D_ij = L_{g_j} L_f² h_i,   a_i = L_f³ h_i               (L1)
//! ```
//!
//! so that ż̃_i = Am z̃_i + Bm ṽ_i with the chain of three integrators (Am, Bm, Cm). The
//! Lie derivatives come from one of two sources ([`LieSource`]):
//! - `exact` ([`super::lie_exact`]): the full multimachine model by automatic
//!   differentiation; D is the full m × m decoupling matrix (MIMO input–output
//!   linearization, all controlled inputs solved at once);
//! - `paper` ([`super::lie_paper`]): the published decentralized expressions from local
//!   measurements; D is diagonal.
//!
//! **Equilibrium of the paper law.** The paper's L_f² Δω is not 0 at the pre-fault
//! equilibrium x0. The controller therefore feeds back deviations from x0: it uses
//! z̃_i(x) − [0, z̃_i,2(x0), z̃_i,3(x0)] (z̃_i,2(x0) = 0 up to the initialisation residual;
//! z̃_i,1 = ω_i − ω_ref is the regulated output and is not shifted). Since f1 … f5 vanish
//! at x0, so does the paper's L_f³ Δω, and with ṽ = 0 the law gives Vc = 0: x0 stays an
//! equilibrium of the closed loop. The exact z̃ vanishes at x0 by itself (no shift).
//!
//! # Linear laws
//! - FBL-LQR: ṽ_i = −K_lqr z̃_i.
//! - FBL-MPC: the controller state ṽ_i integrates dṽ_i/dt = −K_mpc Z_i with
//!   Z_i = [ż̃_i; y_i] = [z̃_i,2, z̃_i,3, ṽ_i, z̃_i,1] (receding horizon; the Laguerre
//!   expansion is of the input derivative), ṽ_i(0) = 0.
//!
//! # Singularities (the guard)
//! D can become singular (e.g. I_q → 0, or ∂Pe/∂E'_q = 0 during a bolted terminal
//! fault). Policy: while |det D| < ρ·|det D(x0)| (exact, MIMO) — or, for the diagonal
//! paper D, while |D_ii| < ρ·|D_ii(x0)| for machine i — the affected inputs hold the last
//! Vc applied at the end of an accepted step (memory updated in
//! [`Controller::on_step_accepted`](excite_sim::Controller::on_step_accepted)); ρ =
//! `singular_ratio`. Entries into the guard are counted per machine at accepted steps,
//! with the time spent in it.
//!
//! # Anti-windup of the MPC state (option `anti_windup`)
//! Conditional integration: dṽ_i/dt is set to 0 (a) while the guard holds machine i's
//! input (ṽ_i has no effect then), and (b) while machine i's exciter is held at a field
//! limit and the change of Vc that dṽ/dt would cause, δVc = D⁻¹ dṽ/dt, pushes machine i's
//! Vc further into that limit (δVc_i > 0 at the upper, < 0 at the lower limit). Off: ṽ
//! integrates −K_mpc Z unconditionally (the paper's law).
//!
//! The field-voltage limit of the plant stays in force; the time each controlled machine
//! spends at a limit is reported in the diagnostics.
//!
//! # Layout
//! - `settings`: the `[control]` section ([`FblSettings`], [`LieSource`]) and
//!   the size limit [`MAX_CONTROLLED`];
//! - `transform`: the shared linearizing transform ([`FblCore`], [`Linearization`]);
//! - `lu`: the fixed-size LU of the decoupling matrix D (det D, D⁻¹ r on the stack);
//! - `law`: the linear laws on the chain ([`FblLaw`], [`check_chain`]);
//! - `controller`: the continuous controller ([`FblController`]) and its diagnostics
//!   ([`MachineFblDiagnostics`], [`PaperVsExact`], [`DiffStats`]);

// Dense small-matrix kernels read best with explicit indices.
#![allow(clippy::needless_range_loop)]

mod controller;
mod law;
mod lu;
mod settings;
mod transform;

pub use crate::diagnostics::{DiffStats, MachineFblDiagnostics, PaperVsExact};
pub use controller::FblController;
pub use law::{FblLaw, check_chain};
pub use settings::{
    DEFAULT_SINGULAR_RATIO, FblOutput, FblSettings, LieSource, MAX_CONTROLLED, SpeedReference,
};
pub use transform::{FblCore, Linearization};
