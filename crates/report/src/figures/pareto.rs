//! Mean CCT against control effort of every design point of a design-space sweep, one
//! colour per controller; the Pareto-optimal points filled, the others hollow.

use plotters::prelude::*;

use super::{
    LegendEntry, Marker, axis_label, controller_color, draw_header, draw_mesh, header_height,
    label_decimals, plot_err,
};
use crate::error::ReportError;

/// One design point of one controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ParetoPoint {
    pub controller: String,
    /// ∫Vc² dt [pu²·s].
    pub effort: f64,
    /// Mean CCT [s].
    pub cct_s: f64,
    pub pareto: bool,
}

/// File name of the figure.
pub const FILE: &str = "design_pareto.svg";

/// The figure as SVG text (`subtitle`: criterion and horizon).
pub fn pareto_svg(points: &[ParetoPoint], subtitle: &str) -> Result<String, ReportError> {
    let err = plot_err(FILE);
    let mut controllers: Vec<&str> = Vec::new();
    for p in points {
        if !controllers.contains(&p.controller.as_str()) {
            controllers.push(&p.controller);
        }
    }
    let color = |c: &str| {
        let k = controllers.iter().position(|x| *x == c).unwrap_or(0);
        controller_color(c, k)
    };
    let legend: Vec<LegendEntry> = controllers
        .iter()
        .map(|c| LegendEntry {
            label: c.to_string(),
            color: color(c),
            marker: Marker::Circle,
        })
        .collect();
    let x1 = points.iter().map(|p| p.effort).fold(0.0f64, f64::max) * 1.1 + 1e-3;
    let y1 = points.iter().map(|p| p.cct_s * 1e3).fold(0.0f64, f64::max) * 1.1 + 1.0;
    let title = format!("Mean CCT against control effort per design point ({subtitle})");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (860, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, 860));
        draw_header(&head, &title, &legend).map_err(&err)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x1, 0.0..y1)
            .map_err(&err)?;
        let (xd, yd) = (label_decimals(0.0, x1, 8), label_decimals(0.0, y1, 8));
        let xfmt = |v: &f64| axis_label(*v, xd);
        let yfmt = |v: &f64| axis_label(*v, yd);
        draw_mesh(
            &mut chart,
            (
                "control effort ∫Vc² dt, mean over the cases [pu²·s]",
                "mean CCT [ms]",
            ),
            &xfmt,
            &yfmt,
            None,
        )
        .map_err(&err)?;
        chart
            .draw_series(points.iter().map(|p| {
                let c = color(&p.controller);
                let style = if p.pareto {
                    c.filled()
                } else {
                    c.stroke_width(2)
                };
                Circle::new((p.effort, p.cct_s * 1e3), 5, style)
            }))
            .map_err(&err)?;
        root.present().map_err(&err)?;
    }
    Ok(svg)
}
