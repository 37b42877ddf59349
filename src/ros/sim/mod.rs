//! `dac sim`: a ROS 2 node that steps a task, in lockstep (or stepped) with the learner or in
//! real time. It speaks one of two interfaces: dac_msgs with `dac learner` ([`dac_topics`]), or
//! that of a ros2_control robot with joint_state_broadcaster and a forward command controller
//! ([`robot`]), so that robot mode can learn on a model of one's own robot.

mod dac_topics;
mod reports;
mod robot;

use super::args::{Param, RosArgs, to_table};
use super::latency::Latency;
use super::node::{RosNode, clock_qos, publish};
use crate::env::{self, CommandInterface};
use crate::protocol::msgs::{Clock, Time};
use anyhow::{Context as _, Result};
use ros2_client::Publisher;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;

/// The longest a real-time wait lasts: on a VM a vCPU left idle for most of a period wakes late
/// for its tick (measured at 1 kHz: p99 2.0-2.6 ms and 3x the overruns with waits to the tick,
/// 1.0-1.3 ms capped).
const TICK_WAKE: Duration = Duration::from_micros(200);

/// The sim's settings, each a ROS parameter.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    pub task: String,
    /// A MuJoCo model's task file instead of a task id.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task_file: Option<PathBuf>,
    /// The model the task file is for (default: the task file's own).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    pub seed: u64,
    /// Tells several sims apart (the node is dac_sim_<id> for ids other than 0).
    pub env_id: u32,
    /// Steps per second in real time; 0 steps in lockstep with the learner.
    pub rate: f64,
    /// Seconds to wait for an action: in lockstep before re-publishing the observation, in
    /// real time before the episode is cut.
    pub action_timeout: f64,
    /// Re-publications before a lockstep episode is cut.
    pub retries: u32,
    /// Seconds between reports of the last period's steps, overruns and latency (0: none).
    pub report_period: f64,
    /// Publish /clock (default: only env_id 0 does).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub publish_clock: Option<bool>,
    /// What the sim speaks: dac_msgs with `dac learner`, or `joint_state`, as a ros2_control
    /// robot (JointState out, Float64MultiArray commands in, reward and done as a task node).
    pub interface: Interface,
    /// The forward command controller whose `<controller>/commands` the robot takes
    /// ("": forward_<command_interface>_controller).
    pub controller: String,
    /// What the commands are: position, velocity or effort ("": what the model's actuators
    /// are, when they all agree).
    #[serde(with = "super::args::empty_is_none")]
    pub command_interface: Option<CommandInterface>,
}

/// What `dac sim` speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interface {
    Dac,
    JointState,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            task: "InvertedPendulum-v5".into(),
            task_file: None,
            model: None,
            seed: 0,
            env_id: 0,
            rate: 0.0,
            action_timeout: 1.0,
            retries: 3,
            report_period: 0.0,
            publish_clock: None,
            interface: Interface::Dac,
            controller: String::new(),
            command_interface: None,
        }
    }
}

impl Settings {
    /// Settings from the node's parameters; unknown names and wrong types are errors.
    pub fn from_parameters(params: &[(String, Param)]) -> Result<Self> {
        let mut settings: Settings = to_table(params).try_into().context("dac sim parameters")?;
        settings.publish_clock.get_or_insert(settings.env_id == 0);
        anyhow::ensure!(
            settings.rate >= 0.0 && settings.rate.is_finite(),
            "rate must be 0 (lockstep) or a positive number of steps per second"
        );
        anyhow::ensure!(
            settings.action_timeout > 0.0,
            "action_timeout must be positive seconds"
        );
        anyhow::ensure!(
            settings.report_period >= 0.0 && settings.report_period.is_finite(),
            "report_period must be 0 (no reports) or positive seconds"
        );
        Ok(settings)
    }
}

pub struct SimOptions {
    pub settings: Settings,
    /// Stop after this many episodes (None: no limit).
    pub episodes: Option<u64>,
    /// Stop after this many env steps, mid-episode if so (None: no limit).
    pub steps: Option<u64>,
    /// Reports (see `report_period`) as JSON lines on stdout instead of log lines.
    pub json: bool,
}

/// What a sim did. On the robot-stack interface an action is a command.
#[derive(Debug, Default, Clone, Serialize)]
pub struct SimSummary {
    /// The task id, or the task file's name.
    pub task: String,
    pub episodes: u64,
    pub steps: u64,
    pub republished: u64,
    pub timeouts: u64,
    /// Actions that answered no pending observation or had the wrong size or non-finite values.
    pub ignored_actions: u64,
    /// Real time: ticks that came late by more than a period.
    pub overruns: u64,
    /// Real time: steps taken with an action that answered an earlier observation.
    pub held_actions: u64,
    /// Observation published to its action received.
    pub latency: Latency,
}

/// Several sims are told apart by name too: `dac_sim`, or `dac_sim_<env_id>` for other ids.
pub fn node_name(env_id: u32) -> String {
    if env_id == 0 {
        "dac_sim".to_string()
    } else {
        format!("dac_sim_{env_id}")
    }
}

pub fn run(options: &SimOptions, args: RosArgs) -> Result<SimSummary> {
    // SIGTERM from here on is a request to stop, also while the model loads, the node starts or
    // it waits for a learner: else it killed the process, and peers kept the sim's endpoints
    // until its lease ran out.
    super::shutdown::install();
    let settings = &options.settings;
    let env = env::Task::resolve(
        &settings.task,
        settings.task_file.as_deref(),
        settings.model.as_deref(),
    )?
    .make(settings.seed)?;
    match settings.interface {
        Interface::Dac => dac_topics::run(options, env, args),
        Interface::JointState => robot::run(options, env, args),
    }
}

/// Sim time since the node started, over every episode, and /clock where this sim owns it.
struct SimClock {
    elapsed: Duration,
    clock: Option<Publisher<Clock>>,
}

impl SimClock {
    fn new(node: &mut RosNode, settings: &Settings) -> Result<Self> {
        let clock = if settings.publish_clock == Some(true) {
            Some(node.publisher("/clock", "rosgraph_msgs/Clock", clock_qos())?)
        } else {
            None
        };
        Ok(Self {
            elapsed: Duration::ZERO,
            clock,
        })
    }

    fn now(&self) -> Time {
        Time {
            sec: self.elapsed.as_secs() as i32,
            nanosec: self.elapsed.subsec_nanos(),
        }
    }

    /// One control period on, published on /clock.
    fn advance(&mut self, period: f64) -> Result<()> {
        self.elapsed += Duration::from_secs_f64(period);
        if let Some(clock) = &self.clock {
            publish(clock, Clock { clock: self.now() })?;
        }
        Ok(())
    }
}

fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&x| x as f32).collect()
}
