//! Robot-stack mode's settings (ROS parameters of `dac learner`): the interfaces, the joints,
//! the command limits and the safe command, checked into a [`Commander`] before the node starts;
//! and the counts it reports.

use super::command::{
    CommandStart, Commander, Limits, SAFE_COMMAND_CHOICES, SafeCommand, check_safe_command,
};
use crate::env::CommandInterface;
pub use crate::protocol::robot_state::JointFields;
use anyhow::{Result, anyhow, bail};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interface {
    /// dac_msgs Observation/Reward/Action with `dac sim` (or a peer speaking them).
    Dac,
    /// Robot-stack mode with sensor_msgs/JointState observations on `joint_states`.
    JointState,
    /// Robot-stack mode with std_msgs/Float64MultiArray observations on `observation_array`.
    Array,
}

/// When robot-stack mode acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlTrigger {
    /// On its own clock, every 1 / `control_rate` s, with the newest observation.
    Timer,
    /// On each new observation message (JointState, or the array), as a controller reads the
    /// state each cycle: the robot's own rate sets the pace.
    JointState,
}

/// Robot-stack settings, each a ROS parameter.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotSettings {
    /// Control ticks per second (with the timer trigger).
    pub control_rate: f64,
    /// What starts a control tick: the timer, or each new observation.
    pub control_trigger: ControlTrigger,
    /// The joints observed, in observation order (JointState interface).
    pub joint_names: Vec<String>,
    /// The JointState fields observed.
    pub joint_fields: JointFields,
    /// Values per observation (Float64MultiArray interface).
    pub observation_size: u32,
    /// Native command bounds, one per action dimension.
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    /// Largest change of a command between ticks, native units (0: no limit).
    pub max_action_change: f64,
    /// Ticks after which an episode is cut as truncated (0: no limit).
    pub max_episode_steps: u32,
    /// Seconds without an observation before the watchdog takes over.
    pub watchdog_timeout: f64,
    /// Uniform random actions during warm-up (off by default on a robot).
    pub random_warmup: bool,
    /// What the robot's controller takes (required; "" while not given).
    #[serde(with = "crate::ros::args::empty_is_none")]
    pub command_interface: Option<CommandInterface>,
    /// What is sent when the policy must not act (required; "" while not given).
    #[serde(with = "crate::ros::args::empty_is_none")]
    pub safe_command: Option<SafeCommand>,
    /// Where the first command ramps from ("": measured for position, zero otherwise).
    #[serde(with = "crate::ros::args::empty_is_none")]
    pub command_start: Option<CommandStart>,
    /// The joints commanded, in command order, for the measured positions (default:
    /// joint_names when there is one per action dimension).
    pub command_joints: Vec<String>,
    /// false: send the safe command and store nothing (may change at run time).
    pub enable_commands: bool,
}

impl Default for RobotSettings {
    fn default() -> Self {
        Self {
            control_rate: 50.0,
            control_trigger: ControlTrigger::Timer,
            joint_names: Vec::new(),
            joint_fields: JointFields::PositionsVelocities,
            observation_size: 0,
            action_low: Vec::new(),
            action_high: Vec::new(),
            max_action_change: 0.0,
            max_episode_steps: 1000,
            watchdog_timeout: 0.5,
            random_warmup: false,
            command_interface: None,
            safe_command: None,
            command_start: None,
            command_joints: Vec::new(),
            enable_commands: true,
        }
    }
}

impl RobotSettings {
    /// The commander these settings describe, or why they are refused.
    pub(super) fn commander(&self, interface: Interface) -> Result<Commander> {
        let rate_ok = self.control_rate > 0.0 && self.control_rate.is_finite();
        let watchdog_ok = self.watchdog_timeout > 0.0 && self.watchdog_timeout.is_finite();
        if !rate_ok || !watchdog_ok {
            bail!(
                "control_rate must be a positive number of ticks per second and watchdog_timeout positive seconds"
            );
        }
        match interface {
            Interface::JointState if self.joint_names.is_empty() => {
                bail!("the joint_state interface needs joint_names")
            }
            Interface::Array if self.observation_size == 0 => {
                bail!("the array interface needs observation_size")
            }
            _ => {}
        }
        let limits = Limits::new(
            self.action_low.clone(),
            self.action_high.clone(),
            self.max_action_change,
        )
        .map_err(anyhow::Error::msg)?;
        let Some(command_interface) = self.command_interface else {
            bail!(
                "robot-stack mode needs command_interface: position, velocity or effort (what the robot's controller takes)"
            );
        };
        let Some(safe) = self.safe_command.clone() else {
            bail!(
                "robot-stack mode needs safe_command, what is sent when the policy must not act: {SAFE_COMMAND_CHOICES}"
            );
        };
        let measured = self.measured_joints(interface, limits.size())?.is_some();
        check_safe_command(command_interface, &safe, &limits, measured)
            .map_err(anyhow::Error::msg)?;
        let start = self
            .command_start
            .unwrap_or(CommandStart::default_for(command_interface));
        if start == CommandStart::Measured && !measured {
            bail!(
                "command_start measured needs the measured positions of the commanded joints (the joint_state interface with command_joints, or joint_names, one per action dimension); or choose zero or command_topic"
            );
        }
        Ok(Commander::new(limits, safe, start))
    }

    /// The indices in `joint_names` of the commanded joints, when known.
    pub(super) fn measured_joints(
        &self,
        interface: Interface,
        action_size: usize,
    ) -> Result<Option<Vec<usize>>> {
        if interface != Interface::JointState {
            return Ok(None);
        }
        let joints = if self.command_joints.is_empty() {
            &self.joint_names
        } else {
            &self.command_joints
        };
        if joints.len() != action_size {
            if self.command_joints.is_empty() {
                return Ok(None);
            }
            bail!(
                "command_joints names {} joints for {action_size} action dimensions",
                joints.len()
            );
        }
        let index = |j: &String| {
            self.joint_names
                .iter()
                .position(|n| n == j)
                .ok_or_else(|| anyhow!("command joint '{j}' is not among joint_names"))
        };
        Ok(Some(joints.iter().map(index).collect::<Result<_>>()?))
    }

    pub(super) fn observation_size(&self, interface: Interface) -> usize {
        if interface == Interface::JointState {
            self.joint_fields.count() * self.joint_names.len()
        } else {
            self.observation_size as usize
        }
    }
}

#[derive(Debug, Default, Clone, PartialEq, Serialize)]
pub struct RobotCounts {
    pub ticks: u64,
    /// From the tick that took an observation (its arrival, on the joint_state trigger) to the
    /// command it led to going out.
    pub latency: crate::ros::latency::Latency,
    /// Ticks with no new observation.
    pub idle_ticks: u64,
    pub watchdog_trips: u64,
    /// Ticks on which the safe command went out.
    pub safe_commands: u64,
}
