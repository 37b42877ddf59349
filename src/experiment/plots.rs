//! The experiment's curves as the paper draws them: one panel per task, for each variant its
//! mean over seeds as a line with a one-standard-deviation band.

use super::summary::{Curve, Point, Spread};
use crate::train::plots::{draw_error, draw_legend, register_font, steps_chart};
use anyhow::Result;
use plotters::prelude::*;
use std::path::Path;

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// `value` of every curve's points over env steps, one panel per task that has it.
pub fn curves(
    path: &Path,
    curves: &[Curve],
    y_label: &str,
    value: impl Fn(&Point) -> Option<Spread>,
) -> Result<()> {
    register_font();
    let mut tasks: Vec<&str> = curves
        .iter()
        .filter(|c| c.points.iter().any(|p| value(p).is_some()))
        .map(|c| c.task.as_str())
        .collect();
    tasks.dedup();
    let mut variants: Vec<&str> = curves.iter().map(|c| c.variant.as_str()).collect();
    variants.sort_unstable();
    variants.dedup();
    let root = BitMapBackend::new(path, (560 * tasks.len() as u32, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error)?;
    for (panel, task) in root.split_evenly((1, tasks.len())).iter().zip(&tasks) {
        let mine: Vec<(&Curve, Vec<(f64, Spread)>)> = curves
            .iter()
            .filter(|c| c.task == *task)
            .map(|c| {
                let points = c
                    .points
                    .iter()
                    .filter_map(|p| value(p).map(|v| (p.env_steps as f64, v)))
                    .collect();
                (c, points)
            })
            .collect();
        let all = mine.iter().flat_map(|(_, points)| points);
        let max_step = all.clone().map(|p| p.0).fold(1.0, f64::max);
        let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, s)| {
            (lo.min(s.mean - s.std), hi.max(s.mean + s.std))
        });
        let range = if lo.is_finite() {
            (lo, hi.max(lo + 1.0))
        } else {
            (0.0, 1.0)
        };
        let mut chart = steps_chart(panel, task, max_step, range, y_label)?;
        for (curve, points) in mine.iter().filter(|(_, points)| !points.is_empty()) {
            let index = variants
                .iter()
                .position(|v| *v == curve.variant)
                .unwrap_or(0);
            let colour = PALETTE[index % PALETTE.len()];
            let band: Vec<(f64, f64)> = points
                .iter()
                .map(|(x, s)| (*x, s.mean + s.std))
                .chain(points.iter().rev().map(|(x, s)| (*x, s.mean - s.std)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    colour.mix(0.2).filled(),
                )))
                .map_err(draw_error)?;
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|(x, s)| (*x, s.mean)),
                    colour.stroke_width(2),
                ))
                .map_err(draw_error)?
                .label(format!(
                    "{} ({} seed{})",
                    curve.variant,
                    curve.seeds,
                    if curve.seeds == 1 { "" } else { "s" }
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    root.present().map_err(draw_error)?;
    Ok(())
}
