//! The candle backend (`backend = "candle"`): the same update as [`super::native`], written as
//! candle ops that follow the paper's equations, with gradients from candle's autograd.
//!
//! Read [`CandleNets::losses`] first: it is the whole of DAC's objectives in one place. Every
//! loss is built from one set of forward passes; what a loss must not train is read through a
//! detached value or a frozen view of a network ([`nets`]), so that one backward pass of their
//! sum gives each network the gradient of its own loss. The networks live on candle's device
//! (a GPU where the build has the `cuda` or `metal` feature and one is present).

mod adam;
mod nets;
#[cfg(test)]
mod tests;

use super::config::{ADAPTIVE_ALPHA_MIN, ADAPTIVE_ALPHA_SPAN, Regime, Weighting};
use super::losses::RATIO_EPS;
use super::matrix::Matrix;
use super::native::NativeNets;
use super::nets::Mlp;
use super::policy::{HALF_LOG_2PI, LOG_SIGMA_MAX, LOG_SIGMA_MIN, SQUASH_EPS};
use super::{Batch, DacConfig, MAX_GRADIENT, PolicyQ, UpdateStats};
use adam::CandleAdam;
use candle_core::{Device, Result, Tensor, Var};
use candle_nn::ops::sigmoid;
pub(super) use nets::to_matrix;
use nets::{CandleMlp, to_tensor};

pub(super) struct CandleNets {
    device: Device,
    policy: CandleMlp,
    q1: CandleMlp,
    q2: CandleMlp,
    v: CandleMlp,
    v_target: CandleMlp,
    ratio: Option<CandleMlp>,
    alpha_net: Option<CandleMlp>,
    adam: CandleAdam,
}

/// One update's losses, every trained parameter's gradient (in the optimiser's order), and the
/// batch rows whose own values were not finite.
pub(super) struct CandleGradients {
    pub(super) stats: UpdateStats,
    pub(super) grads: Vec<Tensor>,
    pub(super) bad_rows: Vec<usize>,
}

/// Every loss as a scalar tensor, and per batch row the sum of the values the losses are made
/// of (not finite exactly where one of them is not).
struct Losses {
    q1: Tensor,
    q2: Tensor,
    v: Tensor,
    policy: Tensor,
    ratio: Option<Tensor>,
    alpha: Option<Tensor>,
    /// alpha per row, and log pi(a_pi|s) per row.
    alpha_rows: Tensor,
    log_pi: Tensor,
    row_check: Tensor,
}

impl CandleNets {
    /// A copy of the native networks and optimiser on the backend's device.
    pub(super) fn from_native(native: &NativeNets) -> Result<Self> {
        let device = device()?;
        let net = |mlp: &Mlp| CandleMlp::from_mlp(mlp, &device);
        let optional = |mlp: &Option<Mlp>| mlp.as_ref().map(net).transpose();
        Ok(Self {
            policy: net(&native.policy)?,
            q1: net(&native.q1)?,
            q2: net(&native.q2)?,
            v: net(&native.v)?,
            v_target: net(&native.v_target)?,
            ratio: optional(&native.ratio)?,
            alpha_net: optional(&native.alpha_net)?,
            adam: CandleAdam::from_native(&native.adam, &device)?,
            device,
        })
    }

    /// The networks and optimiser as native values (for checkpoints, or to switch backend).
    pub(super) fn to_native(&self) -> Result<NativeNets> {
        let optional = |net: &Option<CandleMlp>| net.as_ref().map(CandleMlp::to_mlp).transpose();
        Ok(NativeNets {
            policy: self.policy.to_mlp()?,
            q1: self.q1.to_mlp()?,
            q2: self.q2.to_mlp()?,
            v: self.v.to_mlp()?,
            v_target: self.v_target.to_mlp()?,
            ratio: optional(&self.ratio)?,
            alpha_net: optional(&self.alpha_net)?,
            adam: self.adam.to_native()?,
        })
    }

    pub(super) fn updates(&self) -> u64 {
        self.adam.steps
    }

    /// Writes the policy's current values into `policy` (acting runs natively on the CPU).
    pub(super) fn copy_policy_into(&self, policy: &mut Mlp) -> Result<()> {
        for (to, var) in policy.params_mut().iter_mut().zip(self.policy.vars()) {
            *to = to_matrix(var.as_tensor())?;
        }
        Ok(())
    }

    /// The networks the optimiser steps, in its order (that of the native backend).
    fn trained_nets(&self) -> impl Iterator<Item = &CandleMlp> {
        [&self.policy, &self.q1, &self.q2, &self.v]
            .into_iter()
            .chain(self.ratio.as_ref())
            .chain(self.alpha_net.as_ref())
    }

