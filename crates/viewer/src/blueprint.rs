//! The viewer layout (Rerun blueprint) of a recording.
//!
//! One tab per case: a grid with one row per signal (δ−δ_COI, Δω, Pe, Vt, Efd with its
//! limits, Vc) and one column per focus machine (G3 | G4 side by side), every plot
//! holding all controllers of the case; below it the monitored line flows, the event log
//! and the run summaries. One tab per constrained-MPC run with QP diagnostics (a grid of
//! solve time, iterations, active rows, slack and fallback per controlled machine). One
//! design tab: K_mpc and K_lqr (bar charts), Ω and Ψ (heat maps), the closed-loop poles
//! in the complex plane and the Laguerre functions (on the `tau` timeline), and the
//! design summary.

use rerun::blueprint::{
    BarChartView, Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Tabs, TensorView,
    TextDocumentView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};

use rerun::blueprint::components::PlayState;

use crate::paths::{self, QpSignal, Signal};

/// Choices for the layout.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BlueprintOptions {
    /// Machines plotted side by side in the case tabs, in this order (those present in a
    /// case; if none is present, the first two machines of the case).
    pub focus_machines: Vec<String>,
}

impl Default for BlueprintOptions {
    fn default() -> Self {
        BlueprintOptions {
            focus_machines: vec!["G3".into(), "G4".into()],
        }
    }
}

/// What one controller's run of a case contains (union over its blocks).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct RunLayout {
    pub controller: String,
    pub machines: Vec<String>,
    pub limits: bool,
    pub lines: Vec<(u32, u32)>,
    pub qp_machines: Vec<String>,
    pub events: bool,
    pub summary: bool,
}

/// The runs of one case, in order of arrival.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct CaseLayout {
    pub case: String,
    pub runs: Vec<RunLayout>,
}

/// Everything logged so far, as far as the layout is concerned.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Layout {
    pub cases: Vec<CaseLayout>,
    /// Laguerre functions per input (count per input), if a design was logged.
    pub design: Option<Vec<usize>>,
}

fn push_unique<T: PartialEq + Clone>(v: &mut Vec<T>, x: &T) {
    if !v.contains(x) {
        v.push(x.clone());
    }
}

impl Layout {
    /// The layout entry of (case, controller), created if new.
    pub fn run_mut(&mut self, case: &str, controller: &str) -> &mut RunLayout {
        let ci = match self.cases.iter().position(|c| c.case == case) {
            Some(i) => i,
            None => {
                self.cases.push(CaseLayout {
                    case: case.into(),
                    runs: Vec::new(),
                });
                self.cases.len() - 1
            }
        };
        let runs = &mut self.cases[ci].runs;
        let ri = match runs.iter().position(|r| r.controller == controller) {
            Some(i) => i,
            None => {
                runs.push(RunLayout {
                    controller: controller.into(),
                    ..RunLayout::default()
                });
                runs.len() - 1
            }
        };
        &mut runs[ri]
    }
}

impl RunLayout {
    pub fn add_machine(&mut self, name: &str) {
        push_unique(&mut self.machines, &name.to_string());
    }
    pub fn add_line(&mut self, from: u32, to: u32) {
        push_unique(&mut self.lines, &(from, to));
    }
    pub fn add_qp(&mut self, machine: &str) {
        push_unique(&mut self.qp_machines, &machine.to_string());
    }
}

fn include(path: &str) -> String {
    format!("+ {path}")
}

/// The focus machines of a case.
fn focus(case: &CaseLayout, opts: &BlueprintOptions) -> Vec<String> {
    let present = |m: &String| case.runs.iter().any(|r| r.machines.contains(m));
    let chosen: Vec<String> = opts
        .focus_machines
        .iter()
        .filter(|m| present(m))
        .cloned()
        .collect();
    if !chosen.is_empty() {
        return chosen;
    }
    let mut all = Vec::new();
    for r in &case.runs {
        for m in &r.machines {
            push_unique(&mut all, m);
        }
    }
    all.truncate(2);
    all
}

