//! The command line's definitions (clap): `Cli`, its subcommands, their arguments and value
//! parsers, one file per area as in `commands/`, which holds what each subcommand does. Here:
//! the top level and the arguments several subcommands share (the task, the learner's flags).

mod bag;
mod bench;
mod debug;
mod env;
mod experiment;
mod nodes;
#[cfg(feature = "security")]
mod security;
#[cfg(test)]
mod tests;
mod train;

pub use bag::{BagCommand, BagTraining, Bags, ExportArgs, ExportFormat, RebuildOutput};
pub use bench::{
    BenchCommand, BenchEnvArgs, BenchLearnerArgs, BenchRecordArgs, BenchRobotArgs, BenchTrainArgs,
    LoopArgs, ScalingArgs, SoakArgs,
};
pub use debug::{DebugCommand, ProbeArgs, TraceArgs};
pub use env::{EnvCommand, PlayArgs, RolloutArgs};
pub use experiment::{ExperimentCommand, ExperimentRunArgs, SummarizeArgs};
pub use nodes::{LearnerNodeArgs, SimArgs};
#[cfg(feature = "security")]
pub use security::{EnclaveArgs, KeystoreArgs, SecurityCommand};
pub use train::TrainArgs;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "dac",
    version = dac::VERSION,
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