    fn trained_vars(&self) -> Vec<&Var> {
        self.trained_nets().flat_map(CandleMlp::vars).collect()
    }

    /// The trained parameters' names, in the optimiser's order.
    pub(super) fn trained_param_names(&self) -> Vec<String> {
        self.trained_nets()
            .flat_map(|n| n.var_names().iter().cloned())
            .collect()
    }

    /// Every loss of one update and every trained parameter's gradient of its own loss.
    pub(super) fn gradients(
        &self,
        cfg: &DacConfig,
        batch: &Batch,
        eps: &Matrix,
    ) -> Result<CandleGradients> {
        let losses = self.losses(cfg, batch, &to_tensor(eps, &self.device)?)?;
        let mut total = (&losses.q1 + &losses.q2)?;
        let others = [
            Some(&losses.v),
            Some(&losses.policy),
            losses.ratio.as_ref(),
            losses.alpha.as_ref(),
        ];
        for loss in others.into_iter().flatten() {
            total = (total + loss)?;
        }
        let store = total.backward()?;
        let grads = self
            .trained_vars()
            .into_iter()
            .map(|var| match store.get(var.as_tensor()) {
                Some(g) => Ok(g.clone()),
                None => var.zeros_like(),
            })
            .collect::<Result<Vec<_>>>()?;
        let scalar = |t: &Tensor| -> Result<f64> { Ok(f64::from(t.to_scalar::<f32>()?)) };
        let optional = |t: &Option<Tensor>| t.as_ref().map_or(Ok(0.0), scalar);
        let ratio_loss = optional(&losses.ratio)?;
        let stats = UpdateStats {
            q1_loss: scalar(&losses.q1)?,
            q2_loss: scalar(&losses.q2)?,
            v_loss: scalar(&losses.v)?,
            policy_loss: scalar(&losses.policy)?,
            ratio_loss,
            alpha_loss: optional(&losses.alpha)?,
            alpha: scalar(&losses.alpha_rows.mean_all()?)?,
            js_divergence: -ratio_loss,
            policy_entropy: -scalar(&losses.log_pi.mean_all()?)?,
        };
        let bad_rows = losses
            .row_check
            .flatten_all()?
            .to_vec1::<f32>()?
            .iter()
            .enumerate()
            .filter_map(|(i, v)| (!v.is_finite()).then_some(i))
            .collect();
        Ok(CandleGradients {
            stats,
            grads,
            bad_rows,
        })
    }

