//! The styles of a run's entities: the colour of each run label (by family and order
//! of appearance), the static `SeriesLines` of every series entity (legend name with
//! unit, colour, width; once per entity), and the run's place in the layout — all that
//! is known of a run before its data.

use rerun::{Color, SeriesLines};

use super::RerunSink;
use crate::ViewerError;
use crate::paths::{self, QpSignal, Signal};
use crate::record::RunPlan;
use crate::style;

impl RerunSink {
    /// Colour of a run label: the family colour (the leading letters: `mpc` for
    /// `mpc-exact` and `mpc_10ms-paper`) for the first label of a well-known family,
    /// palette colours for every other label.
    fn controller_color(&mut self, controller: &str) -> Color {
        let k = match self.controllers.iter().position(|c| c == controller) {
            Some(k) => k,
            None => {
                self.controllers.push(controller.to_string());
                self.controllers.len() - 1
            }
        };
        let family = |c: &str| {
            c.chars()
                .take_while(char::is_ascii_alphabetic)
                .collect::<String>()
        };
        let fam = family(controller);
        let first_of_family = self.controllers[..k].iter().all(|c| family(c) != fam);
        let rgb = match style::known_controller_color(&fam) {
            Some(c) if first_of_family => c,
            _ => {
                let others = self.controllers[..k]
                    .iter()
                    .enumerate()
                    .filter(|(j, c)| {
                        let f = family(c);
                        style::known_controller_color(&f).is_none()
                            || self.controllers[..*j].iter().any(|d| family(d) == f)
                    })
                    .count();
                style::palette(others)
            }
        };
        Color::from_rgb(rgb[0], rgb[1], rgb[2])
    }

    /// Everything of a run that does not depend on its data: the static style of each
    /// series entity (legend name with unit, the run's colour, width; once per entity)
    /// and the run's place in the layout.
    pub(super) fn lay_out_run(&mut self, plan: &RunPlan) -> Result<(), ViewerError> {
        self.stream()?;
        let (case, ctrl) = (plan.case.as_str(), plan.controller.as_str());
        let label = plan.label();
        match self.angle_reference.get(&label) {
            Some(&a) if a != plan.angle_reference => {
                return Err(ViewerError::PlanMismatch {
                    run: label,
                    what: "angle_reference",
                    announced: format!("{a:?}"),
                    got: format!("{:?}", plan.angle_reference),
                });
            }
            Some(_) => {}
            None => {
                self.angle_reference
                    .insert(label.clone(), plan.angle_reference);
            }
        }
        let color = self.controller_color(ctrl);
        let line_style = |name: String| {
            move || {
                SeriesLines::new()
                    .with_names([name])
                    .with_colors([color])
                    .with_widths([style::SIGNAL_WIDTH])
            }
        };
        for m in &plan.machines {
            for s in Signal::ALL {
                let symbol = if s == Signal::Delta {
                    plan.angle_reference.symbol()
                } else {
                    s.symbol()
                };
                let name = format!("{ctrl} {m} {symbol} [{}]", s.unit());
                self.style_once(&paths::signal(case, ctrl, m, s), line_style(name))?;
            }
        }
        if plan.efd_limits {
            let c = style::LIMIT_COLOR;
            let limit = Color::from_rgb(c[0], c[1], c[2]);
            let names = [
                format!("{ctrl} Efd_min [pu]"),
                format!("{ctrl} Efd_max [pu]"),
            ];
            self.style_once(&paths::efd_limits(case, ctrl), || {
                SeriesLines::new()
                    .with_names(names)
                    .with_colors([limit, limit])
                    .with_widths([style::LIMIT_WIDTH, style::LIMIT_WIDTH])
            })?;
        }
        for &(a, b) in &plan.lines {
            let name = format!("{ctrl} line {a}-{b} P [MW]");
            self.style_once(&paths::line_flow(case, ctrl, a, b), line_style(name))?;
        }
        for m in &plan.qp_machines {
            for s in QpSignal::ALL {
                let name = format!("{ctrl} {m} {}", s.label());
                self.style_once(&paths::qp(case, ctrl, m, s), line_style(name))?;
            }
        }

        let lay = self.layout.run_mut(case, ctrl);
        for m in &plan.machines {
            lay.add_machine(m);
        }
        lay.limits |= plan.efd_limits;
        for &(a, b) in &plan.lines {
            lay.add_line(a, b);
        }
        for m in &plan.qp_machines {
            lay.add_qp(m);
        }
        lay.events |= plan.events;
        lay.summary |= plan.summary;
        Ok(())
    }
}
