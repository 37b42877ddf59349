//! `dac bench scaling`: how the native update's cost grows with the batch size (at width 256)
//! and with the hidden width (two layers, at batch 256), HalfCheetah sizes, alpha 0.5: time per
//! update next to its matrix-product FLOPs and the fraction of the GEMM peak (measured in the
//! same run) it reaches. A table, and with `--plot` a log-log picture of both sweeps beside the
//! line of time proportional to FLOPs through the batch-256, width-256 point.

use super::flops::{gemm_peak, update_flops};
use super::learner::{ACTION_SIZE, OBS_SIZE, ms_per_update, random_batch};
use super::timing::median;
use anyhow::{Context, Result};
use dac::algorithm::{Dac, DacConfig};
use dac::train::plots::{draw_error, draw_legend, register_font};
use plotters::prelude::*;
use serde::Serialize;
use std::path::Path;

pub const SIZES: [usize; 5] = [64, 128, 256, 512, 1024];
/// Where each sweep holds the other size.
const FIXED: usize = 256;

pub struct Options {
    pub rounds: usize,
    pub updates_per_round: usize,
    pub threads: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct Point {
    /// "batch" or "width".
    pub sweep: &'static str,
    pub batch_size: usize,
    pub width: usize,
    pub ms_per_update: f64,
    pub gflop_per_update: f64,
    pub gflops: f64,
    pub fraction_of_gemm_peak: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub threads: usize,
    pub gemm_peak_gflops: f64,
    pub points: Vec<Point>,
}

pub fn run(options: &Options) -> Result<Report> {
    let peak = gemm_peak(options.threads, options.rounds)?.gflops;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads)
        .build()
        .context("cannot start the thread pool")?;
    let sweeps = SIZES
        .iter()
        .map(|&b| ("batch", b, FIXED))
        .chain(SIZES.iter().map(|&w| ("width", FIXED, w)));
    let mut points = Vec::new();
    for (sweep, batch_size, width) in sweeps {
        let config = DacConfig {
            hidden: vec![width, width],
            batch_size,
            ..DacConfig::default()
        };
        let flops = update_flops(&config, OBS_SIZE, ACTION_SIZE);
        let batch = random_batch(batch_size, 0)?;
        let mut dac = Dac::new(config, OBS_SIZE, ACTION_SIZE, 0)?;
        let mut round = || ms_per_update(&pool, &mut dac, &batch, options.updates_per_round);
        round()?; // warm-up
        let mut times = (0..options.rounds)
            .map(|_| round())
            .collect::<Result<Vec<_>>>()?;
        let ms = median(&mut times).unwrap_or(f64::NAN);
        let gflops = flops / (ms * 1e-3) / 1e9;
        points.push(Point {
            sweep,
            batch_size,
            width,
            ms_per_update: ms,
            gflop_per_update: flops / 1e9,
            gflops,
            fraction_of_gemm_peak: gflops / peak,
        });
    }
    Ok(Report {
        threads: options.threads,
        gemm_peak_gflops: peak,
        points,
    })
}

pub fn table(report: &Report) -> String {
    let mut out = format!(
        "{} thread(s), GEMM peak {:.1} GFLOP/s\n{:<6} {:>6} {:>6} {:>10} {:>8} {:>8} {:>8}\n",
        report.threads,
        report.gemm_peak_gflops,
        "sweep",
        "batch",
        "width",
        "ms/update",
        "GFLOP",
        "GFLOP/s",
        "of peak"
    );
    for p in &report.points {
        out += &format!(
            "{:<6} {:>6} {:>6} {:>10.2} {:>8.3} {:>8.1} {:>7.0}%\n",
            p.sweep,
            p.batch_size,
            p.width,
            p.ms_per_update,
            p.gflop_per_update,
            p.gflops,
            100.0 * p.fraction_of_gemm_peak
        );
    }
    out
}

/// Two log-log panels, time per update against batch size and against width, each with the
/// line of time proportional to FLOPs through the batch-256, width-256 point.
pub fn plot(report: &Report, path: &Path) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1100, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error)?;
    let reference = report
        .points
        .iter()
        .find(|p| p.batch_size == FIXED && p.width == FIXED)
        .context("the sweeps meet at batch 256, width 256")?;
    let ms_per_gflop = reference.ms_per_update / reference.gflop_per_update;
    let (lo, hi) = report
        .points
        .iter()
        .flat_map(|p| [p.ms_per_update, p.gflop_per_update * ms_per_gflop])
        .fold((f64::MAX, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let panels = root.split_evenly((1, 2));
    for (panel, sweep) in panels.iter().zip(["batch", "width"]) {
        let points: Vec<&Point> = report.points.iter().filter(|p| p.sweep == sweep).collect();
        let x = |p: &Point| {
            (if sweep == "batch" {
                p.batch_size
            } else {
                p.width
            }) as f64
        };
        let title = match sweep {
            "batch" => format!("batch size (width {FIXED})"),
            _ => format!("hidden width, 2 layers (batch {FIXED})"),
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("ms per update vs {title}, {} thread(s)", report.threads),
                ("sans-serif", 17),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (48.0..1400.0)
                    .log_scale()
                    .with_key_points(SIZES.iter().map(|&s| s as f64).collect()),
                (lo * 0.7..hi * 1.4).log_scale(),
            )
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .x_desc(sweep)
            .y_desc("ms per update")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y}"))
            .light_line_style(TRANSPARENT)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(draw_error)?;
        let measured: Vec<(f64, f64)> = points.iter().map(|p| (x(p), p.ms_per_update)).collect();
        chart
            .draw_series(LineSeries::new(measured.clone(), BLUE.stroke_width(2)))
            .map_err(draw_error)?
            .label("measured")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        chart
            .draw_series(measured.iter().map(|&p| Circle::new(p, 3, BLUE.filled())))
            .map_err(draw_error)?;
        let proportional: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (x(p), p.gflop_per_update * ms_per_gflop))
            .collect();
        chart
            .draw_series(LineSeries::new(proportional, BLACK.mix(0.5)))
            .map_err(draw_error)?
            .label("proportional to FLOPs")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    root.present().map_err(draw_error)?;
    Ok(())
}
