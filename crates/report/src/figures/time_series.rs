//! Time-series figures of a case: one panel per reported machine (side by side), every
//! controller of the case overlaid, the disturbance interval shaded.
//!
//! The figures of the main comparison (`Report::main_controllers`) and, apart, those of
//! the further variants with the AVR for reference (`…_variants.svg`); every series has
//! its own colour and dash ([`super::controller_styles`]).
//!
//! The time axis starts 1 s before the first disturbance (the runs sit at their
//! equilibrium before it) and ends at the end of the run. The value axis covers every run
//! up to the instant its verdict was decided (it lost synchronism or violated a criterion,
//! or its integration failed); what such a run does afterwards — pole slipping, angles of
//! thousands of degrees — is drawn faded and cut at the frame (the figure title says so,
//! the legend marks the run "unstable"), so that it does not squash the others to a flat
//! line. The Efd figure draws the field limits and always
//! shows them.

use plotters::prelude::*;

use super::geometry::{clip, padded_range, simplify};
use super::{
    FONT, Figure, LIMIT, LINE_WIDTH, LegendEntry, Marker, SHADE, TOL_PX, axis_label,
    controller_styles, dash_color, draw_header, draw_mesh, faded, header_height, label_decimals,
    plot_err,
};
use crate::data::{CaseData, MachineTrace, Outcome, Report, RunData, Traces};
use crate::error::ReportError;

/// Figure width and height [px].
const WIDTH: u32 = 1000;
const HEIGHT: u32 = 400;
/// Time shown before the first disturbance [s].
pub const LEAD_S: f64 = 1.0;

/// A machine signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// Terminal voltage [pu].
    Vt,
    /// Speed deviation [rad/s].
    Dw,
    /// Rotor angle relative to the centre of inertia [°].
    Delta,
    /// Field voltage [pu] with the limits.
    Efd,
    /// Supplementary excitation input [pu].
    Vc,
}

impl Signal {
    /// Every machine signal, in report order.
    pub const ALL: [Signal; 5] = [
        Signal::Vt,
        Signal::Dw,
        Signal::Delta,
        Signal::Efd,
        Signal::Vc,
    ];

    /// File-name key.
    pub fn key(self) -> &'static str {
        match self {
            Signal::Vt => "vt",
            Signal::Dw => "dw",
            Signal::Delta => "delta",
            Signal::Efd => "efd",
            Signal::Vc => "vc",
        }
    }

    /// What the figure shows.
    pub fn title(self) -> &'static str {
        match self {
            Signal::Vt => "terminal voltage",
            Signal::Dw => "speed deviation Δω = ω − ω0",
            Signal::Delta => "rotor angle relative to the centre of inertia",
            Signal::Efd => "field voltage (excitation)",
            Signal::Vc => "supplementary excitation input Vc",
        }
    }

    /// Value-axis label with unit.
    pub fn axis(self) -> &'static str {
        match self {
            Signal::Vt => "Vt [pu]",
            Signal::Dw => "Δω [rad/s]",
            Signal::Delta => "δ − δ_COI [°]",
            Signal::Efd => "Efd [pu]",
            Signal::Vc => "Vc [pu]",
        }
    }

    /// The sampled values in display units.
    fn values(self, m: &MachineTrace) -> Vec<f64> {
        match self {
            Signal::Vt => m.vt.clone(),
            Signal::Dw => m.dw.clone(),
            Signal::Delta => m.delta_coi.iter().map(|d| d.to_degrees()).collect(),
            Signal::Efd => m.efd.clone(),
            Signal::Vc => m.vc.clone(),
        }
    }

    /// Smallest half span of the value axis (flat signals).
    fn min_half_span(self) -> f64 {
        match self {
            Signal::Vt | Signal::Efd | Signal::Vc => 0.01,
            Signal::Dw => 1e-4,
            Signal::Delta => 0.5,
        }
    }
}

/// File name of a signal figure.
pub fn signal_file(case: &str, s: Signal) -> String {
    format!("{case}_{}.svg", s.key())
}

/// File name of a line-flow figure.
pub fn line_file(case: &str, from: u32, to: u32) -> String {
    format!("{case}_line_{from}-{to}.svg")
}

/// The time window of a case's figures.
pub fn window(case: &CaseData) -> (f64, f64) {
    let t0 = case.t_first_event().map_or(0.0, |t| (t - LEAD_S).max(0.0));
    (t0, case.t_end)
}

/// The figures of a case: every machine signal, then every monitored line that the runs
/// recorded.
pub fn case_figures(report: &Report, case: &CaseData) -> Result<Vec<Figure>, ReportError> {
    let all: Vec<&RunData> = report
        .runs_of(&case.name)
        .into_iter()
        .filter(|r| r.traces.is_some())
        .collect();
    let (main, others) = split_main(report, &all);
    let mut out = figures_of(report, case, &main, "")?;
    if !others.is_empty() {
        out.extend(figures_of(report, case, &others, VARIANTS_SUFFIX)?);
    }
    Ok(out)
}

/// File-name suffix of the figures of the other variants.
pub const VARIANTS_SUFFIX: &str = "_variants";

