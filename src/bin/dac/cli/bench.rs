//! `dac bench ...`'s arguments.

use super::TaskArgs;
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Env steps per second vs the raw physics and vs Gymnasium.
    Env(BenchEnvArgs),
    /// Milliseconds per DAC update (batch 256, 256-256, HalfCheetah sizes) on the native backend,
    /// its FLOPs and fraction of the GEMM peak, vs the candle backend, eager PyTorch and JAX.
    Learner(BenchLearnerArgs),
    /// Env steps per second of robot mode learning against the stepped robot-stack sim (the
    /// same run as `dac train`), beside `dac train` on the same task in the same run.
    Robot(BenchRobotArgs),
    /// Env steps per second of `dac train --algo sac` on HalfCheetah-v5, one update per step,
    /// vs Stable-Baselines3's and SBX's SAC training alike in the same run.
    Train(BenchTrainArgs),
    /// How the native update's time grows with batch size and width (64-1024), with FLOPs and
    /// the fraction of the GEMM peak.
    Scaling(ScalingArgs),
    /// The sim-learner loop over loopback DDS (real-time latency, lockstep throughput, several
    /// sims, each node its own process) vs Cyclone's ddsperf ping-pong.
    Loop(LoopArgs),
    /// Hours of the heaviest steady load: several sims in real time into one learner that trains
    /// and records; memory, drops and latency every minute, and the bag checked against what the
    /// learner stored at the end.
    Soak(SoakArgs),
    /// Transitions per second recorded and rebuilt vs mcap-ros2-support, bytes per transition,
    /// and the real-time act path's p99 with recording and without.
    Record(BenchRecordArgs),
}

