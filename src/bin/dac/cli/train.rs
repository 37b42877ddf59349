//! `dac train`'s arguments.

use super::{Algo, LearnerArgs, TaskArgs};
use std::path::PathBuf;

/// `dac train`.
#[derive(clap::Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub task: TaskArgs,
    /// Env steps (the last one given counts).
    #[arg(long, overrides_with = "steps")]
    pub steps: Option<u64>,
    #[arg(long, value_enum)]
    pub algo: Option<Algo>,
    #[command(flatten)]
    pub learner: LearnerArgs,
    /// Run folder: config.toml, metrics.csv, checkpoint/ (default: the --resume folder, else
    /// runs/train; the last one given counts).
    #[arg(long, overrides_with = "out")]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its checkpoint (to --steps, default its own).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Print the resolved config and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Print one JSON object of the final figures instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Show no progress: neither the bar (on a terminal) nor, elsewhere, its line every
    /// few seconds.
    #[arg(long)]
    pub quiet: bool,
}
