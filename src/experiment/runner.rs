//! Runs an experiment's runs that have not finished, as many at once as asked (by default one
//! per core), each on a thread pool of its own, with one progress line for the whole grid. A
//! run that fails does not stop the others; its error is reported at the end.

use super::{Experiment, Run, SUMMARY_FILE, State};
use crate::progress::{Display, Progress};
use crate::train::EnvironmentLoop;
use crate::train::run::{TrainSummary, train_to_end};
use anyhow::{Context, Result, bail};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

pub struct GridOptions {
    /// Runs at once.
    pub parallel: usize,
    /// Show no progress (--quiet, --json).
    pub quiet: bool,
}

/// What an invocation did.
#[derive(Debug, serde::Serialize)]
pub struct Outcome {
    pub runs: usize,
    /// Finished before this invocation, and skipped.
    pub skipped: usize,
    /// Finished now (resumed ones among them).
    pub finished: usize,
    pub resumed: usize,
    /// (run, error) of each run that failed.
    pub failed: Vec<(String, String)>,
}

pub fn run(experiment: &Experiment, options: &GridOptions) -> Result<Outcome> {
    let (earlier, pending): (Vec<_>, Vec<_>) = experiment
        .runs
        .iter()
        .map(|run| (run, run.state()))
        .partition(|(_, state)| *state == State::Finished);
    let steps =
        |runs: &[(&Run, State)]| -> u64 { runs.iter().map(|(r, _)| r.config.train.steps).sum() };
    let (total, done_before) = (steps(&earlier) + steps(&pending), steps(&earlier));
    let skipped = earlier.len();
    let progress: Vec<AtomicU64> = pending.iter().map(|_| AtomicU64::new(0)).collect();
    let queue = Mutex::new((0..pending.len()).collect::<VecDeque<_>>());
    let results: Mutex<Vec<(usize, Result<TrainSummary>)>> = Mutex::new(Vec::new());
    let mut bar = Progress::new(Some(total), "steps", Display::for_stderr(options.quiet)?);
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..options.parallel.clamp(1, pending.len().max(1)))
            .map(|_| {
                scope.spawn(|| {
                    loop {
                        // Its own statement: the lock is released before the run starts.
                        let next = queue.lock().expect("no worker panics").pop_front();
                        let Some(i) = next else { break };
                        let (run, state) = pending[i];
                        let result = run_one(run, state, experiment.threads, &progress[i])
                            .with_context(|| run.label());
                        results.lock().expect("no worker panics").push((i, result));
                    }
                })
            })
            .collect();
        while !workers.iter().all(|w| w.is_finished()) {
            let steps: u64 = progress.iter().map(|p| p.load(Ordering::Relaxed)).sum();
            bar.set_position(done_before + steps);
            let finished = results.lock().expect("no worker panics").len();
            bar.set_message(format!(
                "{} of {} runs finished ({skipped} before)",
                skipped + finished,
                experiment.runs.len(),
            ));
            if let Some(line) = bar.due_line() {
                eprintln!("{line}");
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    });
    bar.finish();
    let results = results.into_inner().expect("no worker panics");
    let failed: Vec<(String, String)> = results
        .iter()
        .filter_map(|(i, r)| {
            r.as_ref()
                .err()
                .map(|e| (pending[*i].0.label(), format!("{e:#}")))
        })
        .collect();
    let finished: Vec<usize> = results
        .iter()
        .filter(|(_, r)| r.is_ok())
        .map(|(i, _)| *i)
        .collect();
    Ok(Outcome {
        runs: experiment.runs.len(),
        skipped,
        resumed: finished
            .iter()
            .filter(|&&i| pending[i].1 == State::Interrupted)
            .count(),
        finished: finished.len(),
        failed,
    })
}

/// The command that runs each cell of `experiment` (read from `file`, runs under `runs`) that
/// has not finished: `dac experiment run FILE --runs RUNS --cell CELL --parallel 1`. Each gives
/// the cell exactly what `run` would, so that the lines can go to any engine that runs
/// commands and the folders be gathered under RUNS afterwards.
pub fn commands(experiment: &Experiment, file: &Path, runs: &Path) -> Result<Vec<String>> {
    let quote = |text: &str| -> Result<String> {
        Ok(shlex::try_quote(text)
            .with_context(|| format!("'{text}' cannot be quoted for a shell"))?
            .into_owned())
    };
    let path = |path: &Path| -> Result<String> {
        quote(
            path.to_str()
                .with_context(|| format!("{} is not UTF-8", path.display()))?,
        )
    };
    let (file, runs) = (path(file)?, path(runs)?);
    experiment
        .runs
        .iter()
        .filter(|run| run.state() != State::Finished)
        .map(|run| {
            Ok(format!(
                "dac experiment run {file} --runs {runs} --cell {} --parallel 1",
                quote(&run.cell())?
            ))
        })
        .collect()
}

/// Trains one run to its end (resuming it from its checkpoint when interrupted) and leaves its
/// summary in its folder.
fn run_one(run: &Run, state: State, threads: usize, progress: &AtomicU64) -> Result<TrainSummary> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let trainer = match state {
        State::Interrupted => {
            let trainer =
                EnvironmentLoop::resume(&run.checkpoint(), Some(run.config.train.steps), None)?;
            if trainer.config != run.config {
                bail!(
                    "its checkpoint in {} was trained with another config than the experiment's \
                     now; remove the folder to start it again",
                    run.dir.display()
                );
            }
            trainer
        }
        _ => EnvironmentLoop::new(run.config.clone())?,
    };
    let summary =
        pool.install(|| train_to_end(trainer, &run.dir, Display::Quiet, Some(progress)))?;
    // Written last and whole: a summary in the folder means the run is complete.
    let staging = run.dir.join(format!("{SUMMARY_FILE}.partial"));
    std::fs::write(&staging, serde_json::to_string_pretty(&summary)?)?;
    std::fs::rename(&staging, run.dir.join(SUMMARY_FILE))?;
    Ok(summary)
}
