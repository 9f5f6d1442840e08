//! Critical clearing time per fault location, one marker per controller (one figure per
//! criterion and horizon of [`crate::data::MarginTable`]).

use plotters::prelude::*;

use super::{
    Figure, LegendEntry, Marker, axis_label, controller_colors, draw_header, draw_mesh,
    header_height, label_decimals, plot_err,
};
use crate::data::{MarginCell, MarginTable, Report};
use crate::error::ReportError;

const WIDTH: u32 = 960;
const HEIGHT: u32 = 480;

/// File name of the figure of table `k`.
pub fn file(t: &MarginTable) -> String {
    match &t.testbed {
        None => format!("margins_cct_{}s.svg", t.horizon_s),
        Some(tb) => format!("margins_{tb}_cct_{}s.svg", t.horizon_s),
    }
}

/// The CCT figure of one table: location index on x, CCT [ms] on y.
pub fn cct_figure(report: &Report, t: &MarginTable) -> Result<Figure, ReportError> {
    let name = file(t);
    let err = plot_err(&name);
    let colors = controller_colors(report);
    let color_of = |key: &str| {
        colors
            .iter()
            .find(|(k, _)| k == key)
            .map_or(BLACK, |(_, c)| *c)
    };
    let values: Vec<f64> = t
        .cells
        .iter()
        .flatten()
        .filter_map(|c| match c {
            MarginCell::Cct(x) => Some(x * 1e3),
            _ => None,
        })
        .collect();
    let y1 = values.iter().fold(0.0f64, |m, &v| m.max(v)) * 1.1 + 1.0;
    // The locations sorted by the AVR's CCT (those without one last, in table order), so
    // that a controller's marker above the AVR's rising line is a longer CCT.
    let avr = t.controllers.iter().position(|k| k == "avr");
    let cct_of = |i: usize, j: usize| match t.cells[i].get(j) {
        Some(MarginCell::Cct(x)) => Some(*x),
        _ => None,
    };
    let mut order: Vec<usize> = (0..t.locations.len()).collect();
    if let Some(a) = avr {
        order.sort_by(|&p, &q| match (cct_of(p, a), cct_of(q, a)) {
            (Some(x), Some(y)) => x.total_cmp(&y),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => p.cmp(&q),
        });
    }
    let x_label = if avr.is_some() {
        "fault location (its row of the table), sorted by the AVR's CCT"
    } else {
        "fault location (row of the table)"
    };
    let n = t.locations.len().max(1) as f64;
    let title = format!(
        "Critical clearing time per fault location{}, {} s after the onset (criteria: \
         the table's heading)",
        t.testbed
            .as_ref()
            .map_or(String::new(), |tb| format!(" on {tb}")),
        t.horizon_s
    );
    let legend: Vec<LegendEntry> = t
        .controllers
        .iter()
        .map(|k| LegendEntry {
            label: k.clone(),
            color: color_of(k),
            marker: Marker::Circle,
        })
        .collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, WIDTH));
        draw_header(&head, &title, &legend).map_err(&err)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..n - 0.5, 0.0..y1)
            .map_err(&err)?;
        let yd = label_decimals(0.0, y1, 8);
        let yfmt = |v: &f64| axis_label(*v, yd);
        let xfmt = |v: &f64| {
            let k = v.round();
            if k >= 0.0 && (k as usize) < order.len() && (v - k).abs() < 1e-9 {
                format!("{}", order[k as usize] + 1)
            } else {
                String::new()
            }
        };
        draw_mesh(
            &mut chart,
            (x_label, "CCT [ms]"),
            &xfmt,
            &yfmt,
            Some((t.locations.len().clamp(2, 24), 8)),
        )
        .map_err(&err)?;
        let m = t.controllers.len().max(1) as f64;
        // The AVR's CCTs joined by a thin line (the reference).
        if let Some(a) = avr {
            let dx = 0.5 * ((a as f64 + 0.5) / m - 0.5);
            let pts: Vec<(f64, f64)> = order
                .iter()
                .enumerate()
                .filter_map(|(pos, &i)| cct_of(i, a).map(|x| (pos as f64 + dx, x * 1e3)))
                .collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts,
                    color_of("avr").stroke_width(1),
                )))
                .map_err(&err)?;
        }
        for (j, key) in t.controllers.iter().enumerate() {
            // Markers of the controllers side by side within a location's slot.
            let dx = 0.5 * ((j as f64 + 0.5) / m - 0.5);
            let col = color_of(key);
            chart
                .draw_series(order.iter().enumerate().filter_map(
                    |(pos, &i)| match t.cells[i].get(j) {
                        Some(MarginCell::Cct(x)) => {
                            Some(Circle::new((pos as f64 + dx, x * 1e3), 4, col.filled()))
                        }
                        _ => None,
                    },
                ))
                .map_err(&err)?;
        }
        root.present().map_err(&err)?;
    }
    drop(err);
    Ok(Figure {
        file: name,
        title,
        svg,
    })
}
