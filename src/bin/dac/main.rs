//! The `dac` command line: one binary, one subcommand per job. The benchmarks (`dac bench`) are
//! part of the binary, not of the library's API.

mod bench;
mod trace;

use anyhow::{Context as _, Result};
use clap::{Parser, Subcommand};
use dac::env::TASK_IDS;
use dac::ros::args::RosArgs;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dac",
    version,
    about = "Diversity Actor-Critic for ROS 2: tasks, learner, tools"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The tasks: list them, or replay an action sequence on one.
    Env {
        #[command(subcommand)]
        command: EnvCommand,
    },
    /// Train DAC on a task in this process (no ROS).
    Train {
        #[command(flatten)]
        task: TaskArgs,
        /// Env steps (the last one given counts).
        #[arg(long, overrides_with = "steps")]
        steps: Option<u64>,
        #[arg(long, value_enum)]
        algo: Option<Algo>,
        #[command(flatten)]
        learner: LearnerArgs,
        /// Run folder: config.toml, metrics.csv, checkpoint/ (default: the --resume folder, else
        /// runs/train; the last one given counts).
        #[arg(long, overrides_with = "out")]
        out: Option<PathBuf>,
        /// Continue the run in this folder from its checkpoint (to --steps, default its own).
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Print the resolved config and exit.
        #[arg(long)]
        print_config: bool,
        /// Print one JSON object of the final figures instead of the summary.
        #[arg(long)]
        json: bool,
        /// Show no progress: neither the bar (on a terminal) nor, elsewhere, its line every
        /// few seconds.
        #[arg(long)]
        quiet: bool,
    },
    /// A ROS 2 node stepping a task for the learner, in lockstep or in real time (takes
    /// --ros-args; every setting is a parameter: -p task:=Hopper-v5 -p rate:=100). The flags
    /// below override the parameters of the same name.
    Sim {
        #[command(flatten)]
        task: TaskArgs,
        #[arg(long)]
        seed: Option<u64>,
        /// Tells several sims apart (the node is dac_sim_<id> for ids other than 0).
        #[arg(long)]
        env_id: Option<u32>,
        /// Steps per second in real time (default: the `rate` parameter; 0 = lockstep).
        #[arg(long)]
        rate: Option<f64>,
        /// Stop after this many episodes (default: run until stopped).
        #[arg(long)]
        episodes: Option<u64>,
        /// Stop after this many env steps, mid-episode if so (default: run until stopped).
        #[arg(long)]
        steps: Option<u64>,
        /// Report the last period's steps, overruns and latency every this many seconds (the
        /// `report_period` parameter; default: no reports).
        #[arg(long)]
        report_every: Option<f64>,
        /// Print one JSON object of the final figures instead of the summary (and the reports
        /// as JSON lines before it).
        #[arg(long)]
        json: bool,
    },
    /// The DAC learner as a ROS 2 node (takes --ros-args; every config key and node setting is
    /// a parameter: -p task:=Hopper-v5 -p seed:=3 -p pacing:=realtime). The flags below
    /// override the parameters of the same name.
    Learner {
        /// TOML file with [train] and [dac] tables (ROS parameters override it).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The task (default: the config's; with none, the shapes of the first sim's EnvInfo).
        #[command(flatten)]
        task: TaskArgs,
        #[arg(long, value_enum)]
        pacing: Option<dac::ros::learner::Pacing>,
        /// Act deterministically with this checkpoint's policy; store and train nothing.
        #[arg(long)]
        eval: Option<PathBuf>,
        /// The run's folder (default runs/learner): checkpoint/ (every checkpoint_interval
        /// transitions and when the node stops: limits, SIGINT, SIGTERM) and bags/.
        #[arg(long, conflicts_with = "resume")]
        out: Option<PathBuf>,
        /// Continue the run in this folder: its checkpoint, then the transitions its bags
        /// recorded after it.
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Fill the buffer of a fresh run with these bags' transitions before acting.
        #[arg(long, num_args = 1.., conflicts_with_all = ["resume", "eval"])]
        pretrain: Vec<PathBuf>,
        /// What of the pretrain bags to read: the transitions topic, the raw dac_msgs topics,
        /// or a robot stack's log (read with this node's robot-mode settings).
        #[arg(long, value_enum, requires = "pretrain")]
        pretrain_from: Option<dac::ros::learner::PretrainFrom>,
        /// Updates on the pretrain bags' transitions before acting (default 0: none).
        #[arg(long, requires = "pretrain")]
        pretrain_updates: Option<u64>,
        /// Stop after this many transitions (default: run until stopped).
        #[arg(long)]
        steps: Option<u64>,
        /// Stop after this many episodes have ended (default: run until stopped).
        #[arg(long)]
        episodes: Option<u64>,
        /// Print one JSON object of the final figures instead of the summary.
        #[arg(long)]
        json: bool,
        /// Show no progress: neither the bar (on a terminal) nor, elsewhere, its line every
        /// few seconds.
        #[arg(long)]
        quiet: bool,
    },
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

/// The bags a command reads, and how their transitions are rebuilt.
#[derive(clap::Args)]
struct Bags {
    /// Bag folders or .mcap files, several in order.
    #[arg(required = true)]
    bags: Vec<PathBuf>,
    /// Join the raw observation and reward topics (as the learner does) instead of reading
    /// the transitions topic.
    #[arg(long)]
    from_topics: bool,
    /// Pair a robot stack's states, rewards, done flags and commands (as robot mode does),
    /// with robot mode's parameters and remaps after --ros-args.
    #[arg(long, conflicts_with = "from_topics")]
    robot: bool,
}

