//! What a learner's networks say at given states, read through the update's own forward passes
//! and objectives, so it is what an update sees: V(s), the policy's entropy and mean action,
//! and the terms DAC's V target adds to Q (eq. 12), the intrinsic reward that a run's values
//! sum. Each is averaged over samples of the policy. docs/experiments.md reads the maze's
//! runs this way.

use super::matrix::Matrix;
use super::{Batch, Dac};
use anyhow::{Result, ensure};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Rows evaluated at once: bounds the forward passes' memory on a whole replay buffer.
const CHUNK_ROWS: usize = 4096;

/// One state's probe, means over the policy's samples (`f64`: their running sums).
#[derive(Debug, Clone, PartialEq)]
pub struct StateProbe<T = f32> {
    pub v: T,
    /// min(Q1, Q2)(s, a_pi).
    pub q_pi: T,
    /// -E[log pi(a|s)].
    pub entropy: T,
    /// E[log R(s, a_pi)] - log alpha: 0 where the ratio network finds pi and the buffer alike.
    pub log_ratio: T,
    /// E[log R(s, a_pi) - log alpha - log pi(a_pi|s)] (SAC: the entropy; alpha 0: 0).
    pub pi_term: T,
    /// clip(log R(s, a_D) - log alpha - log pi(a_D|s), +-|A|) for the action given with the
    /// state (the buffer's, for a buffer row); 0 without a ratio network.
    pub buffer_term: T,
    pub alpha: T,
    /// What the V target adds to min Q: alpha pi_term + (1 - alpha) buffer_term.
    pub intrinsic: T,
    /// E[a_pi], the policy's drift.
    pub mean_action: Vec<T>,
}

impl Dac {
    /// Probes `obs` (row-major, `obs_size` per row) with `actions` (in [-1, 1], `action_size`
    /// per row) as the buffer's actions there, over `samples` draws of the policy from `seed`.
    pub fn probe(
        &self,
        obs: &[f32],
        actions: &[f32],
        samples: usize,
        seed: u64,
    ) -> Result<Vec<StateProbe>> {
        let (obs_size, action_size) = (self.obs_size(), self.action_size());
        let rows = obs.len() / obs_size;
        ensure!(
            obs.len() == rows * obs_size && actions.len() == rows * action_size,
            "probe: {} observation values and {} action values are not rows of {obs_size} and {action_size}",
            obs.len(),
            actions.len()
        );
        ensure!(
            samples > 0,
            "probe: at least one sample of the policy is needed"
        );
        let nets = self.nets.to_native()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut probes = Vec::with_capacity(rows);
        for (obs, actions) in obs
            .chunks(CHUNK_ROWS * obs_size)
            .zip(actions.chunks(CHUNK_ROWS * action_size))
        {
            let n = obs.len() / obs_size;
            let batch = Batch::from_rows(
                obs.to_vec(),
                actions.to_vec(),
                vec![0.0; n],
                obs.to_vec(),
                vec![0.0; n],
            )?;
            let mut sums = vec![StateProbe::zero(action_size); n];
            for _ in 0..samples {
                let eps = Matrix::from_vec(
                    n,
                    action_size,
                    (0..n * action_size)
                        .map(|_| StandardNormal.sample(&mut rng))
                        .collect(),
                );
                let probed = nets.probe(&self.config, &batch, &eps);
                for (i, sum) in sums.iter_mut().enumerate() {
                    sum.add(&probed, i);
                }
            }
            probes.extend(sums.into_iter().map(|sum| sum.mean(samples)));
        }
        Ok(probes)
    }
}

impl StateProbe<f64> {
    fn zero(action_size: usize) -> Self {
        Self {
            v: 0.0,
            q_pi: 0.0,
            entropy: 0.0,
            log_ratio: 0.0,
            pi_term: 0.0,
            buffer_term: 0.0,
            alpha: 0.0,
            intrinsic: 0.0,
            mean_action: vec![0.0; action_size],
        }
    }

    /// Adds row `i` of one sample of the policy.
    fn add(&mut self, probed: &super::native::Probed, i: usize) {
        let t = &probed.terms;
        self.v += f64::from(probed.v[i]);
        self.q_pi += f64::from(t.q_pi[i]);
        self.entropy -= f64::from(probed.sample.log_prob[i]);
        self.log_ratio += f64::from(t.log_ratio[i]);
        self.pi_term += f64::from(t.pi_term[i]);
        self.buffer_term += f64::from(t.buffer_term[i]);
        let alpha = f64::from(t.alpha[i]);
        self.alpha += alpha;
        self.intrinsic +=
            alpha * f64::from(t.pi_term[i]) + (1.0 - alpha) * f64::from(t.buffer_term[i]);
        for (sum, &a) in self.mean_action.iter_mut().zip(probed.sample.action.row(i)) {
            *sum += f64::from(a);
        }
    }

