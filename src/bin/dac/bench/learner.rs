//! `dac bench learner`: milliseconds per DAC update (batch 256, 256-256 networks, HalfCheetah
//! sizes, fixed and adaptive alpha) at 1 and 2 threads on the native backend, next to the
//! candle backend, tests/python/dac_reference.py (eager PyTorch, float32) and
//! tests/python/dac_jax.py (jax.jit) doing the same update in the same run; with the update's
//! matrix-product FLOPs and the fraction of this machine's GEMM peak (measured first, same
//! kernels) that the native update reaches, and of the best peak with NumPy's OpenBLAS and
//! PyTorch's kernels measured alike (tests/python/gemm_rate.py) among them.
//!
//! Each round times a few native updates, then a few candle ones, then a few PyTorch and a few
//! JAX ones (helper processes kept alive between rounds), so machine noise hits all sides; figures are
//! medians over rounds, and ratios the medians of per-round ratios. Time is wall-clock, since
//! every side may use two threads.

use super::flops::{GemmPeak, gemm_peak, update_flops};
use super::python_helper::{PythonHelper, has_module};
use super::timing::{Side, median, ms_per_call};
use anyhow::{Context, Result};
use dac::algorithm::{Alpha, Backend, Batch, Dac, DacConfig, take_busy_times};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// HalfCheetah-v5's observation and action sizes.
pub const OBS_SIZE: usize = 17;
pub const ACTION_SIZE: usize = 6;

