//! The nodes' arguments: `dac sim` and `dac learner`.

use super::TaskArgs;
use std::path::PathBuf;

/// `dac sim`.
#[derive(clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub task: TaskArgs,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Tells several sims apart (the node is dac_sim_<id> for ids other than 0).
    #[arg(long)]
    pub env_id: Option<u32>,
    /// Steps per second in real time (default: the `rate` parameter; 0 = lockstep).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Stop after this many episodes (default: run until stopped).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Stop after this many env steps, mid-episode if so (default: run until stopped).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Report the last period's steps, overruns and latency every this many seconds (the
    /// `report_period` parameter; default: no reports).
    #[arg(long)]
    pub report_every: Option<f64>,
    /// Print one JSON object of the final figures instead of the summary (and the reports
    /// as JSON lines before it).
    #[arg(long)]
    pub json: bool,
}

/// `dac learner`.
#[derive(clap::Args)]
pub struct LearnerNodeArgs {
    /// TOML file with [train] and [dac] tables (ROS parameters override it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The task (default: the config's; with none, the shapes of the first sim's EnvInfo).
    #[command(flatten)]
    pub task: TaskArgs,
    #[arg(long, value_enum)]
    pub pacing: Option<dac::ros::learner::Pacing>,
    /// Act deterministically with this checkpoint's policy; store and train nothing.
    #[arg(long)]
    pub eval: Option<PathBuf>,
    /// The run's folder (default runs/learner): checkpoint/ (every checkpoint_interval
    /// transitions and when the node stops: limits, SIGINT, SIGTERM) and bags/.
    #[arg(long, conflicts_with = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder: its checkpoint, then the transitions its bags
    /// recorded after it.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Fill the buffer of a fresh run with these bags' transitions before acting.
    #[arg(long, num_args = 1.., conflicts_with_all = ["resume", "eval"])]
    pub pretrain: Vec<PathBuf>,
    /// What of the pretrain bags to read: the transitions topic, the raw dac_msgs topics,
    /// or a robot stack's log (read with this node's robot-mode settings).
    #[arg(long, value_enum, requires = "pretrain")]
    pub pretrain_from: Option<dac::ros::learner::PretrainFrom>,
    /// Updates on the pretrain bags' transitions before acting (default 0: none).
    #[arg(long, requires = "pretrain")]
    pub pretrain_updates: Option<u64>,
    /// Stop after this many transitions (default: run until stopped).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Stop after this many episodes have ended (default: run until stopped).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Print one JSON object of the final figures instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Show no progress: neither the bar (on a terminal) nor, elsewhere, its line every
    /// few seconds.
    #[arg(long)]
    pub quiet: bool,
}
