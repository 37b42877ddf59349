//! Diversity Actor-Critic (Han & Sung, ICML 2021): the networks, their losses and optimiser,
//! acting, and checkpoints. It knows nothing of envs, ROS or recording: it takes batches and
//! observations and returns actions in [-1, 1] and statistics.
//!
//! Two backends compute the same update (`backend` in [`DacConfig`]): [`native`], written out
//! on gemm with closed-form gradients (the fastest on a CPU), and [`candle`], candle ops with
//! candle's autograd (on a GPU where candle is built for one). Both start from the same weights
//! for a seed and read and write the same checkpoints, so a run can switch between them.

pub(crate) mod adam;
mod candle;
pub mod checkpoint;
pub mod config;
pub mod losses;
pub mod matrix;
mod native;
pub mod nets;
pub mod policy;
pub mod policy_copy;
pub mod probe;

pub use config::{AdamEpsilon, Alpha, Backend, DacConfig, PolicyQ};
pub use native::take_busy_times;

use anyhow::{Result, ensure};
use candle::CandleNets;
use matrix::Matrix;
use native::NativeNets;
use nets::Mlp;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// A minibatch of transitions (float32, row-major).
pub struct Batch {
    pub obs: Matrix,
    /// In [-1, 1].
    pub action: Matrix,
    pub reward: Vec<f32>,
    pub next_obs: Matrix,
    /// 1 where the transition terminated (no bootstrapping), else 0.
    pub terminated: Vec<f32>,
    /// Pre-squash values of the stored actions and their squash corrections
    /// (see [`policy::pre_squash`]).
    action_u: Matrix,
    action_squash: Vec<f32>,
}

impl Batch {
    /// Builds a batch from row-major columns; `actions` are in [-1, 1].
    pub fn from_rows(
        obs: Vec<f32>,
        actions: Vec<f32>,
        rewards: Vec<f32>,
        next_obs: Vec<f32>,
        terminated: Vec<f32>,
    ) -> Result<Self> {
        let b = rewards.len();
        ensure!(b > 0, "a batch needs at least one transition");
        ensure!(
            obs.len().is_multiple_of(b) && actions.len().is_multiple_of(b),
            "batch columns do not divide into {b} rows"
        );
        let (obs_size, action_size) = (obs.len() / b, actions.len() / b);
        ensure!(
            next_obs.len() == obs.len() && terminated.len() == b,
            "batch columns have different lengths"
        );
        let (mut u, mut squash) = (Vec::with_capacity(actions.len()), Vec::with_capacity(b));
        for row in actions.chunks(action_size.max(1)) {
            let (row_u, row_squash) = policy::pre_squash(row);
            u.extend(row_u);
            squash.push(row_squash);
        }
        Ok(Self {
            obs: Matrix::from_vec(b, obs_size, obs),
            action: Matrix::from_vec(b, action_size, actions),
            reward: rewards,
            next_obs: Matrix::from_vec(b, obs_size, next_obs),
            terminated,
            action_u: Matrix::from_vec(b, action_size, u),
            action_squash: squash,
        })
    }

    pub fn len(&self) -> usize {
        self.reward.len()
    }

    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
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

/// The learner: its networks and optimiser on the configured backend, and the generator of the
/// updates' policy noise (acting is [`policy_copy::PolicyCopy`]'s, with noise of its own).
pub struct Dac {
    /// `backend` is the one the networks are on; [`Dac::set_backend`] moves them.
    pub config: DacConfig,
    obs_size: usize,
    action_size: usize,
    nets: Nets,
    noise_rng: ChaCha8Rng,
}

#[allow(
    clippy::large_enum_variant,
    reason = "a learner holds one, so the variants' sizes do not matter"
)]
enum Nets {
    Native(NativeNets),
    /// The candle networks, and the policy as of the last update on the CPU: acting takes one
    /// observation at a time, for which a device round trip would cost more than the network.
    Candle {
        nets: Box<CandleNets>,
        policy: Mlp,
    },
}

