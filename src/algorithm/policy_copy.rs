//! Acting, apart from training: a copy of the policy network with a noise generator of its own.
//! The learner node acts on one thread while the DAC trains on another; the acting side takes a
//! fresh copy of the policy whenever the learner has stepped it ([`PolicySnapshot`]), so acting
//! never waits for an update.

use super::Dac;
use super::matrix::Matrix;
use super::nets::Mlp;
use super::policy::Gaussian;
use anyhow::{Result, ensure};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

pub struct PolicyCopy {
    policy: Mlp,
    obs_size: usize,
    action_size: usize,
    noise_rng: ChaCha8Rng,
    /// The learner's update count when the policy was copied.
    updates: u64,
}

/// The policy's parameters after some number of updates, handed from the training thread to
/// the acting one.
#[derive(Clone)]
pub struct PolicySnapshot {
    pub params: Vec<Matrix>,
    pub updates: u64,
}

/// What a checkpoint keeps of a policy copy (its policy is the learner's).
#[derive(Serialize, Deserialize)]
pub struct PolicyCopyState {
    noise_rng: ChaCha8Rng,
}

impl PolicyCopy {
    /// The learner's current policy, with noise drawn from a generator seeded from `seed`.
    pub fn new(dac: &Dac, seed: u64) -> Self {
        Self {
            policy: dac.policy().clone(),
            obs_size: dac.obs_size(),
            action_size: dac.action_size(),
            noise_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0061_6374_6f72),
            updates: dac.updates(),
        }
    }

    /// An action in [-1, 1] for one observation: tanh(mu) when `deterministic`, else a sample.
    pub fn act(&mut self, obs: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        ensure!(
            obs.len() == self.obs_size,
            "observation has {} values, the policy takes {}",
            obs.len(),
            self.obs_size
        );
        let obs = Matrix::from_vec(1, self.obs_size, obs.to_vec());
        let pi = Gaussian::from_head(&self.policy.forward(&[&obs]).output);
        let action = if deterministic {
            pi.mode()
        } else {
            let eps: Vec<f32> = (0..self.action_size)
                .map(|_| StandardNormal.sample(&mut self.noise_rng))
                .collect();
            pi.sample(&Matrix::from_vec(1, self.action_size, eps))
                .action
        };
        Ok(action.into_data())
    }

    /// Takes the learner's policy if it changed since the last copy.
    pub fn sync(&mut self, dac: &Dac) {
        if dac.updates() != self.updates {
            copy_params(self.policy.params_mut(), dac.policy().params());
            self.updates = dac.updates();
        }
    }

    /// Takes a snapshot's policy if it is newer than the one acting.
    pub fn sync_snapshot(&mut self, snapshot: &PolicySnapshot) {
        if snapshot.updates != self.updates {
            copy_params(self.policy.params_mut(), &snapshot.params);
            self.updates = snapshot.updates;
        }
    }

    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// The update count of the policy acting.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    pub fn state(&self) -> PolicyCopyState {
        PolicyCopyState {
            noise_rng: self.noise_rng.clone(),
        }
    }

    pub fn restore(&mut self, state: PolicyCopyState) {
        self.noise_rng = state.noise_rng;
    }
}

impl PolicySnapshot {
    pub fn of(dac: &Dac) -> Self {
        Self {
            params: dac.policy().params().to_vec(),
            updates: dac.updates(),
        }
    }

    /// Overwrites this snapshot with the learner's policy, reusing its buffers.
    pub fn update_from(&mut self, dac: &Dac) {
        copy_params(&mut self.params, dac.policy().params());
        self.updates = dac.updates();
    }
}

fn copy_params(into: &mut [Matrix], from: &[Matrix]) {
    for (to, from) in into.iter_mut().zip(from) {
        to.data_mut().copy_from_slice(from.data());
    }
}
