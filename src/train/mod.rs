//! `dac train`: the learner and a task in one process, without ROS. The loop is the paper's:
//! act (uniform random during warm-up), step, store, update `updates_per_step` times once the
//! buffer holds `learning_starts` transitions; every `eval_interval` steps one deterministic
//! episode on a separate env (never stored).

pub mod checkpoint;
pub mod metrics;
pub mod offline;
pub mod plots;
pub mod run;

use crate::algorithm::UpdateStats;
use crate::algorithm::policy_copy::PolicyCopy;
use crate::config::RunConfig;
use crate::env::{CellVisits, Env, FourRoomMaze};
use crate::learner::{Actor, Learner};
use crate::transition::Transition;
use anyhow::Result;
use metrics::MetricsRow;
use std::time::Instant;

/// Everything a run holds; a checkpoint saves all of it, so a resumed run continues exactly.
pub struct EnvironmentLoop {
    pub config: RunConfig,
    /// The learning and acting sides, the same ones the learner node runs.
    pub learner: Learner,
    pub actor: Actor,
    env: Box<dyn Env>,
    eval_env: Box<dyn Env>,
    pub progress: Progress,
    /// The observation the next action answers.
    obs: Vec<f64>,
    /// Visited cells of the maze over every training sample.
    pub visits: Option<CellVisits>,
    pub metrics: Vec<MetricsRow>,
}

/// Counters of a run.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Progress {
    pub env_steps: u64,
    pub episodes: u64,
    pub episode_step: u32,
    pub episode_return: f64,
    pub last_episode_return: Option<f64>,
    pub last_eval_return: Option<f64>,
}

impl EnvironmentLoop {
    pub fn new(config: RunConfig) -> Result<Self> {
        let seed = config.train.seed;
        let task = config.train.env_task()?;
        let mut env = task.make(seed)?;
        let eval_env = task.make(seed.wrapping_add(1_000_003))?;
        let spec = env.spec().clone();
        let learner = Learner::new(&config, spec.observation_size, spec.action_size)?;
        let actor = Actor::new(&learner.dac, &config);
        let obs = env.reset(None);
        let mut visits = (config.train.task == FourRoomMaze::ID).then(CellVisits::default);
        if let Some(v) = visits.as_mut() {
            v.record(obs[0], obs[1], 0);
        }
        Ok(Self {
            learner,
            actor,
            env,
            eval_env,
            progress: Progress::default(),
            obs,
            visits,
            metrics: Vec::new(),
            config,
        })
    }

    /// Runs env steps until `config.train.steps`, calling `on_step` after each (for progress
    /// bars and periodic checkpoints).
    pub fn run(&mut self, mut on_step: impl FnMut(&Self) -> Result<()>) -> Result<()> {
        let mut window = (Instant::now(), self.learner.dac.updates());
        while self.progress.env_steps < self.config.train.steps {
            self.env_step()?;
            if self
                .progress
                .env_steps
                .is_multiple_of(self.config.train.eval_interval)
            {
                let eval_return = self.evaluate()?;
                let seconds = window.0.elapsed().as_secs_f64();
                let updates_per_s =
                    (self.learner.dac.updates() - window.1) as f64 / seconds.max(1e-9);
                window = (Instant::now(), self.learner.dac.updates());
                self.metrics.push(MetricsRow::new(
                    &self.progress,
                    eval_return,
                    &self.learner.last_stats,
                    updates_per_s,
                    self.visits.as_ref(),
                ));
            }
            on_step(self)?;
        }
        Ok(())
    }

    /// One env step: act, step, store, learn (`run` adds the evaluations).
    pub fn env_step(&mut self) -> Result<()> {
        let obs32 = to_f32(&self.obs);
        self.actor.policy.sync(&self.learner.dac);
        let action = self.actor.act(&obs32, self.progress.env_steps)?;
        let step = self.env.step(&self.env.spec().native_action(&action))?;
        let next32 = to_f32(&step.observation);
        self.learner.observe(&Transition {
            env_id: 0,
            episode: self.progress.episodes,
            step: self.progress.episode_step,
            observation: obs32,
            action,
            reward: step.reward,
            next_observation: next32,
            terminated: step.terminated,
            truncated: step.truncated,
        })?;
        if let Some(v) = self.visits.as_mut() {
            v.record(
                step.observation[0],
                step.observation[1],
                self.progress.env_steps + 1,
            );
        }
        self.progress.env_steps += 1;
        self.progress.episode_step += 1;
        self.progress.episode_return += step.reward;
        self.obs = step.observation;
        if step.terminated || step.truncated {
            self.progress.last_episode_return =
                Some(std::mem::take(&mut self.progress.episode_return));
            self.progress.episodes += 1;
            self.progress.episode_step = 0;
            self.obs = self.env.reset(None);
            if let Some(v) = self.visits.as_mut() {
                v.record(self.obs[0], self.obs[1], self.progress.env_steps);
            }
        }
        Ok(())
    }

    /// One episode with the deterministic policy on the evaluation env; its return.
    pub fn evaluate(&mut self) -> Result<f64> {
        self.actor.policy.sync(&self.learner.dac);
        let total = evaluation_episode(self.eval_env.as_mut(), &mut self.actor.policy)?;
        self.progress.last_eval_return = Some(total);
        Ok(total)
    }

    pub fn last_stats(&self) -> &UpdateStats {
        &self.learner.last_stats
    }
}

/// The return of one episode of `env` with `policy` acting deterministically (tanh of the mean).
pub fn evaluation_episode(env: &mut dyn Env, policy: &mut PolicyCopy) -> Result<f64> {
    let mut obs = env.reset(None);
    let mut total = 0.0;
    loop {
        let action = policy.act(&to_f32(&obs), true)?;
        let step = env.step(&env.spec().native_action(&action))?;
        total += step.reward;
        if step.terminated || step.truncated {
            return Ok(total);
        }
        obs = step.observation;
    }
}

/// The learner works in float32; the envs return float64 as Gymnasium does.
fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&v| v as f32).collect()
}
