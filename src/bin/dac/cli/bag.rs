//! `dac bag ...`'s arguments.

use super::{LearnerArgs, TaskArgs};
use clap::Subcommand;
use std::path::PathBuf;

/// The bags a command reads, and how their transitions are rebuilt.
#[derive(clap::Args)]
pub struct Bags {
    /// Bag folders or .mcap files, several in order.
    #[arg(required = true)]
    pub bags: Vec<PathBuf>,
    /// Join the raw observation and reward topics (as the learner does) instead of reading
    /// the transitions topic.
    #[arg(long)]
    pub from_topics: bool,
    /// Pair a robot stack's states, rewards, done flags and commands (as robot mode does),
    /// with robot mode's parameters and remaps after --ros-args.
    #[arg(long, conflicts_with = "from_topics")]
    pub robot: bool,
}

/// What `dac bag rebuild` prints.
#[derive(clap::Args)]
pub struct RebuildOutput {
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// With --json: every transition too, in recorded order.
    #[arg(long, requires = "json")]
    pub transitions: bool,
}

/// Training from bags: `dac bag train`.
#[derive(clap::Args)]
pub struct BagTraining {
    #[arg(long)]
    pub updates: u64,
    /// The task the bags were recorded on (for the shapes, its defaults and evaluation).
    #[command(flatten)]
    pub task: TaskArgs,
    #[command(flatten)]
    pub learner: LearnerArgs,
    /// Where the checkpoint goes (OUT/checkpoint).
    #[arg(long, default_value = "runs/offline")]
    pub out: PathBuf,
    /// Deterministic evaluation episodes before and after training (0: none).
    #[arg(long, default_value_t = 5)]
    pub eval_episodes: u32,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand)]
pub enum BagCommand {
    /// Topics with their types and message counts, files, time range, and whether a file was
    /// cut off (read from the files themselves, so a crashed recording's last file counts).
    Info {
        #[arg(required = true)]
        path: Vec<PathBuf>,
        /// Print one JSON object instead of the summary.
        #[arg(long)]
        json: bool,
    },
    /// Rebuild the transitions the bags recorded and summarise them (episodes, returns, drops).
    Rebuild {
        #[command(flatten)]
        bags: Bags,
        #[command(flatten)]
        output: RebuildOutput,
    },
    /// Draw the training episodes' returns over the transitions stored (a learning curve).
    Plot {
        #[command(flatten)]
        bags: Bags,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Train DAC from the transitions the bags rebuild into (no env but for evaluation).
    Train {
        #[command(flatten)]
        bags: Bags,
        #[command(flatten)]
        training: BagTraining,
    },
    /// Write the transitions the bags rebuild into for Python's offline-RL tools.
    Export(ExportArgs),
}

/// `dac bag export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub bags: Bags,
    /// npz: a D4RL-style dict of arrays (observations, actions, rewards,
    /// next_observations, terminals, timeouts, env_ids, episodes, steps); minari: a
    /// Minari dataset (arrow storage) that `minari.load_dataset` opens.
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// npz: the file to write; minari: the datasets root (MINARI_DATASETS_PATH).
    #[arg(long)]
    pub out: PathBuf,
    /// The Minari dataset's id, `[namespace/]name-vN`.
    #[arg(long, required_if_eq("format", "minari"))]
    pub dataset_id: Option<String>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    Npz,
    Minari,
}
