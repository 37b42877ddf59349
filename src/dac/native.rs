//! The native update: every network runs forward once per input set, each loss's gradient in
//! the network outputs comes in closed form ([`losses`](super::losses), [`policy`](super::policy)),
//! and each network backpropagates only what its own loss needs. Written out rather than left to
//! a generic autograd, it is what makes the learner faster than eager PyTorch on a CPU (docs/benchmarks.md,
//! "Learner speed"); [`super::candle`] computes the same update with candle's autograd.

use super::adam::Adam;
use super::losses::{RATIO_EPS, half_mse, mean, ratio_loss, sigmoid};
use super::matrix::Matrix;
use super::nets::{self, Mlp, ema_update};
use super::policy::{self, Gaussian};
use super::{Alpha, Batch, DacConfig, MAX_GRADIENT, PolicyQ, UpdateStats};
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
    /// Present for 0 < alpha < 1 and for adaptive alpha.
    pub(super) ratio: Option<Mlp>,
    pub(super) alpha_net: Option<Mlp>,
    pub(super) adam: Adam,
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
        let alpha_net =
            (config.alpha == Alpha::Adaptive).then(|| Mlp::new("alpha", &[obs_size], h, 1, rng));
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

    /// The networks the optimiser steps (everything but the target V), in the one order the
    /// optimiser's moments and checkpoints follow.
    pub(super) fn trained_nets(&self) -> Vec<&Mlp> {
        [&self.policy, &self.q1, &self.q2, &self.v]
            .into_iter()
            .chain(self.ratio.as_ref())
            .chain(self.alpha_net.as_ref())
            .collect()
    }

    /// Every network, the target V last.
    pub(super) fn all_nets(&self) -> Vec<&Mlp> {
        let mut nets = self.trained_nets();
        nets.push(&self.v_target);
        nets
    }

    pub(super) fn all_nets_mut(&mut self) -> Vec<&mut Mlp> {
        let Self {
            policy,
            q1,
            q2,
            v,
            v_target,
            ratio,
            alpha_net,
            ..
        } = self;
        [policy, q1, q2, v]
            .into_iter()
            .chain(ratio.as_mut())
            .chain(alpha_net.as_mut())
            .chain([v_target])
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
        let Self {
            policy,
            q1,
            q2,
            v,
            ratio,
            alpha_net,
            adam,
            ..
        } = self;
        let trained = [policy, q1, q2, v]
            .into_iter()
            .chain(ratio.as_mut())
            .chain(alpha_net.as_mut());
        adam.step(
            trained.flat_map(|n| n.params_mut().iter_mut()),
            grads.iter().flatten(),
        );
        ema_update(&mut self.v_target, &self.v, tau);
    }

    /// Every loss of one update and every trained network's gradient of its own loss.
    ///
    /// Three stages: every forward pass (those on a_pi after the policy's, the others beside
    /// it); every loss with its gradient in the network outputs; every backward pass (the
    /// policy's after the gradients in a_pi it reads through Q and R, the others beside it).
    /// Passes run in parallel on rayon's pool; each writes only its own network's gradients, so
    /// the result does not depend on the thread count.
    pub(super) fn gradients(&self, cfg: &DacConfig, batch: &Batch, eps: &Matrix) -> Gradients {
        let rows = batch.len();
        let per_row = 1.0 / rows as f32;
        let action_dim = batch.action.cols() as f32;
        let (actor, buffer) = rayon::join(
            || self.actor_passes(batch, eps),
            || self.buffer_passes(batch),
        );
        let (log_pi, log_pi_d) = (&actor.sample.log_prob, &actor.log_pi_d);
        let (q1_pi, q2_pi) = (actor.q1.output.data(), actor.q2.output.data());
        let q_pi_min: Vec<f32> = q1_pi.iter().zip(q2_pi).map(|(a, b)| a.min(*b)).collect();

        // Q target (eq. 11 with reward scale 1/beta): y = scale r + (1 - d) gamma Vbar(s').
        let (scale, gamma) = (cfg.reward_scale as f32, cfg.gamma as f32);
        let y: Vec<f32> = (0..rows)
            .map(|i| {
                batch.reward[i] * scale + (1.0 - batch.terminated[i]) * buffer.v_next[i] * gamma
            })
            .collect();
        let (q1_loss, q1_grad) = half_mse(buffer.q1.output.data(), &y);
        let (q2_loss, q2_grad) = half_mse(buffer.q2.output.data(), &y);
        let mut stats = UpdateStats {
            q1_loss,
            q2_loss,
            policy_entropy: -mean(log_pi),
            ..UpdateStats::default()
        };

        // The policy loss's gradient in log pi, and in R's logit on a_pi (read, not trained).
        let mut policy_grad_log_pi = vec![0.0f32; rows];
        let mut policy_grad_r_logit = None;
        // The ratio loss's gradients in R's logits on a_pi and a_D, and the alpha loss's in z.
        let (mut ratio_grads, mut alpha_grad) = (None, None);
        let (v_target, policy_rows): (Vec<f32>, Vec<f32>) =
            match self.alpha_rows(cfg.alpha, buffer.alpha.as_ref(), rows) {
                // alpha = 1 (SAC with a V network): no ratio network, log R = 0.
                AlphaRows::One => {
                    policy_grad_log_pi.fill(per_row);
                    stats.alpha = 1.0;
                    (
                        (0..rows).map(|i| q_pi_min[i] - log_pi[i]).collect(),
                        log_pi.clone(),
                    )
                }
                // alpha = 0: no entropy terms.
                AlphaRows::Zero => (q_pi_min.clone(), vec![0.0; rows]),
                AlphaRows::Mixed(alpha) => {
                    let sigmoid_of = |pass: &Option<nets::Trace>| -> Vec<f32> {
                        pass.as_ref()
                            .expect("0 < alpha < 1 has a ratio network")
                            .output
                            .data()
                            .iter()
                            .map(|&z| sigmoid(z))
                            .collect()
                    };
                    let (r_pi, r_d) = (sigmoid_of(&actor.ratio), sigmoid_of(&buffer.ratio));
                    let log_r_pi: Vec<f32> = r_pi.iter().map(|&r| (r + RATIO_EPS).ln()).collect();
                    let log_r_d: Vec<f32> = r_d.iter().map(|&r| (r + RATIO_EPS).ln()).collect();

                    // V target (eq. 12): Q + alpha (log R - log alpha - log pi) on a_pi, plus
                    // (1 - alpha) (log R - log alpha - log pi) on a_D, the latter clipped to +-|A|.
                    let pi_term: Vec<f32> = (0..rows)
                        .map(|i| log_r_pi[i] - alpha[i].ln() - log_pi[i])
                        .collect();
                    let buffer_term: Vec<f32> = (0..rows)
                        .map(|i| {
                            (log_r_d[i] - alpha[i].ln() - log_pi_d[i])
                                .clamp(-action_dim, action_dim)
                        })
                        .collect();
                    let v_target = (0..rows)
                        .map(|i| {
                            q_pi_min[i] + alpha[i] * pi_term[i] + (1.0 - alpha[i]) * buffer_term[i]
                        })
                        .collect();

                    // Policy (eq. 17, minimised): -Q + alpha (log pi - log R) on a_pi.
                    let policy_rows = (0..rows)
                        .map(|i| alpha[i] * (log_pi[i] - log_r_pi[i]))
                        .collect();
                    for i in 0..rows {
                        policy_grad_log_pi[i] = alpha[i] * per_row;
                    }
                    policy_grad_r_logit = Some(column(
                        (0..rows)
                            .map(|i| {
                                -alpha[i]
                                    * per_row
                                    * (r_pi[i] * (1.0 - r_pi[i]) / (r_pi[i] + RATIO_EPS))
                            })
                            .collect(),
                    ));

                    // Ratio (eq. 18, minimised).
                    let (loss, grad_pi, grad_d) = ratio_loss(&r_pi, &r_d, &alpha);
                    ratio_grads = Some((column(grad_pi), column(grad_d)));
                    (stats.ratio_loss, stats.js_divergence) = (loss, -loss);

                    if let (Some(net), Some(pass)) = (&self.alpha_net, &buffer.alpha) {
                        let buffer_log_ratio: Vec<f32> =
                            (0..rows).map(|i| log_r_d[i] - log_pi_d[i]).collect();
                        let (loss, grad) = alpha_loss(
                            cfg,
                            action_dim,
                            net,
                            pass.output.data(),
                            &alpha,
                            &pi_term,
                            &buffer_log_ratio,
                        );
                        stats.alpha_loss = loss;
                        alpha_grad = Some(column(grad));
                    }
                    stats.alpha = mean(&alpha);
                    (v_target, policy_rows)
                }
            };

        // The policy loss reads Q on a_pi: the smaller of the two per row, or Q1 (`policy_q`).
        let (q_for_policy, reads_q1): (&[f32], Vec<bool>) = match cfg.policy_q {
            PolicyQ::Min => (&q_pi_min, (0..rows).map(|i| q1_pi[i] <= q2_pi[i]).collect()),
            PolicyQ::Q1 => (q1_pi, vec![true; rows]),
        };
        stats.policy_loss = mean(
            &(0..rows)
                .map(|i| policy_rows[i] - q_for_policy[i])
                .collect::<Vec<_>>(),
        );
        // dL_pi / dQ on a_pi is -1/B on the rows where that Q is the one read.
        let policy_grad_q = |q1: bool| -> Option<Matrix> {
            reads_q1.contains(&q1).then(|| {
                column(
                    reads_q1
                        .iter()
                        .map(|&r| if r == q1 { -per_row } else { 0.0 })
                        .collect(),
                )
            })
        };
        let (v_loss, v_grad) = half_mse(buffer.v.output.data(), &v_target);
        stats.v_loss = v_loss;
        let squared = |a: f32, b: f32| (a - b) * (a - b);
        let bad_rows = (0..rows)
            .filter(|&i| {
                let q = squared(buffer.q1.output.data()[i], y[i])
                    + squared(buffer.q2.output.data()[i], y[i]);
                let v = squared(buffer.v.output.data()[i], v_target[i]);
                !(q + v + policy_rows[i] - q_for_policy[i] + log_pi[i] + log_pi_d[i]).is_finite()
            })
            .collect();

        let mut grads: Vec<Vec<Matrix>> =
            self.trained_nets().iter().map(|n| n.zero_grads()).collect();
        let [policy_g, q1_g, q2_g, v_g, extra @ ..] = grads.as_mut_slice() else {
            unreachable!("four networks at least")
        };
        let mut extra = extra.iter_mut();
        let (ratio_g, alpha_g) = (extra.next(), extra.next());
        let action_grad = |net: &Mlp, pass: &nets::Trace, grad: Option<Matrix>| {
            grad.and_then(|g| net.backward(pass, g, None, Some(1)))
        };
        rayon::join(
            || {
                let ((via_q1, via_q2), via_r) = rayon::join(
                    || {
                        rayon::join(
                            || action_grad(&self.q1, &actor.q1, policy_grad_q(true)),
                            || action_grad(&self.q2, &actor.q2, policy_grad_q(false)),
                        )
                    },
                    || {
                        self.ratio
                            .as_ref()
                            .zip(actor.ratio.as_ref())
                            .and_then(|(net, pass)| action_grad(net, pass, policy_grad_r_logit))
                    },
                );
                let mut grad_action = Matrix::zeros(rows, batch.action.cols());
                for g in [via_q1, via_q2, via_r].iter().flatten() {
                    add_into(&mut grad_action, g);
                }
                let head_grad =
                    actor
                        .pi
                        .head_gradient(eps, &actor.sample, &grad_action, &policy_grad_log_pi);
                self.policy
                    .backward(&actor.policy, head_grad, Some(policy_g), None);
            },
            || {
                rayon::join(
                    || {
                        rayon::join(
                            || {
                                self.q1
                                    .backward(&buffer.q1, column(q1_grad), Some(q1_g), None)
                            },
                            || {
                                self.q2
                                    .backward(&buffer.q2, column(q2_grad), Some(q2_g), None)
                            },
                        )
                    },
                    || {
                        rayon::join(
                            || self.v.backward(&buffer.v, column(v_grad), Some(v_g), None),
                            || {
                                self.train_ratio(&actor, &buffer, ratio_grads, ratio_g);
                                self.train_alpha(cfg.alpha_l2 as f32, &buffer, alpha_grad, alpha_g)
                            },
                        )
                    },
                );
            },
        );
        Gradients {
            stats,
            grads,
            bad_rows,
        }
    }

    /// The forward passes that start from the policy: pi at s, its sample, and Q1, Q2 and R
    /// on (s, a_pi).
    fn actor_passes(&self, batch: &Batch, eps: &Matrix) -> ActorPasses {
        let s = &batch.obs;
        let policy = self.policy.forward(&[s]);
        let pi = Gaussian::from_head(&policy.output);
        let sample = pi.sample(eps);
        let log_pi_d = pi.buffer_log_prob(&batch.action_u, &batch.action_squash);
        let a_pi = &sample.action;
        let (q1, (q2, ratio)) = rayon::join(
            || self.q1.forward(&[s, a_pi]),
            || {
                rayon::join(
                    || self.q2.forward(&[s, a_pi]),
                    || self.ratio.as_ref().map(|r| r.forward(&[s, a_pi])),
                )
            },
        );
        ActorPasses {
            policy,
            pi,
            sample,
            log_pi_d,
            q1,
            q2,
            ratio,
        }
    }

    /// The forward passes on the batch alone: Q1, Q2 and R on (s, a_D), V(s), Vbar(s'), alpha(s).
    fn buffer_passes(&self, batch: &Batch) -> BufferPasses {
        let (s, a_d) = (&batch.obs, &batch.action);
        let ((q1, q2), ((v, v_next), (ratio, alpha))) = rayon::join(
            || rayon::join(|| self.q1.forward(&[s, a_d]), || self.q2.forward(&[s, a_d])),
            || {
                rayon::join(
                    || {
                        rayon::join(
                            || self.v.forward(&[s]),
                            || self.v_target.forward(&[&batch.next_obs]).output.into_data(),
                        )
                    },
                    || {
                        rayon::join(
                            || self.ratio.as_ref().map(|r| r.forward(&[s, a_d])),
                            || self.alpha_net.as_ref().map(|n| n.forward(&[s])),
                        )
                    },
                )
            },
        );
        BufferPasses {
            q1,
            q2,
            v,
            v_next,
            ratio,
            alpha,
        }
    }

    /// Backpropagates the ratio loss (both passes of R) into the ratio network's gradients.
    fn train_ratio(
        &self,
        actor: &ActorPasses,
        buffer: &BufferPasses,
        ratio_grads: Option<(Matrix, Matrix)>,
        ratio_g: Option<&mut Vec<Matrix>>,
    ) {
        if let (Some(net), Some((grad_pi, grad_d)), Some(g), Some(pi_pass), Some(d_pass)) = (
            &self.ratio,
            ratio_grads,
            ratio_g,
            &actor.ratio,
            &buffer.ratio,
        ) {
            net.backward(pi_pass, grad_pi, Some(g), None);
            net.backward(d_pass, grad_d, Some(g), None);
        }
    }

    /// Backpropagates the alpha loss into the alpha network's gradients, plus its L2 penalty's.
    fn train_alpha(
        &self,
        alpha_l2: f32,
        buffer: &BufferPasses,
        alpha_grad: Option<Matrix>,
        alpha_g: Option<&mut Vec<Matrix>>,
    ) {
        if let (Some(net), Some(grad), Some(g), Some(pass)) =
            (&self.alpha_net, alpha_grad, alpha_g, &buffer.alpha)
        {
            net.backward(pass, grad, Some(g), None);
            for (g, p) in g.iter_mut().zip(net.params()) {
                for (g, &p) in g.data_mut().iter_mut().zip(p.data()) {
                    *g += alpha_l2 * p;
                }
            }
        }
    }

    /// alpha per row: the fixed value, or alpha(s) = 0.49 sigmoid(z) + 0.5 from the alpha
    /// network's pass.
    fn alpha_rows(&self, alpha: Alpha, alpha_pass: Option<&nets::Trace>, rows: usize) -> AlphaRows {
        match (alpha, alpha_pass) {
            (Alpha::Fixed(a), _) if a >= 1.0 => AlphaRows::One,
            (Alpha::Fixed(a), _) if a <= 0.0 => AlphaRows::Zero,
            (Alpha::Fixed(a), _) => AlphaRows::Mixed(vec![a as f32; rows]),
            (Alpha::Adaptive, pass) => {
                let pass = pass.expect("an adaptive learner always runs its alpha network");
                AlphaRows::Mixed(
                    pass.output
                        .data()
                        .iter()
                        .map(|&z| 0.49 * sigmoid(z) + 0.5)
                        .collect(),
                )
            }
        }
    }
}

