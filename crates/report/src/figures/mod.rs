//! SVG figures (plotters, SVG backend, no font dependency: text is emitted as SVG
//! `<text>` and laid out by the browser or Markdown viewer).
//!
//! One module per figure kind: [`time_series`] (a signal of the report's machines, every
//! controller of a case overlaid), [`poles`] (the pole map of both designs) and
//! [`laguerre`] (the Laguerre functions). Colours follow the viewer's: AVR grey, FBL-LQR
//! blue, FBL-MPC green, FBL-CMPC orange (dashed, so it stays visible where it coincides
//! with FBL-MPC), field limits dark red (dashed).
//!
//! Figures are deterministic: equal data give byte-equal SVG files.

pub mod geometry;
pub mod laguerre;
pub mod local_stability;
pub mod margins;
pub mod modes;
pub mod pareto;
pub mod poles;
pub mod pss;
pub mod time_series;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::data::Report;
use crate::error::ReportError;

/// A rendered figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File name inside `figures/` (e.g. `case1_vt.svg`).
    pub file: String,
    /// One-line description (the image's alternative text).
    pub title: String,
    /// The SVG document.
    pub svg: String,
}

/// Every figure of a report: the design figures, then per case its signals.
pub fn all(report: &Report) -> Result<Vec<Figure>, ReportError> {
    let mut out = vec![poles::pole_map(report)?];
    if !report.design.laguerre.is_empty() {
        out.push(laguerre::laguerre(report)?);
    }
    if let Some(p) = report.pss.as_ref().filter(|p| !p.rows.is_empty()) {
        out.push(pss::phase_figure(p)?);
    }
    for (k, set) in report.mode_sets.iter().enumerate() {
        out.push(modes::mode_map(set, k)?);
    }
    for case in &report.cases {
        out.extend(time_series::case_figures(report, case)?);
    }
    for d in &report.local_stability {
        out.push(local_stability::figure(d)?);
    }
    for t in &report.margins {
        out.push(margins::cct_figure(report, t)?);
    }
    Ok(out)
}

/// The grid, axes and tick labels every figure draws the same way: axis descriptions,
/// tick-label formatters and, optionally, the number of ticks (x, y).
pub(crate) fn draw_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    (x_desc, y_desc): (&str, &str),
    xfmt: &dyn Fn(&f64) -> String,
    yfmt: &dyn Fn(&f64) -> String,
    ticks: Option<(usize, usize)>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc).y_desc(y_desc);
    if let Some((x, y)) = ticks {
        mesh.x_labels(x).y_labels(y);
    }
    mesh.x_label_formatter(xfmt)
        .y_label_formatter(yfmt)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .bold_line_style(GRID)
        .light_line_style(TRANSPARENT)
        .axis_style(AXES)
        .draw()
}

/// Font family of every text.
pub(crate) const FONT: &str = "sans-serif";
/// Height of the title and legend strip [px].
pub(crate) const HEADER_PX: u32 = 56;
/// Simplification tolerance [px].
pub(crate) const TOL_PX: f64 = 0.25;

/// Width of signal lines [px].
pub(crate) const LINE_WIDTH: u32 = 2;
/// Field-limit line colour.
pub(crate) const LIMIT: RGBColor = RGBColor(178, 34, 34);
/// Disturbance shading.
pub(crate) const SHADE: RGBColor = RGBColor(255, 228, 196);
/// Grid lines.
pub(crate) const GRID: RGBColor = RGBColor(232, 232, 232);
/// Axes of the pole map, damping rays.
pub(crate) const AXES: RGBColor = RGBColor(150, 150, 150);

/// The controller family of a run label (`mpc-paper-10ms` → `mpc`).
pub(crate) fn family(key: &str) -> &str {
    key.split('-').next().unwrap_or(key)
}

/// Colours of the variants that are not their family's first: distinct from each other
/// and from the families' own (grey, blue, green, orange) and the limit colour.
const PALETTE: [RGBColor; 10] = [
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 128),
    RGBColor(0, 128, 128),
    RGBColor(128, 0, 0),
    RGBColor(204, 153, 0),
    RGBColor(40, 40, 40),
];

