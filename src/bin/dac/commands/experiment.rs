//! `dac experiment`: a grid of `dac train` runs, run (or printed as commands) and summarised.

use super::print_summary;
use crate::cli::{ExperimentCommand, ExperimentRunArgs, SummarizeArgs};
use anyhow::Result;
use std::path::PathBuf;

pub fn run(command: ExperimentCommand) -> Result<()> {
    match command {
        ExperimentCommand::Run(args) => run_grid(args),
        ExperimentCommand::Summarize(args) => summarize(args),
    }
}

/// `dac experiment run`.
fn run_grid(args: ExperimentRunArgs) -> Result<()> {
    let ExperimentRunArgs {
        file,
        runs,
        parallel,
        cell,
        commands,
        json,
        quiet,
    } = args;
    let mut experiment = dac::experiment::Experiment::load(&file, &runs)?;
    if commands {
        for line in dac::experiment::runner::commands(&experiment, &file, &runs)? {
            println!("{line}");
        }
        return Ok(());
    }
    if let Some(cell) = cell {
        experiment.keep_only(&cell)?;
    }
    let parallel = parallel.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let options = dac::experiment::runner::GridOptions {
        parallel,
        quiet: json || quiet,
    };
    let outcome = dac::experiment::runner::run(&experiment, &options)?;
    print_summary(json, &outcome, |outcome| {
        println!(
            "{}: {} runs, {} finished earlier, {} finished now ({} of them resumed), {} failed; run folders under {}",
            experiment.name,
            outcome.runs,
            outcome.skipped,
            outcome.finished,
            outcome.resumed,
            outcome.failed.len(),
            experiment.dir.display()
        );
    })?;
    for (run, error) in &outcome.failed {
        eprintln!("{run}: {error}");
    }
    if !outcome.failed.is_empty() {
        anyhow::bail!("{} of the runs failed", outcome.failed.len());
    }
    Ok(())
}

/// `dac experiment summarize`.
fn summarize(args: SummarizeArgs) -> Result<()> {
    let SummarizeArgs { file, runs, out } = args;
    let mut experiment = dac::experiment::Experiment::load(&file, &runs[0])?;
    experiment.find_runs_in(&runs[1..]);
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&experiment.name));
    dac::experiment::summary::summarize(&experiment, &out)?;
    let started = experiment
        .runs
        .iter()
        .filter(|r| r.state() != dac::experiment::State::NotStarted)
        .count();
    println!(
        "{}: {started} of {} runs started; results in {}",
        experiment.name,
        experiment.runs.len(),
        out.display()
    );
    Ok(())
}