/// Alpha adaptation (paper section 5): minimise E[alpha (log R_pi - log alpha - log pi) +
/// (1 - alpha) clip(log R_D - log alpha - log pi_D, +-|A|) - alpha c] + L2/2 |theta|^2,
/// with c = -alpha_control |A|; only alpha carries gradient, log alpha included. Returns the
/// loss and its gradient in the alpha network's output z (alpha = 0.49 sigmoid(z) + 0.5);
/// the L2 term's gradient is added by the caller. `buffer_log_ratio` is log R_D - log pi_D.
fn alpha_loss(
    cfg: &DacConfig,
    action_dim: f32,
    net: &Mlp,
    logits: &[f32],
    alpha: &[f32],
    pi_term: &[f32],
    buffer_log_ratio: &[f32],
) -> (f64, Vec<f32>) {
    let target = (-cfg.alpha_control * f64::from(action_dim)) as f32;
    let per_row = 1.0 / alpha.len() as f32;
    let (mut rows, mut grad) = (
        Vec::with_capacity(alpha.len()),
        Vec::with_capacity(alpha.len()),
    );
    for i in 0..alpha.len() {
        let a = alpha[i];
        // pi_term was computed at this alpha: log R_pi - log alpha - log pi.
        let buffer = buffer_log_ratio[i] - a.ln();
        let clipped = buffer.clamp(-action_dim, action_dim);
        rows.push(a * pi_term[i] + (1.0 - a) * clipped - a * target);
        let d_clipped = if (-action_dim..=action_dim).contains(&buffer) {
            -1.0 / a
        } else {
            0.0
        };
        let d_alpha = pi_term[i] - 1.0 - clipped + (1.0 - a) * d_clipped - target;
        let sig = sigmoid(logits[i]);
        grad.push(d_alpha * 0.49 * sig * (1.0 - sig) * per_row);
    }
    let l2: f64 = net
        .params()
        .iter()
        .flat_map(|p| p.data())
        .map(|&p| f64::from(p * p))
        .sum();
    (mean(&rows) + cfg.alpha_l2 * l2 / 2.0, grad)
}

/// How alpha enters the losses; alpha = 0 and 1 are taken as limits.
enum AlphaRows {
    One,
    Zero,
    /// 0 < alpha < 1, per row.
    Mixed(Vec<f32>),
}

/// The forward passes that start from the policy's sample.
struct ActorPasses {
    policy: nets::Trace,
    pi: Gaussian,
    sample: policy::Sample,
    /// log pi(a_D|s), with pi held fixed.
    log_pi_d: Vec<f32>,
    q1: nets::Trace,
    q2: nets::Trace,
    ratio: Option<nets::Trace>,
}

/// The forward passes on the batch alone.
struct BufferPasses {
    q1: nets::Trace,
    q2: nets::Trace,
    v: nets::Trace,
    v_next: Vec<f32>,
    ratio: Option<nets::Trace>,
    alpha: Option<nets::Trace>,
}

/// A (B, 1) matrix of per-row values.
fn column(values: Vec<f32>) -> Matrix {
    Matrix::from_vec(values.len(), 1, values)
}

fn add_into(acc: &mut Matrix, x: &Matrix) {
    for (a, &x) in acc.data_mut().iter_mut().zip(x.data()) {
        *a += x;
    }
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
    use super::super::Dac;
    use super::super::tests::bandit_batch;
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
