//! The tasks the learner faces: Gymnasium-exact MuJoCo tasks, DAC's sparse and delayed variants,
//! the continuous four-room maze, and any MuJoCo model with a task file ([`model`]), all behind
//! one [`Env`] interface.
//!
//! Actions are given in the task's native action space (Gymnasium's float32 `Box`); observations
//! are float64 as Gymnasium returns them. Rescaling from the learner's [-1, 1] happens outside.

mod gym_tasks;
pub mod maze;
pub mod model;
mod mujoco;
pub mod numpy_sum;
mod physics;
pub mod task_file;
mod variants;

pub use maze::{CellVisits, FourRoomMaze};
pub use model::{ModelEnv, ModelTask};
pub use mujoco::MujocoEnv;
pub use task_file::TaskFileError;
pub use variants::{Delayed, Sparse};

use gym_tasks::GymTask;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Every episode is cut (truncated, not terminated) after this many steps, as Gymnasium's
/// `TimeLimit` does for all the tasks here.
pub const EPISODE_STEP_LIMIT: u32 = 1000;

/// What a task is, as a learner or a tool needs to know it before the first step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    pub task: String,
    pub observation_size: usize,
    pub action_size: usize,
    /// Native action bounds (float32, as Gymnasium's action space holds them).
    pub action_low: Vec<f32>,
    pub action_high: Vec<f32>,
    /// Simulated seconds per env step.
    pub control_period: f64,
    pub episode_step_limit: u32,
}

impl EnvSpec {
    /// An action from the learner's [-1, 1] (clamped) to the task's native bounds.
    pub fn native_action(&self, action: &[f32]) -> Vec<f32> {
        action
            .iter()
            .zip(self.action_low.iter().zip(&self.action_high))
            .map(|(&a, (&lo, &hi))| to_native(a, lo, hi))
            .collect()
    }
}

/// One action value from the learner's [-1, 1] (clamped) to [low, high], in float32: what every
/// sim and robot-stack mode compute, so that a command means the same in each.
pub fn to_native(action: f32, low: f32, high: f32) -> f32 {
    low + (action.clamp(-1.0, 1.0) + 1.0) * 0.5 * (high - low)
}

/// The result of one env step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub observation: Vec<f64>,
    pub reward: f64,
    /// The task ended (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut by the step limit (bootstrapping continues).
    pub truncated: bool,
}

/// Everything needed to continue an env exactly where it was: physics, step counter, reset-noise
/// RNG, and what a wrapper holds back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSnapshot {
    pub task: String,
    /// Task-specific physics state (MuJoCo's mjSTATE_INTEGRATION vector, or the maze position).
    pub physics: Vec<f64>,
    pub elapsed_steps: u32,
    pub rng: ChaCha8Rng,
    /// Reward a [`Delayed`] wrapper has accumulated but not yet paid out (0 otherwise).
    pub withheld_reward: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("unknown task id '{0}'; valid ids: {ids}", ids = TASK_IDS.join(", "))]
    UnknownTask(String),
    #[error("{what} has {got} values but {task} expects {expected}")]
    WrongSize {
        what: &'static str,
        task: String,
        expected: usize,
        got: usize,
    },
    #[error("snapshot is of task '{got}', not '{expected}'")]
    SnapshotTask { expected: String, got: String },
    #[error("step called before reset")]
    NotReset,
    #[error("MuJoCo: {0}")]
    Mujoco(String),
    #[error("the {0} has a value that is not finite")]
    NotFinite(&'static str),
    #[error(transparent)]
    TaskFile(#[from] TaskFileError),
    /// A task file that does not fit its model, or a model that does not load.
    #[error("{0}")]
    Model(String),
}

/// What an actuator's control sets, named as ros2_control's command interfaces are: a position
/// target (a servo), a velocity target, or a force or torque (a motor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandInterface {
    Position,
    Velocity,
    Effort,
}

impl CommandInterface {
    pub fn name(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Effort => "effort",
        }
    }
}

/// One actuator the action drives.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    pub name: String,
    /// The command interface it acts as; None for actuators of other kinds (activation
    /// dynamics, non-joint transmissions, general gains).
    pub interface: Option<CommandInterface>,
}

/// A MuJoCo task's hinge and slide joints, as a ros2_control robot's joint_state_broadcaster
/// reports them: position, velocity and the actuators' force on each.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointReadings {
    pub names: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// A task: reset, step, and exact save/restore of its state.
pub trait Env: Send {
    fn spec(&self) -> &EnvSpec;

    /// Starts an episode. `Some(seed)` reseeds the reset-noise RNG first (like Gymnasium's
    /// `reset(seed=...)`); `None` continues its stream.
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64>;

    /// Applies `action` (native units, never clipped here) for one control period.
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError>;

