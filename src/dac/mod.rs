//! Diversity Actor-Critic (Han & Sung, ICML 2021) in candle: the networks, their losses and
//! optimiser, acting, and checkpoints. It knows nothing of envs, ROS or recording: it takes
//! batches and observations and returns actions in [-1, 1] and statistics.

pub(crate) mod adam;
pub mod checkpoint;
pub mod config;
pub mod losses;
pub mod nets;
pub mod policy;

pub use config::{default_reward_scale, AdamEpsilon, Alpha, DacConfig, PolicyQ};

use adam::Adam;
use candle_core::{Device, Result, Tensor, Var};
use losses::half_mse;
use nets::{ema_update, Mlp, Params};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Keeps log R and log(1 - R) finite at R = 0 or 1.
const RATIO_EPS: f64 = 1e-20;

/// A minibatch of transitions, as tensors (float32).
pub struct Batch {
    pub obs: Tensor,
    pub action: Tensor,
    /// (B, 1)
    pub reward: Tensor,
    pub next_obs: Tensor,
    /// (B, 1): 1 where the transition terminated (no bootstrapping), else 0.
    pub terminated: Tensor,
    /// Pre-squash values of the stored actions and their squash corrections
    /// (see [`policy::pre_squash`]).
    pub action_u: Tensor,
    pub action_squash: Tensor,
}

impl Batch {
    /// Builds a batch from row-major columns; `actions` are in [-1, 1].
    pub fn from_rows(obs: Vec<f32>, actions: Vec<f32>, rewards: Vec<f32>, next_obs: Vec<f32>, terminated: Vec<f32>, device: &Device) -> Result<Self> {
        let b = rewards.len();
        let (obs_size, action_size) = (obs.len() / b.max(1), actions.len() / b.max(1));
        let (mut u, mut squash) = (Vec::with_capacity(actions.len()), Vec::with_capacity(b));
        for row in actions.chunks(action_size.max(1)) {
            let (row_u, row_squash) = policy::pre_squash(row);
            u.extend(row_u);
            squash.push(row_squash);
        }
        Ok(Self {
            obs: Tensor::from_vec(obs, (b, obs_size), device)?,
            action: Tensor::from_vec(actions, (b, action_size), device)?,
            reward: Tensor::from_vec(rewards, (b, 1), device)?,
            next_obs: Tensor::from_vec(next_obs, (b, obs_size), device)?,
            terminated: Tensor::from_vec(terminated, (b, 1), device)?,
            action_u: Tensor::from_vec(u, (b, action_size), device)?,
            action_squash: Tensor::from_vec(squash, (b, 1), device)?,
        })
    }
}

/// What one update measured (losses before the step).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    pub q1_loss: f64,
    pub q2_loss: f64,
    pub v_loss: f64,
    pub policy_loss: f64,
    pub ratio_loss: f64,
    pub alpha_loss: f64,
    /// Mean alpha over the batch.
    pub alpha: f64,
    /// The alpha-skew Jensen-Shannon divergence estimate between pi and the buffer (= -ratio loss).
    pub js_divergence: f64,
    /// -E[log pi(a|s)] over the batch.
    pub policy_entropy: f64,
}

/// The losses of one update (scalars) and what the statistics need.
struct Losses {
    q1: Tensor,
    q2: Tensor,
    v: Tensor,
    policy: Tensor,
    ratio: Tensor,
    alpha: Tensor,
    alpha_mean: f64,
    log_pi: Tensor,
}

impl Losses {
    fn total(&self) -> Result<Tensor> {
        [&self.q2, &self.v, &self.policy, &self.ratio, &self.alpha].into_iter().try_fold(self.q1.clone(), |acc, l| acc + l)
    }

    fn stats(&self) -> Result<UpdateStats> {
        Ok(UpdateStats {
            q1_loss: scalar(&self.q1)?,
            q2_loss: scalar(&self.q2)?,
            v_loss: scalar(&self.v)?,
            policy_loss: scalar(&self.policy)?,
            ratio_loss: scalar(&self.ratio)?,
            alpha_loss: scalar(&self.alpha)?,
            alpha: self.alpha_mean,
            js_divergence: -scalar(&self.ratio)?,
            policy_entropy: -scalar(&self.log_pi.mean_all()?)?,
        })
    }
}