    /// The means of `samples` added samples.
    fn mean(self, samples: usize) -> StateProbe {
        let k = samples as f64;
        let m = |sum: f64| (sum / k) as f32;
        StateProbe {
            v: m(self.v),
            q_pi: m(self.q_pi),
            entropy: m(self.entropy),
            log_ratio: m(self.log_ratio),
            pi_term: m(self.pi_term),
            buffer_term: m(self.buffer_term),
            alpha: m(self.alpha),
            intrinsic: m(self.intrinsic),
            mean_action: self.mean_action.into_iter().map(m).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::nets::Mlp;
    use super::super::{Alpha, DacConfig, Nets};
    use super::*;

    /// Makes `net` output `bias` whatever its input: its last weights 0, its last bias set.
    fn constant_output(net: &mut Mlp, bias: &[f32]) {
        let inputs = net.input_count();
        let params = net.params_mut();
        // `inputs` first-layer weights, one weight per further layer, then one bias per layer.
        let layers = (params.len() + 1 - inputs) / 2;
        params[inputs + layers - 2].data_mut().fill(0.0);
        params[params.len() - 1].data_mut().copy_from_slice(bias);
    }

    /// A one-dimensional learner whose policy is tanh(N(mu, sigma^2)) at every state and whose
    /// ratio network (where there is one) outputs sigmoid(`ratio_logit`).
    fn learner(alpha: Alpha, mu: f32, sigma: f32, ratio_logit: f32) -> Dac {
        let config = DacConfig {
            alpha,
            hidden: vec![8, 8],
            ..DacConfig::default()
        };
        let mut dac = Dac::new(config, 1, 1, 5).unwrap();
        let Nets::Native(nets) = &mut dac.nets else {
            unreachable!("the default backend is native")
        };
        constant_output(&mut nets.policy, &[mu, sigma.ln()]);
        if let Some(ratio) = &mut nets.ratio {
            constant_output(ratio, &[ratio_logit]);
        }
        dac
    }

    /// E[f(u)] for u ~ N(mu, sigma^2), by the midpoint rule over mu +- 10 sigma.
    fn gaussian_mean(mu: f64, sigma: f64, f: impl Fn(f64) -> f64) -> f64 {
        let n = 20_000;
        let h = 20.0 * sigma / n as f64;
        (0..n)
            .map(|k| {
                let u = mu - 10.0 * sigma + (k as f64 + 0.5) * h;
                let z = (u - mu) / sigma;
                f(u) * (-0.5 * z * z).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt()) * h
            })
            .sum()
    }

    /// SAC's intrinsic term is the entropy; the probe's entropy and drift are those of
    /// tanh(N(0.4, 0.5^2)), within 4 standard errors of 4000 samples.
    #[test]
    fn sac_probes_the_entropy_of_a_known_policy() {
        let (mu, sigma) = (0.4f64, 0.5f64);
        let dac = learner(Alpha::Fixed(1.0), mu as f32, sigma as f32, 0.0);
        let probes = dac.probe(&[3.0, -7.0], &[0.9, -0.2], 4000, 1).unwrap();
        let entropy = 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E * sigma * sigma).ln()
            + gaussian_mean(mu, sigma, |u| (1.0 - u.tanh().powi(2) + 1e-6).ln());
        let drift = gaussian_mean(mu, sigma, f64::tanh);
        let se = 1.0 / 4000f64.sqrt();
        for p in &probes {
            // -log pi spreads by about 0.9 nats here, tanh(u) by under 0.5.
            assert!(
                (f64::from(p.entropy) - entropy).abs() < 4.0 * 0.9 * se,
                "{p:?} vs {entropy}"
            );
            assert!(
                (f64::from(p.mean_action[0]) - drift).abs() < 4.0 * 0.5 * se,
                "{p:?} vs {drift}"
            );
            assert_eq!((p.log_ratio, p.buffer_term, p.alpha), (0.0, 0.0, 1.0));
            assert!((p.intrinsic - p.entropy).abs() < 1e-5, "{p:?}");
        }
    }

    /// With R = alpha everywhere the ratio network sees no divergence: log R - log alpha is
    /// 0, the pi term is the entropy, and the buffer term is -log pi(a_D|s), here at the
    /// policy's mode 0, where log pi = log N(0; 0, sigma^2) - log(1 + 1e-6).
    #[test]
    fn a_ratio_equal_to_alpha_leaves_the_entropies() {
        let sigma = 0.5f32;
        let dac = learner(Alpha::Fixed(0.5), 0.0, sigma, 0.0);
        let probes = dac.probe(&[1.0, 2.0], &[0.0, 0.0], 64, 2).unwrap();
        let minus_log_pi_d = (sigma * (2.0 * std::f32::consts::PI).sqrt()).ln() + 1e-6;
        for p in &probes {
            assert!(p.log_ratio.abs() < 1e-6, "{p:?}");
            assert!((p.pi_term - p.entropy).abs() < 1e-5, "{p:?}");
            assert!((p.buffer_term - minus_log_pi_d).abs() < 1e-5, "{p:?}");
            let mixed = 0.5 * p.pi_term + 0.5 * p.buffer_term;
            assert!((p.intrinsic - mixed).abs() < 1e-5, "{p:?}");
        }
    }

    /// The buffer term is clipped to +-|A| as in the V target: far from the policy's mode,
    /// -log pi(a_D|s) is large and the term stops at 1.
    #[test]
    fn the_buffer_term_is_clipped_as_the_update_clips_it() {
        let dac = learner(Alpha::Fixed(0.5), 0.0, 0.1, 0.0);
        let probes = dac.probe(&[0.0], &[0.95], 8, 3).unwrap();
        assert_eq!(probes[0].buffer_term, 1.0);
    }

    #[test]
    fn sizes_that_are_not_rows_are_refused() {
        let dac = learner(Alpha::Fixed(0.5), 0.0, 0.5, 0.0);
        assert!(dac.probe(&[0.0, 1.0], &[0.0], 8, 0).is_err());
        assert!(dac.probe(&[0.0], &[0.0], 0, 0).is_err());
    }
}
