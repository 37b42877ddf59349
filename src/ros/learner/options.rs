//! What a `dac learner` is configured with — its ROS parameters: the run's config keys, the
//! node's own settings and robot-stack mode's ([`super::robot_settings`]) — and the summary it
//! reports when it stops.

use super::agent::{LearningPlan, Start, Started};
use super::bag_writer::{Raw, Recorded, Recording, TopicNames};
use super::robot_settings::{Interface, RobotCounts, RobotSettings};
use crate::algorithm::UpdateStats;
use crate::config::{RunConfig, resolve_table, reward_scale_origin, set_keys};
use crate::progress::Display;
use crate::protocol::join::DropCounts;
use crate::record::{RecorderOptions, RobotLog, RobotObservation, Source};
use crate::ros::args::{Param, declared, to_table};
use crate::ros::node::{QOS_OVERRIDES, RosNode, check_qos_override};
use anyhow::{Context as _, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Pacing {
    Lockstep,
    Realtime,
}

/// What of a bag `pretrain` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PretrainFrom {
    Transitions,
    Topics,
    Robot,
}

/// The node's own settings, each a ROS parameter beside the config's keys.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NodeSettings {
    /// dac_msgs with sims, or robot-stack mode (joint_state, array: [`super::robot`]).
    pub interface: Interface,
    /// Whether each observation waits for its scheduled updates ("": lockstep with dac_msgs,
    /// realtime in robot-stack mode; robot-stack lockstep needs `control_trigger: joint_state`).
    #[serde(with = "crate::ros::args::empty_is_none")]
    pub pacing: Option<Pacing>,
    /// A checkpoint to evaluate: deterministic actions, nothing stored or trained ("": learn).
    pub eval: String,
    /// The run's folder: checkpoint/ (every `checkpoint_interval` transitions and when the node
    /// stops) and bags/ (one bag a start).
    pub out: String,
    /// Continue the run in `out`: its checkpoint, and the transitions its bags hold after it.
    pub resume: bool,
    /// Bags (folders or .mcap files) whose transitions fill the buffer of a fresh run before
    /// it acts.
    pub pretrain: Vec<String>,
    /// What of those bags to read: their transitions topic, their raw dac_msgs topics, or a
    /// robot stack's log read with this node's robot-mode settings.
    pub pretrain_from: PretrainFrom,
    /// Updates on the bags' transitions before acting (0: none; online learning samples them
    /// as it goes).
    pub pretrain_updates: u64,
    /// Record every stored transition (with LearnerStats and EnvInfo) into out/bags/.
    pub record: bool,
    /// Record the observation, reward and action messages too.
    pub record_raw: bool,
    /// Start a new bag file past this many bytes (0: never).
    pub max_bag_size: u64,
    /// Start a new bag file after this many seconds (0: never).
    pub max_bag_duration: f64,
    /// Seconds between flushes of the recording: at most this much is lost in a crash.
    pub flush_interval: f64,
    /// Also publish every stored transition live on `transitions`.
    pub publish_transitions: bool,
    /// While true, transitions are stored but no updates run (may change at run time).
    pub pause_learning: bool,
    /// Stamp messages with /clock's time (may change at run time).
    pub use_sim_time: bool,
    /// Threads the updates run on (0: one per core). Acting has its own thread either way.
    pub train_threads: u32,
}

impl NodeSettings {
    /// The pacing given, else the interface's default.
    pub fn pacing(&self) -> Pacing {
        self.pacing.unwrap_or(if self.interface == Interface::Dac {
            Pacing::Lockstep
        } else {
            Pacing::Realtime
        })
    }
}

impl Default for NodeSettings {
    fn default() -> Self {
        Self {
            interface: Interface::Dac,
            pacing: None,
            eval: String::new(),
            out: "runs/learner".into(),
            resume: false,
            pretrain: Vec::new(),
            pretrain_from: PretrainFrom::Transitions,
            pretrain_updates: 0,
            record: true,
            record_raw: false,
            max_bag_size: 0,
            max_bag_duration: 0.0,
            flush_interval: 1.0,
            publish_transitions: false,
            pause_learning: false,
            use_sim_time: false,
            train_threads: 0,
        }
    }
}

pub struct LearnerOptions {
    pub config: RunConfig,
    pub node: NodeSettings,
    pub robot: RobotSettings,
    /// `qos_overrides.*` parameters, declared as given (the node reads them back per topic).
    qos_overrides: Vec<(String, Param)>,
    /// Take the task and its shapes from the first EnvInfo: no task was configured.
    pub shapes_from_env_info: bool,
    /// Where `config.dac.reward_scale` came from (logged at the start).
    pub reward_scale_origin: String,
    /// The config file's tree and the parameters all this came from.
    sources: (toml::Table, Vec<(String, Param)>),
    /// Stop after this many transitions (None: no limit).
    pub steps: Option<u64>,
    /// Stop after this many episodes' last transitions (None: no limit).
    pub episodes: Option<u64>,
    /// How the node shows its progress.
    pub progress: Display,
}

