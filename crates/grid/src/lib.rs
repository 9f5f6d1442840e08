//! Network data, MATPOWER import, Newton power flow, Kron reduction and network events.
//!
//! The pipeline, each step in its own module with its own settings and result:
//! 1. [`Network`] — buses, branches, generators (MATPOWER units: MW, MVAr, pu on
//!    `base_mva`, degrees), read from a MATPOWER version-2 case with
//!    [`Network::from_matpower_file`]; bus numbers are external ids mapped once to dense
//!    indices (the order of `net.buses`); or from a PSS/E RAW file (versions 32, 33) with
//!    [`psse::RawCase::from_file`], whose DYR records [`psse::read_dyr`] reads. Loads are
//!    ZIP: `pd, qd` constant power, `pi, qi` constant current, `gs, bs` constant admittance.
//! 2. [`solve_power_flow`] — Newton–Raphson in polar form with sparse LU (faer), settings
//!    in [`PowerFlowOptions`] (slack override, tolerance 1e-10 pu, iteration cap), result
//!    in [`PowerFlowSolution`] (|V| pu, θ rad, generator P/Q in pu). Divergence and a
//!    singular Jacobian are errors ([`GridError::Diverged`],
//!    [`GridError::SingularJacobian`]), never a wrong answer.
//! 3. [`NetworkReduction`] — constant-impedance loads at the power-flow voltages and the
//!    generator internal EMFs behind x'd; [`NetworkReduction::reduce`] gives one
//!    [`ReducedNetwork`] (`I = Y_red·E'`, `V_bus = v_map·E'`) per disturbance phase
//!    ([`Disturbance`]: bus fault, line fault, branch opening).
//!
//! ```
//! use excite_grid::*;
//! let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39/case39.m");
//! let net = Network::from_matpower_file(&path)?;
//! let opts = PowerFlowOptions { slack: Some(39), ..PowerFlowOptions::default() };
//! let pf = solve_power_flow(&net, &opts)?;
//! assert!(pf.max_mismatch < 1e-10);
//! // x'd of the ten machines (pu on 100 MVA), in `net.gens` order.
//! let x_d_prime = [0.031, 0.0697, 0.0531, 0.0436, 0.132, 0.05, 0.049, 0.057, 0.057, 0.006];
//! let reduction = NetworkReduction::new(&net, &pf, &x_d_prime)?;
//! let fault = reduction.reduce(&[Disturbance::BusFault { bus: 16, z: Complex64::new(0.0, 0.0) }])?;
//! assert_eq!(fault.y_red.shape(), (10, 10));
//! // At the power-flow point the reduced network reproduces every generator current.
//! let e = reduction.e_prime_at_power_flow();
//! let mut i = vec![Complex64::new(0.0, 0.0); 10];
//! reduction.reduce(&[])?.gen_currents(e, &mut i);
//! for (a, b) in i.iter().zip(reduction.gen_currents_at_power_flow()) {
//!     assert!((a - b).norm() < 1e-9);
//! }
//! # Ok::<(), GridError>(())
//! ```

mod error;
mod matpower;
mod network;
mod powerflow;
pub mod psse;
mod reduction;
mod ybus;

pub use error::GridError;
pub use nalgebra::DMatrix;
pub use network::{Branch, Bus, BusType, Generator, Network, lone_cr_line};
pub use num_complex::Complex64;
pub use powerflow::{
    InitialGuess, PowerFlowOptions, PowerFlowSolution, bus_types, solve_power_flow,
    solve_power_flow_from,
};
pub use reduction::{Disturbance, NetworkReduction, PhaseNetwork, ReducedNetwork, SplitBranch};
