//! The command line's definitions (clap): `Cli`, its subcommands, their arguments and value
//! parsers. What each subcommand does is in `commands/`.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "dac",
    version,
    about = "Diversity Actor-Critic for ROS 2: tasks, learner, tools"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// The tasks: list them, or replay an action sequence on one.
    Env {
        #[command(subcommand)]
        command: EnvCommand,
    },
    /// Train DAC on a task in this process (no ROS).
    Train(TrainArgs),
    /// A ROS 2 node stepping a task for the learner, in lockstep or in real time (takes
    /// --ros-args; every setting is a parameter: -p task:=Hopper-v5 -p rate:=100). The flags
    /// below override the parameters of the same name.
    Sim(SimArgs),
    /// The DAC learner as a ROS 2 node (takes --ros-args; every config key and node setting is
    /// a parameter: -p task:=Hopper-v5 -p seed:=3 -p pacing:=realtime). The flags below
    /// override the parameters of the same name.
    Learner(LearnerNodeArgs),
    /// Bags: what they hold, the transitions they rebuild into, their learning curve, and
    /// training from them.
    Bag {
        #[command(subcommand)]
        command: BagCommand,
    },
    /// Grids of `dac train` runs (task x variant x seed) from one TOML file, resumable.
    Experiment {
        #[command(subcommand)]
        command: ExperimentCommand,
    },
    /// Keystores for the nodes' DDS Security, laid out as `ros2 security` makes them (point
    /// ROS_SECURITY_KEYSTORE at one, with ROS_SECURITY_ENABLE=true).
    #[cfg(feature = "security")]
    Security {
        #[command(subcommand)]
        command: SecurityCommand,
    },
    /// Speed figures next to a reference measured in the same run.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Tools for checking the learner against other implementations.
    Debug {
        #[command(subcommand)]
        command: DebugCommand,
    },
}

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

