//! The Pareto fronts of every method, one panel per seed on shared axes: each seed's fronts,
//! the framework's interpolated segments, the balanced policies.

use super::style::*;
use super::{DrawError, Figure, FigureKind, PlotError};
use crate::results::CellRecord;
use crate::suite::Suite;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// The first two objectives of `p`, when both are finite.
fn two_d(p: &[f64]) -> Option<(f64, f64)> {
    (p.len() >= 2 && p[0].is_finite() && p[1].is_finite()).then(|| (p[0], p[1]))
}

/// The seeds that have a finite front point in some record of `gs`, in order: one panel each.
fn seeds_with_points(gs: &[Group]) -> Vec<u64> {
    let mut seeds: Vec<u64> = gs
        .iter()
        .flat_map(|g| g.records.iter())
        .filter(|r| {
            r.front.iter().any(|m| two_d(&m.objectives).is_some())
                || r.interpolated_front
                    .iter()
                    .flatten()
                    .any(|p| two_d(p).is_some())
        })
        .map(|r| r.seed)
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    seeds
}

/// Width and height of one seed's panel when there are several (px).
const PANEL: (u32, u32) = (420, 380);
/// Height of the figure's title strip above the panels (px).
const TITLE_H: u32 = 40;

/// The fronts figure, or none when no record has a finite front point: one panel per seed
/// (small multiples in a grid of at most three columns), every panel on the same f1 and f2
/// ranges, with one legend.
pub(super) fn draw(suite: &Suite, gs: &[Group], uav: bool) -> Result<Option<Figure>, PlotError> {
    let (x_desc, y_desc, y_scale) = cost_axes(uav);
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for g in gs {
        for r in &g.records {
            let pts = r.front.iter().filter_map(|m| two_d(&m.objectives)).chain(
                r.interpolated_front
                    .iter()
                    .flatten()
                    .filter_map(|p| two_d(p)),
            );
            for (x, y) in pts {
                xs.push(x);
                ys.push(y * y_scale);
            }
        }
    }
    let (Some(xr), Some(yr)) = (span(xs), span(ys)) else {
        return Ok(None);
    };
    let seeds = seeds_with_points(gs);
    let n = seeds.len().max(1);
    let cols = n.min(3);
    let rows = n.div_ceil(cols);
    // One seed keeps the single chart's size; several get a grid of panels.
    let plot_size = if n == 1 {
        (1000 - LEGEND_W, 620 - TITLE_H)
    } else {
        (PANEL.0 * cols as u32, PANEL.1 * rows as u32)
    };
    let size = (
        plot_size.0 + LEGEND_W,
        legend_height(plot_size.1 + TITLE_H, gs.len() + 2),
    );
    let title = format!("Pareto fronts: {}", suite.name);
    let (svg, panels) = render(FigureKind::Fronts, size, |root| {
        let (plot, side) = root.split_horizontally(size.0 - LEGEND_W);
        let plot = plot.titled(&title, (FONT, 22).into_font().color(&INK))?;
        let areas = plot.split_evenly((rows, cols));
        let mut rects = Vec::with_capacity(seeds.len());
        for (seed, area) in seeds.iter().zip(&areas) {
            let mut ch = chart(
                area,
                Some(&format!("seed {seed}")),
                xr.clone(),
                yr.clone(),
                &x_desc,
                &y_desc,
            )?;
            for g in gs {
                let greedy = !g.is_framework();
                for r in g.records.iter().filter(|r| r.seed == *seed) {
                    draw_record(&mut ch, r, g.color, greedy, y_scale)?;
                }
            }
            rects.push(pixel_rect(ch.plotting_area()));
        }
        let mut entries = Vec::new();
        for g in gs {
            if g.records.iter().any(|r| !r.front.is_empty()) {
                let sw = if g.is_framework() {
                    Swatch::Dot
                } else {
                    Swatch::Triangle
                };
                entries.push((g.name.to_string(), g.color, sw));
            }
        }
        let fronts = |g: &Group| g.records.iter().any(|r| r.balanced.is_some());
        if gs.iter().any(|g| g.is_framework()) {
            entries.push(("interpolated front".into(), INK, Swatch::Line));
        }
        if gs.iter().any(fronts) {
            entries.push(("balanced policy".into(), INK, Swatch::Ring));
        }
        legend(&side, "method", &entries)?;
        Ok(rects)
    })?;
    Ok(Some(Figure {
        name: FigureKind::Fronts.name(),
        title: "Pareto fronts".into(),
        caption: "One panel per seed, all on the same f1 and f2 ranges: each method's external \
                  Pareto archive (EP, dots) with its interpolated front (lines, one per k-means \
                  cluster) for the framework methods, and the single (f1, f2) point of each \
                  greedy method (triangles; a heuristic front, one point per listed value, is a \
                  line of triangles joined in the order of the values); rings mark the balanced \
                  policies. Lower-left is better on both objectives."
            .into(),
        svg,
        panels,
        context: Vec::new(),
    }))
}

/// Draws one record's front on `ch`: its interpolated segments, its members (triangles joined
/// by a line for a heuristic front, dots for EP) and a ring round its balanced policy.
fn draw_record(
    ch: &mut Chart<'_, RangedCoordf64, RangedCoordf64>,
    r: &CellRecord,
    color: RGBColor,
    greedy: bool,
    y_scale: f64,
) -> Result<(), DrawError> {
    let g_color = color;
    for line in &r.interpolated_front {
        let pts: Vec<(f64, f64)> = line
            .iter()
            .filter_map(|p| two_d(p))
            .map(|(x, y)| (x, y * y_scale))
            .collect();
        ch.draw_series(LineSeries::new(pts, g_color.mix(0.6).stroke_width(2)))?;
    }
    let pts: Vec<(f64, f64)> = r
        .front
        .iter()
        .filter_map(|m| two_d(&m.objectives))
        .map(|(x, y)| (x, y * y_scale))
        .collect();
    if greedy {
        // A heuristic front (one point per listed value) is a line through its
        // points in the order of the values, like an interpolated front.
        if pts.len() > 1 {
            ch.draw_series(LineSeries::new(
                pts.clone(),
                g_color.mix(0.6).stroke_width(2),
            ))?;
        }
        ch.draw_series(
            pts.iter()
                .map(|&p| TriangleMarker::new(p, 8, g_color.filled())),
        )?;
    } else {
        ch.draw_series(pts.iter().map(|&p| Circle::new(p, 4, g_color.filled())))?;
    }
    let balanced = r
        .balanced
        .and_then(|b| r.front.get(b))
        .and_then(|m| two_d(&m.objectives))
        .map(|(x, y)| (x, y * y_scale));
    if let Some(p) = balanced {
        ch.draw_series(std::iter::once(Circle::new(p, 8, INK.stroke_width(2))))?;
    }
    Ok(())
}