    /// DAC's objectives (paper section 4.4 and 5, the authors' code where they differ) on one
    /// batch and one draw of the policy's noise `eps` (B, |A|). Per-row values are (B, 1).
    fn losses(&self, cfg: &DacConfig, batch: &Batch, eps: &Tensor) -> Result<Losses> {
        let device = &self.device;
        let matrix = |m: &Matrix| to_tensor(m, device);
        let column = |v: &[f32]| Tensor::from_slice(v, (v.len(), 1), device);
        let (s, a_d, s_next) = (
            matrix(&batch.obs)?,
            matrix(&batch.action)?,
            matrix(&batch.next_obs)?,
        );
        let (reward, done) = (column(&batch.reward)?, column(&batch.terminated)?);
        let n_actions = batch.action.cols();
        let action_dim = n_actions as f64;

        // pi: a = tanh(mu + sigma eps), log pi(a|s) = log N(u; mu, sigma) - sum log(1 - a^2).
        let head = self.policy.forward(&[&s])?;
        let mu = head.narrow(1, 0, n_actions)?;
        let log_sigma = head
            .narrow(1, n_actions, n_actions)?
            .clamp(LOG_SIGMA_MIN, LOG_SIGMA_MAX)?;
        let a_pi = (&mu + (log_sigma.exp()? * eps)?)?.tanh()?;
        let log_pi = (gaussian_log_density(eps, &log_sigma)? - squash_correction(&a_pi)?)?;
        // log pi(a_D|s) of the stored actions, with pi held fixed.
        let (mu_c, log_sigma_c) = (mu.detach(), log_sigma.detach());
        let z_d = ((matrix(&batch.action_u)? - mu_c)? / log_sigma_c.exp()?)?;
        let log_pi_d = (gaussian_log_density(&z_d, &log_sigma_c)? - column(&batch.action_squash)?)?;

        // Q (eq. 19): 1/2 E[(Q(s, a_D) - y)^2], y = r / beta + gamma (1 - d) Vbar(s').
        let v_next = self.v_target.forward_frozen(&[&s_next])?;
        let y = ((&reward * cfg.reward_scale)? + (((1.0 - &done)? * v_next)? * cfg.gamma)?)?;
        let q1_d = self.q1.forward(&[&s, &a_d])?;
        let q2_d = self.q2.forward(&[&s, &a_d])?;
        let (q1_loss, q2_loss) = (half_mse(&q1_d, &y)?, half_mse(&q2_d, &y)?);
        // Q on the policy's actions, read (the policy loss trains pi through it, not Q).
        let q1_pi = self.q1.forward_frozen(&[&s, &a_pi])?;
        let q2_pi = self.q2.forward_frozen(&[&s, &a_pi])?;
        let q_pi_min = q1_pi.minimum(&q2_pi)?;
        let q_read = match cfg.policy_q {
            PolicyQ::Min => q_pi_min.clone(),
            PolicyQ::Q1 => q1_pi,
        };

        let rows = batch.len();
        let (v_target, policy_rows, ratio, alpha_loss, alpha_rows) = match cfg.alpha.regime() {
            // alpha = 1, SAC with a V network: log R = 0 and no ratio network.
            Regime::Sac => (
                (&q_pi_min - log_pi.detach())?,
                log_pi.clone(),
                None,
                None,
                Tensor::ones((rows, 1), candle_core::DType::F32, device)?,
            ),
            // alpha = 0: no entropy terms.
            Regime::NoEntropy => (
                q_pi_min.clone(),
                log_pi.zeros_like()?,
                None,
                None,
                Tensor::zeros((rows, 1), candle_core::DType::F32, device)?,
            ),
            Regime::Diverse(weighting) => {
                let ratio_net = self
                    .ratio
                    .as_ref()
                    .expect("a diverse regime has a ratio network");
                let alpha = match (weighting, &self.alpha_net) {
                    (Weighting::Constant(a), _) => Tensor::full(a, (rows, 1), device)?,
                    (Weighting::Learned, Some(net)) => sigmoid(&net.forward(&[&s])?)?.affine(
                        f64::from(ADAPTIVE_ALPHA_SPAN),
                        f64::from(ADAPTIVE_ALPHA_MIN),
                    )?,
                    (Weighting::Learned, None) => unreachable!("a learned alpha has its network"),
                };
                // alpha is a constant in every loss but its own.
                let alpha_c = alpha.detach();
                let log_alpha_c = alpha_c.log()?;
                // R = sigmoid(f(s, a)): trained on a_pi (as data) and a_D, read on a_pi by pi.
                let r_pi = sigmoid(&ratio_net.forward(&[&s, &a_pi.detach()])?)?;
                let r_d = sigmoid(&ratio_net.forward(&[&s, &a_d])?)?;
                let r_pi_read = sigmoid(&ratio_net.forward_frozen(&[&s, &a_pi])?)?;
                let log_r_pi = log_eps(&r_pi)?;
                let log_r_d = log_eps(&r_d)?;
                let log_1m_r_d = log_eps(&(1.0 - &r_d)?)?;
                let (log_r_pi_c, log_r_d_c, log_pi_c) =
                    (log_r_pi.detach(), log_r_d.detach(), log_pi.detach());

                // V target (eq. 12): Q + alpha (log R - log alpha - log pi) on a_pi, plus
                // (1 - alpha) (log R - log alpha - log pi) on a_D, the latter clipped to +-|A|.
                let pi_term = ((&log_r_pi_c - &log_alpha_c)? - &log_pi_c)?;
                let buffer_term =
                    ((&log_r_d_c - &log_alpha_c)? - &log_pi_d)?.clamp(-action_dim, action_dim)?;
                let v_target =
                    ((&q_pi_min + (&alpha_c * pi_term)?)? + ((1.0 - &alpha_c)? * buffer_term)?)?;
                // Policy (eq. 17, minimised): -Q + alpha (log pi - log R) on a_pi.
                let log_r_pi_read = log_eps(&r_pi_read)?;
                let policy_rows = (&alpha_c * (&log_pi - log_r_pi_read)?)?;
                // Ratio (eq. 18, minimised): minus the alpha-skew JS divergence estimate.
                let objective = ((&alpha_c * (&log_r_pi - &log_alpha_c)?)?
                    + ((1.0 - &alpha_c)? * (log_1m_r_d - (1.0 - &alpha_c)?.log()?)?)?)?;
                let ratio_loss = objective.mean_all()?.neg()?;
                // Alpha (section 5): E[alpha (log R_pi - log alpha - log pi) + (1 - alpha)
                // clip(log R_D - log alpha - log pi_D, +-|A|) - alpha c] + L2 / 2 |theta|^2,
                // c = -alpha_control |A|; only alpha carries gradient, log alpha included.
                let alpha_loss = match &self.alpha_net {
                    Some(net) => {
                        let log_alpha = alpha.log()?;
                        let target = -cfg.alpha_control * action_dim;
                        let rows = (((&alpha * ((&log_r_pi_c - &log_alpha)? - &log_pi_c)?)?
                            + ((1.0 - &alpha)?
                                * ((&log_r_d_c - &log_alpha)? - &log_pi_d)?
                                    .clamp(-action_dim, action_dim)?)?)?
                            - (&alpha * target)?)?;
                        Some((rows.mean_all()? + (squared_norm(net)? * (cfg.alpha_l2 / 2.0))?)?)
                    }
                    None => None,
                };
                (v_target, policy_rows, Some(ratio_loss), alpha_loss, alpha_c)
            }
        };
        // V (eq. 20): 1/2 E[(V(s) - target)^2], the target held fixed.
        let v_target = v_target.detach();
        let v = self.v.forward(&[&s])?;
        let v_loss = half_mse(&v, &v_target)?;
        let policy_rows = (policy_rows - &q_read)?;
        let squared = |a: &Tensor, b: &Tensor| (a - b)?.sqr();
        let row_check = (((((squared(&q1_d, &y)? + squared(&q2_d, &y)?)?
            + squared(&v, &v_target)?)?
            + &policy_rows)?
            + &log_pi)?
            + &log_pi_d)?;
        Ok(Losses {
            q1: q1_loss,
            q2: q2_loss,
            v: v_loss,
            policy: policy_rows.mean_all()?,
            ratio,
            alpha: alpha_loss,
            alpha_rows,
            log_pi,
            row_check,
        })
    }