/// Dash patterns of the variants that are not their family's first, in turn.
const DASHES: [&str; 3] = ["4 3", "1 3", "8 3 2 3"];

/// Colour of a well-known controller family, else the `k`-th entry of a palette.
pub(crate) fn controller_color(key: &str, k: usize) -> RGBColor {
    match family(key) {
        "avr" => RGBColor(127, 127, 127),
        "lqr" => RGBColor(31, 119, 180),
        "mpc" => RGBColor(44, 160, 44),
        "cmpc" => RGBColor(255, 127, 14),
        _ => PALETTE[k % PALETTE.len()],
    }
}

/// The style of every controller of the report, in display order: the first variant of a
/// well-known family gets the family's colour (solid; CMPC dashed), every other one the
/// next palette colour and the next dash pattern, so that no two series of a figure look
/// alike (colours are unique up to 14 controllers).
pub(crate) fn controller_styles(report: &Report) -> Vec<(String, RGBColor, Option<&'static str>)> {
    let keys: Vec<&str> = report.controllers.iter().map(|c| c.key.as_str()).collect();
    styles_of(&keys)
}

/// [`controller_styles`] of the controller keys `keys`, in that order.
fn styles_of(keys: &[&str]) -> Vec<(String, RGBColor, Option<&'static str>)> {
    let mut k = 0;
    let mut seen: Vec<&str> = Vec::new();
    keys.iter()
        .map(|&key| {
            let f = family(key);
            let known = matches!(f, "avr" | "lqr" | "mpc" | "cmpc") && !seen.contains(&f);
            seen.push(f);
            let style = if known {
                (controller_color(key, 0), (f == "cmpc").then_some("7 4"))
            } else {
                k += 1;
                (
                    PALETTE[(k - 1) % PALETTE.len()],
                    Some(DASHES[(k - 1) % DASHES.len()]),
                )
            };
            (key.to_string(), style.0, style.1)
        })
        .collect()
}

/// Colours of every controller of the report, in display order ([`controller_styles`]).
pub(crate) fn controller_colors(report: &Report) -> Vec<(String, RGBColor)> {
    controller_styles(report)
        .into_iter()
        .map(|(k, c, _)| (k, c))
        .collect()
}

