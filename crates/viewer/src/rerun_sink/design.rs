//! Logging the design panel: K_mpc and K_lqr as bar charts, Ω and Ψ as tensors, the
//! closed-loop poles as labelled points with the axes, the Laguerre functions on the
//! `tau` timeline, and the design summary in Markdown (gains and poles as tables).

use rerun::{
    BarChart, Color, LineStrips2D, Points2D, SeriesLines, Tensor, TensorBuffer, TensorData,
    TextDocument, TimeColumn,
};

use super::RerunSink;
use crate::ViewerError;
use crate::paths::{self, TAU};
use crate::record::{DesignRecord, Matrix, PolePoint};
use crate::style;

impl RerunSink {
    pub(super) fn log_design(&mut self, d: &DesignRecord) -> Result<(), ViewerError> {
        self.stream()?;
        if let Some(existing) = &self.design {
            return Err(ViewerError::DuplicateDesign {
                existing: existing.clone(),
            });
        }
        d.validate()?;
        self.pending.clear();
        let rgb = |c: style::Rgb| Color::from_rgb(c[0], c[1], c[2]);

        self.send_static(
            paths::K_MPC,
            &BarChart::new(d.k_mpc.data.clone()).with_color(rgb(style::MPC_COLOR)),
        )?;
        self.send_static(
            paths::K_LQR,
            &BarChart::new(d.k_lqr.data.clone()).with_color(rgb(style::LQR_COLOR)),
        )?;
        self.send_static(paths::OMEGA, &tensor(&d.omega, ["eta_i", "eta_j"]))?;
        self.send_static(paths::PSI, &tensor(&d.psi, ["eta", "X"]))?;

        for (path, poles, c, tag) in [
            (paths::POLES_MPC, &d.poles_mpc, style::MPC_COLOR, "MPC"),
            (paths::POLES_LQR, &d.poles_lqr, style::LQR_COLOR, "LQR"),
        ] {
            // Rerun's 2-D view has its y axis pointing down (rerun issue #1387): plot
            // (Re λ, −Im λ) so that positive imaginary parts appear above the real axis.
            let positions: Vec<[f32; 2]> =
                poles.iter().map(|p| [p.re as f32, -p.im as f32]).collect();
            let labels: Vec<String> = poles.iter().map(|p| pole_label(tag, p)).collect();
            self.send_static(
                path,
                &Points2D::new(positions)
                    .with_labels(labels)
                    .with_colors([rgb(c)])
                    .with_radii([rerun::components::Radius::new_ui_points(5.0)]),
            )?;
        }
        let (re_min, re_max, im_max) = pole_extent(d.poles_mpc.iter().chain(&d.poles_lqr));
        self.send_static(
            paths::POLES_AXES,
            &LineStrips2D::new([
                vec![[re_min as f32, 0.0], [re_max as f32, 0.0]],
                vec![[0.0, -im_max as f32], [0.0, im_max as f32]],
            ])
            .with_colors([rgb(style::AXES_COLOR)]),
        )?;

        let mut counts = Vec::new();
        for (k, lag) in d.laguerre.iter().enumerate() {
            let tau = TimeColumn::new_duration_secs(TAU, lag.tau.iter().copied());
            for (i, row) in lag.l.iter().enumerate() {
                let path = paths::laguerre(k + 1, i + 1);
                let c = style::LAGUERRE[i % style::LAGUERRE.len()];
                let name = format!("u{} l{}(τ), p = {} 1/s", k + 1, i + 1, lag.p);
                self.send_series(&path, &tau, 1, row.iter().copied(), || {
                    SeriesLines::new()
                        .with_names([name])
                        .with_colors([Color::from_rgb(c[0], c[1], c[2])])
                        .with_widths([style::SIGNAL_WIDTH])
                })?;
            }
            counts.push(lag.l.len());
        }
        self.send_static(
            paths::DESIGN_SUMMARY,
            &TextDocument::from_markdown(design_markdown(d)),
        )?;
        self.send_pending()?;
        self.layout.design = Some(counts);
        self.design = Some(d.name.clone());
        Ok(())
    }
}

