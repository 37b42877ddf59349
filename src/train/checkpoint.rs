//! Checkpoints of a `dac train` run: the learner (its own files), the replay buffer, and the
//! rest of the run (counters, both envs' exact state, RNGs, metrics) in trainer.json. Resuming
//! from one continues exactly like the uninterrupted run.

use super::config::Resolved;
use super::metrics::MetricsRow;
use super::{Progress, Trainer};
use crate::dac::{Dac, UpdateStats};
use crate::env::{CellVisits, EnvSnapshot};
use crate::replay::ReplayBuffer;
use anyhow::{Context, Result};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

const REPLAY_FILE: &str = "replay.safetensors";
const TRAINER_FILE: &str = "trainer.json";

#[derive(Serialize, Deserialize)]
struct TrainerState {
    config: Resolved,
    progress: Progress,
    obs: Vec<f64>,
    env: EnvSnapshot,
    eval_env: EnvSnapshot,
    sample_rng: ChaCha8Rng,
    warmup_rng: ChaCha8Rng,
    visits: Option<CellVisits>,
    metrics: Vec<MetricsRow>,
    last_stats: UpdateStats,
}

impl Trainer {
    /// Writes a checkpoint into `dir`, replacing the one there.
    pub fn save(&self, dir: &Path) -> Result<()> {
        // Write beside, then swap, so that a crash mid-write leaves the previous checkpoint.
        let staging = dir.with_extension("partial");
        let _ = std::fs::remove_dir_all(&staging);
        self.dac.save(&staging)?;
        self.replay.save(&staging.join(REPLAY_FILE))?;
        let state = TrainerState {
            config: self.config.clone(),
            progress: self.progress.clone(),
            obs: self.obs.clone(),
            env: self.env.snapshot(),
            eval_env: self.eval_env.snapshot(),
            sample_rng: self.sample_rng.clone(),
            warmup_rng: self.warmup_rng.clone(),
            visits: self.visits.clone(),
            metrics: self.metrics.clone(),
            last_stats: self.last_stats.clone(),
        };
        std::fs::write(staging.join(TRAINER_FILE), serde_json::to_string(&state)?)?;
        let _ = std::fs::remove_dir_all(dir);
        std::fs::rename(&staging, dir).with_context(|| format!("cannot move the checkpoint into {}", dir.display()))?;
        Ok(())
    }

    /// Restores a run from a checkpoint written by [`Trainer::save`]. `steps` (if given)
    /// replaces the run's target step count.
    pub fn resume(dir: &Path, steps: Option<u64>) -> Result<Self> {
        let path = dir.join(TRAINER_FILE);
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let state: TrainerState = serde_json::from_str(&text).with_context(|| format!("{} is not a trainer state", path.display()))?;
        let mut config = state.config;
        config.train.steps = steps.unwrap_or(config.train.steps);
        let mut trainer = Trainer::new(config)?;
        trainer.dac = Dac::load(dir)?;
        trainer.replay = ReplayBuffer::load(&dir.join(REPLAY_FILE), trainer.config.train.replay_capacity)?;
        trainer.env.restore(&state.env)?;
        trainer.eval_env.restore(&state.eval_env)?;
        trainer.progress = state.progress;
        trainer.obs = state.obs;
        trainer.sample_rng = state.sample_rng;
        trainer.warmup_rng = state.warmup_rng;
        trainer.visits = state.visits;
        trainer.metrics = state.metrics;
        trainer.last_stats = state.last_stats;
        Ok(trainer)
    }
}