#[derive(Debug, Clone)]
pub struct Options {
    pub rounds: usize,
    pub updates_per_round: usize,
    pub threads: Vec<usize>,
    /// Leave out the Python peers, PyTorch and JAX (no Python needed).
    pub skip_peers: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub rounds: usize,
    pub updates_per_round: usize,
    pub gemm_peak: Vec<GemmPeak>,
    /// The same measurement with the Python peers' BLAS libraries (absent with --skip-peers).
    pub blas_peaks: Vec<BlasPeak>,
    pub figures: Vec<Figures>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BlasPeak {
    #[serde(default)]
    pub threads: usize,
    pub library: String,
    pub size: usize,
    pub gflops: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Figures {
    pub alpha: String,
    pub threads: usize,
    /// The native backend's.
    pub ms_per_update: f64,
    /// The fraction of the native updates' wall time each thread of the pool spent inside
    /// the update's passes (the rest is waiting, or rayon handing work over): how evenly the
    /// parallel schedule loads the threads.
    pub busy_fraction: Vec<f64>,
    pub updates_per_s: f64,
    /// Matrix-product FLOPs of one update, the rate the native update ran them at, and that
    /// rate over the GEMM peak at the same thread count.
    pub gflop_per_update: f64,
    pub gflops: f64,
    pub fraction_of_gemm_peak: f64,
    /// That rate over the best peak of the gemm crate's and the BLAS libraries'.
    pub fraction_of_best_peak: Option<f64>,
    pub candle_ms_per_update: f64,
    /// Candle time / native time (median over rounds).
    pub speedup_vs_candle: f64,
    pub pytorch_ms_per_update: Option<f64>,
    /// PyTorch time / our time (median over rounds): above 1 means faster than PyTorch.
    pub speedup_vs_pytorch: Option<f64>,
    /// The same for tests/python/dac_jax.py (jax.jit).
    pub jax_ms_per_update: Option<f64>,
    pub speedup_vs_jax: Option<f64>,
}

#[derive(Deserialize)]
struct PeerReply {
    ms_per_update: f64,
}

#[derive(Deserialize)]
struct BlasReply {
    peaks: Vec<BlasPeak>,
}

pub fn run(options: &Options) -> Result<Report> {
    let gemm_peak = options
        .threads
        .iter()
        .map(|&threads| gemm_peak(threads, options.rounds))
        .collect::<Result<Vec<_>>>()?;
    let blas_peaks = if options.skip_peers {
        Vec::new()
    } else {
        blas_peaks(&options.threads, options.rounds)?
    };
    let with_pytorch = !options.skip_peers && has_module("torch");
    if !options.skip_peers && !with_pytorch {
        eprintln!(
            "PyTorch is not installed (launch_scripts/setup.sh --with-torch adds it): no PyTorch figures"
        );
    }
    let mut figures = Vec::new();
    for alpha in [Alpha::Fixed(0.5), Alpha::Adaptive] {
        for (&threads, peak) in options.threads.iter().zip(&gemm_peak) {
            let mut f = measure(alpha, threads, peak.gflops, with_pytorch, options)?;
            f.fraction_of_best_peak = blas_peaks
                .iter()
                .filter(|p| p.threads == threads)
                .map(|p| p.gflops)
                .reduce(f64::max)
                .map(|blas| f.gflops / blas.max(peak.gflops));
            figures.push(f);
        }
    }
    Ok(Report {
        rounds: options.rounds,
        updates_per_round: options.updates_per_round,
        gemm_peak,
        blas_peaks,
        figures,
    })
}

/// tests/python/gemm_rate.py's peaks at each thread count.
fn blas_peaks(threads: &[usize], rounds: usize) -> Result<Vec<BlasPeak>> {
    let mut peaks = Vec::new();
    for &t in threads {
        let args = [
            "--threads".into(),
            t.to_string(),
            "--rounds".into(),
            rounds.min(5).to_string(),
        ];
        let mut helper = PythonHelper::start("gemm_rate.py", &args, "--skip-peers")?;
        peaks.extend(
            helper
                .round::<BlasReply>()?
                .peaks
                .into_iter()
                .map(|p| BlasPeak { threads: t, ..p }),
        );
    }
    Ok(peaks)
}

fn measure(
    alpha: Alpha,
    threads: usize,
    peak_gflops: f64,
    with_pytorch: bool,
    options: &Options,
) -> Result<Figures> {
    let config = DacConfig {
        alpha,
        ..DacConfig::default()
    };
    let batch = random_batch(config.batch_size, 0)?;
    let on = |backend| {
        let config = DacConfig {
            backend,
            ..config.clone()
        };
        Dac::new(config, OBS_SIZE, ACTION_SIZE, 0)
    };
    let (mut native, mut candle) = (on(Backend::Native)?, on(Backend::Candle)?);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let time_round = |dac: &mut Dac| ms_per_update(&pool, dac, &batch, options.updates_per_round);
    // Warm-up.
    time_round(&mut native)?;
    time_round(&mut candle)?;
    let busy_times = || pool.install(take_busy_times);
    let args = [
        "--threads",
        &threads.to_string(),
        "--alpha",
        &alpha.to_string(),
        "--updates",
        &options.updates_per_round.to_string(),
    ]
    .map(String::from);
    // The PyTorch reference first, then JAX; PyTorch only where it is installed.
    let mut peers = Vec::new();
    if !options.skip_peers {
        for (script, wanted) in [("dac_reference.py", with_pytorch), ("dac_jax.py", true)] {
            let helper = wanted
                .then(|| PythonHelper::start(script, &args, "--skip-peers"))
                .transpose()?;
            peers.push((helper, Side::default()));
        }
    }
    let (mut ours, mut candle_side) = (Vec::new(), Side::default());
    // Each thread's time inside the native update's passes, over the rounds.
    let mut busy = vec![Duration::ZERO; threads];
    for _ in 0..options.rounds {
        busy_times();
        let ms = time_round(&mut native)?;
        for (total, round) in busy.iter_mut().zip(busy_times()) {
            *total += round;
        }
        ours.push(ms);
        candle_side.record(time_round(&mut candle)?, ms);
        for (helper, side) in peers.iter_mut() {
            if let Some(helper) = helper {
                side.record(helper.round::<PeerReply>()?.ms_per_update, ms);
            }
        }
    }
    let native_s: f64 = ours.iter().sum::<f64>() * options.updates_per_round as f64 * 1e-3;
    let busy_fraction = busy.iter().map(|b| b.as_secs_f64() / native_s).collect();
    let ms = median(&mut ours).unwrap_or(f64::NAN);
    let flops = update_flops(&native.config, OBS_SIZE, ACTION_SIZE);
    let gflops = flops / (ms * 1e-3) / 1e9;
    let mut peer_figures = peers
        .into_iter()
        .map(|(helper, side)| helper.map(|_| side.figures()));
    let (pytorch, jax) = (peer_figures.next().flatten(), peer_figures.next().flatten());
    let candle = candle_side.figures();
    Ok(Figures {
        alpha: alpha.to_string(),
        threads,
        ms_per_update: ms,
        busy_fraction,
        updates_per_s: 1e3 / ms,
        gflop_per_update: flops / 1e9,
        gflops,
        fraction_of_gemm_peak: gflops / peak_gflops,
        fraction_of_best_peak: None,
        candle_ms_per_update: candle.0,
        speedup_vs_candle: candle.1,
        pytorch_ms_per_update: pytorch.map(|f| f.0),
        speedup_vs_pytorch: pytorch.map(|f| f.1),
        jax_ms_per_update: jax.map(|f| f.0),
        speedup_vs_jax: jax.map(|f| f.1),
    })
}

/// Milliseconds per update over `updates` updates of `dac` on `batch`, on `pool`'s threads.
pub fn ms_per_update(
    pool: &rayon::ThreadPool,
    dac: &mut Dac,
    batch: &Batch,
    updates: usize,
) -> Result<f64> {
    ms_per_call(pool, updates as u64, || {
        dac.update(batch)?;
        Ok(())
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
pub fn table(report: &Report) -> String {
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map(f).unwrap_or_else(|| "-".into());
    let mut out = String::new();
    for peak in &report.gemm_peak {
        out += &format!(
            "GEMM peak, {} thread(s): {:.1} GFLOP/s (float32 products of {n}x{n}x{n}, one per thread; the best of 128-1024)\n",
            peak.threads,
            peak.gflops,
            n = peak.size
        );
    }
    for peak in &report.blas_peaks {
        out += &format!(
            "  {}, {} thread(s): {:.1} GFLOP/s ({n}x{n}x{n})\n",
            peak.library,
            peak.threads,
            peak.gflops,
            n = peak.size
        );
    }
    out += &format!(
        "{:<9} {:>7} {:>10} {:>10} {:>11} {:>7} {:>7} {:>7} {:>7} {:>10} {:>10} {:>11} {:>10} {:>7} {:>7}\n",
        "alpha",
        "threads",
        "ms/update",
        "updates/s",
        "busy",
        "GFLOP",
        "GFLOP/s",
        "of peak",
        "of best",
        "candle ms",
        "vs candle",
        "pytorch ms",
        "vs pytorch",
        "jax ms",
        "vs jax"
    );
    for f in &report.figures {
        out += &format!(
            "{:<9} {:>7} {:>10.2} {:>10.1} {:>11} {:>7.3} {:>7.1} {:>6.0}% {:>7} {:>10.2} {:>9.2}x {:>11} {:>10} {:>7} {:>7}\n",
            f.alpha,
            f.threads,
            f.ms_per_update,
            f.updates_per_s,
            f.busy_fraction
                .iter()
                .map(|b| format!("{:.0}%", 100.0 * b))
                .collect::<Vec<_>>()
                .join("/"),
            f.gflop_per_update,
            f.gflops,
            100.0 * f.fraction_of_gemm_peak,
            opt(f.fraction_of_best_peak, &|v| format!("{:.0}%", 100.0 * v)),
            f.candle_ms_per_update,
            f.speedup_vs_candle,
            opt(f.pytorch_ms_per_update, &|v| format!("{v:.2}")),
            opt(f.speedup_vs_pytorch, &|v| format!("{v:.2}x")),
            opt(f.jax_ms_per_update, &|v| format!("{v:.2}")),
            opt(f.speedup_vs_jax, &|v| format!("{v:.2}x")),
        );
    }
    out
}
