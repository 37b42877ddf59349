//! The learning side of a run, shared by `dac train` and the learner node so that only the
//! transport differs. [`Learner`] trains: the DAC learner, its replay buffer, and the schedule
//! (`updates_per_step` updates per stored transition once the buffer holds `learning_starts`).
//! [`Actor`] acts: uniform random actions during warm-up, samples of a copy of the policy
//! after. The node runs the two on separate threads; `dac train` runs them in turn.

use crate::algorithm::policy_copy::{PolicyCopy, PolicyCopyState};
use crate::algorithm::{Batch, Dac, UpdateError, UpdateStats};
use crate::config::RunConfig;
use crate::replay::ReplayBuffer;
use crate::transition::Transition;
use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The replay buffer's file in a checkpoint folder.
pub const REPLAY_FILE: &str = "replay.safetensors";
const SCHEDULE_FILE: &str = "schedule.json";
const ACTING_FILE: &str = "acting.json";
/// A run folder's record of the builds that ran it, a row per start or resume.
pub const BUILDS_FILE: &str = "builds.csv";

pub struct Learner {
    pub dac: Dac,
    pub replay: ReplayBuffer,
    learning_starts: u64,
    updates_per_step: u32,
    batch_size: usize,
    /// Minibatch sampling.
    sample_rng: ChaCha8Rng,
    /// The statistics of the latest update.
    pub last_stats: UpdateStats,
    /// Transitions stored over the whole run (the buffer keeps the latest `replay_capacity`).
    pub stored_total: u64,
    pub health: Health,
}

/// Updates a run could not apply, and what was done about them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Health {
    /// Updates refused because their results were not finite.
    pub discarded_updates: u64,
    /// Transitions removed from the buffer for making an update non-finite.
    pub removed_transitions: u64,
    /// Refused updates since the last one applied.
    pub discarded_in_a_row: u32,
}

/// Refused updates in a row after which learning stops for the run (acting goes on with the
/// last finite policy): something other than a few bad transitions is wrong.
pub const MAX_DISCARDED_IN_A_ROW: u32 = 10;

impl Health {
    /// Whether learning has stopped.
    pub fn halted(&self) -> bool {
        self.discarded_in_a_row >= MAX_DISCARDED_IN_A_ROW
    }
}

/// Whether the learner can take `transition`: every value finite in the float32 form the
/// updates read, the reward after scaling by `reward_scale` included.
pub fn learnable(transition: &Transition, reward_scale: f64) -> bool {
    let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
    finite(&transition.observation)
        && finite(&transition.action)
        && finite(&transition.next_observation)
        && (transition.reward as f32 * reward_scale as f32).is_finite()
}

/// What a checkpoint keeps beside the learner's networks and the buffer.
#[derive(Serialize, Deserialize)]
struct ScheduleState {
    sample_rng: ChaCha8Rng,
    last_stats: UpdateStats,
    #[serde(default)]
    stored_total: u64,
    #[serde(default)]
    health: Health,
}