impl UpdateStats {
    fn is_finite(&self) -> bool {
        [
            self.q1_loss,
            self.q2_loss,
            self.v_loss,
            self.policy_loss,
            self.ratio_loss,
            self.alpha_loss,
            self.alpha,
            self.js_divergence,
            self.policy_entropy,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// Why an update was not applied.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum UpdateError {
    #[error("{0}")]
    Shape(String),
    /// A loss or gradient was not finite (or a gradient so large that Adam's second moment
    /// would overflow): nothing was changed. `rows`: the batch rows whose own values were
    /// not finite, the transitions to blame where they can be told.
    #[error("the update was not finite (batch rows {rows:?}); nothing was changed")]
    NonFinite { rows: Vec<usize> },
    /// The candle backend failed (a device error): nothing was changed.
    #[error("the candle backend failed: {0}")]
    Backend(String),
}

impl From<candle_core::Error> for UpdateError {
    fn from(error: candle_core::Error) -> Self {
        UpdateError::Backend(error.to_string())
    }
}

/// The largest gradient value an update applies: its square, which Adam's second moment
/// accumulates, must stay finite in float32.
const MAX_GRADIENT: f32 = 1e19;

impl Nets {
    /// `native` moved onto `backend`.
    fn on(backend: Backend, native: NativeNets) -> Result<Self> {
        Ok(match backend {
            Backend::Native => Nets::Native(native),
            Backend::Candle => Nets::Candle {
                nets: Box::new(CandleNets::from_native(&native)?),
                policy: native.policy,
            },
        })
    }

    /// The networks and optimiser as native values.
    fn to_native(&self) -> Result<Cow<'_, NativeNets>> {
        Ok(match self {
            Nets::Native(nets) => Cow::Borrowed(nets),
            Nets::Candle { nets, .. } => Cow::Owned(nets.to_native()?),
        })
    }
}

impl Dac {
    /// Networks initialised from `seed` (the same weights on either backend); noise drawn from
    /// a generator seeded from it too.
    pub fn new(config: DacConfig, obs_size: usize, action_size: usize, seed: u64) -> Result<Self> {
        config.validate().map_err(anyhow::Error::msg)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let nets = NativeNets::new(&config, obs_size, action_size, &mut rng);
        let noise_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x006e_6f69_7365);
        Self::from_parts(config, obs_size, action_size, nets, noise_rng)
    }

    fn from_parts(
        config: DacConfig,
        obs_size: usize,
        action_size: usize,
        nets: NativeNets,
        noise_rng: ChaCha8Rng,
    ) -> Result<Self> {
        Ok(Self {
            nets: Nets::on(config.backend, nets)?,
            config,
            obs_size,
            action_size,
            noise_rng,
        })
    }

    pub fn obs_size(&self) -> usize {
        self.obs_size
    }

    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// Updates taken so far.
    pub fn updates(&self) -> u64 {
        match &self.nets {
            Nets::Native(nets) => nets.adam.steps,
            Nets::Candle { nets, .. } => nets.updates(),
        }
    }

    /// Moves the networks and optimiser onto `backend`; training continues where it was.
    pub fn set_backend(&mut self, backend: Backend) -> Result<()> {
        if backend != self.config.backend {
            let native = self.nets.to_native()?.into_owned();
            self.nets = Nets::on(backend, native)?;
            self.config.backend = backend;
        }
        Ok(())
    }

    /// The policy network as of the last update (what acting copies).
    pub(crate) fn policy(&self) -> &Mlp {
        match &self.nets {
            Nets::Native(nets) => &nets.policy,
            Nets::Candle { policy, .. } => policy,
        }
    }

    /// Every network's parameters by name, the target included.
    pub fn named_params(&self) -> Result<Vec<(String, Matrix)>> {
        Ok(self
            .nets
            .to_native()?
            .all_nets()
            .into_iter()
            .flat_map(|n| n.param_names().into_iter().zip(n.params().iter().cloned()))
            .collect())
    }

