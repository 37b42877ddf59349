//! `dac bench env`: env steps per second for each task, next to the raw physics of the same model
//! in the same process and Gymnasium's env.step measured in the same run.
//!
//! The physics reference replays exactly the env's work minus the task code: the same actions
//! from the same reset states, `frame_skip` mj_step calls and one mj_rnePostConstraint per step,
//! resetting where the env's episodes ended. Rounds alternate env and physics so that machine
//! noise hits both; figures are medians over rounds.

use crate::env::{self, Env, MujocoEnv};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct Options {
    pub tasks: Vec<String>,
    pub steps: usize,
    pub rounds: usize,
    pub seed: u64,
    /// Leave out the Gymnasium reference (no Python needed).
    pub skip_gymnasium: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct TaskFigures {
    pub task: String,
    pub env_steps_per_s: f64,
    /// Raw physics of the same model and actions (absent for the maze, which has none).
    pub physics_steps_per_s: Option<f64>,
    /// env time / physics time - 1.
    pub overhead: Option<f64>,
    /// physics time / env time.
    pub physics_share: Option<f64>,
    /// Gymnasium's env.step on the dense task this id is built on.
    pub gymnasium_steps_per_s: Option<f64>,
    pub speedup_vs_gymnasium: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct GymRate {
    steps_per_s: f64,
}

pub fn run(options: &Options) -> Result<Vec<TaskFigures>> {
    options.tasks.iter().map(|task| measure_task(task, options)).collect()
}

fn measure_task(task: &str, options: &Options) -> Result<TaskFigures> {
    let mut env = env::make(task, options.seed)?;
    let actions = random_actions(env.spec(), options.steps, options.seed);
    let mut physics = env::physics_reference(task, options.seed)?;
    let mut env_rates = Vec::new();
    let mut physics_rates = Vec::new();
    for _ in 0..options.rounds {
        let (rate, episode_ends) = time_env(env.as_mut(), &actions, options.seed)?;
        env_rates.push(rate);
        if let Some(physics) = physics.as_mut() {
            physics_rates.push(time_physics(physics, &actions, &episode_ends, options.seed));
        }
    }
    let env_steps_per_s = median(&mut env_rates);
    let physics_steps_per_s = physics.is_some().then(|| median(&mut physics_rates));
    let gymnasium_steps_per_s = match env::gymnasium_base(task) {
        Some(base) if !options.skip_gymnasium => Some(gymnasium_rate(base, options)?),
        _ => None,
    };
    Ok(TaskFigures {
        task: task.to_string(),
        env_steps_per_s,
        physics_steps_per_s,
        overhead: physics_steps_per_s.map(|p| p / env_steps_per_s - 1.0),
        physics_share: physics_steps_per_s.map(|p| env_steps_per_s / p),
        gymnasium_steps_per_s,
        speedup_vs_gymnasium: gymnasium_steps_per_s.map(|g| env_steps_per_s / g),
    })
}

/// Uniform actions over the task's native box, drawn before timing starts.
fn random_actions(spec: &env::EnvSpec, steps: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..steps)
        .map(|_| spec.action_low.iter().zip(&spec.action_high).map(|(&lo, &hi)| rng.random_range(lo..=hi)).collect())
        .collect()
}

/// Steps per second of the full task, and the step indices after which episodes ended.
fn time_env(env: &mut dyn Env, actions: &[Vec<f32>], seed: u64) -> Result<(f64, Vec<usize>)> {
    let mut episode_ends = Vec::new();
    let start = Instant::now();
    env.reset(Some(seed));
    for (i, action) in actions.iter().enumerate() {
        let step = env.step(action)?;
        if step.terminated || step.truncated {
            episode_ends.push(i);
            env.reset(None);
        }
    }
    Ok((actions.len() as f64 / start.elapsed().as_secs_f64(), episode_ends))
}

fn time_physics(physics: &mut MujocoEnv, actions: &[Vec<f32>], episode_ends: &[usize], seed: u64) -> f64 {
    let controls: Vec<Vec<f64>> = actions.iter().map(|a| a.iter().map(|&v| f64::from(v)).collect()).collect();
    let mut ends = episode_ends.iter().peekable();
    let start = Instant::now();
    physics.reset(Some(seed));
    for (i, ctrl) in controls.iter().enumerate() {
        physics.step_physics_only(ctrl);
        if ends.next_if_eq(&&i).is_some() {
            physics.reset(None);
        }
    }
    controls.len() as f64 / start.elapsed().as_secs_f64()
}

/// Gymnasium's env.step rate on `task`, measured by tests/python/gym_step_rate.py.
fn gymnasium_rate(task: &str, options: &Options) -> Result<f64> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = root.join(".venv/bin/python");
    if !python.exists() {
        bail!("{} is missing: run launch_scripts/setup.sh (or pass --skip-gymnasium)", python.display());
    }
    let output = Command::new(&python)
        .arg(root.join("tests/python/gym_step_rate.py"))
        .args(["--task", task, "--steps", &options.steps.to_string(), "--rounds", &options.rounds.to_string()])
        .args(["--seed", &options.seed.to_string()])
        .output()
        .context("cannot run the Gymnasium reference")?;
    if !output.status.success() {
        bail!("the Gymnasium reference failed: {}", String::from_utf8_lossy(&output.stderr));
    }
    let rate: GymRate = serde_json::from_slice(&output.stdout).context("unexpected output from gym_step_rate.py")?;
    Ok(rate.steps_per_s)
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    if values.len() % 2 == 1 { values[mid] } else { (values[mid - 1] + values[mid]) / 2.0 }
}

/// The human-readable table.
pub fn table(figures: &[TaskFigures]) -> String {
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map(f).unwrap_or_else(|| "-".into());
    let mut out = format!(
        "{:<27} {:>11} {:>11} {:>9} {:>9} {:>11} {:>8}\n",
        "task", "env step/s", "physics/s", "overhead", "physics%", "gym step/s", "vs gym"
    );
    for f in figures {
        out += &format!(
            "{:<27} {:>11.0} {:>11} {:>9} {:>9} {:>11} {:>8}\n",
            f.task,
            f.env_steps_per_s,
            opt(f.physics_steps_per_s, &|v| format!("{v:.0}")),
            opt(f.overhead, &|v| format!("{:+.1}%", v * 100.0)),
            opt(f.physics_share, &|v| format!("{:.1}%", v * 100.0)),
            opt(f.gymnasium_steps_per_s, &|v| format!("{v:.0}")),
            opt(f.speedup_vs_gymnasium, &|v| format!("{v:.2}x")),
        );
    }
    out
}