impl Learner {
    pub fn new(config: &RunConfig, observation_size: usize, action_size: usize) -> Result<Self> {
        let seed = config.train.seed;
        Ok(Self {
            dac: Dac::new(config.dac.clone(), observation_size, action_size, seed)?,
            replay: ReplayBuffer::new(config.train.replay_capacity, observation_size, action_size),
            learning_starts: config.train.learning_starts,
            updates_per_step: config.train.updates_per_step,
            batch_size: config.dac.batch_size,
            sample_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x7361_6d70),
            last_stats: UpdateStats::default(),
            stored_total: 0,
            health: Health::default(),
        })
    }

    /// Stores a transition; returns the updates it schedules.
    pub fn store(&mut self, transition: &Transition) -> Result<u32> {
        self.replay.push(transition)?;
        self.stored_total += 1;
        Ok(if self.replay.len() as u64 >= self.learning_starts {
            self.updates_per_step
        } else {
            0
        })
    }

    /// One update on a minibatch drawn from the buffer; whether it was applied. One whose
    /// results are not finite changes nothing, and the transitions it can blame leave the
    /// buffer; after [`MAX_DISCARDED_IN_A_ROW`] such updates, learning stops ([`Health`]).
    pub fn update(&mut self) -> Result<bool> {
        // Removals can empty the buffer below what the schedule counted on.
        if self.health.halted() || self.replay.is_empty() {
            return Ok(false);
        }
        let sample = self.replay.sample(self.batch_size, &mut self.sample_rng);
        let batch = Batch::from_rows(
            sample.obs,
            sample.actions,
            sample.rewards,
            sample.next_obs,
            sample.terminated,
        )?;
        match self.dac.update(&batch) {
            Ok(stats) => {
                self.last_stats = stats;
                self.health.discarded_in_a_row = 0;
                Ok(true)
            }
            Err(UpdateError::NonFinite { rows }) => {
                let blamed: Vec<usize> = rows.iter().map(|&row| sample.indices[row]).collect();
                self.health.removed_transitions += self.replay.remove(&blamed) as u64;
                self.health.discarded_updates += 1;
                self.health.discarded_in_a_row += 1;
                Ok(false)
            }
            Err(e) => Err(e.into()),
        }
    }

    /// Stores a transition and runs the updates it schedules.
    pub fn observe(&mut self, transition: &Transition) -> Result<()> {
        for _ in 0..self.store(transition)? {
            self.update()?;
        }
        Ok(())
    }

    /// Writes the learner, the buffer and the sampling generator into `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        self.dac.save(dir)?;
        self.replay.save(&dir.join(REPLAY_FILE))?;
        let state = ScheduleState {
            sample_rng: self.sample_rng.clone(),
            last_stats: self.last_stats.clone(),
            stored_total: self.stored_total,
            health: self.health.clone(),
        };
        write_json(&dir.join(SCHEDULE_FILE), &state)
    }

    /// Restores what [`Learner::save`] wrote, under the schedule of `config`, on its backend.
    pub fn load(dir: &Path, config: &RunConfig) -> Result<Self> {
        let mut dac = Dac::load(dir)?;
        dac.set_backend(config.dac.backend)?;
        let mut learner = Self::new(config, dac.obs_size(), dac.action_size())?;
        learner.dac = dac;
        learner.replay = ReplayBuffer::load(&dir.join(REPLAY_FILE), config.train.replay_capacity)?;
        let state: ScheduleState = read_json(&dir.join(SCHEDULE_FILE))?;
        (
            learner.sample_rng,
            learner.last_stats,
            learner.stored_total,
            learner.health,
        ) = (
            state.sample_rng,
            state.last_stats,
            state.stored_total,
            state.health,
        );
        Ok(learner)
    }
}

/// The acting side: uniform random actions during warm-up, then samples of a copy of the policy.
pub struct Actor {
    pub policy: PolicyCopy,
    warmup_steps: u64,
    warmup_rng: ChaCha8Rng,
}

#[derive(Serialize, Deserialize)]
struct ActorState {
    /// Named as checkpoints already written name it.
    #[serde(rename = "actor")]
    policy: PolicyCopyState,
    warmup_rng: ChaCha8Rng,
}

impl Actor {
    /// Acts with `dac`'s policy, with generators seeded from the config's seed.
    pub fn new(dac: &Dac, config: &RunConfig) -> Self {
        let seed = config.train.seed;
        Self {
            policy: PolicyCopy::new(dac, seed),
            warmup_steps: config.train.warmup(),
            warmup_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x7761_726d),
        }
    }

    /// The action in [-1, 1] for `obs`, the `env_step`-th observation answered: uniform random
    /// during warm-up, a sample of the policy after.
    pub fn act(&mut self, obs: &[f32], env_step: u64) -> Result<Vec<f32>> {
        if env_step < self.warmup_steps {
            Ok((0..self.policy.action_size())
                .map(|_| self.warmup_rng.random_range(-1.0f32..=1.0))
                .collect())
        } else {
            self.policy.act(obs, false)
        }
    }

    /// Writes the generators' state into `dir` (the policy is the learner's).
    pub fn save(&self, dir: &Path) -> Result<()> {
        write_json(
            &dir.join(ACTING_FILE),
            &ActorState {
                policy: self.policy.state(),
                warmup_rng: self.warmup_rng.clone(),
            },
        )
    }

    /// The actor as [`Actor::save`] left it, with `dac`'s policy.
    pub fn load(dir: &Path, dac: &Dac, config: &RunConfig) -> Result<Self> {
        let mut actor = Self::new(dac, config);
        let state: ActorState = read_json(&dir.join(ACTING_FILE))?;
        actor.policy.restore(state.policy);
        actor.warmup_rng = state.warmup_rng;
        Ok(actor)
    }
}