/// The runs of the main comparison (`report.main_controllers`; every run when empty) and
/// the others, with the AVR's run among them as the reference.
fn split_main<'a>(report: &Report, runs: &[&'a RunData]) -> (Vec<&'a RunData>, Vec<&'a RunData>) {
    if report.main_controllers.is_empty() {
        return (runs.to_vec(), Vec::new());
    }
    let is_main = |r: &RunData| report.main_controllers.contains(&r.controller.key);
    let main: Vec<&RunData> = runs.iter().copied().filter(|r| is_main(r)).collect();
    let rest: Vec<&RunData> = runs.iter().copied().filter(|r| !is_main(r)).collect();
    if rest.is_empty() {
        return (main, rest);
    }
    let others = runs
        .iter()
        .copied()
        .filter(|r| !is_main(r) || r.controller.key == "avr")
        .collect();
    (main, others)
}

/// The figures of `runs` of a case (file names with `suffix`).
fn figures_of(
    report: &Report,
    case: &CaseData,
    runs: &[&RunData],
    suffix: &str,
) -> Result<Vec<Figure>, ReportError> {
    let mut out = Vec::new();
    if runs.is_empty() {
        return Ok(out);
    }
    let named = |file: String| match suffix {
        "" => file,
        _ => file.replace(".svg", &format!("{suffix}.svg")),
    };
    let what = if suffix.is_empty() {
        String::new()
    } else {
        ": further variants".to_string()
    };
    for s in Signal::ALL {
        let panels: Vec<Panel> = report
            .machines
            .iter()
            .map(|name| Panel {
                title: name.clone(),
                axis: s.axis().to_string(),
                curves: runs
                    .iter()
                    .map(|r| {
                        let tr = r.traces.as_ref().expect("filtered");
                        let vals = tr.machine(name).map(|m| s.values(m)).unwrap_or_default();
                        (*r, vals)
                    })
                    .collect(),
                min_half_span: s.min_half_span(),
                limits: (s == Signal::Efd).then_some(report.efd_limits),
            })
            .collect();
        let title = format!("{} — {}{what}", case.name, s.title());
        let file = named(signal_file(&case.name, s));
        out.push(render(report, case, &file, &title, &panels)?);
    }
    for &(from, to) in &report.lines {
        let recorded = runs.iter().any(|r| {
            r.traces
                .as_ref()
                .is_some_and(|t| t.line(from, to).is_some())
        });
        if !recorded {
            continue;
        }
        let panel = Panel {
            title: format!("line {from}–{to}"),
            axis: format!("P {from}→{to} [MW]"),
            curves: runs
                .iter()
                .map(|r| {
                    let tr: &Traces = r.traces.as_ref().expect("filtered");
                    let vals = tr
                        .line(from, to)
                        .map(|l| l.p_mw.clone())
                        .unwrap_or_default();
                    (*r, vals)
                })
                .collect(),
            min_half_span: 1.0,
            limits: None,
        };
        let title = format!(
            "{} — active power through line {from}–{to} (into the line at bus {from}){what}",
            case.name
        );
        out.push(render(
            report,
            case,
            &named(line_file(&case.name, from, to)),
            &title,
            &[panel],
        )?);
    }
    Ok(out)
}

/// One panel: a curve per run (empty values: the run has no such signal).
struct Panel<'a> {
    title: String,
    axis: String,
    curves: Vec<(&'a RunData, Vec<f64>)>,
    min_half_span: f64,
    limits: Option<(f64, f64)>,
}

impl Panel<'_> {
    /// Value range: every run inside the window up to the moment it lost synchronism or
    /// its integration failed (a stable run: to the end), and the limits. Also whether
    /// some curve leaves it.
    fn range(&self, tw: (f64, f64)) -> ((f64, f64), bool) {
        let in_window = |r: &RunData, v: &[f64], upto: f64| -> Vec<f64> {
            let t = &r.traces.as_ref().expect("filtered").t;
            t.iter()
                .zip(v)
                .filter(|(t, _)| **t >= tw.0 && **t <= tw.1.min(upto))
                .map(|(_, v)| *v)
                .collect()
        };
        let mut vals: Vec<f64> = Vec::new();
        for (r, v) in &self.curves {
            vals.extend(in_window(r, v, valid_until(r)));
        }
        if let Some((lo, hi)) = self.limits {
            vals.extend([lo, hi]);
        }
        let range = padded_range(vals.into_iter(), self.min_half_span);
        let leaves = self.curves.iter().any(|(r, v)| {
            in_window(r, v, f64::INFINITY)
                .iter()
                .any(|x| !x.is_finite() || *x < range.0 || *x > range.1)
        });
        (range, leaves)
    }
}

/// Until when a run's signals set the value axis and are drawn in full colour (faded
/// after): its first loss of synchronism, the first criterion it violated (its verdict
/// decided), the failure of its integration, or the end.
fn valid_until(r: &RunData) -> f64 {
    match &r.outcome {
        Outcome::LostSynchronism { lost } => lost.iter().map(|l| l.1).fold(f64::INFINITY, f64::min),
        Outcome::IntegrationFailed { t, .. } | Outcome::Violated { t, .. } => *t,
        _ => f64::INFINITY,
    }
}

