//! Pole maps of the operating point per controller: the modes in the σ–ω plane (upper
//! half, one of each complex pair) up to 3 Hz, the electromechanical band 0.1–2.5 Hz
//! shaded and the rays ζ = 0.05 and ζ = 0.1 drawn.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::geometry::clip;
use super::{
    AXES, FONT, Figure, LegendEntry, Marker, SHADE, axis_label, controller_color, draw_header,
    draw_mesh, header_height, label_decimals, plot_err,
};
use crate::data::{ModeRow, ModeSet};
use crate::error::ReportError;

const WIDTH: u32 = 720;
const HEIGHT: u32 = 540;
/// Upper edge of the map [Hz].
pub const F_MAX_HZ: f64 = 3.0;
/// Left edge of the map: modes with σ below it are not drawn [1/s].
pub const SIGMA_MIN: f64 = -5.0;
/// The electromechanical band [Hz].
pub const BAND_HZ: (f64, f64) = (0.1, 2.5);
/// Damping ratios drawn as rays.
const ZETAS: [f64; 2] = [0.05, 0.1];

/// File name of a controller's pole map.
pub fn file(controller: &str) -> String {
    format!("modes_{controller}.svg")
}

fn in_window(m: &ModeRow) -> bool {
    let w_max = 2.0 * std::f64::consts::PI * F_MAX_HZ;
    m.pole.im >= 0.0 && m.pole.im <= w_max && m.pole.re >= SIGMA_MIN
}

/// Number of modes of a set drawn on its map.
pub fn shown(set: &ModeSet) -> usize {
    set.modes.iter().filter(|m| in_window(m)).count()
}

/// The pole map of one controller's modes.
pub fn mode_map(set: &ModeSet, k: usize) -> Result<Figure, ReportError> {
    let name = file(&set.controller);
    let err = plot_err(&name);
    let color = controller_color(&set.controller, k);
    let pts: Vec<&ModeRow> = set.modes.iter().filter(|m| in_window(m)).collect();
    let title = format!(
        "Modes with {} (f ≤ {F_MAX_HZ} Hz, σ ≥ {SIGMA_MIN} 1/s)",
        set.controller
    );
    let legend = vec![
        LegendEntry {
            label: "electromechanical".into(),
            color,
            marker: Marker::Circle,
        },
        LegendEntry {
            label: "other".into(),
            color: AXES,
            marker: Marker::Cross,
        },
        LegendEntry {
            label: format!("{}–{} Hz", BAND_HZ.0, BAND_HZ.1),
            color: SHADE,
            marker: Marker::Band,
        },
    ];
    let re_min = pts.iter().map(|m| m.pole.re).fold(-0.5f64, f64::min);
    let re_max = pts.iter().map(|m| m.pole.re).fold(0.0f64, f64::max);
    let span = (re_max - re_min).max(0.5);
    let (x0, x1) = (re_min - 0.08 * span, re_max + 0.08 * span);
    let tau = 2.0 * std::f64::consts::PI;
    let (y0, y1) = (0.0, tau * F_MAX_HZ);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, WIDTH));
        draw_header(&head, &title, &legend).map_err(&err)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(&err)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x0, tau * BAND_HZ.0), (x1, tau * BAND_HZ.1)],
                SHADE.mix(0.6).filled(),
            )))
            .map_err(&err)?;
        let xd = label_decimals(x0, x1, 8);
        let yd = label_decimals(y0, y1, 8);
        let xfmt = |v: &f64| axis_label(*v, xd);
        let yfmt = |v: &f64| axis_label(*v, yd);
        draw_mesh(&mut chart, ("σ [1/s]", "ω [rad/s]"), &xfmt, &yfmt, None).map_err(&err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, y0), (0.0, y1)],
                AXES.stroke_width(1),
            )))
            .map_err(&err)?;
        let label_style = TextStyle::from((FONT, 14).into_font())
            .color(&AXES)
            .pos(Pos::new(HPos::Right, VPos::Top));
        let r_max = x0.abs().hypot(y1) * 2.0;
        for z in ZETAS {
            let w = (1.0 - z * z).sqrt();
            let xs = [0.0, -z * r_max];
            let ys = [0.0, w * r_max];
            for piece in clip(&xs, &ys, (x0, x1), (y0, y1)) {
                let end = *piece.last().expect("pieces have ≥ 2 points");
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        piece,
                        AXES.mix(0.8).stroke_width(1),
                    )))
                    .map_err(&err)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("ζ = {z}"),
                        end,
                        label_style.clone(),
                    )))
                    .map_err(&err)?;
            }
        }
        chart
            .draw_series(
                pts.iter()
                    .filter(|m| m.kind != "electromechanical")
                    .map(|m| Cross::new((m.pole.re, m.pole.im), 5, AXES.stroke_width(2))),
            )
            .map_err(&err)?;
        chart
            .draw_series(
                pts.iter()
                    .filter(|m| m.kind == "electromechanical")
                    .map(|m| Circle::new((m.pole.re, m.pole.im), 6, color.stroke_width(2))),
            )
            .map_err(&err)?;
        root.present().map_err(&err)?;
    }
    Ok(Figure {
        file: name.clone(),
        title,
        svg,
    })
}