    /// One update's losses and every trained parameter's gradient by name, without stepping
    /// (for cross-checks against other implementations).
    pub fn named_gradients(
        &self,
        batch: &Batch,
        eps: &Matrix,
    ) -> Result<(UpdateStats, Vec<(String, Matrix)>)> {
        self.check_shapes(batch, eps)?;
        let (stats, names, grads) = match &self.nets {
            Nets::Native(nets) => {
                let gradients = nets.gradients(&self.config, batch, eps);
                let grads = gradients.grads.into_iter().flatten().collect();
                (gradients.stats, nets.trained_param_names(), grads)
            }
            Nets::Candle { nets, .. } => {
                let gradients = nets.gradients(&self.config, batch, eps)?;
                let grads = gradients
                    .grads
                    .iter()
                    .map(candle::to_matrix)
                    .collect::<candle_core::Result<Vec<_>>>()?;
                (gradients.stats, nets.trained_param_names(), grads)
            }
        };
        Ok((stats, names.into_iter().zip(grads).collect()))
    }

    fn check_shapes(&self, batch: &Batch, eps: &Matrix) -> Result<(), UpdateError> {
        if batch.obs.cols() != self.obs_size || batch.action.cols() != self.action_size {
            return Err(UpdateError::Shape(format!(
                "batch has {} observation and {} action values per row, the learner takes {} and {}",
                batch.obs.cols(),
                batch.action.cols(),
                self.obs_size,
                self.action_size
            )));
        }
        if eps.rows() != batch.len() || eps.cols() != self.action_size {
            return Err(UpdateError::Shape(format!(
                "noise is {}x{}, the batch needs {}x{}",
                eps.rows(),
                eps.cols(),
                batch.len(),
                self.action_size
            )));
        }
        Ok(())
    }

    /// Standard-normal noise of the given shape from the learner's own generator.
    fn noise(&mut self, rows: usize) -> Matrix {
        let values: Vec<f32> = (0..rows * self.action_size)
            .map(|_| StandardNormal.sample(&mut self.noise_rng))
            .collect();
        Matrix::from_vec(rows, self.action_size, values)
    }

