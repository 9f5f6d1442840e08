//! The Laguerre functions l₁(τ) … l_N(τ) of each input's basis over the prediction
//! horizon (L. Wang 2009, §6.2): the shapes the MPC's input-rate trajectory is built from.

use plotters::prelude::*;

use super::geometry::{padded_range, simplify};
use super::{
    AXES, FONT, Figure, LINE_WIDTH, LegendEntry, Marker, TOL_PX, axis_label, draw_header,
    draw_mesh, header_height, label_decimals, plot_err,
};
use crate::data::Report;
use crate::error::ReportError;

/// File name of the Laguerre figure.
pub const FILE: &str = "design_laguerre.svg";
const HEIGHT: u32 = 420;
const PANEL_WIDTH: u32 = 640;

/// Colours of l1, l2, … (as in the viewer).
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The Laguerre figure: one panel per input.
pub fn laguerre(report: &Report) -> Result<Figure, ReportError> {
    let err = plot_err(FILE);
    let curves = &report.design.laguerre;
    let n_max = curves.iter().map(|c| c.l.len()).max().unwrap_or(0);
    let title = "Laguerre functions of the MPC input-rate expansion";
    let legend: Vec<LegendEntry> = (0..n_max)
        .map(|i| LegendEntry {
            label: format!("l{}(τ)", i + 1),
            color: COLORS[i % COLORS.len()],
            marker: Marker::Line,
        })
        .collect();
    let width = PANEL_WIDTH * curves.len().max(1) as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, width));
        draw_header(&head, title, &legend).map_err(&err)?;
        let areas = body.split_evenly((1, curves.len().max(1)));
        for (c, area) in curves.iter().zip(&areas) {
            let (t0, t1) = (c.tau[0], *c.tau.last().expect("≥ 2 samples"));
            let (y0, y1) = padded_range(c.l.iter().flatten().copied(), 0.1);
            let caption = format!("{}: p = {} 1/s, N = {}", c.label, c.p, c.l.len());
            let mut chart = ChartBuilder::on(area)
                .caption(caption, (FONT, 17))
                .margin_left(8)
                .margin_right(18)
                .margin_bottom(6)
                .x_label_area_size(42)
                .y_label_area_size(64)
                .build_cartesian_2d(t0..t1, y0..y1)
                .map_err(&err)?;
            let xd = label_decimals(t0, t1, 8);
            let yd = label_decimals(y0, y1, 6);
            let xfmt = |v: &f64| axis_label(*v, xd);
            let yfmt = |v: &f64| axis_label(*v, yd);
            draw_mesh(&mut chart, ("τ [s]", "l_i(τ) [1/√s]"), &xfmt, &yfmt, None).map_err(&err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(t0, 0.0), (t1, 0.0)],
                    AXES.stroke_width(1),
                )))
                .map_err(&err)?;
            let (px, py) = chart.plotting_area().get_pixel_range();
            let sx = (px.end - px.start) as f64 / (t1 - t0);
            let sy = (py.end - py.start) as f64 / (y1 - y0);
            for (i, l) in c.l.iter().enumerate() {
                let pts: Vec<(f64, f64)> = c.tau.iter().copied().zip(l.iter().copied()).collect();
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        simplify(&pts, sx, sy, TOL_PX),
                        COLORS[i % COLORS.len()].stroke_width(LINE_WIDTH),
                    )))
                    .map_err(&err)?;
            }
        }
        root.present().map_err(&err)?;
    }
    Ok(Figure {
        file: FILE.into(),
        title: title.into(),
        svg,
    })
}
