//! The entity layout: every entity path the crate writes is built here.
//!
//! ```text
//! /<case>/<controller>/G<k>/{delta,dw,vt,efd,vc,pe}     Scalars on sim_time (one per row)
//! /<case>/<controller>/efd_limits                       Scalars [Efd_min, Efd_max] per row
//! /<case>/<controller>/lines/<A>-<B>/p_mw               Scalars on sim_time
//! /<case>/<controller>/events                           TextLog at the event instants
//! /<case>/<controller>/summary                          TextDocument (static, markdown)
//! /<case>/<controller>/qp/G<k>/{solve_time_ms,iterations,active,slack,fallback,efd_pred}
//! /design/{k_mpc,k_lqr}                                 BarChart (static)
//! /design/{omega,psi}                                   Tensor (static)
//! /design/poles/{mpc,lqr,axes}                          Points2D / LineStrips2D (static)
//! /design/laguerre/u<k>/l<i>                            Scalars on the `tau` timeline
//! /design/summary                                       TextDocument (static, markdown)
//! ```

use crate::ViewerError;

/// Timeline of the simulation: duration in seconds from t = 0.
pub const SIM_TIME: &str = "sim_time";
/// Timeline of the Laguerre functions: τ ∈ [0, Tp] in seconds.
pub const TAU: &str = "tau";

/// A signal of a machine, with its entity name, symbol and unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Signal {
    /// Rotor angle relative to the centre of inertia δ − δ_COI \[rad\].
    Delta,
    /// Speed deviation Δω = ω − ω0 \[rad/s\].
    Dw,
    /// Terminal voltage magnitude Vt \[pu\].
    Vt,
    /// Field voltage Efd \[pu\].
    Efd,
    /// Supplementary excitation input Vc \[pu\].
    Vc,
    /// Electrical power Pe \[pu on 100 MVA\].
    Pe,
}

impl Signal {
    /// Every signal, in the order of the layout.
    pub const ALL: [Signal; 6] = [
        Signal::Delta,
        Signal::Dw,
        Signal::Vt,
        Signal::Efd,
        Signal::Vc,
        Signal::Pe,
    ];

    /// Entity-path name (`delta`, `dw`, …).
    pub fn name(self) -> &'static str {
        match self {
            Signal::Delta => "delta",
            Signal::Dw => "dw",
            Signal::Vt => "vt",
            Signal::Efd => "efd",
            Signal::Vc => "vc",
            Signal::Pe => "pe",
        }
    }

    /// Symbol for legends and titles.
    pub fn symbol(self) -> &'static str {
        match self {
            Signal::Delta => "δ−δ_COI",
            Signal::Dw => "Δω",
            Signal::Vt => "Vt",
            Signal::Efd => "Efd",
            Signal::Vc => "Vc",
            Signal::Pe => "Pe",
        }
    }

    /// Unit.
    pub fn unit(self) -> &'static str {
        match self {
            Signal::Delta => "rad",
            Signal::Dw => "rad/s",
            Signal::Vt | Signal::Efd | Signal::Vc | Signal::Pe => "pu",
        }
    }
}

/// A QP diagnostic of the constrained MPC, per machine and step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum QpSignal {
    /// Wall time of the QP solve \[ms\].
    SolveTime,
    /// Interior-point iterations.
    Iterations,
    /// Number of active limit rows.
    Active,
    /// Largest slack max(σ_v, σ_r) \[pu\].
    Slack,
    /// 1 when the analytic law (clipped) replaced the QP, else 0.
    Fallback,
    /// Efd(tᵢ) \[pu\] as the QP predicted it one control period earlier (`field` set;
    /// NaN where there is no such prediction), to overlay the realised Efd.
    EfdPred,
}

impl QpSignal {
    /// Every QP diagnostic, in the order of the layout.
    pub const ALL: [QpSignal; 6] = [
        QpSignal::SolveTime,
        QpSignal::Iterations,
        QpSignal::Active,
        QpSignal::Slack,
        QpSignal::Fallback,
        QpSignal::EfdPred,
    ];

    /// Entity-path name.
    pub fn name(self) -> &'static str {
        match self {
            QpSignal::SolveTime => "solve_time_ms",
            QpSignal::Iterations => "iterations",
            QpSignal::Active => "active",
            QpSignal::Slack => "slack",
            QpSignal::Fallback => "fallback",
            QpSignal::EfdPred => "efd_pred",
        }
    }

    /// Legend text with the unit.
    pub fn label(self) -> &'static str {
        match self {
            QpSignal::SolveTime => "QP solve time [ms]",
            QpSignal::Iterations => "QP iterations",
            QpSignal::Active => "active limit rows",
            QpSignal::Slack => "slack [pu]",
            QpSignal::Fallback => "fallback (1 = analytic law)",
            QpSignal::EfdPred => "Efd predicted one period ahead [pu]",
        }
    }
}

/// `/<case>/<controller>` — the root of one run.
pub fn run_root(case: &str, controller: &str) -> String {
    format!("/{case}/{controller}")
}

/// `/<case>/<controller>/<machine>/<signal>`.
pub fn signal(case: &str, controller: &str, machine: &str, s: Signal) -> String {
    format!("/{case}/{controller}/{machine}/{}", s.name())
}