    /// Whether stepping with these gradients keeps every parameter and moment finite: every
    /// value finite and none so large that its square overflows in Adam's second moment.
    pub(super) fn applicable(&self, gradients: &CandleGradients) -> Result<bool> {
        if !(gradients.bad_rows.is_empty() && gradients.stats.is_finite()) {
            return Ok(false);
        }
        for g in &gradients.grads {
            // 0 * g sums to 0 exactly when every value is finite.
            let non_finite = (g * 0.0)?.sum_all()?.to_scalar::<f32>()? != 0.0;
            if non_finite || g.abs()?.max_all()?.to_scalar::<f32>()? > MAX_GRADIENT {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Steps every trained network with its gradient, then moves the target V towards V.
    pub(super) fn apply(&mut self, grads: &[Tensor], tau: f64) -> Result<()> {
        let vars: Vec<Var> = self.trained_vars().into_iter().cloned().collect();
        self.adam.step(&vars.iter().collect::<Vec<_>>(), grads)?;
        for (target, source) in self.v_target.vars().iter().zip(self.v.vars()) {
            target.set(&((target.as_tensor() * (1.0 - tau))? + (source.as_tensor() * tau)?)?)?;
        }
        Ok(())
    }
}

/// The device the backend computes on: the first CUDA or Metal GPU where the build has that
/// feature of candle's and one is present, else the CPU.
fn device() -> Result<Device> {
    match Device::cuda_if_available(0)? {
        Device::Cpu => Device::metal_if_available(0),
        gpu => Ok(gpu),
    }
}

/// sum_j log N(u_j; mu_j, sigma_j) per row, given z = (u - mu) / sigma.
fn gaussian_log_density(z: &Tensor, log_sigma: &Tensor) -> Result<Tensor> {
    ((z.sqr()? * -0.5)? - log_sigma)?
        .affine(1.0, -f64::from(HALF_LOG_2PI))?
        .sum_keepdim(1)
}

/// sum_j log(1 - a_j^2 + 1e-6) per row: the tanh squash's change of variables.
fn squash_correction(a: &Tensor) -> Result<Tensor> {
    (1.0 - a.sqr()?)?
        .affine(1.0, f64::from(SQUASH_EPS))?
        .log()?
        .sum_keepdim(1)
}

/// log(x + 1e-20): finite where the ratio saturates at 0 or 1.
fn log_eps(x: &Tensor) -> Result<Tensor> {
    (x + f64::from(RATIO_EPS))?.log()
}

/// 1/2 E[(prediction - target)^2].
fn half_mse(prediction: &Tensor, target: &Tensor) -> Result<Tensor> {
    (prediction - target)?.sqr()?.mean_all()? * 0.5
}

/// The sum of a network's squared parameters.
fn squared_norm(net: &CandleMlp) -> Result<Tensor> {
    let mut sum = Tensor::zeros((), candle_core::DType::F32, net.vars()[0].device())?;
    for var in net.vars() {
        sum = (sum + var.as_tensor().sqr()?.sum_all()?)?;
    }
    Ok(sum)
}
