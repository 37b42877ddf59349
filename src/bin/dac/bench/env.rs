//! `dac bench env`: env steps per second for each task, next to the raw physics of the same model
//! in the same process and Gymnasium's env.step measured in the same run.
//!
//! The physics reference replays exactly the env's work minus the task code: the same actions
//! from the same reset states, `frame_skip` mj_step calls and one mj_rnePostConstraint per step,
//! resetting where the env's episodes ended. Each round times env, physics and Gymnasium (a helper
//! process kept alive between rounds) back to back, so machine noise hits all three; rates are
//! medians over rounds and ratios are medians of the per-round ratios. Time is the thread's CPU
//! time on both sides (Python's `time.thread_time`), so that other processes on a shared machine
//! do not count.

use super::python_helper::PythonHelper;
use super::timing::{median, thread_cpu_seconds};
use anyhow::Result;
use dac::env::{self, Env, MujocoEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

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
    /// env time / physics time - 1 (median over rounds).
    pub overhead: Option<f64>,
    /// physics time / env time (median over rounds).
    pub physics_share: Option<f64>,
    /// Gymnasium's env.step on the dense task this id is built on.
    pub gymnasium_steps_per_s: Option<f64>,
    /// env rate / Gymnasium rate (median over rounds).
    pub speedup_vs_gymnasium: Option<f64>,
}

pub fn run(options: &Options) -> Result<Vec<TaskFigures>> {
    options
        .tasks
        .iter()
        .map(|task| measure_task(task, options))
        .collect()
}

fn measure_task(task: &str, options: &Options) -> Result<TaskFigures> {
    let mut env = env::make(task, options.seed)?;
    let actions = random_actions(env.spec(), options.steps, options.seed);
    let mut physics = env::physics_reference(task, options.seed)?;
    let mut gymnasium = match env::gymnasium_base(task) {
        Some(base) if !options.skip_gymnasium => {
            let args = [
                "--task",
                base,
                "--steps",
                &options.steps.to_string(),
                "--seed",
                &options.seed.to_string(),
            ]
            .map(String::from);
            Some(PythonHelper::start(
                "gym_step_rate.py",
                &args,
                "--skip-gymnasium",
            )?)
        }
        _ => None,
    };
    // An untimed pass warms the caches and finds where episodes end (the same every round).
    let (_, episode_ends) = time_env(env.as_mut(), &actions, options.seed)?;
    let (mut env_rates, mut physics_rates, mut gym_rates) = (Vec::new(), Vec::new(), Vec::new());
    let (mut overheads, mut shares, mut speedups) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..options.rounds {
        // Whichever runs right after the Python process pays for the caches it evicted:
        // alternate that between env and physics.
        let mut time_physics_round = || {
            physics
                .as_mut()
                .map(|p| time_physics(p, &actions, &episode_ends, options.seed))
        };
        let (rate, physics_rate) = if round % 2 == 0 {
            let rate = time_env(env.as_mut(), &actions, options.seed)?.0;
            (rate, time_physics_round())
        } else {
            let physics_rate = time_physics_round();
            (
                time_env(env.as_mut(), &actions, options.seed)?.0,
                physics_rate,
            )
        };
        env_rates.push(rate);
        if let Some(physics_rate) = physics_rate {
            physics_rates.push(physics_rate);
            overheads.push(physics_rate / rate - 1.0);
            shares.push(rate / physics_rate);
        }
        if let Some(gymnasium) = gymnasium.as_mut() {
            let gym_rate = gymnasium.round::<GymReply>()?.steps_per_s;
            gym_rates.push(gym_rate);
            speedups.push(rate / gym_rate);
        }
    }
    Ok(TaskFigures {
        task: task.to_string(),
        env_steps_per_s: median(&mut env_rates).unwrap_or(0.0),
        physics_steps_per_s: median(&mut physics_rates),
        overhead: median(&mut overheads),
        physics_share: median(&mut shares),
        gymnasium_steps_per_s: median(&mut gym_rates),
        speedup_vs_gymnasium: median(&mut speedups),
    })
}

/// Uniform actions over the task's native box, drawn before timing starts.
fn random_actions(spec: &env::EnvSpec, steps: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..steps)
        .map(|_| {
            spec.action_low
                .iter()
                .zip(&spec.action_high)
                .map(|(&lo, &hi)| rng.random_range(lo..=hi))
                .collect()
        })
        .collect()
}

/// Steps per second of the full task, and the step indices after which episodes ended.
fn time_env(env: &mut dyn Env, actions: &[Vec<f32>], seed: u64) -> Result<(f64, Vec<usize>)> {
    let mut episode_ends = Vec::new();
    let start = thread_cpu_seconds();
    env.reset(Some(seed));
    for (i, action) in actions.iter().enumerate() {
        let step = env.step(action)?;
        if step.terminated || step.truncated {
            episode_ends.push(i);
            env.reset(None);
        }
    }
    Ok((
        actions.len() as f64 / (thread_cpu_seconds() - start),
        episode_ends,
    ))
}

fn time_physics(
    physics: &mut MujocoEnv,
    actions: &[Vec<f32>],
    episode_ends: &[usize],
    seed: u64,
) -> f64 {
    let controls: Vec<Vec<f64>> = actions
        .iter()
        .map(|a| a.iter().map(|&v| f64::from(v)).collect())
        .collect();
    let mut ends = episode_ends.iter().peekable();
    let start = thread_cpu_seconds();
    physics.reset(Some(seed));
    for (i, ctrl) in controls.iter().enumerate() {
        physics.step_physics_only(ctrl);
        if ends.next_if_eq(&&i).is_some() {
            physics.reset(None);
        }
    }
    controls.len() as f64 / (thread_cpu_seconds() - start)
}

#[derive(Deserialize)]
struct GymReply {
    steps_per_s: f64,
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