/// What `dac bag rebuild` prints.
#[derive(clap::Args)]
struct RebuildOutput {
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    json: bool,
    /// With --json: every transition too, in recorded order.
    #[arg(long, requires = "json")]
    transitions: bool,
}

/// Training from bags: `dac bag train`.
#[derive(clap::Args)]
struct BagTraining {
    #[arg(long)]
    updates: u64,
    /// The task the bags were recorded on (for the shapes, its defaults and evaluation).
    #[command(flatten)]
    task: TaskArgs,
    #[command(flatten)]
    learner: LearnerArgs,
    /// Where the checkpoint goes (OUT/checkpoint).
    #[arg(long, default_value = "runs/offline")]
    out: PathBuf,
    /// Deterministic evaluation episodes before and after training (0: none).
    #[arg(long, default_value_t = 5)]
    eval_episodes: u32,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    json: bool,
}

/// `dac debug trace`'s settings.
#[derive(clap::Args)]
struct TraceArgs {
    #[arg(long)]
    out: PathBuf,
    /// A number in [0, 1] or "adaptive".
    #[arg(long, default_value = "0.5")]
    alpha: dac::dac::Alpha,
    /// Which Q the policy loss reads.
    #[arg(long, value_enum, default_value_t = PolicyQArg::Min)]
    policy_q: PolicyQArg,
    #[arg(long, default_value_t = 5)]
    updates: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// What computes the updates, "native" or "candle".
    #[arg(long, default_value = "native")]
    backend: dac::dac::Backend,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum PolicyQArg {
    /// The smaller of the two Qs.
    Min,
    /// The first Q.
    Q1,
}

impl From<PolicyQArg> for dac::dac::PolicyQ {
    fn from(arg: PolicyQArg) -> Self {
        match arg {
            PolicyQArg::Min => Self::Min,
            PolicyQArg::Q1 => Self::Q1,
        }
    }
}

#[derive(Subcommand)]
enum DebugCommand {
    /// Write a few updates' weights, batches, noise, losses, gradients and parameters, for
    /// cross-checking against another implementation (tests/python/test_dac_crosscheck.py).
    Trace(TraceArgs),
}

/// The algorithm `dac train` runs.
#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum Algo {
    /// Diversity Actor-Critic (the default).
    Dac,
    /// Soft Actor-Critic: DAC with alpha = 1.
    Sac,
}

/// The learner's settings that `dac train` and `dac bag train` take as flags.
#[derive(clap::Args)]
struct LearnerArgs {
    /// A number in [0, 1] or "adaptive".
    #[arg(long)]
    alpha: Option<dac::dac::Alpha>,
    #[arg(long)]
    seed: Option<u64>,
    /// TOML file with [train] and [dac] tables.
    #[arg(long)]
    config: Option<PathBuf>,
    /// What computes the updates, "native" or "candle" (dac.backend; with --resume, the run
    /// continues on this one).
    #[arg(long)]
    backend: Option<dac::dac::Backend>,
}

/// The task: an id, or a MuJoCo model with its task file.
#[derive(clap::Args)]
struct TaskArgs {
    /// Task id (`dac env list`; default: the config's, else InvertedPendulum-v5).
    #[arg(long, conflicts_with = "task_file")]
    task: Option<String>,
    /// A MuJoCo model's task file (TOML: observation, actuators, reward and termination terms)
    /// as the task.
    #[arg(long)]
    task_file: Option<PathBuf>,
    /// The model (MJCF) for --task-file (default: the task file's `model`).
    #[arg(long, requires = "task_file")]
    model: Option<PathBuf>,
}

