//! How far an update is from the hardware's limit: the matrix products' FLOPs in one update,
//! and this machine's GEMM peak measured with the same kernels (gemm, float32).

use super::timing::median;
use anyhow::{Context, Result};
use dac::algorithm::DacConfig;
use dac::algorithm::matrix::{Matrix, matmul_into};
use serde::Serialize;
use std::time::Instant;

/// Matrix-product FLOPs (2 m n k per product) of one update as the native backend computes it:
/// every forward pass, the parameter gradients of each network's own loss, and the gradients
/// in the policy's actions that its loss reads through Q and R. The elementwise work (ReLU,
/// the losses, Adam) is left out: it is O(parameters + batch), the products O(batch x
/// parameters).
pub fn update_flops(config: &DacConfig, obs: usize, act: usize) -> f64 {
    let b = config.batch_size as f64;
    let net = |inputs: &[usize], output: usize| Net {
        inputs: inputs.to_vec(),
        widths: config.hidden.iter().copied().chain([output]).collect(),
    };
    let (policy, q, v) = (net(&[obs], 2 * act), net(&[obs, act], 1), net(&[obs], 1));
    let trained = |n: &Net| n.forward() + n.parameter_grads() + n.hidden_grads();
    let read_for_policy = |n: &Net| n.forward() + n.hidden_grads() + n.action_grad();
    // pi; Q1 and Q2 on a_D (trained) and on a_pi (read); V(s) trained and Vbar(s') forward.
    let mut per_row = trained(&policy) + 2.0 * (trained(&q) + read_for_policy(&q));
    per_row += trained(&v) + v.forward();
    if config.alpha.uses_ratio() {
        // R on a_D and a_pi, both trained, and read on a_pi (one forward pass serves both).
        per_row += trained(&q) + read_for_policy(&q) + q.parameter_grads() + q.hidden_grads();
    }
    if config.alpha.is_learned() {
        per_row += trained(&v);
    }
    b * per_row
}

/// A network's layer sizes, for counting; the counts are per batch row.
struct Net {
    inputs: Vec<usize>,
    widths: Vec<usize>,
}

impl Net {
    fn forward(&self) -> f64 {
        let first: usize = self.inputs.iter().map(|&n| n * self.widths[0]).sum();
        let rest: usize = self.widths.windows(2).map(|w| w[0] * w[1]).sum();
        2.0 * (first + rest) as f64
    }

    /// dL/dW for every layer: one product the size of the forward one per layer.
    fn parameter_grads(&self) -> f64 {
        self.forward()
    }

    /// dL/d hidden through every layer but the first.
    fn hidden_grads(&self) -> f64 {
        2.0 * self.widths.windows(2).map(|w| w[0] * w[1]).sum::<usize>() as f64
    }

    /// dL/d action through the first layer (the last input is the action).
    fn action_grad(&self) -> f64 {
        2.0 * (self.inputs.last().copied().unwrap_or(0) * self.widths[0]) as f64
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct GemmPeak {
    pub threads: usize,
    /// m = n = k of the products that ran fastest.
    pub size: usize,
    pub gflops: f64,
}

/// The sizes tried for the peak (which one is fastest varies from run to run).
const PEAK_SIZES: [usize; 4] = [128, 256, 512, 1024];

/// The best GFLOP/s of `threads` float32 products at once, one per thread, through the
/// update's own entry point into gemm, over square sizes 128-1024: the rate `threads` cores
/// sustain on these kernels (each size's median over `rounds`).
pub fn gemm_peak(threads: usize, rounds: usize) -> Result<GemmPeak> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let mut best = GemmPeak {
        threads,
        size: 0,
        gflops: 0.0,
    };
    for size in PEAK_SIZES {
        let gflops = products_rate(&pool, threads, size, rounds);
        if gflops > best.gflops {
            (best.size, best.gflops) = (size, gflops);
        }
    }
    Ok(best)
}

/// Median GFLOP/s of `threads` concurrent size^3 products on `pool`.
fn products_rate(pool: &rayon::ThreadPool, threads: usize, size: usize, rounds: usize) -> f64 {
    let a = Matrix::from_vec(
        size,
        size,
        (0..size * size).map(|i| (i % 7) as f32 * 0.1).collect(),
    );
    let mut outs: Vec<Matrix> = (0..threads).map(|_| Matrix::zeros(size, size)).collect();
    // About 0.1 GFLOP or more per thread and round.
    let products = (100_000_000 / (2 * size.pow(3))).max(1);
    let mut round = || -> f64 {
        let start = Instant::now();
        pool.scope(|scope| {
            for out in outs.iter_mut() {
                let a = &a;
                scope.spawn(move |_| {
                    for _ in 0..products {
                        matmul_into(out, a.view(), a.view(), false);
                    }
                });
            }
        });
        let flops = (threads * products) as f64 * 2.0 * (size as f64).powi(3);
        flops / start.elapsed().as_secs_f64() / 1e9
    };
    round(); // warm-up
    let mut rates: Vec<f64> = (0..rounds).map(|_| round()).collect();
    median(&mut rates).unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dac::algorithm::Alpha;

    /// Counted by hand for one hidden layer: obs 3, act 2, width 4, batch 1, alpha 1 (no R).
    #[test]
    fn the_flop_count_of_a_tiny_sac_update() {
        let config = DacConfig {
            alpha: Alpha::SAC,
            hidden: vec![4],
            batch_size: 1,
            ..DacConfig::default()
        };
        // Per pass, 2 x (sum of in * out): pi 3*4 + 4*4 = 28; Q 3*4 + 2*4 + 4*1 = 24;
        // V 3*4 + 4*1 = 16. Trained: forward + parameter grads + hidden (layers >= 1).
        let pi = 2.0 * (28.0 + 28.0 + 16.0);
        let q_trained = 2.0 * (24.0 + 24.0 + 4.0);
        let q_read = 2.0 * (24.0 + 4.0 + 8.0);
        let v = 2.0 * (16.0 + 16.0 + 4.0) + 2.0 * 16.0;
        assert_eq!(
            update_flops(&config, 3, 2),
            pi + 2.0 * (q_trained + q_read) + v
        );
    }
}