fn case_tab(case: &CaseLayout, opts: &BlueprintOptions) -> ContainerLike {
    let c = &case.case;
    let machines = focus(case, opts);
    let order = [
        Signal::Delta,
        Signal::Dw,
        Signal::Pe,
        Signal::Vt,
        Signal::Efd,
        Signal::Vc,
    ];
    let mut plots: Vec<ContainerLike> = Vec::new();
    for s in order {
        for m in &machines {
            let mut contents = Vec::new();
            for r in case.runs.iter().filter(|r| r.machines.contains(m)) {
                contents.push(include(&paths::signal(c, &r.controller, m, s)));
                if s == Signal::Efd && r.limits {
                    contents.push(include(&paths::efd_limits(c, &r.controller)));
                }
            }
            let title = format!("{c} · {m} {} [{}]", s.symbol(), s.unit());
            plots.push(TimeSeriesView::new(title).with_contents(contents).into());
        }
    }
    let grid = Grid::new(plots).with_grid_columns(machines.len().max(1) as u32);

    let mut bottom: Vec<ContainerLike> = Vec::new();
    let lines: Vec<String> = case
        .runs
        .iter()
        .flat_map(|r| {
            r.lines
                .iter()
                .map(|&(a, b)| include(&paths::line_flow(c, &r.controller, a, b)))
        })
        .collect();
    if !lines.is_empty() {
        bottom.push(
            TimeSeriesView::new(format!("{c} · line flows P [MW]"))
                .with_contents(lines)
                .into(),
        );
    }
    let events: Vec<String> = case
        .runs
        .iter()
        .filter(|r| r.events)
        .map(|r| include(&paths::events(c, &r.controller)))
        .collect();
    if !events.is_empty() {
        bottom.push(
            TextLogView::new(format!("{c} · events"))
                .with_contents(events)
                .into(),
        );
    }
    let summaries: Vec<ContainerLike> = case
        .runs
        .iter()
        .filter(|r| r.summary)
        .map(|r| {
            TextDocumentView::new(format!("{c} · {} summary", r.controller))
                .with_contents([include(&paths::run_summary(c, &r.controller))])
                .into()
        })
        .collect();
    if !summaries.is_empty() {
        bottom.push(
            Tabs::new(summaries)
                .with_name(format!("{c} · summaries"))
                .into(),
        );
    }
    if bottom.is_empty() {
        return grid.with_name(c.clone()).into();
    }
    Vertical::new([grid.into(), Horizontal::new(bottom).into()])
        .with_name(c.clone())
        .with_row_shares([4.0, 1.0])
        .into()
}

fn qp_tab(case: &str, run: &RunLayout) -> ContainerLike {
    let ctrl = &run.controller;
    let mut plots: Vec<ContainerLike> = Vec::new();
    for s in QpSignal::ALL {
        for m in &run.qp_machines {
            plots.push(
                TimeSeriesView::new(format!("{case} · {ctrl} · {m} {}", s.label()))
                    .with_contents([include(&paths::qp(case, ctrl, m, s))])
                    .into(),
            );
        }
    }
    Grid::new(plots)
        .with_grid_columns(run.qp_machines.len().max(1) as u32)
        .with_name(format!("{case} · {ctrl} QP"))
        .into()
}

fn design_tab(laguerre: &[usize]) -> ContainerLike {
    let gains = Vertical::new([
        BarChartView::new("K_mpc (u̇ = −K_mpc X)")
            .with_origin(paths::K_MPC)
            .into(),
        BarChartView::new("K_lqr (u = −K_lqr x)")
            .with_origin(paths::K_LQR)
            .into(),
    ]);
    let integrals = Vertical::new([
        TensorView::new("Ω").with_origin(paths::OMEGA).into(),
        TensorView::new("Ψ").with_origin(paths::PSI).into(),
    ]);
    let lag_contents: Vec<String> = laguerre
        .iter()
        .enumerate()
        .flat_map(|(k, &n)| (1..=n).map(move |i| include(&paths::laguerre(k + 1, i))))
        .collect();
    let curves = Vertical::new([
        Spatial2DView::new("closed-loop poles (Re → right, Im ↑ up) [1/s]")
            .with_origin("/design/poles")
            .into(),
        TimeSeriesView::new("Laguerre functions lᵢ(τ) — select the `tau` timeline")
            .with_contents(lag_contents)
            .into(),
    ]);
    let summary = TextDocumentView::new("design summary").with_origin(paths::DESIGN_SUMMARY);
    Horizontal::new([
        gains.into(),
        integrals.into(),
        curves.into(),
        summary.into(),
    ])
    .with_name("design")
    .into()
}

/// The blueprint of everything in `layout`.
pub(crate) fn build(layout: &Layout, opts: &BlueprintOptions) -> Blueprint {
    let mut tabs: Vec<ContainerLike> = layout.cases.iter().map(|c| case_tab(c, opts)).collect();
    for c in &layout.cases {
        for r in c.runs.iter().filter(|r| !r.qp_machines.is_empty()) {
            tabs.push(qp_tab(&c.case, r));
        }
    }
    if let Some(lag) = &layout.design {
        tabs.push(design_tab(lag));
    }
    Blueprint::new(Tabs::new(tabs)).with_time_panel(
        TimePanel::new()
            .with_timeline(paths::SIM_TIME)
            .with_play_state(PlayState::Paused),
    )
}
