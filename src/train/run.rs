//! `dac train` as a command: resolve the config, train showing progress, and leave the run
//! folder (config.toml, builds.csv, metrics.csv, learning_curve.png, maze_visits.png on the
//! maze, checkpoint/) behind.

use super::{EnvironmentLoop, metrics, plots};
use crate::config::{self, Overrides};
use crate::progress::{Display, Progress};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

pub struct TrainOptions {
    pub config_file: Option<PathBuf>,
    pub overrides: Overrides,
    pub out: PathBuf,
    pub resume: Option<PathBuf>,
    /// Show no progress (--quiet, --json).
    pub quiet: bool,
}

/// The final figures of a run (`--json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainSummary {
    pub task: String,
    pub env_steps: u64,
    pub episodes: u64,
    pub updates: u64,
    pub final_eval_return: Option<f64>,
    pub best_eval_return: Option<f64>,
    pub last_train_return: Option<f64>,
    pub alpha: f64,
    /// Updates per second of wall time over this invocation (env steps and evaluation included).
    pub updates_per_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub visited_cells: Option<usize>,
    /// On the maze: the env step at which each room (`env::maze::ROOMS`) was first reached.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rooms_first_reached_at: Option<[Option<u64>; 4]>,
    pub out: PathBuf,
}

pub fn train(options: &TrainOptions) -> Result<TrainSummary> {
    let o = &options.overrides;
    if options.resume.is_some()
        && (options.config_file.is_some()
            || o.task.is_some()
            || o.task_file.is_some()
            || o.seed.is_some()
            || o.alpha.is_some()
            || o.sac)
    {
        anyhow::bail!(
            "--resume continues a run with its own config: only --steps, --out and --backend may be given with it"
        );
    }
    let trainer = match &options.resume {
        Some(dir) => EnvironmentLoop::resume(&dir.join("checkpoint"), o.steps, o.backend)
            .with_context(|| format!("cannot resume from {}", dir.display()))?,
        None => EnvironmentLoop::new(config::resolve(
            options.config_file.as_deref(),
            &options.overrides,
        )?)?,
    };
    train_to_end(
        trainer,
        &options.out,
        Display::for_stderr(options.quiet)?,
        None,
    )
}

/// Trains `trainer` to its step count with `out` as its run folder (config.toml, the reports
/// at every evaluation, checkpoints every `checkpoint_interval` steps and at the end), with a
/// its progress shown as `display` says; `progress`, when given, follows the env steps.
pub fn train_to_end(
    mut trainer: EnvironmentLoop,
    out: &Path,
    display: Display,
    progress: Option<&AtomicU64>,
) -> Result<TrainSummary> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    std::fs::write(out.join("config.toml"), trainer.config.to_toml())?;
    crate::learner::record_build(out, trainer.progress.env_steps)?;

    let mut bar = Progress::new(Some(trainer.config.train.steps), "steps", display);
    bar.set_position(trainer.progress.env_steps);
    let checkpoint_dir = out.join("checkpoint");
    let (checkpoint_every, eval_every) = (
        trainer.config.train.checkpoint_interval,
        trainer.config.train.eval_interval,
    );
    let (started, updates_before) = (std::time::Instant::now(), trainer.learner.dac.updates());
    let ran = trainer.run(|t| {
        let step = t.progress.env_steps;
        bar.set_position(step);
        if let Some(progress) = progress {
            progress.store(step, Ordering::Relaxed);
        }
        if step % 100 == 0 {
            bar.set_message(status(t));
        }
        if let Some(line) = bar.due_line() {
            eprintln!("{line}");
        }
        if step % eval_every == 0 {
            write_reports(t, out)?;
        }
        if checkpoint_every > 0 && step % checkpoint_every == 0 {
            t.save(&checkpoint_dir)?;
        }
        Ok(())
    });
    bar.finish();
    if let Err(error) = ran {
        // What was learned up to the error is kept: --resume starts from here.
        return Err(match trainer.save(&checkpoint_dir) {
            Ok(()) => error.context(format!(
                "stopped (checkpoint written to {})",
                checkpoint_dir.display()
            )),
            Err(not_saved) => error.context(format!("stopped, and no checkpoint: {not_saved:#}")),
        });
    }
    let updates_per_s = (trainer.learner.dac.updates() - updates_before) as f64
        / started.elapsed().as_secs_f64().max(1e-9);
    write_outputs(&trainer, out, &checkpoint_dir)?;
    Ok(summary(&trainer, out, updates_per_s))
}

fn write_outputs(trainer: &EnvironmentLoop, out: &Path, checkpoint_dir: &Path) -> Result<()> {
    write_reports(trainer, out)?;
    trainer.save(checkpoint_dir)
}

/// metrics.csv, learning_curve.png and, on the maze, maze_visits.png.
fn write_reports(trainer: &EnvironmentLoop, out: &Path) -> Result<()> {
    metrics::write_csv(&out.join("metrics.csv"), &trainer.metrics)?;
    let task = &trainer.config.train.task;
    plots::learning_curve(&out.join("learning_curve.png"), task, &trainer.metrics)?;
    if let Some(visits) = &trainer.visits {
        let title = format!(
            "{task}, alpha {}, {} steps",
            trainer.config.dac.alpha, trainer.progress.env_steps
        );
        plots::maze_heatmap(&out.join("maze_visits.png"), &title, visits)?;
    }
    Ok(())
}

fn status(t: &EnvironmentLoop) -> String {
    let fmt = |v: Option<f64>| v.map(|r| format!("{r:.1}")).unwrap_or_else(|| "-".into());
    let mut text = format!(
        "return {}  eval {}  alpha {:.3}",
        fmt(t.progress.last_episode_return),
        fmt(t.progress.last_eval_return),
        t.last_stats().alpha
    );
    if let Some(v) = &t.visits {
        text += &format!("  cells {}", v.distinct_cells());
    }
    text
}

fn summary(t: &EnvironmentLoop, out: &Path, updates_per_s: f64) -> TrainSummary {
    let evals = t.metrics.iter().map(|m| m.eval_return);
    TrainSummary {
        task: t.config.train.task.clone(),
        env_steps: t.progress.env_steps,
        episodes: t.progress.episodes,
        updates: t.learner.dac.updates(),
        final_eval_return: t.metrics.last().map(|m| m.eval_return),
        best_eval_return: evals.reduce(f64::max),
        last_train_return: t.progress.last_episode_return,
        alpha: t.last_stats().alpha,
        updates_per_s,
        visited_cells: t.visits.as_ref().map(|v| v.distinct_cells()),
        rooms_first_reached_at: t.visits.as_ref().map(|v| v.first_entries()),
        out: out.to_path_buf(),
    }
}
