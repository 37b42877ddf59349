//! The native update: every network runs forward once per input set, each loss's gradient in
//! the network outputs comes in closed form, and each network backpropagates only what its own
//! loss needs. Written out rather than left to a generic autograd, it is what makes the learner
//! faster than eager PyTorch on a CPU (docs/benchmarks.md, "Learner speed"); [`super::candle`]
//! computes the same update with candle's autograd.
//!
//! One update is three stages: every forward pass, every loss with its gradient in the network
//! outputs ([`objectives`], the math, to read beside candle's losses), every backward pass.
//! [`schedule`] says which passes run side by side; the math knows nothing of threads.

mod objectives;
mod schedule;

pub(super) use objectives::RowTerms;

pub use schedule::take_busy_times;

use super::adam::Adam;
use super::matrix::Matrix;
use super::nets::{Mlp, ema_update};
use super::policy::ActionSample;
use super::{Batch, DacConfig, MAX_GRADIENT, UpdateStats};
use rand_chacha::ChaCha8Rng;

/// Every network and the optimiser's state, as [`Mlp`]s and [`Matrix`]es: the form checkpoints
/// are written from and read into, whichever backend trains.
#[derive(Clone)]
pub(super) struct NativeNets {
    pub(super) policy: Mlp,
    pub(super) q1: Mlp,
    pub(super) q2: Mlp,
    pub(super) v: Mlp,
    pub(super) v_target: Mlp,
    /// Present when alpha's regime is diverse (0 < alpha < 1, or adaptive).
    pub(super) ratio: Option<Mlp>,
    /// Present for adaptive alpha.
    pub(super) alpha_net: Option<Mlp>,
    pub(super) adam: Adam,
}

/// The trained networks of a [`NativeNets`] (everything but the target V), in the one order
/// the optimiser's moments, the gradients and checkpoints follow: written once, for shared
/// (`trained_nets!(nets, as_ref)`) and for mutable borrows (`trained_nets!(nets, as_mut, mut)`;
/// its fields borrowed apart, so the optimiser and the target V stay usable beside it).
macro_rules! trained_nets {
    ($nets:expr, $as_ref:ident $(, $mut:tt)?) => {
        [
            &$($mut)? $nets.policy,
            &$($mut)? $nets.q1,
            &$($mut)? $nets.q2,
            &$($mut)? $nets.v,
        ]
        .into_iter()
        .chain($nets.ratio.$as_ref())
        .chain($nets.alpha_net.$as_ref())
    };
}

impl NativeNets {
    /// Networks initialised from `rng`, in a fixed order (the same seed gives the same weights
    /// whichever backend then trains them).
    pub(super) fn new(
        config: &DacConfig,
        obs_size: usize,
        action_size: usize,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let h = &config.hidden;
        let policy = Mlp::new("policy", &[obs_size], h, 2 * action_size, rng);
        let q1 = Mlp::new("q1", &[obs_size, action_size], h, 1, rng);
        let q2 = Mlp::new("q2", &[obs_size, action_size], h, 1, rng);
        let v = Mlp::new("v", &[obs_size], h, 1, rng);
        let mut v_target = Mlp::new("v_target", &[obs_size], h, 1, rng);
        // The authors start the target with one EMA step from V, not a hard copy.
        ema_update(&mut v_target, &v, config.tau);
        let ratio = config
            .alpha
            .uses_ratio()
            .then(|| Mlp::new("ratio", &[obs_size, action_size], h, 1, rng));
        let alpha_net = config
            .alpha
            .is_learned()
            .then(|| Mlp::new("alpha", &[obs_size], h, 1, rng));
        let mut nets = Self {
            policy,
            q1,
            q2,
            v,
            v_target,
            ratio,
            alpha_net,
            adam: Adam::new([], 0.0, config.adam_epsilon),
        };
        nets.adam = Adam::new(
            nets.trained_nets().iter().flat_map(|n| n.params()),
            config.learning_rate,
            config.adam_epsilon,
        );
        nets
    }

    /// The networks the optimiser steps, in its order.
    pub(super) fn trained_nets(&self) -> Vec<&Mlp> {
        trained_nets!(self, as_ref).collect()
    }

    /// Every network, the target V last.
    pub(super) fn all_nets(&self) -> Vec<&Mlp> {
        trained_nets!(self, as_ref)
            .chain([&self.v_target])
            .collect()
    }

    pub(super) fn all_nets_mut(&mut self) -> Vec<&mut Mlp> {
        trained_nets!(self, as_mut, mut)
            .chain([&mut self.v_target])
            .collect()
    }

