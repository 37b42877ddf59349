//! The `dac` command line: one binary, one subcommand per job. The benchmarks (`dac bench`) are
//! part of the binary, not of the library's API.

mod bench;
mod cli;
mod commands;

use anyhow::Result;
use clap::Parser;
use cli::{Cli, Command};
use dac::ros::args::RosArgs;
use std::process::ExitCode;

fn main() -> ExitCode {
    // MuJoCo's warnings (e.g. the deprecated `settotalmass` in Gymnasium's half_cheetah.xml)
    // go to the `log` facade instead of MUJOCO_LOG.TXT in the working directory.
    // SAFETY: no other thread exists yet, so none uses MuJoCo.
    unsafe { mujoco_rs::prelude::install_logging_hook() };
    // The ROS 2 section (--ros-args ... [--]) is the nodes' business, not clap's.
    let (own, ros) = dac::ros::args::split(&std::env::args().collect::<Vec<_>>());
    let cli = Cli::parse_from(own);
    if !matches!(cli.command, Command::Sim(_) | Command::Learner(_)) {
        end_quietly_on_a_closed_pipe();
    }
    match run(cli, ros) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// Piped into `head` or the like, a command ends as Unix tools do when the reader goes,
/// instead of panicking in `println!` (Rust ignores SIGPIPE). Not the nodes: whatever becomes
/// of their stdout, they must get to their safe command.
fn end_quietly_on_a_closed_pipe() {
    // SAFETY: no other thread exists yet; restoring a signal's default handler.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
}

/// Hands the subcommand to its function (`commands/`).
fn run(cli: Cli, ros_args: Vec<String>) -> Result<()> {
    let ros_args = RosArgs::parse(&ros_args)?;
    match cli.command {
        Command::Env { command } => commands::env::run(command),
        Command::Train(args) => commands::train::run(args),
        Command::Sim(args) => commands::nodes::sim(args, ros_args),
        Command::Learner(args) => commands::nodes::learner(args, ros_args),
        Command::Bag { command } => commands::bag::run(command, &ros_args),
        Command::Experiment { command } => commands::experiment::run(command),
        #[cfg(feature = "security")]
        Command::Security { command } => commands::security::run(command),
        Command::Bench { command } => commands::bench::run(command),
        Command::Debug { command } => commands::debug::run(command),
    }
}