    /// One DAC update on `batch` with noise from the learner's generator.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, UpdateError> {
        let eps = self.noise(batch.len());
        self.update_with_noise(batch, &eps)
    }

    /// One DAC update with the policy noise given (B, |A|) (for cross-checks against other
    /// implementations). Follows the paper's Algorithm 1 and the authors' losses: every loss
    /// from the same forward pass, each stepping only its own network, then the target-V EMA.
    /// An update whose losses or gradients are not finite changes nothing
    /// ([`UpdateError::NonFinite`]): the parameters stay finite whatever the batch holds.
    pub fn update_with_noise(
        &mut self,
        batch: &Batch,
        eps: &Matrix,
    ) -> Result<UpdateStats, UpdateError> {
        self.check_shapes(batch, eps)?;
        let (cfg, tau) = (&self.config, self.config.tau);
        match &mut self.nets {
            Nets::Native(nets) => {
                let gradients = nets.gradients(cfg, batch, eps);
                if !gradients.applicable() {
                    return Err(UpdateError::NonFinite {
                        rows: gradients.bad_rows,
                    });
                }
                nets.apply(&gradients.grads, tau);
                Ok(gradients.stats)
            }
            Nets::Candle { nets, policy } => {
                let gradients = nets.gradients(cfg, batch, eps)?;
                if !nets.applicable(&gradients)? {
                    return Err(UpdateError::NonFinite {
                        rows: gradients.bad_rows,
                    });
                }
                nets.apply(&gradients.grads, tau)?;
                nets.copy_policy_into(policy)?;
                Ok(gradients.stats)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// A one-step bandit: every transition terminates with reward -(a - 0.6)^2 (state
    /// irrelevant), so Q must learn the parabola and the policy must move its mean to 0.6.
    pub(super) fn bandit_batch(rng: &mut ChaCha8Rng, n: usize) -> Batch {
        let obs: Vec<f32> = (0..n * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
        let actions: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let rewards: Vec<f32> = actions.iter().map(|a| -(a - 0.6) * (a - 0.6)).collect();
        Batch::from_rows(obs.clone(), actions, rewards, obs, vec![1.0; n]).unwrap()
    }

    #[test]
    fn learns_a_one_step_bandit_in_every_alpha_mode() -> Result<()> {
        for alpha in [
            Alpha::Fixed(0.5),
            Alpha::Fixed(1.0),
            Alpha::Fixed(0.0),
            Alpha::Adaptive,
        ] {
            let config = DacConfig {
                alpha,
                hidden: vec![64, 64],
                batch_size: 128,
                reward_scale: 30.0,
                learning_rate: 1e-3,
                ..DacConfig::default()
            };
            let mut dac = Dac::new(config, 2, 1, 5)?;
            let mut rng = ChaCha8Rng::seed_from_u64(6);
            for _ in 0..3000 {
                let batch = bandit_batch(&mut rng, 128);
                let stats = dac.update(&batch)?;
                assert!(
                    stats.q1_loss.is_finite() && stats.policy_loss.is_finite(),
                    "{alpha:?}: {stats:?}"
                );
            }
            let mut policy = policy_copy::PolicyCopy::new(&dac, 0);
            let actions: Vec<f32> = (0..10)
                .map(|i| policy.act(&[0.2 * i as f32 - 1.0, 0.3], true).unwrap()[0])
                .collect();
            // An untrained policy acts near 0 (0.6 away); the learned one must be 6x closer.
            assert!(
                actions.iter().all(|a| (a - 0.6).abs() < 0.1),
                "{alpha:?}: {actions:?}"
            );
        }
        Ok(())
    }

    /// A reward whose square overflows float32 makes the update non-finite: it is refused
    /// whole (every parameter and the optimiser as they were), the row is named, and the
    /// same batch without it updates normally. On either backend.
    #[test]
    fn a_non_finite_update_changes_nothing_and_names_its_rows() -> Result<()> {
        let modes = [Alpha::Fixed(0.5), Alpha::Fixed(1.0), Alpha::Adaptive];
        for (alpha, backend) in modes
            .into_iter()
            .flat_map(|a| [(a, Backend::Native), (a, Backend::Candle)])
        {
            let config = DacConfig {
                alpha,
                backend,
                hidden: vec![16, 16],
                ..DacConfig::default()
            };
            let mut dac = Dac::new(config, 2, 1, 5)?;
            let mut rng = ChaCha8Rng::seed_from_u64(6);
            dac.update(&bandit_batch(&mut rng, 32))?;
            let params = |dac: &Dac| dac.named_params().unwrap();
            let before = (params(&dac), dac.updates());
            let good = bandit_batch(&mut rng, 32);
            let mut rewards = good.reward.clone();
            (rewards[3], rewards[17]) = (1e30, -3e38);
            let bad = Batch::from_rows(
                good.obs.data().to_vec(),
                good.action.data().to_vec(),
                rewards,
                good.next_obs.data().to_vec(),
                good.terminated.clone(),
            )?;
            assert_eq!(
                dac.update(&bad),
                Err(UpdateError::NonFinite { rows: vec![3, 17] }),
                "{alpha:?} {backend:?}"
            );
            assert_eq!(
                (params(&dac), dac.updates()),
                before,
                "{alpha:?} {backend:?}: a refused update changed the learner"
            );
            let stats = dac.update(&good)?;
            assert!(
                stats.is_finite() && dac.updates() == before.1 + 1,
                "{alpha:?} {backend:?}"
            );
        }
        Ok(())
    }
}
