//! The local stability along a run that loses: max Re λ of the closed-loop Jacobian at
//! each sample against time, the zero line (above it the linearized closed loop is
//! unstable at that state) and the instant the verdict was decided (a dashed dark-red
//! vertical line); the participating states are named in the report's table below it.

use plotters::prelude::*;

use super::geometry::{padded_range, simplify};
use super::{
    AXES, FONT, Figure, LIMIT, LINE_WIDTH, LegendEntry, Marker, TOL_PX, axis_label,
    controller_color, draw_header, draw_mesh, header_height, label_decimals, plot_err,
};
use crate::data::LocalStabilityData;
use crate::error::ReportError;

const WIDTH: u32 = 900;
const HEIGHT: u32 = 420;

/// File name of the figure of `case` / `controller`.
pub fn file(case: &str, controller: &str) -> String {
    format!("{case}_local_stability_{controller}.svg")
}

/// The figure of one run.
pub fn figure(d: &LocalStabilityData) -> Result<Figure, ReportError> {
    let name = file(&d.case, &d.controller);
    let err = plot_err(&name);
    let title = format!(
        "{} / {}: largest real part of the closed-loop eigenvalues along the run",
        d.case, d.controller
    );
    let color = controller_color(&d.controller, 0);
    let mut legend = vec![LegendEntry {
        label: format!("max Re λ, every {} s", d.dt),
        color,
        marker: Marker::Line,
    }];
    if d.t_violation.is_some() {
        legend.push(LegendEntry {
            label: "verdict decided".into(),
            color: LIMIT,
            marker: Marker::Line,
        });
    }
    let (t0, t1) = match (d.t.first(), d.t.last()) {
        (Some(&a), Some(&b)) if b > a => (a, b),
        (Some(&a), _) => (a, a + 1.0),
        _ => (0.0, 1.0),
    };
    let finite = d.max_re.iter().copied().filter(|v| v.is_finite());
    let (y0, y1) = padded_range(finite.chain([0.0]), 0.1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, WIDTH));
        draw_header(&head, &title, &legend).map_err(&err)?;
        let mut chart = ChartBuilder::on(&body)
            .caption(d.verdict.clone(), (FONT, 15))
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
        draw_mesh(&mut chart, ("t [s]", "max Re λ [1/s]"), &xfmt, &yfmt, None).map_err(&err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t0, 0.0), (t1, 0.0)],
                AXES.stroke_width(1),
            )))
            .map_err(&err)?;
        if let Some(tv) = d.t_violation.filter(|t| (t0..=t1).contains(t)) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(tv, y0), (tv, y1)],
                    LIMIT.stroke_width(LINE_WIDTH),
                )))
                .map_err(&err)?;
        }
        let (px, py) = chart.plotting_area().get_pixel_range();
        let sx = (px.end - px.start) as f64 / (t1 - t0);
        let sy = (py.end - py.start) as f64 / (y1 - y0);
        let pts: Vec<(f64, f64)> =
            d.t.iter()
                .copied()
                .zip(d.max_re.iter().copied())
                .filter(|(_, v)| v.is_finite())
                .collect();
        chart
            .draw_series(std::iter::once(PathElement::new(
                simplify(&pts, sx, sy, TOL_PX),
                color.stroke_width(LINE_WIDTH),
            )))
            .map_err(&err)?;
        root.present().map_err(&err)?;
    }
    Ok(Figure {
        file: name.clone(),
        title,
        svg,
    })
}
