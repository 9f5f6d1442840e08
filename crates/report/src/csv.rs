//! The compact trajectory CSV of a run (`data/<case>/<controller>/trajectory.csv`).
//!
//! Columns: `t` [s]; per reported machine `<G>.delta_coi` [rad] (δ − δ_COI), `<G>.dw`
//! [rad/s], `<G>.vt`, `<G>.efd`, `<G>.vc`, `<G>.pe` [pu]; per monitored line
//! `line.<A>-<B>.p_mw` [MW]. Values with 7 significant digits (a relative rounding error
//! below 5·10⁻⁷, far below the integration tolerance). A network event is two rows with
//! the same `t` (left and right limit).

use std::fmt::Write as _;

use crate::data::Traces;
use crate::format::sig;

/// Significant digits of the CSV values.
pub const DIGITS: usize = 7;

/// The CSV text of `traces` for the machines `machines` (those present) and every line.
pub fn trajectory_csv(traces: &Traces, machines: &[String]) -> String {
    let ms: Vec<_> = machines.iter().filter_map(|n| traces.machine(n)).collect();
    let mut out = String::from("t");
    for m in &ms {
        for s in ["delta_coi", "dw", "vt", "efd", "vc", "pe"] {
            let _ = write!(out, ",{}.{s}", m.name);
        }
    }
    for l in &traces.lines {
        let _ = write!(out, ",line.{}-{}.p_mw", l.from, l.to);
    }
    out.push('\n');
    for k in 0..traces.t.len() {
        out.push_str(&sig(traces.t[k], 9));
        for m in &ms {
            for v in [m.delta_coi[k], m.dw[k], m.vt[k], m.efd[k], m.vc[k], m.pe[k]] {
                out.push(',');
                out.push_str(&sig(v, DIGITS));
            }
        }
        for l in &traces.lines {
            out.push(',');
            out.push_str(&sig(l.p_mw[k], DIGITS));
        }
        out.push('\n');
    }
    out
}

/// Keep the rows at multiples of `dt` (within 10⁻⁶·dt), both rows of every event (equal
/// times) and the last row: decimation of a trajectory sampled at a finer interval.
pub fn decimate(traces: &Traces, dt: f64) -> Traces {
    let n = traces.t.len();
    let t = &traces.t;
    let keep: Vec<bool> = (0..n)
        .map(|k| {
            let on_grid = {
                let q = t[k] / dt;
                (q - q.round()).abs() <= 1e-6
            };
            let event = (k > 0 && t[k - 1] == t[k]) || (k + 1 < n && t[k + 1] == t[k]);
            on_grid || event || k + 1 == n || k == 0
        })
        .collect();
    let pick = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(x, _)| *x)
            .collect()
    };
    Traces {
        t: pick(t),
        machines: traces
            .machines
            .iter()
            .map(|m| crate::data::MachineTrace {
                name: m.name.clone(),
                delta_coi: pick(&m.delta_coi),
                dw: pick(&m.dw),
                vt: pick(&m.vt),
                efd: pick(&m.efd),
                vc: pick(&m.vc),
                pe: pick(&m.pe),
            })
            .collect(),
        lines: traces
            .lines
            .iter()
            .map(|l| crate::data::LineTrace {
                from: l.from,
                to: l.to,
                p_mw: pick(&l.p_mw),
            })
            .collect(),
    }
}
