//! `dac bag train`: DAC trained from recorded bags instead of an env. The transitions
//! rebuilt from the bags (their transitions topic, their raw topics through the live join, or
//! a robot stack's log paired as robot mode pairs it)
//! fill the replay buffer, then `updates` updates run on it; the deterministic policy is
//! evaluated on the task before and after, and the checkpoint goes to `out/checkpoint`.

use super::evaluation_episode;
use crate::algorithm::UpdateStats;
use crate::algorithm::policy_copy::PolicyCopy;
use crate::config::{self, Overrides};
use crate::learner::{Learner, save_checkpoint};
use crate::record::{Source, rebuild_from};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::PathBuf;

pub struct BagTrainOptions {
    pub bags: Vec<PathBuf>,
    /// What of the bags to read.
    pub source: Source,
    pub updates: u64,
    pub config_file: Option<PathBuf>,
    pub overrides: Overrides,
    pub out: PathBuf,
    /// Deterministic episodes on the task before and after training (0: none).
    pub eval_episodes: u32,
}

#[derive(Debug, Serialize)]
pub struct BagTrainSummary {
    pub task: String,
    pub transitions: u64,
    pub updates: u64,
    pub updates_per_s: f64,
    /// Mean return of the evaluation episodes with the untrained and the trained policy.
    pub eval_return_before: Option<f64>,
    pub eval_return_after: Option<f64>,
    pub last_stats: UpdateStats,
    pub checkpoint: PathBuf,
}

pub fn train_offline(options: &BagTrainOptions) -> Result<BagTrainSummary> {
    let config = config::resolve(options.config_file.as_deref(), &options.overrides)?;
    let rebuilt = rebuild_from(&options.bags, &options.source)?;
    let Some(first) = rebuilt.transitions.first() else {
        bail!("the bags hold no transitions")
    };
    let task = config.train.env_task()?;
    let spec = task.make(config.train.seed)?.spec().clone();
    if (first.observation.len(), first.action.len()) != (spec.observation_size, spec.action_size) {
        bail!(
            "the bags' transitions have {} observation and {} action values, {} has {} and {}: give the task they were recorded on (--task)",
            first.observation.len(),
            first.action.len(),
            config.train.task,
            spec.observation_size,
            spec.action_size
        );
    }
    let mut learner = Learner::new(&config, spec.observation_size, spec.action_size)?;
    for transition in &rebuilt.transitions {
        learner.store(transition).context("a rebuilt transition")?;
    }
    let evaluate = |learner: &Learner| -> Result<Option<f64>> {
        if options.eval_episodes == 0 {
            return Ok(None);
        }
        let mut env = task.make(config.train.seed.wrapping_add(1_000_003))?;
        let mut policy = PolicyCopy::new(&learner.dac, config.train.seed);
        let returns = (0..options.eval_episodes)
            .map(|_| evaluation_episode(env.as_mut(), &mut policy))
            .collect::<Result<Vec<f64>>>()?;
        Ok(Some(returns.iter().sum::<f64>() / returns.len() as f64))
    };
    let eval_return_before = evaluate(&learner)?;
    let started = std::time::Instant::now();
    for _ in 0..options.updates {
        learner.update()?;
    }
    let updates_per_s = options.updates as f64 / started.elapsed().as_secs_f64().max(1e-9);
    let eval_return_after = evaluate(&learner)?;
    let checkpoint = options.out.join("checkpoint");
    save_checkpoint(&checkpoint, |dir| learner.save(dir))?;
    Ok(BagTrainSummary {
        task: config.train.task.clone(),
        transitions: rebuilt.transitions.len() as u64,
        updates: learner.dac.updates(),
        updates_per_s,
        eval_return_before,
        eval_return_after,
        last_stats: learner.last_stats.clone(),
        checkpoint,
    })
}
