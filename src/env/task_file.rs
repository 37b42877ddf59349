//! A task file: the TOML that makes a MuJoCo model a task. It names what is observed, which
//! actuators the action drives, and the reward and termination, from a small vocabulary:
//!
//! ```toml
//! name = "CartPoleSwingUp-v0"     # the task's id in logs, bags and EnvInfo
//! model = "cartpole.xml"          # relative to this file (--model overrides it)
//! frame_skip = 2                  # mj_step calls per env step (default 1)
//! episode_steps = 1000            # the episode is truncated after this many steps (default 1000)
//! keyframe = "hanging"            # reset to this keyframe (default: the model's qpos0)
//! reset_noise = { qpos = 0.01, qvel = 0.01 }   # U(-a, a) added at reset (qvel_normal = true:
//!                                              # qvel + a * N(0, 1)); default none
//! actuators = ["slide"]           # what the action drives, in order (default: every actuator)
//!
//! [observation]                   # in this order: positions, velocities, sensor values
//! joint_positions = ["slider", "hinge"]
//! joint_velocities = ["slider", "hinge"]
//! sensors = []
//!
//! [[reward]]                      # the reward is the sum of weight x value over the terms
//! term = "alive"                  # 1 on each step that does not terminate
//! weight = 1.0                    # (default 1)
//! # term = "velocity", body = "torso", axis = "x": the body's velocity over the step
//! # term = "distance", sites = ["tip", "target"]: the distance between two sites
//! # term = "control": the sum of the squared action (native units; weight < 0 makes it a cost)
//!
//! [[termination]]                 # the episode ends when any term holds (and always when
//! term = "joint_range"            # the observation is not finite)
//! joint = "hinge"                 # its position leaves [min, max] (a hinge or slide joint)
//! min = -0.2
//! max = 0.2
//! # term = "height", body = "torso", min = 0.7, max = 2.0: the body's z leaves [min, max]
//!
//! [learner]                       # defaults for the learner (the config resolves them)
//! reward_scale = 1.0
//! warmup_steps = 1000
//! ```
//!
//! Unknown keys and terms are errors that name them; names the model lacks are errors that list
//! what it has ([`super::model`] checks them).

use super::EPISODE_STEP_LIMIT;
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskFile {
    pub name: String,
    /// The model, relative to the task file's folder.
    pub model: Option<PathBuf>,
    #[serde(default = "one")]
    pub frame_skip: u32,
    #[serde(default = "episode_limit")]
    pub episode_steps: u32,
    pub keyframe: Option<String>,
    #[serde(default)]
    pub reset_noise: ResetNoiseSpec,
    #[serde(default)]
    pub actuators: Vec<String>,
    pub observation: ObservationSpec,
    #[serde(default)]
    pub reward: Vec<RewardTerm>,
    #[serde(default)]
    pub termination: Vec<TerminationTerm>,
    #[serde(default)]
    pub learner: LearnerDefaults,
}

fn one() -> u32 {
    1
}

fn episode_limit() -> u32 {
    EPISODE_STEP_LIMIT
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResetNoiseSpec {
    #[serde(default)]
    pub qpos: f64,
    #[serde(default)]
    pub qvel: f64,
    #[serde(default)]
    pub qvel_normal: bool,
}

#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationSpec {
    #[serde(default)]
    pub joint_positions: Vec<String>,
    #[serde(default)]
    pub joint_velocities: Vec<String>,
    #[serde(default)]
    pub sensors: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "term", rename_all = "snake_case", deny_unknown_fields)]
pub enum RewardTerm {
    /// 1 on each step that does not terminate.
    Alive {
        #[serde(default = "unit")]
        weight: f64,
    },
    /// (position after - position before) / control period of a body along an axis.
    Velocity {
        body: String,
        axis: Axis,
        #[serde(default = "unit")]
        weight: f64,
    },
    /// The distance between two sites after the step.
    Distance {
        sites: [String; 2],
        #[serde(default = "unit")]
        weight: f64,
    },
    /// The sum of the squared native action (float32, as Gymnasium computes its control costs).
    Control {
        #[serde(default = "unit")]
        weight: f64,
    },
}

fn unit() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "term", rename_all = "snake_case", deny_unknown_fields)]
pub enum TerminationTerm {
    /// A hinge or slide joint's position leaves [min, max].
    JointRange { joint: String, min: f64, max: f64 },
    /// A body's height (z) leaves [min, max].
    Height {
        body: String,
        #[serde(default = "minus_infinity")]
        min: f64,
        #[serde(default = "infinity")]
        max: f64,
    },
}

fn minus_infinity() -> f64 {
    f64::NEG_INFINITY
}

fn infinity() -> f64 {
    f64::INFINITY
}

/// What the task file suggests to the learner; the env itself ignores it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerDefaults {
    pub reward_scale: Option<f64>,
    pub warmup_steps: Option<u64>,
}

#[derive(Debug, thiserror::Error)]
pub enum TaskFileError {
    #[error("cannot read task file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("task file {path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

impl TaskFile {
    /// Reads and checks a task file (not yet against its model).
    pub fn read(path: &Path) -> Result<Self, TaskFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| TaskFileError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let invalid = |message: String| TaskFileError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let file: TaskFile = toml::from_str(&text).map_err(|e| invalid(e.to_string()))?;
        file.check().map_err(invalid)?;
        Ok(file)
    }