/// Writes a checkpoint into `dir` through `write`, replacing the one there, so that at every
/// moment one checkpoint can be loaded ([`load_checkpoint`]): the new one is written beside it
/// first, the old one moved aside to [`previous_checkpoint`], the new one moved in, and only
/// then the old one removed. A crash mid-write leaves the old one in place; a crash between the
/// two moves leaves it aside, where loading finds it. A write that fails (a full disk) leaves
/// the old one as it was, and what it wrote is removed again.
pub fn save_checkpoint(dir: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let staging = dir.with_extension("partial");
    let _ = std::fs::remove_dir_all(&staging);
    let written = std::fs::create_dir_all(&staging)
        .with_context(|| format!("cannot create {}", staging.display()))
        .and_then(|()| write(&staging));
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    let previous = previous_checkpoint(dir);
    let _ = std::fs::remove_dir_all(&previous);
    if dir.exists() {
        std::fs::rename(dir, &previous)
            .with_context(|| format!("cannot move the old checkpoint to {}", previous.display()))?;
    }
    std::fs::rename(&staging, dir)
        .with_context(|| format!("cannot move the checkpoint into {}", dir.display()))?;
    let _ = std::fs::remove_dir_all(&previous);
    Ok(())
}

/// Where the checkpoint `dir` is kept while [`save_checkpoint`] swaps in its successor.
pub fn previous_checkpoint(dir: &Path) -> PathBuf {
    dir.with_extension("previous")
}

/// `load` of the checkpoint in `dir`, or, where that fails and the previous one is still there
/// (a crash mid-swap), of the previous one, with a warning.
pub fn load_checkpoint<T>(dir: &Path, load: impl Fn(&Path) -> Result<T>) -> Result<T> {
    let error = match load(dir) {
        Ok(loaded) => return Ok(loaded),
        Err(error) => error,
    };
    let previous = previous_checkpoint(dir);
    if !previous.is_dir() {
        return Err(error);
    }
    log::warn!(
        "the checkpoint {} does not load ({error:#}): loading the one before it, {}",
        dir.display(),
        previous.display()
    );
    load(&previous).with_context(|| {
        format!(
            "neither {} ({error:#}) nor {} loads",
            dir.display(),
            previous.display()
        )
    })
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    std::fs::write(path, serde_json::to_string(value)?)
        .with_context(|| format!("cannot write {}", path.display()))
}

fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not what a checkpoint writes there", path.display()))
}

