//! The report's figures, drawn with `plotters` as SVG from a results directory's records: the
//! Pareto fronts of all methods (one panel per seed), the framework's convergence curves, the
//! learners' training curves, bars of the balanced policies and the greedy baselines, and each
//! method's trajectory over the map. Each figure records where its plot panels lie, so that a browser
//! can check that data was drawn inside them (see [`super::html`]).
//!
//! A figure is made only when some record has the data it shows (no empty frames): a suite of
//! single-weight learners on Pendulum has training curves and no fronts, a greedy suite has
//! fronts, bars and trajectories and no convergence curves.

mod bars;
mod convergence;
mod fronts;
mod style;
mod training;
mod trajectories;

pub use style::tick;

use crate::results::CellRecord;
use crate::suite::Suite;
use plotters::prelude::DrawingAreaErrorKind;
use style::groups;
use thiserror::Error;

/// What plotters says when it cannot draw on an SVG (its backend's error is an I/O error).
pub type DrawError = DrawingAreaErrorKind<std::io::Error>;

/// A figure could not be drawn.
#[derive(Debug, Error)]
#[error("figure `{figure}`: {source}")]
pub struct PlotError {
    /// The figure's name.
    pub figure: &'static str,
    /// What plotters said.
    #[source]
    pub source: DrawError,
}

/// One SVG figure of the report.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// File stem: the figure is written to `figures/<name>.svg`.
    pub name: &'static str,
    /// One-line title.
    pub title: String,
    /// What is drawn, for the report's caption.
    pub caption: String,
    /// The SVG document.
    pub svg: String,
    /// The plot panels' pixel rectangles `[x0, y0, x1, y1]` in SVG user units: every data mark
    /// lies in one of them, every legend and label outside them.
    pub panels: Vec<[i32; 4]>,
    /// Colours (`#RRGGBB`) of context drawn inside the panels that is not data (the GDs and
    /// their discs on a map): the render check does not count them as marks.
    pub context: Vec<String>,
}

/// The report's figures, each once: its name (the file stem) comes from here.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FigureKind {
    /// Every method's Pareto front.
    Fronts,
    /// The framework's convergence curves.
    Convergence,
    /// The single-weight learners' training curves.
    Training,
    /// The balanced policies' bars.
    Bars,
    /// Each method's path over the map.
    Trajectories,
}

impl FigureKind {
    /// Every figure, in report order.
    pub const ALL: [FigureKind; 5] = [
        FigureKind::Fronts,
        FigureKind::Convergence,
        FigureKind::Training,
        FigureKind::Bars,
        FigureKind::Trajectories,
    ];

    /// The file stem: the figure is written to `figures/<name>.svg`.
    pub const fn name(self) -> &'static str {
        match self {
            FigureKind::Fronts => "fronts",
            FigureKind::Convergence => "convergence",
            FigureKind::Training => "training",
            FigureKind::Bars => "bars",
            FigureKind::Trajectories => "trajectories",
        }
    }
}

/// The names of every figure this module draws, in report order ([`FigureKind::ALL`]).
pub const FIGURE_NAMES: [&str; 5] = {
    let mut names = [""; 5];
    let mut i = 0;
    while i < names.len() {
        names[i] = FigureKind::ALL[i].name();
        i += 1;
    }
    names
};

/// Every figure that the records have data for, in report order.
pub fn figures(suite: &Suite, records: &[CellRecord]) -> Result<Vec<Figure>, PlotError> {
    let gs = groups(suite, records);
    let uav = records.iter().any(|r| r.objectives.is_some());
    let mut out = Vec::new();
    for fig in [
        fronts::draw(suite, &gs, uav)?,
        convergence::draw(&gs)?,
        training::draw(suite, &gs)?,
        bars::draw(&gs)?,
        trajectories::draw(suite, &gs)?,
    ]
    .into_iter()
    .flatten()
    {
        out.push(fig);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::style::*;
    use super::*;
    use crate::results::CellStatus;

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(12.5), "12.5");
        assert_eq!(tick(150.0), "150");
        assert_eq!(tick(25_000.0), "25k");
        assert_eq!(tick(12_500.0), "12.5k");
        assert_eq!(tick(1.5e8), "1.5e8");
        assert_eq!(tick(2e8), "2e8");
        assert_eq!(tick(-0.25), "-0.25");
    }

    #[test]
    fn failed_cells_draw_no_empty_frames() {
        let suite = crate::report::test_suite(
            "name: t\nseeds: [1]\nenv: {gds: 3, slots: 10}\nmethods:\n  - {name: g, learner: {kind: greedy}}\n",
        );
        let failed = CellRecord {
            method: "g".into(),
            seed: 1,
            status: CellStatus::Failed,
            error: Some("boom".into()),
            trajectory: vec![[0.0, 0.0], [10.0, 10.0]],
            ..CellRecord::default()
        };
        assert!(figures(&suite, std::slice::from_ref(&failed))
            .expect("draws")
            .is_empty());
        // The same cell finished: a point, a bar pair and a trajectory.
        let ok = CellRecord {
            status: CellStatus::Ok,
            error: None,
            objectives: Some(crate::results::Objectives {
                f1_task_s: 100.0,
                f2_j: 2000.0,
                mean_task_delay_s: Some(1.5),
                ..Default::default()
            }),
            front: vec![crate::results::FrontMember {
                objectives: vec![100.0, 2000.0],
                returns: vec![],
                weight: vec![],
                generation: 0,
                policy: None,
                label: None,
            }],
            ..failed
        };
        let figs = figures(&suite, &[ok]).expect("draws");
        let names: Vec<&str> = figs.iter().map(|f| f.name).collect();
        assert_eq!(names, ["fronts", "bars", "trajectories"]);
        // One method still gets a bar of positive height in its colour.
        let bars = &figs[1].svg;
        let bar = bars
            .lines()
            .find(|l| l.starts_with("<rect") && l.contains("fill=\"#4E79A7\""))
            .expect("a bar");
        let h: f64 = bar
            .split("height=\"")
            .nth(1)
            .and_then(|t| t.split('"').next())
            .and_then(|t| t.parse().ok())
            .expect("its height");
        assert!(h > 10.0, "{bar}");
        // The map's context colours are listed for the render check.
        assert_eq!(figs[2].context, ["#2F4B7C", "#3A8FD0"]);
    }

    #[test]
    fn bands_span_the_seeds() {
        let b = band(&[vec![(0.0, 1.0), (1.0, 3.0)], vec![(0.0, 3.0)]]);
        assert_eq!(b, vec![(0.0, 2.0, 1.0, 3.0), (1.0, 3.0, 3.0, 3.0)]);
    }
}