/// The learner: every network, the optimiser state, and the noise generator.
pub struct Dac {
    pub config: DacConfig,
    obs_size: usize,
    action_size: usize,
    device: Device,
    policy: Mlp,
    q1: Mlp,
    q2: Mlp,
    v: Mlp,
    v_target: Mlp,
    /// Present for 0 < alpha < 1 and for adaptive alpha.
    ratio: Option<Mlp>,
    alpha_net: Option<Mlp>,
    adam: Adam,
    noise_rng: ChaCha8Rng,
}

/// How the alpha-weighted terms enter the losses; alpha = 0 and 1 are taken as limits.
enum AlphaTerms {
    /// alpha = 1: SAC with a V network; no ratio network, log R = 0.
    Sac,
    /// alpha = 0: no entropy terms.
    NoEntropy,
    /// 0 < alpha < 1 (per state with adaptation), with log alpha and log(1 - alpha).
    Mixed { alpha: Tensor },
}

impl Dac {
    /// Networks initialised from `seed`; noise drawn from a generator seeded from it too.
    pub fn new(config: DacConfig, obs_size: usize, action_size: usize, seed: u64) -> Result<Self> {
        config.validate().map_err(candle_core::Error::msg)?;
        let device = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let h = &config.hidden;
        let policy = Mlp::new("policy", &[obs_size], h, 2 * action_size, &mut rng, &device)?;
        let q1 = Mlp::new("q1", &[obs_size, action_size], h, 1, &mut rng, &device)?;
        let q2 = Mlp::new("q2", &[obs_size, action_size], h, 1, &mut rng, &device)?;
        let v = Mlp::new("v", &[obs_size], h, 1, &mut rng, &device)?;
        let v_target = Mlp::new("v_target", &[obs_size], h, 1, &mut rng, &device)?;
        // The authors start the target with one EMA step from V, not a hard copy.
        ema_update(&v_target, &v, config.tau)?;
        let uses_ratio = match config.alpha {
            Alpha::Fixed(a) => a > 0.0 && a < 1.0,
            Alpha::Adaptive => true,
        };
        let ratio = uses_ratio.then(|| Mlp::new("ratio", &[obs_size, action_size], h, 1, &mut rng, &device)).transpose()?;
        let alpha_net =
            (config.alpha == Alpha::Adaptive).then(|| Mlp::new("alpha", &[obs_size], h, 1, &mut rng, &device)).transpose()?;
        let noise_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x006e_6f69_7365);
        let params = params_of(&trained_nets(&policy, &q1, &q2, &v, &ratio, &alpha_net));
        let adam = Adam::new(&params, config.learning_rate, config.adam_epsilon)?;
        Ok(Self { config, obs_size, action_size, device, policy, q1, q2, v, v_target, ratio, alpha_net, adam, noise_rng })
    }

    pub fn obs_size(&self) -> usize {
        self.obs_size
    }

    pub fn action_size(&self) -> usize {
        self.action_size
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Updates taken so far.
    pub fn updates(&self) -> u64 {
        self.adam.steps
    }

    /// The networks the optimiser steps (everything but the target V).
    fn trained_nets(&self) -> Vec<&Mlp> {
        trained_nets(&self.policy, &self.q1, &self.q2, &self.v, &self.ratio, &self.alpha_net)
    }

    fn trained_params(&self) -> Vec<Var> {
        params_of(&self.trained_nets())
    }

    /// Every network, target included, for checkpoints.
    fn all_nets(&self) -> Vec<&Mlp> {
        let mut nets = self.trained_nets();
        nets.push(&self.v_target);
        nets
    }

    /// Standard-normal noise of the given shape from the learner's own generator.
    fn noise(&mut self, rows: usize) -> Result<Tensor> {
        let values: Vec<f32> = (0..rows * self.action_size).map(|_| StandardNormal.sample(&mut self.noise_rng)).collect();
        Tensor::from_vec(values, (rows, self.action_size), &self.device)
    }

    /// An action in [-1, 1] for one observation: tanh(mu) when `deterministic`, else a sample.
    pub fn act(&mut self, obs: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        let obs = Tensor::from_slice(obs, (1, self.obs_size), &self.device)?;
        let head = self.policy.forward(&[&obs], Params::Frozen)?;
        let (mu, log_sigma) = policy::split_head(&head, self.action_size)?;
        let action = if deterministic { mu.tanh()? } else { policy::sample(&mu, &log_sigma, &self.noise(1)?)? };
        action.flatten_all()?.to_vec1()
    }

    /// One DAC update on `batch` with noise from the learner's generator.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats> {
        let rows = batch.obs.dim(0)?;
        let eps = self.noise(rows)?;
        self.update_with_noise(batch, &eps)
    }

    /// One DAC update with the policy noise given (for cross-checks against other
    /// implementations). Follows the paper's Algorithm 1 and the authors' losses:
    /// every loss from the same forward pass, each stepping only its own network, then the
    /// target-V EMA.
    pub fn update_with_noise(&mut self, batch: &Batch, eps: &Tensor) -> Result<UpdateStats> {
        let losses = self.losses(batch, eps)?;
        // Each network receives gradients from its own loss only (the others see it frozen or
        // detached), so one backward pass over the sum serves them all.
        let grads = losses.total()?.backward()?;
        let params = self.trained_params();
        self.adam.step(&params, &grads)?;
        ema_update(&self.v_target, &self.v, self.config.tau)?;
        losses.stats()
    }

    /// Every loss of one update, from one forward pass, without stepping.
    fn losses(&self, batch: &Batch, eps: &Tensor) -> Result<Losses> {
        use Params::{Frozen, Tracked};
        let cfg = &self.config;
        let action_dim = self.action_size as f64;
        let (s, a_d) = (&batch.obs, &batch.action);

        // pi: one reparameterised sample a_pi ~ pi(.|s) per state; log pi of it and of a_D.
        let (mu, log_sigma) = policy::split_head(&self.policy.forward(&[s], Tracked)?, self.action_size)?;
        let a_pi = policy::sample(&mu, &log_sigma, eps)?;
        let log_pi = policy::sampled_log_prob(&log_sigma, eps, &a_pi)?;
        let log_pi_d = policy::buffer_log_prob(&mu.detach(), &log_sigma.detach(), &batch.action_u, &batch.action_squash)?;

        // Critics. Q on a_pi has frozen weights: the policy loss differentiates through it into
        // a_pi without updating Q.
        let q1_d = self.q1.forward(&[s, a_d], Tracked)?;
        let q2_d = self.q2.forward(&[s, a_d], Tracked)?;
        let q1_pi = self.q1.forward(&[s, &a_pi], Frozen)?;
        let q_pi_min = q1_pi.minimum(&self.q2.forward(&[s, &a_pi], Frozen)?)?;
        let q_for_policy = match cfg.policy_q {
            PolicyQ::Min => q_pi_min.clone(),
            PolicyQ::Q1 => q1_pi,
        };
        let v = self.v.forward(&[s], Tracked)?;
        let v_next = self.v_target.forward(&[&batch.next_obs], Frozen)?;

        // Q target (eq. 11 with reward scale 1/beta): y = scale * r + (1 - d) * gamma * Vbar(s').
        let not_done = batch.terminated.affine(-1.0, 1.0)?;
        let y = ((&batch.reward * cfg.reward_scale)? + (not_done * v_next)?.affine(cfg.gamma, 0.0)?)?.detach();
        let q1_loss = half_mse(&q1_d, &y)?;
        let q2_loss = half_mse(&q2_d, &y)?;

        let terms = match (cfg.alpha, &self.alpha_net) {
            (Alpha::Fixed(a), _) if a >= 1.0 => AlphaTerms::Sac,
            (Alpha::Fixed(a), _) if a <= 0.0 => AlphaTerms::NoEntropy,
            (Alpha::Fixed(a), _) => AlphaTerms::Mixed { alpha: Tensor::full(a as f32, (s.dim(0)?, 1), &self.device)? },
            (Alpha::Adaptive, Some(net)) => {
                let sigmoid = candle_nn::ops::sigmoid(&net.forward(&[s], Tracked)?)?;
                AlphaTerms::Mixed { alpha: sigmoid.affine(0.49, 0.5)? }
            }
            (Alpha::Adaptive, None) => unreachable!("an adaptive learner always has its alpha network"),
        };

        let zero = Tensor::zeros((), candle_core::DType::F32, &self.device)?;
        let (v_target, policy_loss, ratio_loss, alpha_loss, alpha_mean) = match terms {
            AlphaTerms::Sac => {
                let v_target = (&q_pi_min - &log_pi)?.detach();
                let policy_loss = (&log_pi - &q_for_policy)?.mean_all()?;
                (v_target, policy_loss, zero.clone(), zero.clone(), 1.0)
            }
            AlphaTerms::NoEntropy => (q_pi_min.detach(), q_for_policy.neg()?.mean_all()?, zero.clone(), zero.clone(), 0.0),
            AlphaTerms::Mixed { alpha } => {
                let ratio = self.ratio.as_ref().expect("0 < alpha < 1 has a ratio network");
                let alpha_d = alpha.detach();
                let log_alpha = alpha_d.log()?;
                // R on the policy sample, twice: trained by the ratio loss (a_pi held fixed), and
                // frozen for the policy loss (gradient into a_pi).
                let log_r_pi_train = log_eps(&sigmoid_of(ratio, s, &a_pi.detach(), Tracked)?)?;
                let log_r_pi_policy = log_eps(&sigmoid_of(ratio, s, &a_pi, Frozen)?)?;
                let r_d = sigmoid_of(ratio, s, a_d, Tracked)?;
                let log_r_d = log_eps(&r_d)?;
                let log_1m_r_d = log_eps(&r_d.affine(-1.0, 1.0)?)?;

                // V target (eq. 12): Q + alpha (log R - log alpha - log pi) on a_pi, plus
                // (1 - alpha) (log R - log alpha - log pi) on a_D, the latter clipped to +-|A|.
                let log_r_pi = log_r_pi_train.detach();
                let pi_term = ((&log_r_pi - &log_alpha)? - log_pi.detach())?;
                let buffer_term = ((log_r_d.detach() - &log_alpha)? - &log_pi_d)?.clamp(-action_dim, action_dim)?;
                let one_m_alpha_d = alpha_d.affine(-1.0, 1.0)?;
                let v_target = ((&q_pi_min + (&alpha_d * &pi_term)?)? + (&one_m_alpha_d * &buffer_term)?)?.detach();

                // Policy (eq. 17, minimised): -Q + alpha (log pi - log R) on a_pi.
                let policy_loss = ((&alpha_d * (&log_pi - &log_r_pi_policy)?)? - &q_for_policy)?.mean_all()?;

                // Ratio (eq. 18, minimised): -[alpha (log R_pi - log alpha) + (1 - alpha)(log(1 - R_D) - log(1 - alpha))].
                let ratio_loss = losses::ratio_objective(&log_r_pi_train, &log_1m_r_d, &alpha_d)?.neg()?;

                let alpha_loss = match &self.alpha_net {
                    Some(net) => self.alpha_loss(net, &alpha, &log_r_pi, &log_pi.detach(), &log_r_d.detach(), &log_pi_d)?,
                    None => zero.clone(),
                };
                let alpha_mean = scalar(&alpha_d.mean_all()?)?;
                (v_target, policy_loss, ratio_loss, alpha_loss, alpha_mean)
            }
        };
        let v_loss = half_mse(&v, &v_target)?;
        Ok(Losses { q1: q1_loss, q2: q2_loss, v: v_loss, policy: policy_loss, ratio: ratio_loss, alpha: alpha_loss, alpha_mean, log_pi })
    }

    /// Alpha adaptation (paper section 5): minimise
    /// E[alpha (log R_pi - log alpha - log pi) + (1 - alpha) clip(log R_D - log alpha - log pi_D, +-|A|)
    ///   - alpha c] + L2, with c = -alpha_control * |A|; only alpha carries gradient.
    fn alpha_loss(&self, net: &Mlp, alpha: &Tensor, log_r_pi: &Tensor, log_pi: &Tensor, log_r_d: &Tensor, log_pi_d: &Tensor) -> Result<Tensor> {
        let action_dim = self.action_size as f64;
        let log_alpha = alpha.log()?;
        let target = -self.config.alpha_control * action_dim;
        let pi_term = (alpha * ((log_r_pi - &log_alpha)? - log_pi)?)?;
        let buffer_term = (alpha.affine(-1.0, 1.0)? * ((log_r_d - &log_alpha)? - log_pi_d)?.clamp(-action_dim, action_dim)?)?;
        let objective = ((pi_term + buffer_term)? - alpha.affine(target, 0.0)?)?.mean_all()?;
        let mut l2 = Tensor::zeros((), candle_core::DType::F32, &self.device)?;
        for (_, p) in net.named_params() {
            l2 = (l2 + p.as_tensor().sqr()?.sum_all()?)?;
        }
        objective + (l2 * (self.config.alpha_l2 / 2.0))?
    }
}