fn tensor(m: &Matrix, dims: [&str; 2]) -> Tensor {
    let data = TensorData::new(
        vec![m.rows as u64, m.cols as u64],
        TensorBuffer::F64(m.data.clone().into()),
    );
    Tensor::new(data).with_dim_names(dims)
}

/// `MPC −0.172 + j0.919 (ζ 0.18)`: short, so neighbouring labels do not overlap.
fn pole_label(tag: &str, p: &PolePoint) -> String {
    format!(
        "{tag} {} {} j{} (ζ {:.2})",
        num(p.re),
        if p.im < 0.0 { "−" } else { "+" },
        num(p.im.abs()),
        p.zeta()
    )
}

/// A number for tables and labels: fixed point when readable, else scientific.
fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-3..1e5).contains(&a) {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" { "0".into() } else { s.to_string() }
    } else {
        format!("{x:.4e}")
    }
}

/// Axis extents of the pole plot: [re_min, re_max] and ±im_max, with a margin.
fn pole_extent<'a>(poles: impl Iterator<Item = &'a PolePoint>) -> (f64, f64, f64) {
    let (mut lo, mut hi, mut im) = (0.0f64, 0.0f64, 0.0f64);
    for p in poles {
        lo = lo.min(p.re);
        hi = hi.max(p.re);
        im = im.max(p.im.abs());
    }
    let span = (hi - lo).max(2.0 * im).max(1e-3);
    (lo - 0.1 * span, hi + 0.1 * span, im + 0.1 * span)
}

fn matrix_markdown(title: &str, m: &Matrix, col: &str) -> String {
    let mut s = format!("**{title}** ({}×{})\n\n|", m.rows, m.cols);
    for j in 0..m.cols {
        s.push_str(&format!(" {col}{} |", j + 1));
    }
    s.push_str("\n|");
    for _ in 0..m.cols {
        s.push_str("---:|");
    }
    for i in 0..m.rows {
        s.push_str("\n|");
        for j in 0..m.cols {
            s.push_str(&format!(" {} |", num(m.get(i, j))));
        }
    }
    s.push_str("\n\n");
    s
}

fn poles_markdown(title: &str, poles: &[PolePoint]) -> String {
    let mut s =
        format!("**{title}**\n\n| Re [1/s] | Im [rad/s] | ζ | ωn [rad/s] |\n|---:|---:|---:|---:|");
    for p in poles {
        s.push_str(&format!(
            "\n| {} | {} | {:.4} | {} |",
            num(p.re),
            num(p.im),
            p.zeta(),
            num(p.omega_n())
        ));
    }
    s.push_str("\n\n");
    s
}

/// The design summary shown in the design tab.
fn design_markdown(d: &DesignRecord) -> String {
    let mut s = format!(
        "## Design `{}`\n\nPrediction horizon Tp = {} s",
        d.name, d.tp
    );
    for (k, l) in d.laguerre.iter().enumerate() {
        s.push_str(&format!(
            "; input {}: p = {} 1/s, N = {}",
            k + 1,
            l.p,
            l.l.len()
        ));
    }
    s.push_str(".\n\n");
    s.push_str(&matrix_markdown(
        "K_mpc (u̇ = −K_mpc X, X = [ẋm; y])",
        &d.k_mpc,
        "X",
    ));
    s.push_str(&matrix_markdown("K_lqr (u = −K_lqr xm)", &d.k_lqr, "x"));
    s.push_str(&poles_markdown(
        "Closed-loop poles, MPC (A − B K_mpc)",
        &d.poles_mpc,
    ));
    s.push_str(&poles_markdown(
        "Closed-loop poles, LQR (Am − Bm K_lqr)",
        &d.poles_lqr,
    ));
    if let Some(n) = &d.notes {
        s.push_str(n);
        s.push('\n');
    }
    s
}