/// `c` faded towards white (a run's curve after it lost synchronism).
pub(crate) fn faded(c: RGBColor) -> RGBColor {
    let f = |x: u8| (x as f64 + 0.65 * (255.0 - x as f64)).round() as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// SVG colour notation as plotters writes it.
pub(crate) fn svg_color(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// Add `stroke-dasharray` to every stroke of colour `c` (plotters' SVG backend has no
/// dashes; every colour of a figure is unique to one series, so this is exact).
pub(crate) fn dash_color(svg: &mut String, c: RGBColor, pattern: &str) {
    let from = format!("stroke=\"{}\"", svg_color(c));
    let to = format!("{from} stroke-dasharray=\"{pattern}\"");
    *svg = svg.replace(&from, &to);
}

/// A plotters error as a report error.
pub(crate) fn plot_err<E: std::fmt::Debug>(figure: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Plot {
        figure: figure.to_string(),
        message: format!("{e:?}"),
    }
}

/// One legend entry: a line sample (or a marker) and a label.
pub(crate) struct LegendEntry {
    pub label: String,
    pub color: RGBColor,
    pub marker: Marker,
}

/// What a legend entry shows.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Marker {
    Line,
    Circle,
    Cross,
    Band,
}

/// Width of a legend entry [px] (sample, gap, label estimated at ~0.53 em per character
/// at 16 px, a sans-serif's width with hyphens and digits — plotters' SVG backend has no
/// font metrics; 0.45 em let long labels run into the next entry).
fn entry_width(e: &LegendEntry) -> i32 {
    32 + (e.label.chars().count() as f64 * 8.4).ceil() as i32 + 22
}

/// Legend positions: (x, row) of every entry, wrapping at `width`.
fn legend_layout(legend: &[LegendEntry], width: u32) -> Vec<(i32, i32)> {
    let mut out = Vec::with_capacity(legend.len());
    let (mut x, mut row) = (16, 0);
    for e in legend {
        let w = entry_width(e);
        if x > 16 && x + w > width as i32 - 8 {
            x = 16;
            row += 1;
        }
        out.push((x, row));
        x += w;
    }
    out
}

/// Height of the header strip for a title and a legend in a figure `width` px wide.
pub(crate) fn header_height(legend: &[LegendEntry], width: u32) -> u32 {
    let rows = legend_layout(legend, width).last().map_or(0, |p| p.1 + 1);
    HEADER_PX + 22 * (rows.max(1) as u32 - 1)
}

/// Draw the title (first line) and the legend (next lines) in the header strip.
pub(crate) fn draw_header<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    legend: &[LegendEntry],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let title_style = TextStyle::from((FONT, 19).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    area.draw(&Text::new(title.to_string(), (14, 15), title_style))?;
    let label_style = TextStyle::from((FONT, 16).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let width = area.dim_in_pixel().0;
    for (e, (x, row)) in legend.iter().zip(legend_layout(legend, width)) {
        let y = 40 + 22 * row;
        match e.marker {
            Marker::Line => {
                area.draw(&PathElement::new(
                    vec![(x, y), (x + 26, y)],
                    e.color.stroke_width(LINE_WIDTH + 1),
                ))?;
            }
            Marker::Band => {
                area.draw(&Rectangle::new(
                    [(x, y - 6), (x + 26, y + 6)],
                    e.color.filled(),
                ))?;
            }
            Marker::Circle => {
                area.draw(&Circle::new((x + 13, y), 5, e.color.stroke_width(2)))?;
            }
            Marker::Cross => {
                area.draw(&Cross::new((x + 13, y), 5, e.color.stroke_width(2)))?;
            }
        }
        area.draw(&Text::new(
            e.label.clone(),
            (x + 32, y),
            label_style.clone(),
        ))?;
    }
    Ok(())
}

/// Number of decimals for axis labels of a range split into about `n` ticks.
pub(crate) fn label_decimals(lo: f64, hi: f64, n: usize) -> usize {
    let step = (hi - lo).abs() / n.max(1) as f64;
    if !(step.is_finite() && step > 0.0) {
        return 2;
    }
    (-step.log10()).ceil().clamp(0.0, 6.0) as usize
}

/// An axis label: fixed decimals, no negative zero.
pub(crate) fn axis_label(v: f64, decimals: usize) -> String {
    crate::format::fixed(v, decimals)
}

#[cfg(test)]
mod style_tests {
    use super::*;

    /// The paper report's eleven controllers: no two share a colour, every variant that
    /// is not its family's first is dashed, CMPC's first is dashed and the other
    /// families' first are solid.
    #[test]
    fn every_controller_of_a_report_has_its_own_style() {
        let keys = [
            "avr",
            "pss",
            "lqr-paper",
            "mpc-paper",
            "mpc-paper-10ms",
            "mpc-paper-10ms-aw",
            "cmpc-paper-10ms-field",
            "cmpc-paper-10ms-command",
            "lqr-paper-coi",
            "lqr-exact",
            "lqr-exact-coi",
        ];
        let styles = styles_of(&keys);
        let mut colours: Vec<RGBColor> = styles.iter().map(|s| s.1).collect();
        colours.sort_by_key(|c| (c.0, c.1, c.2));
        colours.dedup();
        assert_eq!(colours.len(), keys.len(), "{styles:?}");
        let dash = |k: &str| styles.iter().find(|s| s.0 == k).unwrap().2;
        assert_eq!(dash("avr"), None);
        assert_eq!(dash("lqr-paper"), None);
        assert_eq!(dash("cmpc-paper-10ms-field"), Some("7 4"));
        assert!(dash("pss").is_some() && dash("lqr-exact").is_some());
        // The faded tail is another colour still.
        assert!(styles.iter().all(|s| !colours.contains(&faded(s.1))));
    }
}