/// `dac debug trace`'s settings.
#[derive(clap::Args)]
pub struct TraceArgs {
    #[arg(long)]
    pub out: PathBuf,
    /// A number in [0, 1] or "adaptive".
    #[arg(long, default_value = "0.5")]
    pub alpha: dac::algorithm::Alpha,
    /// Which Q the policy loss reads.
    #[arg(long, value_enum, default_value_t = PolicyQArg::Min)]
    pub policy_q: PolicyQArg,
    #[arg(long, default_value_t = 5)]
    pub updates: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// What computes the updates, "native" or "candle".
    #[arg(long, default_value = "native")]
    pub backend: dac::algorithm::Backend,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum PolicyQArg {
    /// The smaller of the two Qs.
    Min,
    /// The first Q.
    Q1,
}

impl From<PolicyQArg> for dac::algorithm::PolicyQ {
    fn from(arg: PolicyQArg) -> Self {
        match arg {
            PolicyQArg::Min => Self::Min,
            PolicyQArg::Q1 => Self::Q1,
        }
    }
}

#[derive(Subcommand)]
pub enum DebugCommand {
    /// Write a few updates' weights, batches, noise, losses, gradients and parameters, for
    /// cross-checking against another implementation (tests/python/test_dac_crosscheck.py).
    Trace(TraceArgs),
}

/// The algorithm `dac train` runs.
#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
pub enum Algo {
    /// Diversity Actor-Critic (the default).
    Dac,
    /// Soft Actor-Critic: DAC with alpha = 1.
    Sac,
}

/// The learner's settings that `dac train` and `dac bag train` take as flags.
#[derive(clap::Args)]
pub struct LearnerArgs {
    /// A number in [0, 1] or "adaptive".
    #[arg(long)]
    pub alpha: Option<dac::algorithm::Alpha>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// TOML file with [train] and [dac] tables.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// What computes the updates, "native" or "candle" (dac.backend; with --resume, the run
    /// continues on this one).
    #[arg(long)]
    pub backend: Option<dac::algorithm::Backend>,
}

/// The task: an id, or a MuJoCo model with its task file.
#[derive(clap::Args)]
pub struct TaskArgs {
    /// Task id (`dac env list`; default: the config's, else InvertedPendulum-v5).
    #[arg(long, conflicts_with = "task_file")]
    pub task: Option<String>,
    /// A MuJoCo model's task file (TOML: observation, actuators, reward and termination terms)
    /// as the task.
    #[arg(long)]
    pub task_file: Option<PathBuf>,
    /// The model (MJCF) for --task-file (default: the task file's `model`).
    #[arg(long, requires = "task_file")]
    pub model: Option<PathBuf>,
}

impl TaskArgs {
    /// The flags as the nodes' parameters of the same names.
    pub fn parameters(self) -> [(&'static str, Option<dac::ros::args::Param>); 3] {
        use dac::ros::args::Param;
        let path = |p: Option<PathBuf>| p.map(|p| Param::String(p.display().to_string()));
        [
            ("task", self.task.map(Param::String)),
            ("task_file", path(self.task_file)),
            ("model", path(self.model)),
        ]
    }
}

impl TaskArgs {
    /// The flags as given, for a child `dac` (InvertedPendulum-v5 when none).
    pub fn flags(&self) -> Vec<String> {
        match (&self.task, &self.task_file) {
            (_, Some(file)) => {
                let mut flags = vec!["--task-file".to_string(), file.display().to_string()];
                if let Some(model) = &self.model {
                    flags.extend(["--model".to_string(), model.display().to_string()]);
                }
                flags
            }
            (task, None) => vec![
                "--task".to_string(),
                task.clone().unwrap_or("InvertedPendulum-v5".into()),
            ],
        }
    }
}

impl LearnerArgs {
    pub fn overrides(
        &self,
        task: TaskArgs,
        steps: Option<u64>,
        sac: bool,
    ) -> dac::config::Overrides {
        dac::config::Overrides {
            task: task.task,
            task_file: task.task_file,
            model: task.model,
            steps,
            seed: self.seed,
            alpha: self.alpha,
            sac,
            backend: self.backend,
        }
    }
}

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

#[derive(Subcommand)]
pub enum ExperimentCommand {
    /// Trains every run of the grid that has not finished: skips finished ones, resumes
    /// interrupted ones from their checkpoints, starts the rest.
    Run(ExperimentRunArgs),
    /// The runs' results: curves.csv, curves.png (mean and one-sigma band per variant, one
    /// panel per task), on the maze cells.png and a visits heatmap per variant, table.md.
    Summarize(SummarizeArgs),
}

/// `dac experiment run`.
#[derive(clap::Args)]
pub struct ExperimentRunArgs {
    /// The experiment's TOML file.
    pub file: PathBuf,
    /// Where the runs' folders go: RUNS/<name>/<task>/<variant>/seed_<seed>/.
    #[arg(long, default_value = "runs/experiments")]
    pub runs: PathBuf,
    /// Runs at once (default: one per core).
    #[arg(long)]
    pub parallel: Option<usize>,
    /// Only this cell of the grid: TASK/VARIANT/seed_N, as its folder is named.
    #[arg(long, value_name = "CELL")]
    pub cell: Option<String>,
    /// Train nothing: print, one per line, the command that runs each cell that has not
    /// finished (for a Slurm job array, GNU parallel or ssh; `dac` on PATH).
    #[arg(long, conflicts_with_all = ["json", "cell"])]
    pub commands: bool,
    /// Print one JSON object of what was done instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Show no progress: neither the bar (on a terminal) nor, elsewhere, its line every
    /// few seconds.
    #[arg(long)]
    pub quiet: bool,
}

/// `dac experiment summarize`.
#[derive(clap::Args)]
pub struct SummarizeArgs {
    /// The experiment's TOML file.
    pub file: PathBuf,
    /// Where the runs' folders are (as for `run`); given again, each run is also looked for
    /// under the other folders (runs gathered from other machines), the first started copy
    /// counting.
    #[arg(long, default_value = "runs/experiments")]
    pub runs: Vec<PathBuf>,
    /// The results folder (default: results/<name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[cfg(feature = "security")]
#[derive(Subcommand)]
pub enum SecurityCommand {
    /// A new keystore: its certificate authority (EC P-256) and the signed governance.
    CreateKeystore(KeystoreArgs),
    /// An enclave: its identity certificate and key, and its permissions, signed by the
    /// keystore's authority. Give a node the enclave with `--ros-args --enclave NAME`.
    CreateEnclave(EnclaveArgs),
}

/// `dac security create-keystore`.
#[cfg(feature = "security")]
#[derive(clap::Args)]
pub struct KeystoreArgs {
    /// The keystore's folder (made if missing).
    pub keystore: PathBuf,
    /// dac: whole RTPS messages encrypted (topic announcements hidden too); sros2: sros2's
    /// default (messages signed, each payload and submessage encrypted).
    #[arg(long, value_enum, default_value_t = dac::ros::keystore::Governance::Dac)]
    pub governance: dac::ros::keystore::Governance,
}

/// `dac security create-enclave`.
#[cfg(feature = "security")]
#[derive(clap::Args)]
pub struct EnclaveArgs {
    pub keystore: PathBuf,
    /// The enclave's name, e.g. /dac/learner.
    pub name: String,
    /// A topic it may publish and subscribe, as a DDS name (`rt/dac/observation`; `*` is a
    /// wildcard), once per topic. Default: every ROS topic and service.
    #[arg(long = "grant")]
    pub grant: Vec<String>,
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// The `dac` argument lists that a launch script's arguments become (how each script
    /// starts `dac`; the other nodes it starts take no arguments of the caller's).
    fn through_script(script: &str, args: &[String]) -> Option<Vec<String>> {
        let own = |fixed: &[&str], rest: &[String]| -> Vec<String> {
            fixed
                .iter()
                .map(|s| s.to_string())
                .chain(rest.iter().cloned())
                .collect()
        };
        // TASK, then the learner's options (sims_and_learner.sh: N first).
        let with_task = |rest: &[String]| match rest.first() {
            Some(task) if !task.starts_with('-') => own(&["learner", "--task", task], &rest[1..]),
            _ => own(&["learner"], rest),
        };
        Some(match script {
            "main.sh" => own(&["learner", "--steps", "15000", "--out", "runs/main"], args),
            "learner.sh" => own(&["learner"], args),
            "sim.sh" => own(&["sim"], args),
            "sim_and_learner.sh" => with_task(args),
            "sims_and_learner.sh" => with_task(args.get(1..).unwrap_or_default()),
            _ => return None,
        })
    }

