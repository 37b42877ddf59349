//! The run's pictures: the learning curve (learning_curve.png) and, on the maze, the visit
//! heatmap with the walls (maze_visits.png, as in the paper's Figure 1); and the font every
//! picture of the project's draws with.

use super::metrics::MetricsRow;
use crate::env::CellVisits;
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// DejaVu Sans, unpacked by launch_scripts/setup.sh, so the plots need no system font.
static FONT: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/.deps/fonts/DejaVuSans.ttf"
));

/// Makes "sans-serif" the embedded font; call before drawing text.
pub fn register_font() {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("the embedded DejaVu Sans is not a valid font: rerun launch_scripts/setup.sh");
        }
    });
}

pub fn draw_error<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e:?}")
}

/// A chart on `area` of env steps 0..`max_step` against `lo..hi` (padded by 5%), captioned and
/// meshed as every curve over env steps of the project's.
pub fn steps_chart<'a, DB: DrawingBackend + 'a>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    max_step: f64,
    (lo, hi): (f64, f64),
    y_desc: &str,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>>
where
    DB::ErrorType: 'static,
{
    let pad = (hi - lo) * 0.05;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max_step, (lo - pad)..(hi + pad))
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc("env steps")
        .y_desc(y_desc)
        .x_label_formatter(&|x| short_number(*x))
        .y_label_formatter(&|y| short_number(*y))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(draw_error)?;
    Ok(chart)
}

/// An axis label as people write it: 20k rather than 20000.0, 1.5M, 0.25.
fn short_number(v: f64) -> String {
    let trim = |text: String| {
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        }
    };
    match v.abs() {
        a if a >= 1e6 => format!("{}M", trim(format!("{:.2}", v / 1e6))),
        a if a >= 1e4 => format!("{}k", trim(format!("{:.1}", v / 1e3))),
        _ => trim(format!("{v:.2}")),
    }
}

/// The series' legend at `position`, as every plot of the project's draws it.
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(draw_error)
}

/// Evaluation and training returns over env steps.
pub fn learning_curve(path: &Path, task: &str, rows: &[MetricsRow]) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error)?;
    let max_step = rows.last().map(|r| r.env_steps).unwrap_or(1).max(1) as f64;
    let returns = rows
        .iter()
        .flat_map(|r| [Some(r.eval_return), r.train_return])
        .flatten();
    let range = returns.fold((0.0f64, 1.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let caption = format!("{task}: return over env steps");
    let mut chart = steps_chart(&root, &caption, max_step, range, "return")?;
    let eval: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.env_steps as f64, r.eval_return))
        .collect();
    chart
        .draw_series(LineSeries::new(eval, BLUE.stroke_width(2)))
        .map_err(draw_error)?
        .label("evaluation (deterministic)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    let train: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| r.train_return.map(|t| (r.env_steps as f64, t)))
        .collect();
    chart
        .draw_series(LineSeries::new(train, RED.mix(0.6)))
        .map_err(draw_error)?
        .label("last training episode")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.mix(0.6)));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(draw_error)?;
    Ok(())
}

/// Training episodes' returns at the env step each ended (several envs' episodes interleaved
/// in the order they ended), with their running mean over `window` episodes: a learning curve
/// from what a learner recorded.
pub fn episode_returns(
    path: &Path,
    title: &str,
    points: &[(f64, f64)],
    window: usize,
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error)?;
    let max_step = points.last().map_or(1.0, |p| p.0).max(1.0);
    let range = points
        .iter()
        .fold((0.0f64, 1.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let mut chart = steps_chart(&root, title, max_step, range, "episode return")?;
    chart
        .draw_series(
            points
                .iter()
                .map(|&p| Circle::new(p, 2, RED.mix(0.4).filled())),
        )
        .map_err(draw_error)?
        .label("training episode")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, RED.mix(0.4).filled()));
    let mean: Vec<(f64, f64)> = (0..points.len())
        .map(|i| {
            let from = (i + 1).saturating_sub(window);
            (
                points[i].0,
                points[from..=i].iter().map(|p| p.1).sum::<f64>() / (i + 1 - from) as f64,
            )
        })
        .collect();
    chart
        .draw_series(LineSeries::new(mean, BLUE.stroke_width(2)))
        .map_err(draw_error)?
        .label(format!("mean of the last {window}"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present().map_err(draw_error)?;
    Ok(())
}

/// Visits per 1 x 1 cell on a log colour scale, walls in black.
pub fn maze_heatmap(path: &Path, title: &str, visits: &CellVisits) -> Result<()> {
    register_font();
    let side = crate::env::maze::SIZE as usize;
    let root = BitMapBackend::new(path, (640, 680)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{title}: {} cells visited", visits.distinct_cells()),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0..side, 0..side)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(draw_error)?;
    let max = visits.counts().iter().copied().max().unwrap_or(1).max(1) as f64;
    let cells = visits.counts().iter().enumerate().map(|(i, &n)| {
        let (x, y) = (i % side, i / side);
        let colour = if crate::env::maze::is_wall(x as f64 + 0.5, y as f64 + 0.5) {
            BLACK.to_rgba()
        } else if n == 0 {
            WHITE.to_rgba()
        } else {
            // log scale: one visit is pale, the most visited cell is dark.
            let level = (n as f64).ln_1p() / max.ln_1p();
            ViridisRGB::get_color(1.0 - level).to_rgba()
        };
        Rectangle::new([(x, y), (x + 1, y + 1)], colour.filled())
    });
    chart.draw_series(cells).map_err(draw_error)?;
    root.present().map_err(draw_error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::short_number;

    #[test]
    fn axis_labels_are_short() {
        let labels: Vec<String> = [0.0, 0.25, -12.5, 1800.0, 20_000.0, 25_500.0, 1_500_000.0]
            .into_iter()
            .map(short_number)
            .collect();
        assert_eq!(
            labels,
            ["0", "0.25", "-12.5", "1800", "20k", "25.5k", "1.5M"]
        );
    }
}