/// Legend label of a run: the controller, marked when it did not stay stable.
fn legend_label(r: &RunData) -> String {
    match &r.outcome {
        Outcome::Stable => r.controller.label.clone(),
        Outcome::LostSynchronism { .. } | Outcome::Violated { .. } => {
            format!("{} (unstable)", r.controller.label)
        }
        Outcome::IntegrationFailed { .. } => format!("{} (failed)", r.controller.label),
        Outcome::NotRun { .. } => format!("{} (not run)", r.controller.label),
    }
}

fn render(
    report: &Report,
    case: &CaseData,
    file: &str,
    title: &str,
    panels: &[Panel],
) -> Result<Figure, ReportError> {
    let err = plot_err(file);
    let styles = controller_styles(report);
    let color_of = |key: &str| {
        styles
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, c, _)| *c)
            .unwrap_or(BLACK)
    };
    let tw = window(case);
    let ranges: Vec<((f64, f64), bool)> = panels.iter().map(|p| p.range(tw)).collect();
    let clipped = ranges.iter().any(|r| r.1);
    let full_title = if clipped {
        format!("{title} (curves that leave the axes are cut at the frame)")
    } else {
        title.to_string()
    };
    let mut legend: Vec<LegendEntry> = panels[0]
        .curves
        .iter()
        .map(|(r, _)| LegendEntry {
            label: legend_label(r),
            color: color_of(&r.controller.key),
            marker: Marker::Line,
        })
        .collect();
    if panels.iter().any(|p| p.limits.is_some()) {
        legend.push(LegendEntry {
            label: "field limits".into(),
            color: LIMIT,
            marker: Marker::Line,
        });
    }
    if !case.events.is_empty() {
        legend.push(LegendEntry {
            label: "disturbance".into(),
            color: SHADE,
            marker: Marker::Band,
        });
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let (head, body) = root.split_vertically(header_height(&legend, WIDTH));
        draw_header(&head, &full_title, &legend).map_err(&err)?;
        let areas = body.split_evenly((1, panels.len()));
        for ((panel, area), ((y0, y1), _)) in panels.iter().zip(&areas).zip(&ranges) {
            let (y0, y1) = (*y0, *y1);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT, 17))
                .margin_left(8)
                .margin_right(16)
                .margin_bottom(6)
                .x_label_area_size(42)
                .y_label_area_size(70)
                .build_cartesian_2d(tw.0..tw.1, y0..y1)
                .map_err(&err)?;
            let yd = label_decimals(y0, y1, 6);
            let xd = label_decimals(tw.0, tw.1, 10);
            let yfmt = |v: &f64| axis_label(*v, yd);
            let xfmt = |v: &f64| axis_label(*v, xd);
            draw_mesh(
                &mut chart,
                ("time t [s]", panel.axis.as_str()),
                &xfmt,
                &yfmt,
                Some((10, 6)),
            )
            .map_err(&err)?;
            // Disturbance intervals.
            for e in &case.events {
                let a = e.t_on.max(tw.0);
                let b = e.t_off.unwrap_or(tw.1).min(tw.1);
                if b > a {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(a, y0), (b, y1)],
                            SHADE.filled(),
                        )))
                        .map_err(&err)?;
                }
            }
            if let Some((lo, hi)) = panel.limits {
                for v in [lo, hi] {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(tw.0, v), (tw.1, v)],
                            LIMIT.stroke_width(1),
                        )))
                        .map_err(&err)?;
                }
            }
            let (px, py) = chart.plotting_area().get_pixel_range();
            let sx = (px.end - px.start) as f64 / (tw.1 - tw.0);
            let sy = (py.end - py.start) as f64 / (y1 - y0);
            for (r, vals) in &panel.curves {
                if vals.is_empty() {
                    continue;
                }
                let t = &r.traces.as_ref().expect("filtered").t;
                let color = color_of(&r.controller.key);
                // Up to its loss of synchronism (or failure) in its colour, then faded.
                let t_loss = valid_until(r);
                for (window, c) in [
                    ((tw.0, tw.1.min(t_loss)), color),
                    ((tw.0.max(t_loss), tw.1), faded(color)),
                ] {
                    if window.1 <= window.0 {
                        continue;
                    }
                    for piece in clip(t, vals, window, (y0, y1)) {
                        let pts = simplify(&piece, sx, sy, TOL_PX);
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                pts,
                                c.stroke_width(LINE_WIDTH),
                            )))
                            .map_err(&err)?;
                    }
                }
            }
        }
        root.present().map_err(&err)?;
    }
    for (_, c, dash) in &styles {
        if let Some(d) = dash {
            dash_color(&mut svg, *c, d);
            dash_color(&mut svg, faded(*c), d);
        }
    }
    dash_color(&mut svg, LIMIT, "5 4");
    Ok(Figure {
        file: file.to_string(),
        title: full_title,
        svg,
    })
}