    /// Every command line of `text` (code and comments alike, `\` continuations joined) that
    /// runs `dac` or a launch script: as (where, its `dac` arguments). Synopses (`[--flag]`,
    /// `PATH...`, `a|b`) are not command lines.
    fn command_lines(name: &str, text: &str) -> Vec<(String, Vec<String>)> {
        let mut joined: Vec<(usize, String)> = Vec::new();
        let mut continued = false;
        for (number, line) in text.lines().enumerate() {
            let line = line.trim_start().trim_start_matches('#').trim();
            if continued {
                let (_, last) = joined.last_mut().expect("a line to continue");
                last.push(' ');
                last.push_str(line.trim_end_matches('\\'));
            } else {
                joined.push((number + 1, line.trim_end_matches('\\').to_string()));
            }
            continued = line.ends_with('\\');
        }
        let mut found = Vec::new();
        for (number, line) in joined {
            // The command, from where `dac` or a script starts (after `e.g.`, `VAR=x`, ...).
            let words = line.split_whitespace().collect::<Vec<_>>();
            // (Not `cargo build --bin dac`, nor a shell function's argument `run dac`.)
            let Some(start) = words.iter().enumerate().position(|(i, w)| {
                let after = |previous: &str| i > 0 && words[i - 1] == previous;
                !after("--bin")
                    && !after("run")
                    && (matches!(
                        *w,
                        "dac" | "\"$dac\"" | "./target/release/dac" | "target/release/dac"
                    ) || w.ends_with(".sh")
                        && !w.contains('/')
                        && through_script(w, &[]).is_some()
                        || w.starts_with("launch_scripts/") && w.ends_with(".sh"))
            }) else {
                continue;
            };
            // `ros2 run dac dac ...`: the package, then the executable.
            let start = start + usize::from(words.get(start..start + 2) == Some(&["dac", "dac"]));
            let command = words[start..].join(" ");
            let command = command.split(" # ").next().unwrap_or_default();
            // Up to the end of the command: a redirect, `&`, `;` or a closing backtick.
            let command = command
                .split([';', '`', '>', '&'])
                .next()
                .unwrap_or_default();
            if command.contains(" [") || command.contains("...") || command.contains(" | ") {
                continue;
            }
            let Some(mut argv) = shlex::split(command) else {
                panic!("{name}:{number}: unbalanced quotes in `{command}`");
            };
            let program = argv.remove(0);
            if argv == ["$@"] {
                continue; // a launcher's own forwarding (ros_common.sh's `start`)
            }
            let script = program.rsplit('/').next().unwrap_or_default();
            let args = if script.ends_with(".sh") {
                match through_script(script, &argv) {
                    Some(args) => args,
                    None => continue,
                }
            } else {
                argv
            };
            // Shell variables: the values the scripts give them (the others are parts of paths).
            let values = [
                ("$steps", "100"),
                ("$task", "Hopper-v5"),
                ("$algo", "sac"),
                ("$seed", "1"),
            ];
            let args = args
                .into_iter()
                .filter(|a| a != "$@")
                .map(|a| {
                    let a = values
                        .iter()
                        .fold(a, |a, (var, value)| a.replace(var, value));
                    a.replace('$', "")
                })
                .collect();
            found.push((format!("{name}:{number}"), args));
        }
        found
    }

