//! `dac train`: DAC on a task in this process.

use super::{fmt_return, print_summary};
use crate::cli::{Algo, TrainArgs};
use anyhow::Result;
use std::path::PathBuf;

/// `dac train`.
pub fn run(args: TrainArgs) -> Result<()> {
    let overrides = args
        .learner
        .overrides(args.task, args.steps, args.algo == Some(Algo::Sac));
    let config = args.learner.config;
    if args.print_config {
        print!(
            "{}",
            dac::config::resolve(config.as_deref(), &overrides)?.to_toml()
        );
        return Ok(());
    }
    let out = args
        .out
        .or_else(|| args.resume.clone())
        .unwrap_or_else(|| PathBuf::from("runs/train"));
    let options = dac::train::run::TrainOptions {
        config_file: config,
        overrides,
        out,
        resume: args.resume,
        quiet: args.json || args.quiet,
    };
    let summary = dac::train::run::train(&options)?;
    print_summary(args.json, &summary, |summary| {
        println!(
            "{}: {} steps, {} episodes, {} updates ({:.0}/s); eval return {} (best {}); run folder {}",
            summary.task,
            summary.env_steps,
            summary.episodes,
            summary.updates,
            summary.updates_per_s,
            fmt_return(summary.final_eval_return),
            fmt_return(summary.best_eval_return),
            summary.out.display()
        );
    })
}