    /// The trained networks' parameter names, in the optimiser's order.
    pub(super) fn trained_param_names(&self) -> Vec<String> {
        self.trained_nets()
            .iter()
            .flat_map(|n| n.param_names())
            .collect()
    }

    /// Steps every trained network with its gradients (in [`NativeNets::trained_nets`] order),
    /// then moves the target V towards V.
    pub(super) fn apply(&mut self, grads: &[Vec<Matrix>], tau: f64) {
        self.adam.step(
            trained_nets!(self, as_mut, mut).flat_map(|n| n.params_mut().iter_mut()),
            grads.iter().flatten(),
        );
        ema_update(&mut self.v_target, &self.v, tau);
    }

    /// The update's forward passes and objectives on `batch`, without a backward pass.
    pub(super) fn probe(&self, cfg: &DacConfig, batch: &Batch, eps: &Matrix) -> Probed {
        let passes = schedule::forward(self, batch, eps);
        let terms = objectives::evaluate(cfg, self, batch, &passes).terms;
        Probed {
            terms,
            v: passes.buffer.v.output.into_data(),
            sample: passes.actor.sample,
        }
    }

    /// Every loss of one update and every trained network's gradient of its own loss.
    pub(super) fn gradients(&self, cfg: &DacConfig, batch: &Batch, eps: &Matrix) -> Gradients {
        let passes = schedule::forward(self, batch, eps);
        let objectives = schedule::serial(|| objectives::evaluate(cfg, self, batch, &passes));
        let mut grads: Vec<Vec<Matrix>> =
            self.trained_nets().iter().map(|n| n.zero_grads()).collect();
        schedule::backward(self, cfg, eps, &passes, objectives.output_grads, &mut grads);
        Gradients {
            stats: objectives.stats,
            grads,
            bad_rows: objectives.bad_rows,
        }
    }
}

/// What a probe reads of one batch: the V target's terms, V(s), and the policy's sample.
pub(super) struct Probed {
    pub(super) terms: RowTerms,
    pub(super) v: Vec<f32>,
    pub(super) sample: ActionSample,
}

/// One update's losses and every trained network's gradients, in [`NativeNets::trained_nets`] order,
/// and the batch rows whose per-row values (targets, errors, log-probabilities) were not finite.
pub(super) struct Gradients {
    pub(super) stats: UpdateStats,
    pub(super) grads: Vec<Vec<Matrix>>,
    pub(super) bad_rows: Vec<usize>,
}

