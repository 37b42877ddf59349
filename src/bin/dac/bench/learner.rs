//! `dac bench learner`: milliseconds per DAC update (batch 256, 256-256 networks, HalfCheetah
//! sizes, fixed and adaptive alpha) at 1 and 2 threads, next to tests/python/dac_reference.py
//! (eager PyTorch, float32) doing the same update in the same run.
//!
//! Each round times a few Rust updates and then a few PyTorch updates (a helper process kept
//! alive between rounds), so machine noise hits both; figures are medians over rounds, and the
//! ratio is the median of per-round ratios. Time is wall-clock, since both sides may use two
//! threads.

use super::python_helper::PythonHelper;
use super::timing::median;
use anyhow::{Context, Result};
use dac::dac::{Alpha, Batch, Dac, DacConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// HalfCheetah-v5's observation and action sizes.
pub const OBS_SIZE: usize = 17;
pub const ACTION_SIZE: usize = 6;

#[derive(Debug, Clone)]
pub struct Options {
    pub rounds: usize,
    pub updates_per_round: usize,
    pub threads: Vec<usize>,
    /// Leave out the PyTorch reference (no Python needed).
    pub skip_pytorch: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Figures {
    pub alpha: String,
    pub threads: usize,
    pub ms_per_update: f64,
    pub updates_per_s: f64,
    pub pytorch_ms_per_update: Option<f64>,
    /// PyTorch time / our time (median over rounds): above 1 means faster than PyTorch.
    pub speedup_vs_pytorch: Option<f64>,
}

#[derive(Deserialize)]
struct TorchReply {
    ms_per_update: f64,
}

pub fn run(options: &Options) -> Result<Vec<Figures>> {
    let mut figures = Vec::new();
    for alpha in [Alpha::Fixed(0.5), Alpha::Adaptive] {
        for &threads in &options.threads {
            figures.push(measure(alpha, threads, options)?);
        }
    }
    Ok(figures)
}

fn measure(alpha: Alpha, threads: usize, options: &Options) -> Result<Figures> {
    let config = DacConfig {
        alpha,
        ..DacConfig::default()
    };
    let batch = random_batch(config.batch_size, 0)?;
    let mut dac = Dac::new(config, OBS_SIZE, ACTION_SIZE, 0)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let mut time_round = || -> Result<f64> {
        pool.install(|| {
            let start = Instant::now();
            for _ in 0..options.updates_per_round {
                dac.update(&batch)?;
            }
            Ok(start.elapsed().as_secs_f64() * 1e3 / options.updates_per_round as f64)
        })
    };
    time_round()?; // warm-up
    let mut torch = if options.skip_pytorch {
        None
    } else {
        let args = [
            "--threads",
            &threads.to_string(),
            "--alpha",
            &alpha.to_string(),
            "--updates",
            &options.updates_per_round.to_string(),
        ]
        .map(String::from);
        Some(PythonHelper::start(
            "dac_reference.py",
            &args,
            "--skip-pytorch",
        )?)
    };
    let (mut ours, mut theirs, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..options.rounds {
        let ms = time_round()?;
        ours.push(ms);
        if let Some(torch) = torch.as_mut() {
            let torch_ms = torch.round::<TorchReply>()?.ms_per_update;
            theirs.push(torch_ms);
            ratios.push(torch_ms / ms);
        }
    }
    let ms = median(&mut ours).unwrap_or(f64::NAN);
    Ok(Figures {
        alpha: alpha.to_string(),
        threads,
        ms_per_update: ms,
        updates_per_s: 1e3 / ms,
        pytorch_ms_per_update: median(&mut theirs),
        speedup_vs_pytorch: median(&mut ratios),
    })
}

/// A batch shaped like HalfCheetah's: standard-normal states and rewards, uniform actions (the
/// first two saturated at +1 and -1, as stored actions can be), one in ten terminal.
pub fn random_batch(rows: usize, seed: u64) -> Result<Batch> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal =
        |n: usize| -> Vec<f32> { (0..n).map(|_| rng.sample(StandardNormal)).collect() };
    let (obs, next_obs, rewards) = (
        normal(rows * OBS_SIZE),
        normal(rows * OBS_SIZE),
        normal(rows),
    );
    let mut actions: Vec<f32> = (0..rows * ACTION_SIZE)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    actions[..2].copy_from_slice(&[1.0, -1.0]);
    let terminated = (0..rows).map(|_| f32::from(rng.random_bool(0.1))).collect();
    Batch::from_rows(obs, actions, rewards, next_obs, terminated)
}

/// The human-readable table.
pub fn table(figures: &[Figures]) -> String {
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map(f).unwrap_or_else(|| "-".into());
    let mut out = format!(
        "{:<9} {:>7} {:>10} {:>10} {:>11} {:>10}\n",
        "alpha", "threads", "ms/update", "updates/s", "pytorch ms", "vs pytorch"
    );
    for f in figures {
        out += &format!(
            "{:<9} {:>7} {:>10.2} {:>10.1} {:>11} {:>10}\n",
            f.alpha,
            f.threads,
            f.ms_per_update,
            f.updates_per_s,
            opt(f.pytorch_ms_per_update, &|v| format!("{v:.2}")),
            opt(f.speedup_vs_pytorch, &|v| format!("{v:.2}x")),
        );
    }
    out
}