/// Adds this start's row to the run folder `out`'s builds.csv (making the folder): the env step
/// it starts from and the build that runs it. A seed retrains a run bit for bit only on the same
/// build, and a resumed run may have been continued by another.
pub fn record_build(out: &Path, from_env_steps: u64) -> Result<()> {
    use std::io::Write;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join(BUILDS_FILE);
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    let header = file.metadata()?.len() == 0;
    let mut row = String::new();
    if header {
        row += "from_env_steps,version,build\n";
    }
    row += &format!(
        "{from_env_steps},{},{}\n",
        env!("CARGO_PKG_VERSION"),
        crate::BUILD
    );
    file.write_all(row.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algorithm::DacConfig;
    use crate::config::TrainConfig;

    fn learner(batch_size: usize) -> Learner {
        Learner::new(&config(batch_size), 2, 1).unwrap()
    }

    fn config(batch_size: usize) -> RunConfig {
        RunConfig {
            train: TrainConfig {
                replay_capacity: 1000,
                learning_starts: 1,
                ..TrainConfig::default()
            },
            dac: DacConfig {
                hidden: vec![16, 16],
                batch_size,
                ..DacConfig::default()
            },
        }
    }

    fn transition(k: u32, reward: f64) -> Transition {
        let x = k as f32 / 100.0;
        Transition {
            env_id: 0,
            episode: 0,
            step: k,
            observation: vec![x, -x],
            action: vec![0.5 - x],
            reward,
            next_observation: vec![x, x],
            terminated: false,
            truncated: false,
        }
    }

    /// A checkpoint of a learner that stored `n` transitions, in a fresh scratch folder (removed
    /// with the returned guard).
    fn saved(n: u32) -> (tempfile::TempDir, PathBuf, RunConfig) {
        let root = tempfile::tempdir().unwrap();
        let mut l = learner(4);
        for k in 0..n {
            l.store(&transition(k, 1.0)).unwrap();
        }
        let dir = root.path().join("checkpoint");
        save_checkpoint(&dir, |d| l.save(d)).unwrap();
        (root, dir, config(4))
    }

    fn stored(dir: &Path, config: &RunConfig) -> Result<u64> {
        load_checkpoint(dir, |d| Learner::load(d, config)).map(|l| l.stored_total)
    }

    #[test]
    fn a_checkpoint_can_be_loaded_at_every_point_of_its_swap() {
        let (_root, dir, config) = saved(5);
        let mut next = learner(4);
        for k in 0..9 {
            next.store(&transition(k, 2.0)).unwrap();
        }
        // A crash while writing the new one: the old one is untouched.
        let failed = save_checkpoint(&dir, |d| {
            next.save(d)?;
            anyhow::bail!("killed mid-write")
        });
        assert!(failed.is_err());
        assert_eq!(stored(&dir, &config).unwrap(), 5);
        // A crash after the old one moved aside, before the new one moved in: the old one.
        std::fs::rename(&dir, previous_checkpoint(&dir)).unwrap();
        assert!(!dir.exists());
        assert_eq!(stored(&dir, &config).unwrap(), 5);
        // The next save completes the swap and leaves no previous behind.
        save_checkpoint(&dir, |d| next.save(d)).unwrap();
        assert_eq!(stored(&dir, &config).unwrap(), 9);
        assert!(!previous_checkpoint(&dir).exists());
    }

    #[test]
    fn a_damaged_checkpoint_falls_back_to_the_previous_and_says_why_when_both_fail() {
        let (_root, dir, config) = saved(3);
        // As a crash mid-swap leaves it: the old one aside, a damaged one in place.
        std::fs::rename(&dir, previous_checkpoint(&dir)).unwrap();
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(SCHEDULE_FILE), "{").unwrap();
        assert_eq!(stored(&dir, &config).unwrap(), 3);
        std::fs::remove_dir_all(previous_checkpoint(&dir)).unwrap();
        let error = format!("{:#}", stored(&dir, &config).unwrap_err());
        assert!(error.contains(&dir.display().to_string()), "{error}");
    }

    #[test]
    fn learnable_means_finite_as_float32_after_scaling() {
        assert!(learnable(&transition(1, 3e38), 1.0));
        assert!(!learnable(&transition(1, 3e38), 2.0));
        assert!(!learnable(&transition(1, 1e300), 1.0));
        assert!(!learnable(&transition(1, f64::NAN), 1.0));
        let mut t = transition(1, 0.0);
        t.next_observation[1] = f32::INFINITY;
        assert!(!learnable(&t, 1.0));
    }

    /// A transition whose reward overflows the Q loss is removed by the first update that
    /// draws it; every other stays, the updates go on, the policy stays finite.
    #[test]
    fn a_transition_that_makes_updates_non_finite_leaves_the_buffer() {
        let mut learner = learner(64);
        for k in 0..100 {
            learner
                .store(&transition(k, if k == 42 { 1e30 } else { 0.1 }))
                .unwrap();
        }
        let applied = (0..40).filter(|_| learner.update().unwrap()).count();
        assert_eq!(learner.health.removed_transitions, 1);
        assert_eq!(
            (learner.health.discarded_updates as usize, applied),
            (1, 39)
        );
        assert_eq!(learner.replay.len(), 99);
        assert!((0..99).all(|i| learner.replay.get(i).unwrap().step != 42));
        assert!(
            learner
                .dac
                .named_params()
                .unwrap()
                .iter()
                .all(|(_, m)| m.data().iter().all(|v| v.is_finite()))
        );
    }

    /// When updates keep failing, learning stops after MAX_DISCARDED_IN_A_ROW and changes
    /// nothing more.
    #[test]
    fn learning_halts_after_too_many_refused_updates_in_a_row() {
        let mut learner = learner(2);
        for k in 0..500 {
            learner.store(&transition(k, 1e30)).unwrap();
        }
        for _ in 0..MAX_DISCARDED_IN_A_ROW + 5 {
            assert!(!learner.update().unwrap());
        }
        assert!(learner.health.halted());
        assert_eq!(
            learner.health.discarded_updates,
            u64::from(MAX_DISCARDED_IN_A_ROW)
        );
        assert_eq!(learner.dac.updates(), 0);
        assert_eq!(
            learner.replay.len() as u64,
            500 - learner.health.removed_transitions
        );
    }
}