impl TaskArgs {
    /// The flags as the nodes' parameters of the same names.
    fn parameters(self) -> [(&'static str, Option<dac::ros::args::Param>); 3] {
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
    fn flags(&self) -> Vec<String> {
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

/// Robot mode's parameters for the task's robot (its joints, bounds and command interface), as
/// its own env reports them: the joint state interface observes every hinge and slide joint's
/// position and velocity, which is the task's observation only where the task observes exactly
/// that (InvertedPendulum-v5, the cartpole example).
fn robot_parameters(task: &TaskArgs) -> Result<Vec<String>> {
    let task = dac::env::Task::resolve(
        task.task.as_deref().unwrap_or("InvertedPendulum-v5"),
        task.task_file.as_deref(),
        task.model.as_deref(),
    )?;
    let env = task.make(0)?;
    let joints = env.joints().context("the task has no joints")?.names;
    let interface = env
        .actuators()
        .first()
        .and_then(|a| a.interface)
        .context("the task's first actuator is not a position, velocity or effort one")?;
    let spec = env.spec();
    let list = |values: &[f32]| {
        let values: Vec<String> = values
            .iter()
            .map(|v| format!("{:?}", f64::from(*v)))
            .collect();
        format!("[{}]", values.join(", "))
    };
    Ok(vec![
        format!("joint_names:=[{}]", joints.join(", ")),
        format!("command_interface:={}", interface.name()),
        "safe_command:=zero".into(),
        format!("action_low:={}", list(&spec.action_low)),
        format!("action_high:={}", list(&spec.action_high)),
    ])
}

impl LearnerArgs {
    fn overrides(&self, task: TaskArgs, steps: Option<u64>, sac: bool) -> dac::config::Overrides {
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
enum EnvCommand {
    /// Print the task ids, one per line.
    List,
    /// Replay actions (native units, one per CSV row) and print each step as JSON Lines.
    Rollout {
        #[arg(long)]
        task: String,
        #[arg(long)]
        actions: PathBuf,
        /// {"qpos":[...],"qvel":[...]}: the state right after reset, replacing the reset noise.
        #[arg(long)]
        init_state: Option<PathBuf>,
        /// Seeds the project's own reset-noise generator (not NumPy's stream).
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Play episodes with uniform random actions and print their lengths and returns.
    Play {
        #[arg(long, default_value = "Hopper-v5")]
        task: String,
        #[arg(long, default_value_t = 5)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print one JSON object instead of a line per episode.
        #[arg(long)]
        json: bool,
        /// Also record the episodes into this new bag folder (the sim's and learner's topics).
        #[arg(long)]
        record: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ExperimentCommand {
    /// Trains every run of the grid that has not finished: skips finished ones, resumes
    /// interrupted ones from their checkpoints, starts the rest.
    Run {
        /// The experiment's TOML file.
        file: PathBuf,
        /// Where the runs' folders go: RUNS/<name>/<task>/<variant>/seed_<seed>/.
        #[arg(long, default_value = "runs/experiments")]
        runs: PathBuf,
        /// Runs at once (default: one per core).
        #[arg(long)]
        parallel: Option<usize>,
        /// Only this cell of the grid: TASK/VARIANT/seed_N, as its folder is named.
        #[arg(long, value_name = "CELL")]
        cell: Option<String>,
        /// Train nothing: print, one per line, the command that runs each cell that has not
        /// finished (for a Slurm job array, GNU parallel or ssh; `dac` on PATH).
        #[arg(long, conflicts_with_all = ["json", "cell"])]
        commands: bool,
        /// Print one JSON object of what was done instead of the summary.
        #[arg(long)]
        json: bool,
        /// Show no progress: neither the bar (on a terminal) nor, elsewhere, its line every
        /// few seconds.
        #[arg(long)]
        quiet: bool,
    },
    /// The runs' results: curves.csv, curves.png (mean and one-sigma band per variant, one
    /// panel per task), on the maze cells.png and a visits heatmap per variant, table.md.
    Summarize {
        /// The experiment's TOML file.
        file: PathBuf,
        /// Where the runs' folders are (as for `run`); given again, each run is also looked for
        /// under the other folders (runs gathered from other machines), the first started copy
        /// counting.
        #[arg(long, default_value = "runs/experiments")]
        runs: Vec<PathBuf>,
        /// The results folder (default: results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[cfg(feature = "security")]
#[derive(Subcommand)]
enum SecurityCommand {
    /// A new keystore: its certificate authority (EC P-256) and the signed governance.
    CreateKeystore {
        /// The keystore's folder (made if missing).
        keystore: PathBuf,
        /// dac: whole RTPS messages encrypted (topic announcements hidden too); sros2: sros2's
        /// default (messages signed, each payload and submessage encrypted).
        #[arg(long, value_enum, default_value_t = dac::ros::keystore::Governance::Dac)]
        governance: dac::ros::keystore::Governance,
    },
    /// An enclave: its identity certificate and key, and its permissions, signed by the
    /// keystore's authority. Give a node the enclave with `--ros-args --enclave NAME`.
    CreateEnclave {
        keystore: PathBuf,
        /// The enclave's name, e.g. /dac/learner.
        name: String,
        /// A topic it may publish and subscribe, as a DDS name (`rt/dac/observation`; `*` is a
        /// wildcard), once per topic. Default: every ROS topic and service.
        #[arg(long = "grant")]
        grant: Vec<String>,
    },
}

#[derive(Subcommand)]
enum BagCommand {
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
    Export {
        #[command(flatten)]
        bags: Bags,
        /// npz: a D4RL-style dict of arrays (observations, actions, rewards,
        /// next_observations, terminals, timeouts, env_ids, episodes, steps); minari: a
        /// Minari dataset (arrow storage) that `minari.load_dataset` opens.
        #[arg(long, value_enum)]
        format: ExportFormat,
        /// npz: the file to write; minari: the datasets root (MINARI_DATASETS_PATH).
        #[arg(long)]
        out: PathBuf,
        /// The Minari dataset's id, `[namespace/]name-vN`.
        #[arg(long, required_if_eq("format", "minari"))]
        dataset_id: Option<String>,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ExportFormat {
    Npz,
    Minari,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Env steps per second vs the raw physics and vs Gymnasium.
    Env {
        /// One task id (default: every task).
        #[arg(long)]
        task: Option<String>,
        /// Env steps per round.
        #[arg(long, default_value_t = 2000)]
        steps: usize,
        /// Rounds per figure (the median is reported).
        #[arg(long, default_value_t = 15)]
        rounds: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Leave out the Gymnasium reference.
        #[arg(long)]
        skip_gymnasium: bool,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Milliseconds per DAC update (batch 256, 256-256, HalfCheetah sizes) on the native backend,
    /// its FLOPs and fraction of the GEMM peak, vs the candle backend, eager PyTorch and JAX.
    Learner {
        /// Rounds per figure (the median is reported).
        #[arg(long, default_value_t = 15)]
        rounds: usize,
        /// Updates timed per round on each side.
        #[arg(long, default_value_t = 10)]
        updates: usize,
        /// Thread counts to measure (both sides).
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Leave out the Python peers (PyTorch and JAX).
        #[arg(long)]
        skip_peers: bool,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Env steps per second of robot mode learning against the stepped robot-stack sim (the
    /// same run as `dac train`), beside `dac train` on the same task in the same run.
    Robot {
        #[command(flatten)]
        task: TaskArgs,
        /// Env steps per round.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Rounds per figure (the median is reported).
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Round k runs in ROS domain DOMAIN + k.
        #[arg(long, default_value_t = 60)]
        domain: u16,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Env steps per second of `dac train --algo sac` on HalfCheetah-v5, one update per step,
    /// vs Stable-Baselines3's and SBX's SAC training alike in the same run.
    Train {
        /// Rounds per figure (the median is reported).
        #[arg(long, default_value_t = 10)]
        rounds: usize,
        /// Env steps timed per round on each side.
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Env steps each side trains, untimed, before the rounds (updates start at 1000).
        #[arg(long, default_value_t = 2000)]
        start_at: u64,
        /// Thread counts to measure (every side).
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Leave out the Python peers (SB3 and SBX).
        #[arg(long)]
        skip_peers: bool,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// How the native update's time grows with batch size and width (64-1024), with FLOPs and
    /// the fraction of the GEMM peak.
    Scaling {
        /// Rounds per point (the median is reported).
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        /// Updates timed per round.
        #[arg(long, default_value_t = 5)]
        updates: usize,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Also draw both sweeps into this PNG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// The sim-learner loop over loopback DDS (real-time latency, lockstep throughput, several
    /// sims, each node its own process) vs Cyclone's ddsperf ping-pong.
    Loop {
        #[arg(long, default_value = "InvertedPendulum-v5")]
        task: String,
        /// Steps per second of the real-time rows (the sim's and ddsperf's rate).
        #[arg(long, default_value_t = 1000.0, value_parser = positive_rate)]
        rate: f64,
        /// Steps of each real-time row.
        #[arg(long, default_value_t = 15_000)]
        realtime_steps: u64,
        /// Steps of the lockstep row with updates off.
        #[arg(long, default_value_t = 100_000)]
        lockstep_steps: u64,
        /// Steps of the lockstep row with one update per step.
        #[arg(long, default_value_t = 10_000)]
        training_steps: u64,
        /// Sims of the several-sims row (lockstep, updates off).
        #[arg(long, default_value_t = 8)]
        sims: u32,
        /// Steps of each sim in the several-sims row.
        #[arg(long, default_value_t = 2000)]
        sim_steps: u64,
        /// Seconds of ddsperf ping.
        #[arg(long, default_value_t = 5)]
        ddsperf_seconds: u64,
        /// ROS domain of the first scenario; the others and ddsperf take the next ones.
        #[arg(long, default_value_t = 160)]
        domain: u16,
        /// Also run each scenario with the nodes on virtual hosts (network namespaces joined by
        /// veth links; needs root), beside its loopback row.
        #[arg(long)]
        across_hosts: bool,
        /// With --across-hosts: also run each scenario across hosts whose links each drop this
        /// percentage of the packets they send, at random (nftables).
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=100))]
        loss: u32,
        /// Also run each scenario with both nodes secured (DDS Security, enforced, with a
        /// keystore made for the run), beside its unsecured row.
        #[arg(long)]
        secured: bool,
        /// With --secured: also run each scenario beside a participant of another CA that
        /// fails authentication over and over (started anew each second).
        #[arg(long)]
        intruder: bool,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Hours of the heaviest steady load: several sims in real time into one learner that trains
    /// and records; memory, drops and latency every minute, and the bag checked against what the
    /// learner stored at the end.
    Soak {
        /// How long the sims step.
        #[arg(long, default_value_t = 60)]
        minutes: u64,
        #[arg(long, default_value_t = 8)]
        sims: u32,
        /// Each sim's steps per second.
        #[arg(long, default_value_t = 1000.0, value_parser = positive_rate)]
        rate: f64,
        #[arg(long, default_value = "InvertedPendulum-v5")]
        task: String,
        #[arg(long, default_value_t = 150)]
        domain: u16,
        /// Keep the learner's run folder (bag and checkpoint) here (default: a scratch folder,
        /// removed at the end).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The learner only acts and records (no updates), as when training runs elsewhere.
        #[arg(long)]
        no_updates: bool,
        /// Print one JSON object instead of the table (the minutes still go to stderr as they
        /// come).
        #[arg(long)]
        json: bool,
    },
    /// Transitions per second recorded and rebuilt vs mcap-ros2-support, bytes per transition,
    /// and the real-time act path's p99 with recording and without.
    Record {
        /// HalfCheetah-sized transitions written and rebuilt per round.
        #[arg(long, default_value_t = 200_000)]
        transitions: usize,
        /// Rounds per figure (the median is reported).
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Leave out the mcap-ros2-support reference.
        #[arg(long)]
        skip_python: bool,
        /// Task of the act-path runs (sim and learner as child processes).
        #[arg(long, default_value = "InvertedPendulum-v5")]
        task: String,
        /// The sim's steps per second in the act-path runs.
        #[arg(long, default_value_t = 1000.0, value_parser = positive_rate)]
        rate: f64,
        /// Steps of each act-path run.
        #[arg(long, default_value_t = 15_000)]
        act_steps: u64,
        /// Pairs of act-path runs (one recording, one not); 0 leaves them out.
        #[arg(long, default_value_t = 3)]
        pairs: usize,
        /// ROS domain of the first act-path run; the others take the next ones.
        #[arg(long, default_value_t = 170)]
        domain: u16,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
}

/// A benchmark's --rate: a positive, finite number of steps per second.
fn positive_rate(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(rate) if rate > 0.0 && rate.is_finite() => Ok(rate),
        _ => Err(format!(
            "'{text}' is not a positive number of steps per second"
        )),
    }
}

fn main() -> ExitCode {
    // MuJoCo's warnings (e.g. the deprecated `settotalmass` in Gymnasium's half_cheetah.xml)
    // go to the `log` facade instead of MUJOCO_LOG.TXT in the working directory.
    // SAFETY: no other thread exists yet, so none uses MuJoCo.
    unsafe { mujoco_rs::prelude::install_logging_hook() };
    // The ROS 2 section (--ros-args ... [--]) is the nodes' business, not clap's.
    let (own, ros) = dac::ros::args::split(&std::env::args().collect::<Vec<_>>());
    match run(Cli::parse_from(own), ros) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli, ros_args: Vec<String>) -> Result<()> {
    let ros_args = RosArgs::parse(&ros_args)?;
    match cli.command {
        Command::Sim {
            task,
            seed,
            env_id,
            rate,
            episodes,
            steps,
            report_every,
            json,
        } => {
            use dac::ros::args::Param;
            let flags = task.parameters().into_iter().chain([
                ("seed", seed.map(|v| Param::Integer(v as i64))),
                ("env_id", env_id.map(|v| Param::Integer(v.into()))),
                ("rate", rate.map(Param::Double)),
                ("report_period", report_every.map(Param::Double)),
            ]);
            let (node_name, namespace) = ros_args.node_identity(
                &dac::ros::sim::node_name(env_id.unwrap_or(0)),
                dac::ros::node::DEFAULT_NAMESPACE,
            );
            dac::ros::logging::install(
                &ros_args,
                &dac::ros::logging::logger_name(&node_name, &namespace),
            );
            let mut params = ros_args.parameters(&node_name, &namespace)?;
            params.extend(
                flags
                    .into_iter()
                    .filter_map(|(k, v)| Some((k.to_string(), v?))),
            );
            let options = dac::ros::sim::Options {
                settings: dac::ros::sim::Settings::from_parameters(&params)?,
                episodes,
                steps,
                json,
            };
            let summary = dac::ros::sim::run(&options, ros_args)?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                let l = &summary.latency;
                println!(
                    "{}: {} episodes, {} steps, {} re-published, {} timeouts; answered in p50 {:.0} us, p99 {:.0} us, max {:.0} us",
                    summary.task,
                    summary.episodes,
                    summary.steps,
                    summary.republished,
                    summary.timeouts,
                    l.p50_us,
                    l.p99_us,
                    l.max_us
                );
            }
        }
        Command::Learner {
            config,
            task,
            pacing,
            eval,
            out,
            resume,
            pretrain,
            pretrain_from,
            pretrain_updates,
            steps,
            episodes,
            json,
            quiet,
        } => {
            use dac::ros::args::Param;
            let path_param = |p: Option<PathBuf>| p.map(|p| Param::String(p.display().to_string()));
            let pacing = pacing.map(|p| {
                Param::String(
                    if p == dac::ros::learner::Pacing::Realtime {
                        "realtime"
                    } else {
                        "lockstep"
                    }
                    .into(),
                )
            });
            let resuming = resume.is_some().then_some(Param::Bool(true));
            let flags = task.parameters().into_iter().chain([
                ("pacing", pacing),
                ("eval", path_param(eval)),
                ("out", path_param(out.or(resume))),
                ("resume", resuming),
                (
                    "pretrain",
                    (!pretrain.is_empty()).then(|| {
                        Param::StringArray(
                            pretrain.iter().map(|p| p.display().to_string()).collect(),
                        )
                    }),
                ),
                (
                    "pretrain_from",
                    pretrain_from.map(|f| {
                        Param::String(
                            clap::ValueEnum::to_possible_value(&f)
                                .expect("named")
                                .get_name()
                                .into(),
                        )
                    }),
                ),
                (
                    "pretrain_updates",
                    pretrain_updates.map(|n| Param::Integer(n as i64)),
                ),
            ]);
            let (node_name, namespace) =
                ros_args.node_identity("dac_learner", dac::ros::node::DEFAULT_NAMESPACE);
            dac::ros::logging::install(
                &ros_args,
                &dac::ros::logging::logger_name(&node_name, &namespace),
            );
            let file = dac::config::read(config.as_deref())?;
            let mut params = ros_args.parameters(&node_name, &namespace)?;
            params.extend(
                flags
                    .into_iter()
                    .filter_map(|(k, v)| Some((k.to_string(), v?))),
            );
            let mut options = dac::ros::learner::Options::from_parameters(file, &params)?
                .with_limits(steps, episodes);
            options.progress = dac::progress::Display::for_stderr(json || quiet)?;
            let summary = dac::ros::learner::run(&options, ros_args)?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                println!(
                    "{} transitions, {} updates, {} episodes, {} dropped",
                    summary.transitions,
                    summary.updates,
                    summary.episodes,
                    summary.drops.total()
                );
                if let Some(bag) = &summary.bag {
                    println!(
                        "recorded {} messages into {}",
                        summary.recorded,
                        bag.display()
                    );
                }
            }
        }
        Command::Env {
            command: EnvCommand::List,
        } => {
            for id in TASK_IDS {
                println!("{id}");
            }
        }
        Command::Env {
            command:
                EnvCommand::Rollout {
                    task,
                    actions,
                    init_state,
                    seed,
                },
        } => {
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            dac::rollout::rollout_command(&task, &actions, init_state.as_deref(), seed, &mut out)?;
        }
        Command::Env {
            command:
                EnvCommand::Play {
                    task,
                    episodes,
                    seed,
                    json,
                    record,
                },
        } => {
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
        }
        Command::Train {
            task,
            steps,
            algo,
            learner,
            out,
            resume,
            print_config,
            json,
            quiet,
        } => {
            let overrides = learner.overrides(task, steps, algo == Some(Algo::Sac));
            let config = learner.config;
            if print_config {
                print!(
                    "{}",
                    dac::config::resolve(config.as_deref(), &overrides)?.to_toml()
                );
                return Ok(());
            }
            let out = out
                .or_else(|| resume.clone())
                .unwrap_or_else(|| PathBuf::from("runs/train"));
            let options = dac::train::run::Options {
                config_file: config,
                overrides,
                out,
                resume,
                quiet: json || quiet,
            };
            let summary = dac::train::run::train(&options)?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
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
            }
        }
        Command::Bag {
            command: BagCommand::Rebuild { bags, output },
        } => bag_rebuild(&bags, &output, &ros_args)?,
        Command::Bag {
            command: BagCommand::Plot { bags, out },
        } => bag_plot(&bags, &out, &ros_args)?,
        Command::Bag {
            command: BagCommand::Train { bags, training },
        } => bag_train(bags, training, &ros_args)?,
        Command::Bag {
            command:
                BagCommand::Export {
                    bags,
                    format,
                    out,
                    dataset_id,
                },
        } => {
            let rebuilt = rebuilt(&bags, &ros_args)?;
            let written = match format {
                ExportFormat::Minari => {
                    let id = dataset_id.context("--format minari needs --dataset-id")?;
                    dac::export::minari::write_minari(&rebuilt.transitions, &out, &id)?
                }
                ExportFormat::Npz => {
                    dac::export::npz::write_npz(&rebuilt.transitions, &out)?;
                    out
                }
            };
            println!(
                "{} transitions ({} episodes, {} dropped) into {}",
                rebuilt.summary.transitions,
                rebuilt.summary.episodes,
                rebuilt.summary.drops.total(),
                written.display()
            );
        }
        #[cfg(feature = "security")]
        Command::Security { command } => match command {
            SecurityCommand::CreateKeystore {
                keystore,
                governance,
            } => {
                dac::ros::keystore::create_keystore(&keystore, governance)?;
                println!("keystore {}", keystore.display());
            }
            SecurityCommand::CreateEnclave {
                keystore,
                name,
                grant,
            } => {
                let grant = match grant.is_empty() {
                    true => dac::ros::keystore::DEFAULT_GRANT.map(String::from).to_vec(),
                    false => grant,
                };
                let dir = dac::ros::keystore::create_enclave(&keystore, &name, &grant)?;
                println!("enclave {name}: {}", dir.display());
            }
        },
        Command::Debug {
            command: DebugCommand::Trace(args),
        } => trace(args)?,
        Command::Experiment {
            command:
                ExperimentCommand::Run {
                    file,
                    runs,
                    parallel,
                    cell,
                    commands,
                    json,
                    quiet,
                },
        } => {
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
            let options = dac::experiment::runner::Options {
                parallel,
                quiet: json || quiet,
            };
            let outcome = dac::experiment::runner::run(&experiment, &options)?;
            if json {
                println!("{}", serde_json::to_string(&outcome)?);
            } else {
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
            }
            for (run, error) in &outcome.failed {
                eprintln!("{run}: {error}");
            }
            if !outcome.failed.is_empty() {
                anyhow::bail!("{} of the runs failed", outcome.failed.len());
            }
        }
        Command::Experiment {
            command: ExperimentCommand::Summarize { file, runs, out },
        } => {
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
        }
        Command::Bench {
            command:
                BenchCommand::Robot {
                    task,
                    steps,
                    rounds,
                    domain,
                    json,
                },
        } => {
            let options = bench::robot::Options {
                robot: robot_parameters(&task)?,
                task: task.flags(),
                steps,
                rounds: rounds.max(1),
                first_domain: domain,
            };
            print_report(
                json,
                "robot",
                &bench::robot::run(&options)?,
                bench::robot::table,
            )?;
        }
        Command::Bag {
            command: BagCommand::Info { path, json },
        } => {
            let info = dac::record::info(&path)?;
            for type_name in &info.stale_schemas {
                eprintln!(
                    "warning: the bag's schema of {type_name} is not this build's (msg/): written by another version, its messages of that type may not decode as this build reads them"
                );
            }
            if json {
                println!("{}", serde_json::to_string(&info)?);
            } else {
                print!("{}", bag_info_text(&info));
            }
        }
        Command::Bench {
            command:
                BenchCommand::Env {
                    task,
                    steps,
                    rounds,
                    seed,
                    skip_gymnasium,
                    json,
                },
        } => {
            let tasks = match task {
                Some(task) => vec![task],
                None => TASK_IDS.iter().map(|t| t.to_string()).collect(),
            };
            let options = bench::env::Options {
                tasks,
                steps,
                rounds: rounds.max(1),
                seed,
                skip_gymnasium,
            };
            let figures = bench::env::run(&options)?;
            if json {
                println!(
                    "{}",
                    serde_json::json!({ "bench": "env", "steps": steps, "rounds": options.rounds, "tasks": figures })
                );
            } else {
                print!("{}", bench::env::table(&figures));
            }
        }
        Command::Bench {
            command:
                BenchCommand::Learner {
                    rounds,
                    updates,
                    threads,
                    skip_peers,
                    json,
                },
        } => {
            let options = bench::learner::Options {
                rounds: rounds.max(1),
                updates_per_round: updates.max(1),
                threads,
                skip_peers,
            };
            let report = bench::learner::run(&options)?;
            print_report(json, "learner", &report, bench::learner::table)?;
        }
        Command::Bench {
            command:
                BenchCommand::Train {
                    rounds,
                    steps,
                    start_at,
                    threads,
                    skip_peers,
                    json,
                },
        } => {
            let options = bench::train::Options {
                rounds: rounds.max(1),
                steps_per_round: steps.max(1),
                start_at,
                threads,
                skip_peers,
            };
            let report = bench::train::run(&options)?;
            print_report(json, "train", &report, bench::train::table)?;
        }
        Command::Bench {
            command:
                BenchCommand::Scaling {
                    rounds,
                    updates,
                    threads,
                    plot,
                    json,
                },
        } => {
            let options = bench::scaling::Options {
                rounds: rounds.max(1),
                updates_per_round: updates.max(1),
                threads: threads.max(1),
            };
            let report = bench::scaling::run(&options)?;
            if let Some(path) = &plot {
                bench::scaling::plot(&report, path)?;
            }
            print_report(json, "scaling", &report, bench::scaling::table)?;
        }
        Command::Bench {
            command:
                BenchCommand::Loop {
                    task,
                    rate,
                    realtime_steps,
                    lockstep_steps,
                    training_steps,
                    sims,
                    sim_steps,
                    ddsperf_seconds,
                    domain,
                    across_hosts,
                    loss,
                    secured,
                    intruder,
                    json,
                },
        } => {
            let options = bench::ros_loop::Options {
                task,
                rate,
                realtime_steps,
                lockstep_steps,
                training_steps,
                sims: sims.max(1),
                steps_per_sim: sim_steps,
                ddsperf_seconds,
                first_domain: domain,
                across_hosts,
                loss,
                secured,
                intruder,
            };
            print_report(
                json,
                "loop",
                &bench::ros_loop::run(&options)?,
                bench::ros_loop::table,
            )?;
        }
        Command::Bench {
            command:
                BenchCommand::Soak {
                    minutes,
                    sims,
                    rate,
                    task,
                    domain,
                    out,
                    no_updates,
                    json,
                },
        } => {
            let options = bench::soak::Options {
                task,
                sims,
                rate,
                minutes,
                domain,
                out,
                training: !no_updates,
            };
            eprint!("{}", bench::soak::header());
            let report = bench::soak::run(&options, |minute| {
                eprint!("{}", bench::soak::minute_row(minute))
            })?;
            print_report(json, "soak", &report, bench::soak::table)?;
        }
        Command::Bench {
            command:
                BenchCommand::Record {
                    transitions,
                    rounds,
                    seed,
                    skip_python,
                    task,
                    rate,
                    act_steps,
                    pairs,
                    domain,
                    json,
                },
        } => {
            let last_domain = usize::from(domain) + 2 * pairs;
            anyhow::ensure!(
                last_domain <= 233,
                "domains {domain}-{}: Cyclone refuses 233 and up",
                last_domain - 1
            );
            let act_path = (pairs > 0).then_some(bench::record::ActPathOptions {
                task,
                rate,
                steps: act_steps,
                pairs,
                first_domain: domain,
            });
            let report = bench::record::run(&bench::record::Options {
                transitions,
                rounds: rounds.max(1),
                seed,
                skip_python,
                act_path,
            })?;
            print_report(json, "record", &report, bench::record::table)?;
        }
    }
    Ok(())
}

/// What of the bags to read; with `--robot`, robot mode's settings for reading a robot
/// stack's log, from the node's parameters and remaps (`--ros-args`), as `dac learner` would
/// take them.
fn source(bags: &Bags, ros_args: &RosArgs) -> Result<dac::record::Source> {
    use dac::record::Source;
    if !bags.robot {
        return Ok(if bags.from_topics {
            Source::RawTopics
        } else {
            Source::Transitions
        });
    }
    let (node, namespace) =
        ros_args.node_identity("dac_learner", dac::ros::node::DEFAULT_NAMESPACE);
    let params = ros_args.parameters(&node, &namespace)?;
    let options = dac::ros::learner::Options::from_parameters(toml::Table::new(), &params)?;
    options
        .robot_log(|topic| ros_args.remap_topic(&node, &namespace, topic))
        .map(|log| Source::Robot(Box::new(log)))
}

/// The transitions of the bags, as `bags` says to read them.
fn rebuilt(bags: &Bags, ros_args: &RosArgs) -> Result<dac::record::Rebuilt> {
    dac::record::rebuild_from(&bags.bags, &source(bags, ros_args)?)
}

fn bag_rebuild(bags: &Bags, output: &RebuildOutput, ros_args: &RosArgs) -> Result<()> {
    let rebuilt = rebuilt(bags, ros_args)?;
    if output.json {
        let mut object = serde_json::to_value(&rebuilt.summary)?;
        if output.transitions {
            object["transition_list"] = serde_json::to_value(&rebuilt.transitions)?;
        }
        println!("{object}");
    } else {
        print!("{}", rebuild_text(&rebuilt.summary));
    }
    Ok(())
}

fn bag_plot(bags: &Bags, out: &std::path::Path, ros_args: &RosArgs) -> Result<()> {
    let rebuilt = rebuilt(bags, ros_args)?;
    let points: Vec<(f64, f64)> = dac::record::ended_episodes(&rebuilt.transitions)
        .iter()
        .map(|e| (e.ended_at as f64, e.episode_return))
        .collect();
    let names: Vec<String> = bags.bags.iter().map(|b| b.display().to_string()).collect();
    let title = format!("{}: training episodes", names.join(", "));
    dac::train::plots::episode_returns(out, &title, &points, 20)
}

fn bag_train(bags: Bags, training: BagTraining, ros_args: &RosArgs) -> Result<()> {
    let overrides = training.learner.overrides(training.task, None, false);
    let source = source(&bags, ros_args)?;
    let options = dac::train::offline::Options {
        bags: bags.bags,
        source,
        updates: training.updates,
        config_file: training.learner.config,
        overrides,
        out: training.out,
        eval_episodes: training.eval_episodes,
    };
    let summary = dac::train::offline::train_offline(&options)?;
    if training.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!(
            "{}: {} transitions, {} updates ({:.0}/s); evaluation return {} before, {} after; checkpoint {}",
            summary.task,
            summary.transitions,
            summary.updates,
            summary.updates_per_s,
            fmt_return(summary.eval_return_before),
            fmt_return(summary.eval_return_after),
            summary.checkpoint.display()
        );
    }
    Ok(())
}

fn trace(args: TraceArgs) -> Result<()> {
    trace::write(
        &args.out,
        &trace::Options {
            alpha: args.alpha,
            policy_q: args.policy_q.into(),
            updates: args.updates,
            seed: args.seed,
            backend: args.backend,
        },
    )
}

/// A bench's report: its table, or with `json` one object naming the bench.
fn print_report<R: serde::Serialize>(
    json: bool,
    bench: &str,
    report: &R,
    table: fn(&R) -> String,
) -> Result<()> {
    if json {
        let mut value = serde_json::to_value(report)?;
        value["bench"] = bench.into();
        println!("{value}");
    } else {
        print!("{}", table(report));
    }
    Ok(())
}

/// `dac bag rebuild`'s summary.
fn rebuild_text(s: &dac::record::Summary) -> String {
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |r| format!("{r:.3}"));
    let d = &s.drops;
    let mut text = format!(
        "{} transitions, {} episodes; return mean {}, last {}\ndropped {}: lost {}, late {}, duplicate {}, stale {}, wrong size {}, not finite {}\n{}",
        s.transitions,
        s.episodes,
        fmt(s.return_mean),
        fmt(s.return_last),
        d.total(),
        d.lost,
        d.late,
        d.duplicate,
        d.stale,
        d.wrong_size,
        d.not_finite,
        time_text(&s.time_range)
    );
    text.push_str(&files_text(&s.files));
    text
}

/// `dac bag info`'s summary.
fn bag_info_text(info: &dac::record::BagInfo) -> String {
    let mut text = format!(
        "{} messages; {}",
        info.messages,
        time_text(&info.time_range)
    );
    text.push_str("topics:\n");
    for t in &info.topics {
        text.push_str(&format!(
            "  {}  {}  {} messages{}\n",
            t.name,
            if t.type_name.is_empty() {
                "(no schema)"
            } else {
                &t.type_name
            },
            t.messages,
            if info.stale_schemas.contains(&t.type_name) {
                "  (schema not this build's)"
            } else {
                ""
            }
        ));
    }
    text.push_str(&files_text(&info.files));
    text
}

fn time_text(range: &dac::record::TimeRange) -> String {
    let seconds = |ns: u64| format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
    match range.0 {
        Some((first, last)) => format!(
            "log time {} to {} s since the epoch ({:.3} s)\n",
            seconds(first),
            seconds(last),
            range.duration_ns() as f64 / 1e9
        ),
        None => "no messages\n".to_string(),
    }
}

fn files_text(files: &[dac::record::FileRead]) -> String {
    let mut text = format!("files ({}):\n", files.len());
    for f in files {
        text.push_str(&format!("  {}  {} messages", f.path.display(), f.messages));
        if let Some(t) = &f.truncation {
            let lost = f
                .unreadable_messages
                .map_or(String::new(), |n| format!(", {n} messages"));
            text.push_str(&format!(
                "; TRUNCATED after {} bytes: {} bytes unreadable{lost} ({})",
                t.readable_bytes, t.unreadable_bytes, t.reason
            ));
        }
        text.push('\n');
    }
    text
}

/// A return for the human summaries ("-" before there is one).
fn fmt_return(value: Option<f64>) -> String {
    value.map_or_else(|| "-".into(), |r| format!("{r:.1}"))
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