/// `/<case>/<controller>/efd_limits`.
pub fn efd_limits(case: &str, controller: &str) -> String {
    format!("/{case}/{controller}/efd_limits")
}

/// `/<case>/<controller>/lines/<from>-<to>/p_mw`.
pub fn line_flow(case: &str, controller: &str, from: u32, to: u32) -> String {
    format!("/{case}/{controller}/lines/{from}-{to}/p_mw")
}

/// `/<case>/<controller>/events`.
pub fn events(case: &str, controller: &str) -> String {
    format!("/{case}/{controller}/events")
}

/// `/<case>/<controller>/local_stability/<what>` (`max_re_lambda`, `participation`).
pub fn local_stability(case: &str, controller: &str, what: &str) -> String {
    format!("/{case}/{controller}/local_stability/{what}")
}

/// `/<case>/<controller>/summary`.
pub fn run_summary(case: &str, controller: &str) -> String {
    format!("/{case}/{controller}/summary")
}

/// `/<case>/<controller>/qp/<machine>/<signal>`.
pub fn qp(case: &str, controller: &str, machine: &str, s: QpSignal) -> String {
    format!("/{case}/{controller}/qp/{machine}/{}", s.name())
}

/// Root of the design diagnostics.
pub const DESIGN: &str = "/design";
/// Bar chart of K_mpc.
pub const K_MPC: &str = "/design/k_mpc";
/// Bar chart of K_lqr.
pub const K_LQR: &str = "/design/k_lqr";
/// Tensor of Ω.
pub const OMEGA: &str = "/design/omega";
/// Tensor of Ψ.
pub const PSI: &str = "/design/psi";
/// Closed-loop poles of the MPC design.
pub const POLES_MPC: &str = "/design/poles/mpc";
/// Closed-loop poles of the LQR design.
pub const POLES_LQR: &str = "/design/poles/lqr";
/// Real and imaginary axes of the pole plot.
pub const POLES_AXES: &str = "/design/poles/axes";
/// Design summary (markdown).
pub const DESIGN_SUMMARY: &str = "/design/summary";

/// `/design/laguerre/u<input>/l<index>` (both 1-based).
pub fn laguerre(input: usize, index: usize) -> String {
    format!("/design/laguerre/u{input}/l{index}")
}

/// A label made usable as one entity-path part: ASCII letters, digits, `_`, `-` and `.`
/// are kept, `/` becomes `-`, every other character `_` (`mpc@10ms/paper` →
/// `mpc_10ms-paper`, `mpc+aw/exact` → `mpc_aw-exact`).
pub fn path_part(label: &str) -> String {
    let s: String = label
        .chars()
        .map(|c| match c {
            c if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') => c,
            '/' => '-',
            _ => '_',
        })
        .collect();
    match s.strip_prefix("__") {
        Some(rest) => format!("x__{rest}"),
        None => s,
    }
}

/// Check that `value` can be one entity-path part: non-empty, ASCII letters, digits,
/// `_`, `-` and `.` only, and not starting with `__` (Rerun's reserved namespace).
pub fn check_part(field: &str, value: &str) -> Result<(), ViewerError> {
    let bad = |reason| ViewerError::InvalidName {
        field: field.to_string(),
        value: value.to_string(),
        reason,
    };
    if value.is_empty() {
        return Err(bad("must not be empty"));
    }
    if value.starts_with("__") {
        return Err(bad("must not start with `__` (reserved by Rerun)"));
    }
    if value == "design" && field == "case" {
        return Err(bad("`design` is reserved for the design diagnostics"));
    }
    if !value
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
    {
        return Err(bad(
            "may contain only ASCII letters, digits, `_`, `-` and `.` (it is an entity-path part)",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked() {
        assert!(check_part("case", "case1").is_ok());
        assert!(check_part("machine", "G10").is_ok());
        assert!(check_part("controller", "fbl-mpc_v2.1").is_ok());
        for bad in ["", "a/b", "with space", "__x", "δ"] {
            let e = check_part("controller", bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("controller = {bad:?}")), "{e}");
        }
        assert!(check_part("case", "design").is_err());
        assert!(check_part("controller", "design").is_ok());
    }

    #[test]
    fn labels_become_path_parts() {
        assert_eq!(path_part("mpc@10ms/paper"), "mpc_10ms-paper");
        assert_eq!(path_part("mpc+aw/exact"), "mpc_aw-exact");
        assert_eq!(path_part("cmpc/paper"), "cmpc-paper");
        assert_eq!(path_part("avr"), "avr");
        for l in ["mpc@10ms/paper", "a b/c", "δω", "__x", "mpc-exact"] {
            assert!(check_part("controller", &path_part(l)).is_ok(), "{l}");
        }
    }

    #[test]
    fn paths_follow_the_documented_layout() {
        assert_eq!(signal("case1", "mpc", "G3", Signal::Dw), "/case1/mpc/G3/dw");
        assert_eq!(
            line_flow("case2", "avr", 16, 19),
            "/case2/avr/lines/16-19/p_mw"
        );
        assert_eq!(
            qp("case1", "cmpc", "G4", QpSignal::SolveTime),
            "/case1/cmpc/qp/G4/solve_time_ms"
        );
        assert_eq!(laguerre(1, 3), "/design/laguerre/u1/l3");
    }
}
