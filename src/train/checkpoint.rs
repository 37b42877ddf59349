//! Checkpoints of a `dac train` run: the learning side (networks, optimiser, replay buffer and
//! the schedule's generators, in their own files) and the rest of the run (counters, both envs'
//! exact state, metrics) in trainer.json. Resuming from one continues exactly like the
//! uninterrupted run.

use super::metrics::MetricsRow;
use super::{EnvironmentLoop, Progress};
use crate::algorithm::Backend;
use crate::config::RunConfig;
use crate::env::{CellVisits, EnvSnapshot};
use crate::learner::{Actor, Learner, load_checkpoint, save_checkpoint};
use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

const TRAINER_FILE: &str = "trainer.json";

#[derive(Serialize, Deserialize)]
struct LoopState {
    config: RunConfig,
    progress: Progress,
    obs: Vec<f64>,
    env: EnvSnapshot,
    eval_env: EnvSnapshot,
    visits: Option<CellVisits>,
    metrics: Vec<MetricsRow>,
}

/// What a checkpoint holds of a run's history: its metrics rows and maze visits.
#[derive(Deserialize)]
pub struct History {
    pub metrics: Vec<MetricsRow>,
    pub visits: Option<CellVisits>,
}

impl History {
    /// Reads them from the checkpoint in `dir` (or the one before it), without loading its
    /// networks and buffer.
    pub fn read(dir: &Path) -> Result<Self> {
        load_checkpoint(dir, read_state)
    }
}

/// The checkpoint's trainer.json in `dir`, whole or in part.
fn read_state<T: DeserializeOwned>(dir: &Path) -> Result<T> {
    let path = dir.join(TRAINER_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a trainer state", path.display()))
}

impl EnvironmentLoop {
    /// Writes a checkpoint into `dir`, replacing the one there.
    pub fn save(&self, dir: &Path) -> Result<()> {
        save_checkpoint(dir, |staging| {
            self.learner.save(staging)?;
            self.actor.save(staging)?;
            self.write_state(staging)
        })
    }

    fn write_state(&self, dir: &Path) -> Result<()> {
        let state = LoopState {
            config: self.config.clone(),
            progress: self.progress.clone(),
            obs: self.obs.clone(),
            env: self.env.snapshot(),
            eval_env: self.eval_env.snapshot(),
            visits: self.visits.clone(),
            metrics: self.metrics.clone(),
        };
        std::fs::write(dir.join(TRAINER_FILE), serde_json::to_string(&state)?)?;
        Ok(())
    }

    /// Restores a run from a checkpoint written by [`EnvironmentLoop::save`] (or the one before it,
    /// where a crash mid-swap left that one: [`load_checkpoint`]). `steps` (if given) replaces
    /// the run's target step count, `backend` (if given) the one that computes its updates.
    pub fn resume(dir: &Path, steps: Option<u64>, backend: Option<Backend>) -> Result<Self> {
        load_checkpoint(dir, |dir| Self::load(dir, steps, backend))
    }

    fn load(dir: &Path, steps: Option<u64>, backend: Option<Backend>) -> Result<Self> {
        let state: LoopState = read_state(dir)?;
        let mut config = state.config;
        config.train.steps = steps.unwrap_or(config.train.steps);
        config.dac.backend = backend.unwrap_or(config.dac.backend);
        let mut trainer = EnvironmentLoop::new(config)?;
        trainer.learner = Learner::load(dir, &trainer.config)?;
        trainer.actor = Actor::load(dir, &trainer.learner.dac, &trainer.config)?;
        trainer.env.restore(&state.env)?;
        trainer.eval_env.restore(&state.eval_env)?;
        trainer.progress = state.progress;
        trainer.obs = state.obs;
        trainer.visits = state.visits;
        trainer.metrics = state.metrics;
        Ok(trainer)
    }
}