    /// The model file: `model` if given, else the file's `model` key beside the task file.
    pub fn model_path(&self, task_file: &Path, model: Option<&Path>) -> Result<PathBuf, String> {
        match (model, &self.model) {
            (Some(model), _) => Ok(model.to_path_buf()),
            (None, Some(relative)) => {
                Ok(task_file.parent().unwrap_or(Path::new("")).join(relative))
            }
            (None, None) => Err(format!(
                "task file {} names no model: add model = \"FILE.xml\" or pass --model",
                task_file.display()
            )),
        }
    }

    /// The checks that need no model: sizes, finite numbers, ranges.
    fn check(&self) -> Result<(), String> {
        if self.name.trim().is_empty() || self.name.contains(['/', '\0']) {
            return Err("name must be a non-empty id without '/'".into());
        }
        if self.frame_skip == 0 || self.episode_steps == 0 {
            return Err("frame_skip and episode_steps must be at least 1".into());
        }
        let noise = self.reset_noise;
        let scale_ok = |a: f64| a >= 0.0 && a.is_finite();
        if !(scale_ok(noise.qpos) && scale_ok(noise.qvel)) {
            return Err("reset_noise.qpos and reset_noise.qvel must be finite and >= 0".into());
        }
        let observation = &self.observation;
        if observation.joint_positions.is_empty()
            && observation.joint_velocities.is_empty()
            && observation.sensors.is_empty()
        {
            return Err(
                "[observation] is empty: name joint_positions, joint_velocities or sensors".into(),
            );
        }
        for term in &self.reward {
            let weight = match term {
                RewardTerm::Alive { weight }
                | RewardTerm::Velocity { weight, .. }
                | RewardTerm::Distance { weight, .. }
                | RewardTerm::Control { weight } => *weight,
            };
            if !weight.is_finite() {
                return Err(format!("reward term {term:?}: the weight must be finite"));
            }
        }
        for term in &self.termination {
            let (min, max) = match term {
                TerminationTerm::JointRange { min, max, .. }
                | TerminationTerm::Height { min, max, .. } => (*min, *max),
            };
            if min.is_nan() || max.is_nan() || min > max {
                return Err(format!("termination term {term:?}: needs min <= max"));
            }
        }
        let learner = self.learner;
        if learner
            .reward_scale
            .is_some_and(|s| !(s > 0.0 && s.is_finite()))
        {
            return Err("learner.reward_scale must be a positive number".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<TaskFile, String> {
        let file: TaskFile = toml::from_str(text).map_err(|e| e.to_string())?;
        file.check()?;
        Ok(file)
    }

    const MINIMAL: &str = "name = \"T-v0\"\n[observation]\njoint_positions = [\"a\"]\n";

    #[test]
    fn a_minimal_file_gets_the_defaults() {
        let file = parse(MINIMAL).unwrap();
        assert_eq!((file.frame_skip, file.episode_steps), (1, 1000));
        assert_eq!(file.reset_noise, ResetNoiseSpec::default());
        assert!(file.reward.is_empty() && file.termination.is_empty());
    }

    #[test]
    fn terms_parse_with_their_fields() {
        let text = format!(
            "{MINIMAL}[[reward]]\nterm = \"velocity\"\nbody = \"torso\"\naxis = \"x\"\n\
             [[reward]]\nterm = \"control\"\nweight = -0.1\n\
             [[termination]]\nterm = \"height\"\nbody = \"torso\"\nmin = 0.7\n"
        );
        let file = parse(&text).unwrap();
        assert_eq!(
            file.reward,
            vec![
                RewardTerm::Velocity {
                    body: "torso".into(),
                    axis: Axis::X,
                    weight: 1.0
                },
                RewardTerm::Control { weight: -0.1 }
            ]
        );
        assert_eq!(
            file.termination,
            vec![TerminationTerm::Height {
                body: "torso".into(),
                min: 0.7,
                max: f64::INFINITY
            }]
        );
    }

    #[test]
    fn unknown_keys_terms_and_bad_numbers_are_named() {
        let cases = [
            (format!("{MINIMAL}frame_skp = 2\n"), "frame_skp"),
            (
                format!("{MINIMAL}[[reward]]\nterm = \"speed\"\n"),
                "unknown variant `speed`",
            ),
            (
                format!("{MINIMAL}[[reward]]\nterm = \"alive\"\nbody = \"x\"\n"),
                "body",
            ),
            (
                format!(
                    "{MINIMAL}[[termination]]\nterm = \"joint_range\"\njoint = \"a\"\nmin = 1.0\nmax = 0.0\n"
                ),
                "min <= max",
            ),
            (format!("{MINIMAL}frame_skip = 0\n"), "frame_skip"),
            (
                format!("{MINIMAL}reset_noise = {{ qpos = -1.0 }}\n"),
                "reset_noise",
            ),
            ("name = \"T\"\n[observation]\n".to_string(), "is empty"),
            (
                format!("{MINIMAL}[learner]\nreward_scale = 0.0\n"),
                "reward_scale",
            ),
        ];
        for (text, expected) in cases {
            let err = parse(&text).unwrap_err();
            assert!(err.contains(expected), "{expected}: {err}");
        }
    }

    #[test]
    fn the_model_is_found_beside_the_task_file_unless_given() {
        let file = parse(&format!("model = \"arm.xml\"\n{MINIMAL}")).unwrap();
        let task = Path::new("robots/arm/task.toml");
        assert_eq!(
            file.model_path(task, None).unwrap(),
            Path::new("robots/arm/arm.xml")
        );
        assert_eq!(
            file.model_path(task, Some(Path::new("other.xml"))).unwrap(),
            Path::new("other.xml")
        );
        let bare = parse(MINIMAL).unwrap();
        assert!(bare.model_path(task, None).unwrap_err().contains("--model"));
    }
}