impl LearnerOptions {
    /// The node's settings and the config from a config file's tree and the node's parameters
    /// (which override it); unknown names and wrong types are errors.
    pub fn from_parameters(file: toml::Table, params: &[(String, Param)]) -> Result<Self> {
        let sources = (file.clone(), params.to_vec());
        let (qos_overrides, params): (Vec<_>, Vec<_>) = params
            .iter()
            .cloned()
            .partition(|(k, _)| k.starts_with(QOS_OVERRIDES));
        for (key, value) in &qos_overrides {
            check_qos_override(key, value)?;
        }
        let (mut node, rest) = settings_from::<NodeSettings>(params)?;
        // Declared as it is in force, so that `ros2 param get` shows the interface's default.
        node.pacing = Some(node.pacing());
        let (robot, config_keys) = settings_from::<RobotSettings>(rest)?;
        let task_keys = ["task", "task_file"];
        let task_given = config_keys
            .iter()
            .any(|(k, _)| task_keys.contains(&k.as_str()))
            || file
                .get("train")
                .is_some_and(|t| task_keys.iter().any(|k| t.get(k).is_some()));
        let table = set_keys(
            file,
            config_keys
                .into_iter()
                .map(|(k, v)| (k, v.to_toml()))
                .collect(),
        )?;
        let config = resolve_table(table.clone(), "config and parameters", &Default::default())?;
        let reward_scale_origin = reward_scale_origin(&table, &config);
        Ok(Self {
            config,
            node,
            robot,
            qos_overrides,
            shapes_from_env_info: !task_given,
            reward_scale_origin,
            sources,
            steps: None,
            episodes: None,
            progress: Display::Bar,
        })
    }

    /// These settings, stopping after `steps` transitions or `episodes` episodes.
    pub fn with_limits(self, steps: Option<u64>, episodes: Option<u64>) -> Self {
        Self {
            steps,
            episodes,
            ..self
        }
    }

    /// The same settings for `task` (its defaults too: reward scale, warm-up).
    pub(super) fn with_task(&self, task: &str) -> Result<Self> {
        let mut params = self.sources.1.clone();
        params.push(("task".into(), Param::String(task.into())));
        Ok(Self {
            steps: self.steps,
            episodes: self.episodes,
            ..Self::from_parameters(self.sources.0.clone(), &params)?
        })
    }

    /// What a rebuild of a robot stack's log needs of robot mode's settings, its topics named
    /// by `topic` (the node's full names for them, remaps applied); an error unless these are
    /// robot-stack settings.
    pub fn robot_log(&self, topic: impl Fn(&str) -> String) -> Result<RobotLog> {
        let robot = &self.robot;
        let observation = match self.node.interface {
            Interface::JointState => RobotObservation::Joints {
                topic: topic("joint_states"),
                joints: robot.joint_names.clone(),
                fields: robot.joint_fields,
            },
            Interface::Array => RobotObservation::Array {
                topic: topic("observation_array"),
                size: robot.observation_size as usize,
            },
            Interface::Dac => anyhow::bail!(
                "a robot stack's log is read with robot mode's settings: -p interface:=joint_state (or array), joint_names (or observation_size), action_low, action_high, and the remaps of its topics, after --ros-args"
            ),
        };
        Ok(RobotLog {
            observation,
            reward_topic: topic("robot_reward"),
            done_topic: topic("robot_done"),
            command_topic: topic("robot_command"),
            action_topic: topic("robot_action"),
            action_low: robot.action_low.clone(),
            action_high: robot.action_high.clone(),
            max_episode_steps: robot.max_episode_steps,
            watchdog_timeout_ns: (robot.watchdog_timeout * 1e9) as u64,
            at_once: self.node.pacing() == Pacing::Lockstep,
        })
    }

    /// Every setting as the parameters the node declares.
    pub fn declared(&self) -> Result<Vec<(String, Param)>> {
        let mut params = declared(&self.node)?;
        if self.node.interface != Interface::Dac {
            params.extend(declared(&self.robot)?);
        }
        params.extend(declared(&self.config.train)?);
        params.extend(declared(&self.config.dac)?);
        params.extend(self.qos_overrides.iter().cloned());
        Ok(params)
    }

    pub(super) fn eval(&self) -> Option<PathBuf> {
        (!self.node.eval.is_empty()).then(|| PathBuf::from(&self.node.eval))
    }

    pub fn checkpoint_dir(&self) -> PathBuf {
        Path::new(&self.node.out).join("checkpoint")
    }

