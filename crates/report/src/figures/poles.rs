//! The pole map: closed-loop poles of the Laguerre MPC (augmented model, A − B K_mpc) and
//! of the LQR (plant model, Am − Bm K_lqr) in the complex plane, with the imaginary axis
//! and rays of constant damping ratio ζ.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::geometry::clip;
use super::{
    AXES, FONT, Figure, LegendEntry, Marker, axis_label, controller_color, draw_header, draw_mesh,
    header_height, label_decimals, plot_err,
};
use crate::data::{Pole, Report};
use crate::error::ReportError;

/// File name of the pole map.
pub const FILE: &str = "design_poles.svg";
const WIDTH: u32 = 720;
const HEIGHT: u32 = 560;
/// Damping ratios drawn as rays.
const ZETAS: [f64; 3] = [0.2, 0.5, 0.707];

/// Axis ranges covering every pole with margins; the imaginary axis stays in view.
fn ranges(poles: &[Pole]) -> ((f64, f64), (f64, f64)) {
    let re_min = poles.iter().map(|p| p.re).fold(0.0f64, f64::min);
    let re_max = poles.iter().map(|p| p.re).fold(0.0f64, f64::max);
    let im_max = poles.iter().map(|p| p.im.abs()).fold(0.0f64, f64::max);
    let span = (re_max - re_min).max(im_max).max(1e-3);
    let x = (re_min - 0.12 * span, re_max + 0.12 * span);
    let h = (im_max * 1.2).max(0.3 * (x.1 - x.0));
    (x, (-h, h))
}

/// The pole map of the report's design.
pub fn pole_map(report: &Report) -> Result<Figure, ReportError> {
    let err = plot_err(FILE);
    let d = &report.design;
    let mpc = controller_color("mpc", 0);
    let lqr = controller_color("lqr", 0);
    let all: Vec<Pole> = d.mpc_poles.iter().chain(&d.lqr_poles).copied().collect();
    let ((x0, x1), (y0, y1)) = ranges(&all);
    let title = "Closed-loop poles of both designs";
    let legend = vec![
        LegendEntry {
            label: format!("FBL-MPC: A − B·K_mpc ({} poles)", d.mpc_poles.len()),
            color: mpc,
            marker: Marker::Circle,
        },
        LegendEntry {
            label: format!("FBL-LQR: Am − Bm·K_lqr ({} poles)", d.lqr_poles.len()),
            color: lqr,
            marker: Marker::Cross,
        },
    ];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, WIDTH));
        draw_header(&head, title, &legend).map_err(&err)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(&err)?;
        let xd = label_decimals(x0, x1, 8);
        let yd = label_decimals(y0, y1, 8);
        let xfmt = |v: &f64| axis_label(*v, xd);
        let yfmt = |v: &f64| axis_label(*v, yd);
        draw_mesh(
            &mut chart,
            ("Re λ [1/s]", "Im λ [rad/s]"),
            &xfmt,
            &yfmt,
            None,
        )
        .map_err(&err)?;
        // Axes through the origin.
        for line in [vec![(0.0, y0), (0.0, y1)], vec![(x0, 0.0), (x1, 0.0)]] {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    line,
                    AXES.stroke_width(1),
                )))
                .map_err(&err)?;
        }
        // Rays of constant ζ: λ = r·(−ζ ± j√(1−ζ²)), clipped to the frame.
        let label_style = TextStyle::from((FONT, 14).into_font())
            .color(&AXES)
            .pos(Pos::new(HPos::Left, VPos::Top));
        let r_max = x0.abs().hypot(y1.abs()) * 1.5;
        for z in ZETAS {
            let w = (1.0 - z * z).sqrt();
            for sign in [1.0, -1.0] {
                let xs = [0.0, -z * r_max];
                let ys = [0.0, sign * w * r_max];
                for piece in clip(&xs, &ys, (x0, x1), (y0, y1)) {
                    let end = *piece.last().expect("pieces have ≥ 2 points");
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            piece,
                            AXES.mix(0.6).stroke_width(1),
                        )))
                        .map_err(&err)?;
                    if sign > 0.0 {
                        chart
                            .draw_series(std::iter::once(Text::new(
                                format!("ζ = {z}"),
                                end,
                                label_style.clone(),
                            )))
                            .map_err(&err)?;
                    }
                }
            }
        }
        chart
            .draw_series(
                d.mpc_poles
                    .iter()
                    .map(|p| Circle::new((p.re, p.im), 6, mpc.stroke_width(2))),
            )
            .map_err(&err)?;
        chart
            .draw_series(
                d.lqr_poles
                    .iter()
                    .map(|p| Cross::new((p.re, p.im), 6, lqr.stroke_width(2))),
            )
            .map_err(&err)?;
        root.present().map_err(&err)?;
    }
    Ok(Figure {
        file: FILE.into(),
        title: title.into(),
        svg,
    })
}