/// The trained networks in the one order the optimiser's moments follow.
fn trained_nets<'a>(policy: &'a Mlp, q1: &'a Mlp, q2: &'a Mlp, v: &'a Mlp, ratio: &'a Option<Mlp>, alpha: &'a Option<Mlp>) -> Vec<&'a Mlp> {
    [policy, q1, q2, v].into_iter().chain(ratio.as_ref()).chain(alpha.as_ref()).collect()
}

fn params_of(nets: &[&Mlp]) -> Vec<Var> {
    nets.iter().flat_map(|n| n.named_params()).map(|(_, v)| v.clone()).collect()
}

fn sigmoid_of(net: &Mlp, s: &Tensor, a: &Tensor, params: Params) -> Result<Tensor> {
    candle_nn::ops::sigmoid(&net.forward(&[s, a], params)?)
}

fn log_eps(x: &Tensor) -> Result<Tensor> {
    x.affine(1.0, RATIO_EPS)?.log()
}

fn scalar(t: &Tensor) -> Result<f64> {
    Ok(f64::from(t.to_scalar::<f32>()?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// A one-step bandit: every transition terminates with reward -(a - 0.6)^2 (state
    /// irrelevant), so Q must learn the parabola and the policy must move its mean to 0.6.
    pub(super) fn bandit_batch(rng: &mut ChaCha8Rng, n: usize, device: &Device) -> Batch {
        let obs: Vec<f32> = (0..n * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
        let actions: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let rewards: Vec<f32> = actions.iter().map(|a| -(a - 0.6) * (a - 0.6)).collect();
        Batch::from_rows(obs.clone(), actions, rewards, obs, vec![1.0; n], device).unwrap()
    }

    #[test]
    fn learns_a_one_step_bandit_in_every_alpha_mode() -> Result<()> {
        for alpha in [Alpha::Fixed(0.5), Alpha::Fixed(1.0), Alpha::Fixed(0.0), Alpha::Adaptive] {
            let config = DacConfig { alpha, hidden: vec![64, 64], batch_size: 128, reward_scale: 30.0, learning_rate: 1e-3, ..DacConfig::default() };
            let mut dac = Dac::new(config, 2, 1, 5)?;
            let mut rng = ChaCha8Rng::seed_from_u64(6);
            for _ in 0..3000 {
                let batch = bandit_batch(&mut rng, 128, &Device::Cpu);
                let stats = dac.update(&batch)?;
                assert!(stats.q1_loss.is_finite() && stats.policy_loss.is_finite(), "{alpha:?}: {stats:?}");
            }
            let actions: Vec<f32> = (0..10).map(|i| dac.act(&[0.2 * i as f32 - 1.0, 0.3], true).unwrap()[0]).collect();
            // An untrained policy acts near 0 (0.6 away); the learned one must be 6x closer.
            assert!(actions.iter().all(|a| (a - 0.6).abs() < 0.1), "{alpha:?}: {actions:?}");
        }
        Ok(())
    }
}

#[cfg(test)]
mod gradient_tests {
    use super::tests::bandit_batch;
    use super::*;

    /// Nudges element `index` of `var` by `delta`.
    fn nudge(var: &Var, index: usize, delta: f32) -> Result<()> {
        let shape = var.as_tensor().shape().clone();
        let mut values = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        values[index] += delta;
        var.set(&Tensor::from_vec(values, shape, var.device())?)
    }

    /// Autograd of the summed losses against central differences of the one loss that
    /// should train each network (the others see it frozen or detached).
    #[test]
    fn every_network_gets_the_gradient_of_its_own_loss() -> Result<()> {
        for alpha in [Alpha::Fixed(0.5), Alpha::Adaptive, Alpha::Fixed(1.0), Alpha::Fixed(0.0)] {
            let config = DacConfig { alpha, hidden: vec![16, 16], reward_scale: 3.0, ..DacConfig::default() };
            let dac = Dac::new(config, 2, 2, 8)?;
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            let b = bandit_batch(&mut rng, 64, &Device::Cpu);
            // Two action dimensions: duplicate the action column.
            let a = b.action.to_vec2::<f32>()?.into_iter().flat_map(|r| [r[0], -0.5 * r[0]]).collect::<Vec<f32>>();
            let mut terminated = vec![0.0f32; 64];
            terminated[..32].fill(1.0);
            let batch = Batch::from_rows(
                b.obs.flatten_all()?.to_vec1()?,
                a,
                b.reward.flatten_all()?.to_vec1()?,
                b.next_obs.affine(0.5, 0.1)?.flatten_all()?.to_vec1()?,
                terminated,
                &Device::Cpu,
            )?;
            let eps = Tensor::from_vec((0..128).map(|i| ((i * 37 % 17) as f32 - 8.0) / 5.0).collect::<Vec<f32>>(), (64, 2), &Device::Cpu)?;
            let grads = dac.losses(&batch, &eps)?.total()?.backward()?;
            let mut checks: Vec<(&Mlp, fn(&Losses) -> &Tensor)> =
                vec![(&dac.policy, |l| &l.policy), (&dac.q1, |l| &l.q1), (&dac.q2, |l| &l.q2), (&dac.v, |l| &l.v)];
            if let Some(r) = &dac.ratio {
                checks.push((r, |l| &l.ratio));
            }
            if let Some(a) = &dac.alpha_net {
                checks.push((a, |l| &l.alpha));
            }
            for (net, loss_of) in checks {
                for (name, var) in net.named_params() {
                    let autograd = grads.get(var.as_tensor()).map(|g| g.flatten_all().unwrap().to_vec1::<f32>().unwrap());
                    for index in [0, var.as_tensor().elem_count() / 2, var.as_tensor().elem_count() - 1] {
                        let h = 1e-3f32;
                        nudge(var, index, h)?;
                        let up = scalar(loss_of(&dac.losses(&batch, &eps)?))?;
                        nudge(var, index, -2.0 * h)?;
                        let down = scalar(loss_of(&dac.losses(&batch, &eps)?))?;
                        nudge(var, index, h)?;
                        let numeric = (up - down) / (2.0 * f64::from(h));
                        let analytic = autograd.as_ref().map(|g| f64::from(g[index])).unwrap_or(0.0);
                        let tolerance = 2e-3 + 3e-2 * numeric.abs().max(analytic.abs());
                        assert!((numeric - analytic).abs() < tolerance, "{alpha:?} {name}[{index}]: numeric {numeric} vs autograd {analytic}");
                    }
                }
            }
        }
        Ok(())
    }
}
