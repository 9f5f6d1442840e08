//! The Jacobian of a closed loop (plant and controller) by central differences, for the
//! small-signal analysis of the closed-loop equilibrium.

use crate::control::{Controller, PlantView};
use crate::exciter::LimitState;
use crate::model::PlantModel;

/// Jacobian of the closed loop [ẋ; ẋc] = F(x, xc) of the plant (without field limits) and
/// a controller at (x, xc), by central differences (step 1e-6·max(1, |y_k|)) of the f64
/// right-hand side — the controller's law may contain the paper's expressions, which are
/// not written for dual numbers. `controller` must be initialised; the field-limit modes
/// are all free. Returns an (n + nc) × (n + nc) matrix (small-signal analysis of the
/// closed-loop equilibrium, e.g. with [`crate::analysis::modes`]).
pub fn closed_loop_jacobian(
    model: &PlantModel,
    x: &[f64],
    xc: &[f64],
    controller: &dyn Controller,
) -> nalgebra::DMatrix<f64> {
    let n = model.n_states();
    let nc = xc.len();
    let free = vec![LimitState::Free; model.n_machines()];
    let mut sol = crate::model::NetworkSolution::new(model.n_machines());
    let mut meas = vec![crate::model::Measurement::default(); model.n_machines()];
    let mut vc = vec![0.0; model.n_machines()];
    let mut eval = |y: &[f64], dy: &mut [f64]| {
        let (x, xc) = y.split_at(n);
        model.solve_network(x, &mut sol);
        model.measure(x, &sol, &mut meas);
        vc.iter_mut().for_each(|v| *v = 0.0);
        let (dx, dxc) = dy.split_at_mut(n);
        let view = PlantView {
            t: 0.0,
            x,
            meas: &meas,
            model,
            limits: &free,
        };
        controller.evaluate(&view, xc, &mut vc, dxc);
        model.derivatives(x, &sol, &vc, dx);
    };
    let m = n + nc;
    let mut y: Vec<f64> = x.iter().chain(xc).copied().collect();
    let (mut fp, mut fm) = (vec![0.0; m], vec![0.0; m]);
    let mut jac = nalgebra::DMatrix::zeros(m, m);
    for k in 0..m {
        let y0 = y[k];
        let h = 1e-6 * y0.abs().max(1.0);
        y[k] = y0 + h;
        eval(&y, &mut fp);
        y[k] = y0 - h;
        eval(&y, &mut fm);
        y[k] = y0;
        for i in 0..m {
            jac[(i, k)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}