    /// Replaces the state right after reset with generalised positions and velocities
    /// (the maze: position only) and returns the observation there.
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, EnvError>;

    fn snapshot(&self) -> EnvSnapshot;
    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError>;

    /// Steps taken in the current episode.
    fn elapsed_steps(&self) -> u32;

    /// The joints, for a task on a MuJoCo model (the maze has none).
    fn joints(&self) -> Option<JointReadings> {
        None
    }

    /// The actuators the action drives, in action order, for a task on a MuJoCo model.
    fn actuators(&self) -> Vec<Actuator> {
        Vec::new()
    }
}

/// All task ids, in the order `dac env list` prints them.
pub const TASK_IDS: &[&str] = &[
    "HalfCheetah-v5",
    "Hopper-v5",
    "Walker2d-v5",
    "Ant-v5",
    "Humanoid-v5",
    "HumanoidStandup-v5",
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "SparseHalfCheetah-v5",
    "SparseHopper-v5",
    "SparseWalker2d-v5",
    "SparseAnt-v5",
    "DelayedHalfCheetah-v5",
    "DelayedHopper-v5",
    "DelayedWalker2d-v5",
    "DelayedAnt-v5",
    "DelayedHumanoidStandup-v5",
    "FourRoomMaze-v0",
];

/// A task: one of the built-in ids, or a MuJoCo model with its task file.
#[derive(Debug, Clone, PartialEq)]
pub enum Task {
    Id(String),
    Model(Box<ModelTask>),
}

impl Task {
    /// The task file's task (its model: `model`, else the file's own) if a task file is given,
    /// else the task id, checked.
    pub fn resolve(
        id: &str,
        task_file: Option<&Path>,
        model: Option<&Path>,
    ) -> Result<Self, EnvError> {
        match task_file {
            Some(file) => Ok(Self::Model(Box::new(ModelTask::load(file, model)?))),
            None if TASK_IDS.contains(&id) => Ok(Self::Id(id.to_string())),
            None => Err(EnvError::UnknownTask(id.to_string())),
        }
    }

    /// The task id, or the task file's name.
    pub fn name(&self) -> &str {
        match self {
            Self::Id(id) => id,
            Self::Model(task) => &task.file.name,
        }
    }

    /// A fresh env of the task; its reset-noise RNG starts from `seed`.
    pub fn make(&self, seed: u64) -> Result<Box<dyn Env>, EnvError> {
        match self {
            Self::Id(id) => make(id, seed),
            Self::Model(task) => Ok(Box::new(task.make(seed)?)),
        }
    }
}

/// Builds the task with this id. Its reset-noise RNG starts from `seed`.
pub fn make(task: &str, seed: u64) -> Result<Box<dyn Env>, EnvError> {
    if !TASK_IDS.contains(&task) {
        return Err(EnvError::UnknownTask(task.to_string()));
    }
    let Some(dense) = physics_reference(task, seed)? else {
        return Ok(Box::new(FourRoomMaze::new(seed)));
    };
    if task.starts_with("Sparse") {
        return Ok(Box::new(Sparse::new(dense, task)));
    }
    if task.starts_with("Delayed") {
        return Ok(Box::new(Delayed::new(Box::new(dense), task)));
    }
    Ok(Box::new(dense))
}

/// The Gymnasium task a task id is built on (itself for the dense tasks; none for the maze).
pub fn gymnasium_base(task: &str) -> Option<&str> {
    let base = task
        .strip_prefix("Sparse")
        .or_else(|| task.strip_prefix("Delayed"))
        .unwrap_or(task);
    GymTask::from_id(base).is_ok().then_some(base)
}

/// The MuJoCo env of the dense task behind `task`, or `None` for the maze.
pub fn physics_reference(task: &str, seed: u64) -> Result<Option<MujocoEnv>, EnvError> {
    if !TASK_IDS.contains(&task) {
        return Err(EnvError::UnknownTask(task.to_string()));
    }
    gymnasium_base(task)
        .map(|base| MujocoEnv::new(GymTask::from_id(base)?, seed))
        .transpose()
}

/// The project's seeded generator for reset noise.
pub(crate) fn reset_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Checks that a snapshot was taken of this task.
pub(crate) fn check_snapshot_task(spec: &EnvSpec, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
    if snapshot.task == spec.task {
        Ok(())
    } else {
        Err(EnvError::SnapshotTask {
            expected: spec.task.clone(),
            got: snapshot.task.clone(),
        })
    }
}

/// Checks a slice's length against what the task expects.
pub(crate) fn check_size(
    what: &'static str,
    spec: &EnvSpec,
    expected: usize,
    got: usize,
) -> Result<(), EnvError> {
    if expected == got {
        Ok(())
    } else {
        Err(EnvError::WrongSize {
            what,
            task: spec.task.clone(),
            expected,
            got,
        })
    }
}
