//! `dac env`: the tasks listed, replayed through actions, or played at random.

use crate::cli::{EnvCommand, PlayArgs, RolloutArgs};
use anyhow::Result;
use dac::env::TASK_IDS;

pub fn run(command: EnvCommand) -> Result<()> {
    match command {
        EnvCommand::List => list(),
        EnvCommand::Rollout(args) => rollout(args),
        EnvCommand::Play(args) => play(args),
    }
}

/// `dac env list`.
fn list() -> Result<()> {
    for id in TASK_IDS {
        println!("{id}");
    }
    Ok(())
}

/// `dac env rollout`.
fn rollout(args: RolloutArgs) -> Result<()> {
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    dac::rollout::rollout_command(
        &args.task,
        &args.actions,
        args.init_state.as_deref(),
        args.seed,
        &mut out,
    )
}

/// `dac env play`.
fn play(args: PlayArgs) -> Result<()> {
    let PlayArgs {
        task,
        episodes,
        seed,
        json,
        record,
    } = args;
    let played = dac::play::play(&task, episodes, seed, record.as_deref(), |i, e| {
        if !json {
            let end = if e.terminated {
                "terminated"
            } else {
                "truncated"
            };
            println!(
                "{task} episode {i}: {} steps, return {:.2} ({end})",
                e.steps, e.episode_return
            );
        }
    })?;
    if json {
        println!(
            "{}",
            serde_json::json!({ "task": task, "seed": seed, "episodes": played })
        );
    }
    Ok(())
}