impl Gradients {
    /// Whether stepping with these gradients keeps every parameter and moment finite.
    pub(super) fn applicable(&self) -> bool {
        // `&` rather than `&&`: no branch per value, so the loop vectorises.
        let within = |m: &Matrix| {
            m.data()
                .iter()
                .fold(true, |ok, g| ok & (g.abs() <= MAX_GRADIENT))
        };
        self.bad_rows.is_empty()
            && self.stats.is_finite()
            && self.grads.iter().flatten().all(within)
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::bandit_batch;
    use super::super::{Alpha, Dac, PolicyQ};
    use super::*;
    use rand::SeedableRng;

    /// Passes run in parallel, but each network's gradient is computed by one thread in a fixed
    /// order: one thread or two give the same update, bit for bit.
    #[test]
    fn the_update_does_not_depend_on_the_thread_count() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let config = DacConfig {
                    alpha: Alpha::Adaptive,
                    hidden: vec![64, 64],
                    ..DacConfig::default()
                };
                let mut dac = Dac::new(config, 2, 1, 3).unwrap();
                let mut rng = ChaCha8Rng::seed_from_u64(4);
                let stats: Vec<UpdateStats> = (0..3)
                    .map(|_| dac.update(&bandit_batch(&mut rng, 256)).unwrap())
                    .collect();
                (stats, dac.named_params().unwrap())
            })
        };
        assert_eq!(run(1), run(2));
    }

    /// A batch with two action dimensions, half of it terminal, s' != s.
    fn mixed_batch() -> Batch {
        let b = bandit_batch(&mut ChaCha8Rng::seed_from_u64(2), 64);
        let actions = b
            .action
            .data()
            .iter()
            .flat_map(|&a| [a, -0.5 * a])
            .collect();
        let mut terminated = vec![0.0f32; 64];
        terminated[..32].fill(1.0);
        let next_obs = b.next_obs.data().iter().map(|&x| 0.5 * x + 0.1).collect();
        Batch::from_rows(
            b.obs.data().to_vec(),
            actions,
            b.reward.clone(),
            next_obs,
            terminated,
        )
        .unwrap()
    }

    /// The closed-form gradients against central differences of the one loss that should
    /// train each network (every other loss must leave it alone).
    #[test]
    fn every_network_gets_the_gradient_of_its_own_loss() {
        for alpha in [
            Alpha::Fixed(0.5),
            Alpha::Adaptive,
            Alpha::Fixed(1.0),
            Alpha::Fixed(0.0),
        ] {
            for policy_q in [PolicyQ::Min, PolicyQ::Q1] {
                let config = DacConfig {
                    alpha,
                    policy_q,
                    hidden: vec![16, 16],
                    reward_scale: 3.0,
                    ..DacConfig::default()
                };
                let mut nets = NativeNets::new(&config, 2, 2, &mut ChaCha8Rng::seed_from_u64(8));
                let batch = mixed_batch();
                let eps = Matrix::from_vec(
                    64,
                    2,
                    (0..128)
                        .map(|i| ((i * 37 % 17) as f32 - 8.0) / 5.0)
                        .collect(),
                );
                let analytic = nets.gradients(&config, &batch, &eps).grads;
                let losses: [fn(&UpdateStats) -> f64; 6] = [
                    |s| s.policy_loss,
                    |s| s.q1_loss,
                    |s| s.q2_loss,
                    |s| s.v_loss,
                    |s| s.ratio_loss,
                    |s| s.alpha_loss,
                ];
                let trained = nets.trained_nets().len();
                for (net, loss_of) in losses.into_iter().enumerate().take(trained) {
                    let names = nets.trained_nets()[net].param_names();
                    for (p, name) in names.iter().enumerate() {
                        let count = analytic[net][p].data().len();
                        for index in [0, count / 2, count - 1] {
                            let h = 2e-4f32;
                            let mut at = |delta: f32| {
                                nets.all_nets_mut()[net].params_mut()[p].data_mut()[index] += delta;
                                loss_of(&nets.gradients(&config, &batch, &eps).stats)
                            };
                            let up = at(h);
                            let down = at(-2.0 * h);
                            at(h);
                            let numeric = (up - down) / (2.0 * f64::from(h));
                            let got = f64::from(analytic[net][p].data()[index]);
                            let tolerance = 2e-3 + 3e-2 * numeric.abs().max(got.abs());
                            assert!(
                                (numeric - got).abs() < tolerance,
                                "{alpha:?} {policy_q:?} {name}[{index}]: numeric {numeric} vs analytic {got}"
                            );
                        }
                    }
                }
            }
        }
    }
}

/// A benchmark, not a test (run it with `cargo test --lib update_check_cost -- --ignored
/// --nocapture`; the dev profile is optimised): the finiteness check before every update against
/// the update itself, medians side by side, on a Hopper-sized learner (17 / 6, hidden 256x256,
/// batch 256).
#[cfg(test)]
mod update_check_cost {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    #[ignore]
    fn update_check_cost() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (rows, obs, act) = (256, 17, 6);
        let mut values =
            |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let batch = Batch::from_rows(
            values(rows * obs),
            values(rows * act),
            values(rows),
            values(rows * obs),
            vec![0.0; rows],
        )
        .unwrap();
        let config = DacConfig::default();
        let mut nets = NativeNets::new(&config, obs, act, &mut ChaCha8Rng::seed_from_u64(3));
        let eps = Matrix::from_vec(rows, act, values(rows * act));
        let (mut update_s, mut check_s) = (Vec::new(), Vec::new());
        for _ in 0..15 {
            let started = std::time::Instant::now();
            for _ in 0..20 {
                let gradients = nets.gradients(&config, &batch, &eps);
                nets.apply(&gradients.grads, config.tau);
            }
            update_s.push(started.elapsed().as_secs_f64() / 20.0);
            let gradients = nets.gradients(&config, &batch, &eps);
            let started = std::time::Instant::now();
            for _ in 0..2000 {
                assert!(std::hint::black_box(&gradients).applicable());
            }
            check_s.push(started.elapsed().as_secs_f64() / 2000.0);
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (update, check) = (median(update_s), median(check_s));
        let values: usize = nets
            .gradients(&config, &batch, &eps)
            .grads
            .iter()
            .flatten()
            .map(|m| m.data().len())
            .sum();
        println!(
            "update {:.1} us, its check {:.2} us ({:.2}% of the update; {values} gradient values scanned)",
            update * 1e6,
            check * 1e6,
            100.0 * check / update
        );
    }
}
