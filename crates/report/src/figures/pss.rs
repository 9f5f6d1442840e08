//! The PSS baseline's phase compensation: ∠GEP(f) of each stabilized machine (solid) and
//! the compensated ∠(PSS·GEP)(f) (dashed) over 0.1–3 Hz, one colour per machine, the
//! machine's local-mode frequency marked by a vertical line.

use plotters::prelude::*;

use super::geometry::padded_range;
use super::{
    AXES, Figure, LINE_WIDTH, LegendEntry, Marker, axis_label, dash_color, draw_header, draw_mesh,
    header_height, label_decimals, plot_err,
};
use crate::data::PssData;
use crate::error::ReportError;

/// File name of the phase figure.
pub const FILE: &str = "pss_phase.svg";
const WIDTH: u32 = 820;
const HEIGHT: u32 = 500;

/// Colours of the machines.
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
];

/// Colour of machine `k`'s GEP curve.
pub fn color(k: usize) -> RGBColor {
    COLORS[k % COLORS.len()]
}

/// The colour of the compensated curve: visually the machine's, but a distinct value so
/// that it alone can be dashed ([`dash_color`]).
fn compensated_color(k: usize) -> RGBColor {
    let c = color(k);
    RGBColor(c.0, c.1, if c.2 > 0 { c.2 - 1 } else { 1 })
}

/// The phase figure of the PSS tunings.
pub fn phase_figure(p: &PssData) -> Result<Figure, ReportError> {
    let err = plot_err(FILE);
    let title = "PSS phase compensation: ∠GEP (solid) and ∠(PSS·GEP) (dashed)";
    let legend: Vec<LegendEntry> = p
        .rows
        .iter()
        .enumerate()
        .map(|(k, r)| LegendEntry {
            label: format!(
                "{} (local mode {} Hz)",
                r.machine,
                crate::format::fixed(r.mode_before.freq_hz(), 3)
            ),
            color: color(k),
            marker: Marker::Line,
        })
        .collect();
    let (f0, f1) = p
        .rows
        .iter()
        .flat_map(|r| r.phase_curve.iter().map(|c| c.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), f| {
            (a.min(f), b.max(f))
        });
    let (f0, f1) = if f0.is_finite() && f1 > f0 {
        (f0, f1)
    } else {
        (0.1, 3.0)
    };
    let (y0, y1) = padded_range(
        p.rows
            .iter()
            .flat_map(|r| r.phase_curve.iter().flat_map(|c| [c.1, c.2]))
            .chain([0.0]),
        10.0,
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, WIDTH));
        draw_header(&head, title, &legend).map_err(&err)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(f0..f1, y0..y1)
            .map_err(&err)?;
        let xd = label_decimals(f0, f1, 10);
        let yd = label_decimals(y0, y1, 8);
        let xfmt = |v: &f64| axis_label(*v, xd);
        let yfmt = |v: &f64| axis_label(*v, yd);
        draw_mesh(&mut chart, ("f [Hz]", "phase [°]"), &xfmt, &yfmt, None).map_err(&err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(f0, 0.0), (f1, 0.0)],
                AXES.stroke_width(1),
            )))
            .map_err(&err)?;
        for (k, r) in p.rows.iter().enumerate() {
            let fm = r.mode_before.freq_hz();
            if fm >= f0 && fm <= f1 {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(fm, y0), (fm, y1)],
                        color(k).mix(0.45).stroke_width(1),
                    )))
                    .map_err(&err)?;
            }
            let gep: Vec<(f64, f64)> = r.phase_curve.iter().map(|c| (c.0, c.1)).collect();
            let comp: Vec<(f64, f64)> = r.phase_curve.iter().map(|c| (c.0, c.2)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    gep,
                    color(k).stroke_width(LINE_WIDTH),
                )))
                .map_err(&err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    comp,
                    compensated_color(k).stroke_width(LINE_WIDTH),
                )))
                .map_err(&err)?;
        }
        root.present().map_err(&err)?;
    }
    for k in 0..p.rows.len() {
        dash_color(&mut svg, compensated_color(k), "7 4");
    }
    Ok(Figure {
        file: FILE.into(),
        title: title.into(),
        svg,
    })
}
