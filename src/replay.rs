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
pub struct Minibatch {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    pub next_obs: Vec<f32>,
    /// 1.0 where terminated, else 0.0.
    pub terminated: Vec<f32>,
    /// Each row's age index in the buffer (0 = oldest), for [`ReplayBuffer::remove`].
    pub indices: Vec<usize>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReplayError {
    #[error("transition has {field} of size {got}, buffer expects {expected}")]
    WrongSize {
        field: &'static str,
        expected: usize,
        got: usize,
    },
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

    /// Stores a transition, overwriting the oldest when full. Wrong sizes and values that are
    /// not finite are refused (nothing is written); the reward counts as not finite when its
    /// float32 form, which the updates read, is not.
    pub fn push(&mut self, t: &Transition) -> Result<(), ReplayError> {
        let check = |field, expected, got| {
            if expected == got {
                Ok(())
            } else {
                Err(ReplayError::WrongSize {
                    field,
                    expected,
                    got,
                })
            }
        };
        check("observation", self.obs_size, t.observation.len())?;
        check("action", self.action_size, t.action.len())?;
        check("next_observation", self.obs_size, t.next_observation.len())?;
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        for (name, ok) in [
            ("observation", finite(&t.observation)),
            ("action", finite(&t.action)),
            ("next_observation", finite(&t.next_observation)),
            ("reward", (t.reward as f32).is_finite()),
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
        let i = self.slot(index);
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

    /// The slot holding the `index`-th oldest transition.
    fn slot(&self, index: usize) -> usize {
        (self.head + self.capacity - self.len + index) % self.capacity
    }

    /// `batch` transitions drawn uniformly with replacement.
    pub fn sample(&self, batch: usize, rng: &mut ChaCha8Rng) -> Minibatch {
        let (o, a) = (self.obs_size, self.action_size);
        let mut out = Minibatch {
            obs: Vec::with_capacity(batch * o),
            actions: Vec::with_capacity(batch * a),
            rewards: Vec::with_capacity(batch),
            next_obs: Vec::with_capacity(batch * o),
            terminated: Vec::with_capacity(batch),
            indices: Vec::with_capacity(batch),
        };
        for _ in 0..batch {
            // Drawn by age, not slot, so that a buffer saved and reloaded oldest-first samples
            // the same transitions.
            let index = rng.random_range(0..self.len);
            out.indices.push(index);
            let i = self.slot(index);
            out.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            out.actions
                .extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            out.rewards.push(self.rewards[i] as f32);
            out.next_obs
                .extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            out.terminated
                .push(if self.terminated[i] { 1.0 } else { 0.0 });
        }
        out
    }
}

impl ReplayBuffer {
    /// Removes the transitions at these age indices (repeats allowed); returns how many went.
    /// Each place is filled by the newest transition, so the others keep their slots; the
    /// newest then counts as older than it was (it is overwritten sooner), which sampling,
    /// being uniform, does not notice.
    pub fn remove(&mut self, indices: &[usize]) -> usize {
        let mut indices: Vec<usize> = indices.iter().copied().filter(|&i| i < self.len).collect();
        indices.sort_unstable();
        indices.dedup();
        // Highest first: the newest is moved only once nothing above it is still to go.
        for &index in indices.iter().rev() {
            let (hole, newest) = (self.slot(index), self.slot(self.len - 1));
            if hole != newest {
                self.move_slot(newest, hole);
            }
            self.head = (self.head + self.capacity - 1) % self.capacity;
            self.len -= 1;
        }
        indices.len()
    }

    fn move_slot(&mut self, from: usize, to: usize) {
        let (o, a) = (self.obs_size, self.action_size);
        self.obs.copy_within(from * o..(from + 1) * o, to * o);
        self.actions.copy_within(from * a..(from + 1) * a, to * a);
        self.next_obs.copy_within(from * o..(from + 1) * o, to * o);
        self.rewards[to] = self.rewards[from];
        self.origin[to] = self.origin[from];
        self.terminated[to] = self.terminated[from];
        self.truncated[to] = self.truncated[from];
    }
}

/// Writing the held transitions, oldest first, to a safetensors file and reading them back.
impl ReplayBuffer {
    pub fn save(&self, path: &std::path::Path) -> candle_core::Result<()> {
        use candle_core::{Device, Tensor};
        let held: Vec<Transition> = (0..self.len).filter_map(|i| self.get(i)).collect();
        let n = held.len();
        let flat = |f: fn(&Transition) -> &[f32]| {
            held.iter()
                .flat_map(|t| f(t).iter().copied())
                .collect::<Vec<f32>>()
        };
        let dev = &Device::Cpu;
        let tensors = std::collections::HashMap::from([
            (
                "observation",
                Tensor::from_vec(flat(|t| &t.observation), (n, self.obs_size), dev)?,
            ),
            (
                "action",
                Tensor::from_vec(flat(|t| &t.action), (n, self.action_size), dev)?,
            ),
            (
                "next_observation",
                Tensor::from_vec(flat(|t| &t.next_observation), (n, self.obs_size), dev)?,
            ),
            (
                "reward",
                Tensor::from_vec(held.iter().map(|t| t.reward).collect::<Vec<f64>>(), n, dev)?,
            ),
            (
                "terminated",
                Tensor::from_vec(
                    held.iter()
                        .map(|t| u8::from(t.terminated))
                        .collect::<Vec<u8>>(),
                    n,
                    dev,
                )?,
            ),
            (
                "truncated",
                Tensor::from_vec(
                    held.iter()
                        .map(|t| u8::from(t.truncated))
                        .collect::<Vec<u8>>(),
                    n,
                    dev,
                )?,
            ),
            (
                "env_id",
                Tensor::from_vec(held.iter().map(|t| t.env_id).collect::<Vec<u32>>(), n, dev)?,
            ),
            (
                "episode",
                Tensor::from_vec(
                    held.iter().map(|t| t.episode as i64).collect::<Vec<i64>>(),
                    n,
                    dev,
                )?,
            ),
            (
                "step",
                Tensor::from_vec(held.iter().map(|t| t.step).collect::<Vec<u32>>(), n, dev)?,
            ),
        ]);
        candle_core::safetensors::save(&tensors, path)
    }

    /// Reads a file written by [`ReplayBuffer::save`] into a buffer of `capacity`.
    pub fn load(path: &std::path::Path, capacity: usize) -> anyhow::Result<Self> {
        Self::read(path, Some(capacity))
    }

    /// Reads a file written by [`ReplayBuffer::save`] into a buffer just large enough for it.
    pub fn load_whole(path: &std::path::Path) -> anyhow::Result<Self> {
        Self::read(path, None)
    }

    fn read(path: &std::path::Path, capacity: Option<usize>) -> anyhow::Result<Self> {
        use anyhow::Context;
        let tensors = candle_core::safetensors::load(path, &candle_core::Device::Cpu)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let get = |name: &str| {
            tensors
                .get(name)
                .with_context(|| format!("{} lacks {name}", path.display()))
        };
        let (n, obs_size) = get("observation")?.dims2()?;
        let action_size = get("action")?.dims2()?.1;
        let obs = get("observation")?.to_vec2::<f32>()?;
        let actions = get("action")?.to_vec2::<f32>()?;
        let next = get("next_observation")?.to_vec2::<f32>()?;
        let rewards = get("reward")?.to_vec1::<f64>()?;
        let terminated = get("terminated")?.to_vec1::<u8>()?;
        let truncated = get("truncated")?.to_vec1::<u8>()?;
        let env_ids = get("env_id")?.to_vec1::<u32>()?;
        let episodes = get("episode")?.to_vec1::<i64>()?;
        let steps = get("step")?.to_vec1::<u32>()?;
        let mut buffer = Self::new(capacity.unwrap_or(n), obs_size, action_size);
        for i in 0..n {
            buffer.push(&Transition {
                env_id: env_ids[i],
                episode: episodes[i] as u64,
                step: steps[i],
                observation: obs[i].clone(),
                action: actions[i].clone(),
                reward: rewards[i],
                next_observation: next[i].clone(),
                terminated: terminated[i] != 0,
                truncated: truncated[i] != 0,
            })?;
        }
        Ok(buffer)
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
        assert_eq!(
            held,
            (6..10).map(|k| transition(k as f32)).collect::<Vec<_>>()
        );
        assert_eq!(buffer.get(4), None);
    }

    #[test]
    fn terminated_and_truncated_stay_apart() {
        let mut buffer = ReplayBuffer::new(8, 2, 1);
        for k in [3.0, 5.0, 15.0] {
            buffer.push(&transition(k)).unwrap();
        }
        let flags: Vec<(bool, bool)> = (0..3)
            .map(|i| buffer.get(i).map(|t| (t.terminated, t.truncated)).unwrap())
            .collect();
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
        assert!(
            counts.iter().all(|&c| (800..1200).contains(&c)),
            "{counts:?}"
        );
        // Rows stay aligned across columns.
        for (i, row) in a.obs.chunks(2).enumerate() {
            assert_eq!(a.rewards[i], row[0] * 2.0);
            assert_eq!(a.next_obs[2 * i], row[0] + 1.0);
        }
    }

    #[test]
    fn a_saved_wrapped_buffer_samples_the_same_after_loading() {
        let mut buffer = ReplayBuffer::new(5, 2, 1);
        for k in 0..13 {
            buffer.push(&transition(k as f32)).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("replay.safetensors");
        buffer.save(&path).unwrap();
        let loaded = ReplayBuffer::load(&path, 5).unwrap();
        assert_eq!(
            (0..5).map(|i| loaded.get(i)).collect::<Vec<_>>(),
            (0..5).map(|i| buffer.get(i)).collect::<Vec<_>>()
        );
        let draw = |b: &ReplayBuffer| b.sample(32, &mut ChaCha8Rng::seed_from_u64(4));
        assert_eq!(draw(&loaded), draw(&buffer));
    }

    #[test]
    fn bad_transitions_are_refused_and_nothing_is_written() {
        let mut buffer = ReplayBuffer::new(4, 2, 1);
        let mut t = transition(1.0);
        t.action.push(0.0);
        assert_eq!(
            buffer.push(&t),
            Err(ReplayError::WrongSize {
                field: "action",
                expected: 1,
                got: 2
            })
        );
        for reward in [f64::NAN, f64::INFINITY, 1e300, -4e38] {
            let mut t = transition(1.0);
            t.reward = reward;
            assert_eq!(
                buffer.push(&t),
                Err(ReplayError::NotFinite("reward")),
                "{reward}"
            );
        }
        assert!(buffer.is_empty());
    }

    #[test]
    fn removal_keeps_every_other_transition_whole() {
        for (pushed, remove) in [
            (3, vec![0]),
            (3, vec![2]),
            (4, vec![1, 1, 3]),
            (9, vec![0, 3, 2]),
            (9, vec![3, 2, 1, 0]),
            (9, vec![7]),
        ] {
            let mut buffer = ReplayBuffer::new(4, 2, 1);
            for k in 0..pushed {
                buffer.push(&transition(k as f32)).unwrap();
            }
            let before: Vec<Transition> = (0..buffer.len()).filter_map(|i| buffer.get(i)).collect();
            let removed = buffer.remove(&remove);
            let mut want: Vec<Transition> = before
                .iter()
                .enumerate()
                .filter(|(i, _)| !remove.contains(i))
                .map(|(_, t)| t.clone())
                .collect();
            let mut got: Vec<Transition> =
                (0..buffer.len()).filter_map(|i| buffer.get(i)).collect();
            assert_eq!(removed, before.len() - want.len(), "{pushed} {remove:?}");
            let key = |t: &Transition| (t.episode, t.step);
            want.sort_by_key(key);
            got.sort_by_key(key);
            assert_eq!(got, want, "{pushed} pushed, {remove:?} removed");
            // The freed places are written next, and the buffer still wraps correctly.
            for k in 100..106 {
                buffer.push(&transition(k as f32)).unwrap();
            }
            let held: Vec<Transition> = (0..4).filter_map(|i| buffer.get(i)).collect();
            assert_eq!(
                held,
                (102..106).map(|k| transition(k as f32)).collect::<Vec<_>>()
            );
        }
    }
}