    /// The lines of a Markdown text's shell code blocks (```sh; others blanked, so that line
    /// numbers stay the file's).
    fn code_blocks(markdown: &str) -> String {
        let mut inside = false;
        let mut out = String::new();
        for line in markdown.lines() {
            let fence = line.trim_start().starts_with("```");
            if fence {
                inside = !inside && line.trim_start() == "```sh";
            }
            if inside && !fence {
                out.push_str(line);
            }
            out.push('\n');
        }
        out
    }

    #[test]
    fn every_command_line_in_the_readme_the_docs_and_the_scripts_parses() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut files = vec![root.join("README.md"), root.join("bags/make_samples.sh")];
        for (folder, extension) in [("launch_scripts", "sh"), ("docs", "md")] {
            for entry in std::fs::read_dir(root.join(folder)).unwrap() {
                let path = entry.unwrap().path();
                if path.extension().is_some_and(|e| e == extension) {
                    files.push(path);
                }
            }
        }
        let mut checked = 0;
        for file in files {
            let mut text = std::fs::read_to_string(&file).unwrap();
            if file.extension().is_some_and(|e| e == "md") {
                text = code_blocks(&text);
            }
            let name = file.strip_prefix(root).unwrap().display().to_string();
            for (at, args) in command_lines(&name, &text) {
                let argv: Vec<String> = std::iter::once("dac".to_string()).chain(args).collect();
                let (own, ros) = dac::ros::args::split(&argv);
                if let Err(e) = Cli::try_parse_from(&own) {
                    panic!("{at}: `{}` does not parse:\n{e}", argv.join(" "));
                }
                if let Err(e) = dac::ros::args::RosArgs::parse(&ros) {
                    panic!("{at}: the --ros-args of `{}`: {e:#}", argv.join(" "));
                }
                checked += 1;
                println!("{at}: {}", argv.join(" "));
            }
        }
        // 30 when this was written: fewer means the extraction broke.
        assert!(checked >= 30, "only {checked} command lines found");
    }

    #[test]
    fn every_command_is_shown_and_none_is_an_alias() {
        for old in [
            &["dac", "replay", "--bag", "b", "--plot", "p.png"][..],
            &["dac", "train-offline", "--bag", "b", "--updates", "3"],
            &["dac", "bench", "trace", "--out", "t"],
        ] {
            assert!(Cli::try_parse_from(old).is_err(), "{old:?}");
        }
        let command = Cli::command();
        let shown: Vec<&str> = command
            .get_subcommands()
            .filter(|c| !c.is_hide_set())
            .map(|c| c.get_name())
            .collect();
        assert_eq!(
            shown,
            [
                "env",
                "train",
                "sim",
                "learner",
                "bag",
                "experiment",
                #[cfg(feature = "security")]
                "security",
                "bench",
                "debug"
            ]
        );
    }
}
