//! The replay buffer: a columnar ring buffer of transitions with seeded uniform sampling.
//! `terminated` and `truncated` are kept apart: only `terminated` stops bootstrapping.

use crate::transition::Transition;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_size: usize,
    action_size: usize,
    /// Next slot to write.
    head: usize,
    len: usize,
    /// (env_id, episode, step) of each transition.
    origin: Vec<(u32, u64, u32)>,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f64>,
    next_obs: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

/// A sampled minibatch, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    pub next_obs: Vec<f32>,
    /// 1.0 where terminated, else 0.0.
    pub terminated: Vec<f32>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReplayError {
    #[error("transition has {field} of size {got}, buffer expects {expected}")]
    WrongSize { field: &'static str, expected: usize, got: usize },
    #[error("transition has a non-finite {0}")]
    NotFinite(&'static str),
}

impl ReplayBuffer {
    pub fn new(capacity: usize, obs_size: usize, action_size: usize) -> Self {
        Self {
            capacity,
            obs_size,
            action_size,
            head: 0,
            len: 0,
            origin: vec![(0, 0, 0); capacity],
            obs: vec![0.0; capacity * obs_size],
            actions: vec![0.0; capacity * action_size],
            rewards: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_size],
            terminated: vec![false; capacity],
            truncated: vec![false; capacity],
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Stores a transition, overwriting the oldest when full. Wrong sizes and non-finite values
    /// are refused (nothing is written).
    pub fn push(&mut self, t: &Transition) -> Result<(), ReplayError> {
        let check = |field, expected, got| if expected == got { Ok(()) } else { Err(ReplayError::WrongSize { field, expected, got }) };
        check("observation", self.obs_size, t.observation.len())?;
        check("action", self.action_size, t.action.len())?;
        check("next_observation", self.obs_size, t.next_observation.len())?;
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        for (name, ok) in [
            ("observation", finite(&t.observation)),
            ("action", finite(&t.action)),
            ("next_observation", finite(&t.next_observation)),
            ("reward", t.reward.is_finite()),
        ] {
            if !ok {
                return Err(ReplayError::NotFinite(name));
            }
        }
        let i = self.head;
        let (o, a) = (self.obs_size, self.action_size);
        self.obs[i * o..(i + 1) * o].copy_from_slice(&t.observation);
        self.actions[i * a..(i + 1) * a].copy_from_slice(&t.action);
        self.next_obs[i * o..(i + 1) * o].copy_from_slice(&t.next_observation);
        self.rewards[i] = t.reward;
        self.origin[i] = (t.env_id, t.episode, t.step);
        self.terminated[i] = t.terminated;
        self.truncated[i] = t.truncated;
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        Ok(())
    }

    /// The transition in slot order `index` (0 = oldest still held).
    pub fn get(&self, index: usize) -> Option<Transition> {
        if index >= self.len {
            return None;
        }
        let i = (self.head + self.capacity - self.len + index) % self.capacity;
        let (o, a) = (self.obs_size, self.action_size);
        let (env_id, episode, step) = self.origin[i];
        Some(Transition {
            env_id,
            episode,
            step,
            observation: self.obs[i * o..(i + 1) * o].to_vec(),
            action: self.actions[i * a..(i + 1) * a].to_vec(),
            reward: self.rewards[i],
            next_observation: self.next_obs[i * o..(i + 1) * o].to_vec(),
            terminated: self.terminated[i],
            truncated: self.truncated[i],
        })
    }

    /// `batch` transitions drawn uniformly with replacement.
    pub fn sample(&self, batch: usize, rng: &mut ChaCha8Rng) -> Sample {
        let (o, a) = (self.obs_size, self.action_size);
        let mut out = Sample {
            obs: Vec::with_capacity(batch * o),
            actions: Vec::with_capacity(batch * a),
            rewards: Vec::with_capacity(batch),
            next_obs: Vec::with_capacity(batch * o),
            terminated: Vec::with_capacity(batch),
        };
        for _ in 0..batch {
            let i = rng.random_range(0..self.len);
            out.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            out.actions.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            out.rewards.push(self.rewards[i] as f32);
            out.next_obs.extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            out.terminated.push(if self.terminated[i] { 1.0 } else { 0.0 });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn transition(k: f32) -> Transition {
        Transition {
            env_id: 1,
            episode: k as u64 / 4,
            step: k as u32 % 4,
            observation: vec![k, -k],
            action: vec![k / 10.0],
            reward: f64::from(k) * 2.0,
            next_observation: vec![k + 1.0, -k - 1.0],
            terminated: k as i32 % 3 == 0,
            truncated: k as i32 % 5 == 0,
        }
    }

    #[test]
    fn wraps_around_keeping_the_newest() {
        let mut buffer = ReplayBuffer::new(4, 2, 1);
        for k in 0..10 {
            buffer.push(&transition(k as f32)).unwrap();
        }
        assert_eq!(buffer.len(), 4);
        let held: Vec<Transition> = (0..4).map(|i| buffer.get(i).unwrap()).collect();
        assert_eq!(held, (6..10).map(|k| transition(k as f32)).collect::<Vec<_>>());
        assert_eq!(buffer.get(4), None);
    }

    #[test]
    fn terminated_and_truncated_stay_apart() {
        let mut buffer = ReplayBuffer::new(8, 2, 1);
        for k in [3.0, 5.0, 15.0] {
            buffer.push(&transition(k)).unwrap();
        }
        let flags: Vec<(bool, bool)> = (0..3).map(|i| buffer.get(i).map(|t| (t.terminated, t.truncated)).unwrap()).collect();
        assert_eq!(flags, vec![(true, false), (false, true), (true, true)]);
    }

    #[test]
    fn sampling_is_seeded_and_uniform() {
        let mut buffer = ReplayBuffer::new(16, 2, 1);
        for k in 0..16 {
            buffer.push(&transition(k as f32)).unwrap();
        }
        let a = buffer.sample(64, &mut ChaCha8Rng::seed_from_u64(9));
        let b = buffer.sample(64, &mut ChaCha8Rng::seed_from_u64(9));
        assert_eq!(a, b);
        let big = buffer.sample(16_000, &mut ChaCha8Rng::seed_from_u64(1));
        let mut counts = [0usize; 16];
        for row in big.obs.chunks(2) {
            counts[row[0] as usize] += 1;
        }
        assert!(counts.iter().all(|&c| (800..1200).contains(&c)), "{counts:?}");
        // Rows stay aligned across columns.
        for (i, row) in a.obs.chunks(2).enumerate() {
            assert_eq!(a.rewards[i], row[0] * 2.0);
            assert_eq!(a.next_obs[2 * i], row[0] + 1.0);
        }
    }

    #[test]
    fn bad_transitions_are_refused_and_nothing_is_written() {
        let mut buffer = ReplayBuffer::new(4, 2, 1);
        let mut t = transition(1.0);
        t.action.push(0.0);
        assert_eq!(buffer.push(&t), Err(ReplayError::WrongSize { field: "action", expected: 1, got: 2 }));
        let mut t = transition(1.0);
        t.reward = f64::NAN;
        assert_eq!(buffer.push(&t), Err(ReplayError::NotFinite("reward")));
        assert!(buffer.is_empty());
    }
}