    fn bags_dir(&self) -> PathBuf {
        Path::new(&self.node.out).join("bags")
    }

    /// How the node learns; `node` names its topics (a robot stack's log to pretrain from is
    /// read under the node's own names for them).
    pub(super) fn learning_plan(
        &self,
        lockstep: bool,
        random_warmup: bool,
        node: &RosNode,
    ) -> Result<LearningPlan> {
        let pretrain = &self.node.pretrain;
        let start = match (self.node.resume, pretrain.is_empty()) {
            (true, false) => anyhow::bail!(
                "pretrain fills a fresh run's buffer; resume continues a run with its own: give one of them"
            ),
            (true, true) => Start::Resume(self.bags_dir()),
            (false, true) => Start::Fresh,
            (false, false) => Start::Pretrain {
                bags: pretrain.iter().map(PathBuf::from).collect(),
                source: match self.node.pretrain_from {
                    PretrainFrom::Transitions => Source::Transitions,
                    PretrainFrom::Topics => Source::RawTopics,
                    PretrainFrom::Robot => {
                        Source::Robot(Box::new(self.robot_log(|topic| node.topic_name(topic))?))
                    }
                },
                updates: self.node.pretrain_updates,
            },
        };
        Ok(LearningPlan {
            run_folder: PathBuf::from(&self.node.out),
            checkpoint: self.checkpoint_dir(),
            train_threads: self.node.train_threads as usize,
            lockstep,
            random_warmup,
            start,
        })
    }

    /// A new bag under out/bags/ (bag_000, bag_001, ... in the order of the starts), unless
    /// recording is off or the node evaluates.
    pub(super) fn start_recording(&self, node: &RosNode) -> Result<Option<Recording>> {
        if !self.node.record || self.eval().is_some() {
            return Ok(None);
        }
        let bags = self.bags_dir();
        let taken = std::fs::read_dir(&bags).map_or(0, |entries| entries.count());
        let dir = (taken..)
            .map(|i| bags.join(format!("bag_{i:03}")))
            .find(|d| !d.exists())
            .expect("a free name");
        let seconds = |s: f64| (s > 0.0).then(|| Duration::from_secs_f64(s));
        let options = RecorderOptions {
            max_bag_size: (self.node.max_bag_size > 0).then_some(self.node.max_bag_size),
            max_bag_duration: seconds(self.node.max_bag_duration),
            flush_interval: seconds(self.node.flush_interval)
                .context("flush_interval must be positive seconds")?,
            ..RecorderOptions::default()
        };
        let names = TopicNames::new(|topic| node.topic_name(topic));
        let raw = self.node.record_raw.then_some(match self.node.interface {
            Interface::Dac => Raw::Dac,
            Interface::JointState | Interface::Array => Raw::Robot,
        });
        node.info(&format!("recording into {}", dir.display()));
        Ok(Some(Recording::start(&dir, options, names, raw)?))
    }
}

/// The settings of type `T` among `params` (those named like its fields), and the others.
fn settings_from<T: Default + Serialize + DeserializeOwned>(
    params: Vec<(String, Param)>,
) -> Result<(T, Vec<(String, Param)>)> {
    let keys = toml::Table::try_from(T::default()).expect("settings serialise");
    let (own, rest): (Vec<_>, Vec<_>) = params.into_iter().partition(|(k, _)| keys.contains_key(k));
    Ok((
        to_table(&own)
            .try_into()
            .context("dac learner parameters")?,
        rest,
    ))
}

#[derive(Debug, Default, Clone, Serialize)]
pub struct LearnerSummary {
    /// Transitions joined (and, unless evaluating, stored).
    pub transitions: u64,
    pub updates: u64,
    pub actions: u64,
    pub episodes: u64,
    pub last_episode_return: Option<f64>,
    pub drops: DropCounts,
    /// The latest update's losses and figures.
    pub last_stats: UpdateStats,
    /// Robot-stack mode's tick counts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<RobotCounts>,
    /// The bag this start recorded into, and how many messages it holds.
    pub bag: Option<PathBuf>,
    pub recorded: u64,
    /// Messages the bag did not get, and why the recording stopped early, if it did.
    pub recording_dropped: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording_failure: Option<String>,
    /// Transitions training could not take (real time) and checkpoints it could not write.
    pub training_dropped: u64,
    pub checkpoints_failed: u64,
    /// What `resume` restored or `pretrain` read.
    #[serde(flatten)]
    pub started: Started,
}

/// Finishes the bag: its folder and what it holds (nothing when there is none).
pub(super) fn finish_recording(
    recording: Option<Recording>,
) -> Result<(Option<PathBuf>, Recorded)> {
    let Some(recording) = recording else {
        return Ok((None, Recorded::default()));
    };
    let dir = recording.dir().to_path_buf();
    Ok((Some(dir), recording.finish()?))
}
