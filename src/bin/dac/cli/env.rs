//! `dac env ...`'s arguments.

use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum EnvCommand {
    /// Print the task ids, one per line.
    List,
    /// Replay actions (native units, one per CSV row) and print each step as JSON Lines.
    Rollout(RolloutArgs),
    /// Play episodes with uniform random actions and print their lengths and returns.
    Play(PlayArgs),
}

/// `dac env rollout`.
#[derive(clap::Args)]
pub struct RolloutArgs {
    #[arg(long)]
    pub task: String,
    #[arg(long)]
    pub actions: PathBuf,
    /// {"qpos":[...],"qvel":[...]}: the state right after reset, replacing the reset noise.
    #[arg(long)]
    pub init_state: Option<PathBuf>,
    /// Seeds the project's own reset-noise generator (not NumPy's stream).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `dac env play`.
#[derive(clap::Args)]
pub struct PlayArgs {
    #[arg(long, default_value = "Hopper-v5")]
    pub task: String,
    #[arg(long, default_value_t = 5)]
    pub episodes: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of a line per episode.
    #[arg(long)]
    pub json: bool,
    /// Also record the episodes into this new bag folder (the sim's and learner's topics).
    #[arg(long)]
    pub record: Option<PathBuf>,
}