/// `dac bench env`.
#[derive(clap::Args)]
pub struct BenchEnvArgs {
    /// One task id (default: every task).
    #[arg(long)]
    pub task: Option<String>,
    /// Env steps per round.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Rounds per figure (the median is reported).
    #[arg(long, default_value_t = 15)]
    pub rounds: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Leave out the Gymnasium reference.
    #[arg(long)]
    pub skip_gymnasium: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `dac bench learner`.
#[derive(clap::Args)]
pub struct BenchLearnerArgs {
    /// Rounds per figure (the median is reported).
    #[arg(long, default_value_t = 15)]
    pub rounds: usize,
    /// Updates timed per round on each side.
    #[arg(long, default_value_t = 10)]
    pub updates: usize,
    /// Thread counts to measure (both sides).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Leave out the Python peers (PyTorch and JAX).
    #[arg(long)]
    pub skip_peers: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `dac bench robot`.
#[derive(clap::Args)]
pub struct BenchRobotArgs {
    #[command(flatten)]
    pub task: TaskArgs,
    /// Env steps per round.
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Rounds per figure (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Round k runs in ROS domain DOMAIN + k.
    #[arg(long, default_value_t = 60)]
    pub domain: u16,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `dac bench train`.
#[derive(clap::Args)]
pub struct BenchTrainArgs {
    /// Rounds per figure (the median is reported).
    #[arg(long, default_value_t = 10)]
    pub rounds: usize,
    /// Env steps timed per round on each side.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// Env steps each side trains, untimed, before the rounds (updates start at 1000).
    #[arg(long, default_value_t = 2000)]
    pub start_at: u64,
    /// Thread counts to measure (every side).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Leave out the Python peers (SB3 and SBX).
    #[arg(long)]
    pub skip_peers: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `dac bench scaling`.
#[derive(clap::Args)]
pub struct ScalingArgs {
    /// Rounds per point (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Updates timed per round.
    #[arg(long, default_value_t = 5)]
    pub updates: usize,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Also draw both sweeps into this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `dac bench loop`.
#[derive(clap::Args)]
pub struct LoopArgs {
    #[arg(long, default_value = "InvertedPendulum-v5")]
    pub task: String,
    /// Steps per second of the real-time rows (the sim's and ddsperf's rate).
    #[arg(long, default_value_t = 1000.0, value_parser = positive_rate)]
    pub rate: f64,
    /// Steps of each real-time row.
    #[arg(long, default_value_t = 15_000)]
    pub realtime_steps: u64,
    /// Steps of the lockstep row with updates off.
    #[arg(long, default_value_t = 100_000)]
    pub lockstep_steps: u64,
    /// Steps of the lockstep row with one update per step.
    #[arg(long, default_value_t = 10_000)]
    pub training_steps: u64,
    /// Sims of the several-sims row (lockstep, updates off).
    #[arg(long, default_value_t = 8)]
    pub sims: u32,
    /// Steps of each sim in the several-sims row.
    #[arg(long, default_value_t = 2000)]
    pub sim_steps: u64,
    /// Seconds of ddsperf ping.
    #[arg(long, default_value_t = 5)]
    pub ddsperf_seconds: u64,
    /// ROS domain of the first scenario; the others and ddsperf take the next ones.
    #[arg(long, default_value_t = 160)]
    pub domain: u16,
    /// Also run each scenario with the nodes on virtual hosts (network namespaces joined by
    /// veth links; needs root), beside its loopback row.
    #[arg(long)]
    pub across_hosts: bool,
    /// With --across-hosts: also run each scenario across hosts whose links each drop this
    /// percentage of the packets they send, at random (nftables).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=100))]
    pub loss: u32,
    /// Also run each scenario with both nodes secured (DDS Security, enforced, with a
    /// keystore made for the run), beside its unsecured row.
    #[arg(long)]
    pub secured: bool,
    /// With --secured: also run each scenario beside a participant of another CA that
    /// fails authentication over and over (started anew each second).
    #[arg(long)]
    pub intruder: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `dac bench soak`.
#[derive(clap::Args)]
pub struct SoakArgs {
    /// How long the sims step.
    #[arg(long, default_value_t = 60)]
    pub minutes: u64,
    #[arg(long, default_value_t = 8)]
    pub sims: u32,
    /// Each sim's steps per second.
    #[arg(long, default_value_t = 1000.0, value_parser = positive_rate)]
    pub rate: f64,
    #[arg(long, default_value = "InvertedPendulum-v5")]
    pub task: String,
    #[arg(long, default_value_t = 150)]
    pub domain: u16,
    /// Keep the learner's run folder (bag and checkpoint) here (default: a scratch folder,
    /// removed at the end).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The learner only acts and records (no updates), as when training runs elsewhere.
    #[arg(long)]
    pub no_updates: bool,
    /// Print one JSON object instead of the table (the minutes still go to stderr as they
    /// come).
    #[arg(long)]
    pub json: bool,
}

/// `dac bench record`.
#[derive(clap::Args)]
pub struct BenchRecordArgs {
    /// HalfCheetah-sized transitions written and rebuilt per round.
    #[arg(long, default_value_t = 200_000)]
    pub transitions: usize,
    /// Rounds per figure (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Leave out the mcap-ros2-support reference.
    #[arg(long)]
    pub skip_python: bool,
    /// Task of the act-path runs (sim and learner as child processes).
    #[arg(long, default_value = "InvertedPendulum-v5")]
    pub task: String,
    /// The sim's steps per second in the act-path runs.
    #[arg(long, default_value_t = 1000.0, value_parser = positive_rate)]
    pub rate: f64,
    /// Steps of each act-path run.
    #[arg(long, default_value_t = 15_000)]
    pub act_steps: u64,
    /// Pairs of act-path runs (one recording, one not); 0 leaves them out.
    #[arg(long, default_value_t = 3)]
    pub pairs: usize,
    /// ROS domain of the first act-path run; the others take the next ones.
    #[arg(long, default_value_t = 170)]
    pub domain: u16,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// A benchmark's --rate: a positive, finite number of steps per second.
pub fn positive_rate(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(rate) if rate > 0.0 && rate.is_finite() => Ok(rate),
        _ => Err(format!(
            "'{text}' is not a positive number of steps per second"
        )),
    }
}
