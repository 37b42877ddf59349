//! A robot stack's log back into transitions: the states (sensor_msgs/JointState or
//! std_msgs/Float64MultiArray), rewards (std_msgs/Float64), done flags (std_msgs/Bool) and
//! commands (std_msgs/Float64MultiArray) of any rosbag2 MCAP bag, ordered by log time (equal
//! times keep file order) and paired by robot mode's own rule ([`RobotPairing`]).
//!
//! Where robot mode ticked is read from its commands: a command answers the newest state logged
//! since the command before it (older ones are stale); a command with no new state before it is
//! an idle tick's, and answers nothing. Its action (in [-1, 1]) is the action robot mode
//! recorded for it (`robot_action`, in robot mode's own raw bags: the policy's own where the
//! limits left it as it was), else the command scaled from `[action_low, action_high]` (beyond
//! them, read as the bound). A
//! command that answers the state ending an episode is the safe command and starts no step. A
//! gap of `watchdog_timeout` or more between two states answered cuts the episode (its newest
//! step truncated), as robot mode's watchdog does.

use super::bag::{self, FileRead};
use super::rebuild::decode;
use super::scan::Message;
use super::time::{TimeRange, header_at};
use crate::protocol::join::{DropCounts, DropReason};
use crate::protocol::msgs::{Action, Bool, Float64, Float64MultiArray, JointState, RosMessage};
use crate::protocol::robot_pairing::RobotPairing;
use crate::protocol::robot_state::{self, Input, JointFields};
use crate::transition::Transition;
use anyhow::{Result, ensure};
use std::path::PathBuf;

/// What robot mode observes, on which topic.
#[derive(Debug, Clone)]
pub enum RobotObservation {
    /// sensor_msgs/JointState: `fields` of `joints`, in that order.
    Joints {
        topic: String,
        joints: Vec<String>,
        fields: JointFields,
    },
    /// std_msgs/Float64MultiArray of `size` values.
    Array { topic: String, size: usize },
}

/// Robot mode's settings, as far as the pairing needs them, with its topics' full names.
#[derive(Debug, Clone)]
pub struct RobotLog {
    pub observation: RobotObservation,
    pub reward_topic: String,
    pub done_topic: String,
    pub command_topic: String,
    /// Robot mode's record of each action it stored (its raw bags have it).
    pub action_topic: String,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    /// 0: no limit.
    pub max_episode_steps: u32,
    pub watchdog_timeout_ns: u64,
    /// Each step kept at once (lockstep) rather than held back a tick: tells where a cut
    /// marks the newest step truncated.
    pub at_once: bool,
}

/// One message of the log, decoded.
enum Logged {
    Observation(Observation),
    Reward(f64),
    Done(bool),
    Command(Vec<f64>),
    Action(Vec<f32>),
}

enum Observation {
    Joints(JointState),
    Array(Float64MultiArray),
}

/// The transitions, drops, time range and files of the robot stack's log in `paths`.
pub(super) fn from_robot_topics(
    paths: &[PathBuf],
    log: &RobotLog,
) -> Result<(Vec<Transition>, DropCounts, TimeRange, Vec<FileRead>)> {
    ensure!(
        !log.action_low.is_empty() && log.action_low.len() == log.action_high.len(),
        "action_low and action_high must name the same number of bounds (one per commanded value)"
    );
    let observation_topic = match &log.observation {
        RobotObservation::Joints { topic, .. } | RobotObservation::Array { topic, .. } => topic,
    };
    let mut logged: Vec<(u64, Logged)> = Vec::new();
    let mut drops = DropCounts::default();
    let mut times = TimeRange::default();
    // Messages seen on the observation, command and action topics.
    let mut found = [false; 3];
    let files = bag::read(paths, |message| {
        times.add(message.log_time);
        let topic = message.channel.topic.as_str();
        let decoded = if topic == observation_topic {
            found[0] = true;
            match log.observation {
                RobotObservation::Joints { .. } => typed::<JointState>(&message)
                    .map(|m| Logged::Observation(Observation::Joints(m))),
                RobotObservation::Array { .. } => typed::<Float64MultiArray>(&message)
                    .map(|m| Logged::Observation(Observation::Array(m))),
            }
        } else if topic == log.reward_topic {
            typed::<Float64>(&message).map(|m| Logged::Reward(m.data))
        } else if topic == log.done_topic {
            typed::<Bool>(&message).map(|m| Logged::Done(m.data))
        } else if topic == log.command_topic {
            found[1] = true;
            typed::<Float64MultiArray>(&message).map(|m| Logged::Command(m.data))
        } else if topic == log.action_topic {
            found[2] = true;
            typed::<Action>(&message).map(|m| Logged::Action(m.data))
        } else {
            return Ok(());
        };
        match decoded {
            Some(logged_message) => logged.push((message.log_time, logged_message)),
            None => drops.count(DropReason::Malformed),
        }
        Ok(())
    })?;
    ensure!(
        found[0],
        "the bags hold no messages on {observation_topic}, the observation topic (name it as robot mode would: -r joint_states:=..., or -p interface:=array for observation_array)"
    );
    ensure!(
        found[1],
        "the bags hold no messages on {}, the command topic: without commands there is no telling which state was acted on",
        log.command_topic
    );
    // Stable: messages logged at the same time keep their recorded order.
    logged.sort_by_key(|(time, _)| *time);
    let mut pairing = Pairer::new(log, found[2]);
    for (time, message) in logged {
        pairing.take(time, message, &mut drops);
    }
    Ok((pairing.finish(), drops, times, files))
}

/// A message of type M on its topic, or None where it is of another type or does not decode.
fn typed<M: RosMessage + serde::de::DeserializeOwned>(message: &Message) -> Option<M> {
    (message.channel.schema_name == M::NAME)
        .then(|| decode::<M>(message).ok())
        .flatten()
}

/// The rule, applied message by message.
struct Pairer<'a> {
    log: &'a RobotLog,
    pairing: RobotPairing,
    /// The states logged since the last command, oldest first.
    pending: Vec<Observation>,
    /// The state a command just answered, waiting for robot mode's record of its action.
    awaiting_action: Option<Vec<f32>>,
    /// When the last state answered was logged.
    last_answered_at: Option<u64>,
    /// The log holds robot mode's record of its actions.
    recorded_actions: bool,
    kept: Vec<Transition>,
}

impl<'a> Pairer<'a> {
    fn new(log: &'a RobotLog, recorded_actions: bool) -> Self {
        Self {
            log,
            pairing: RobotPairing::new(log.max_episode_steps, log.at_once),
            pending: Vec::new(),
            awaiting_action: None,
            last_answered_at: None,
            recorded_actions,
            kept: Vec::new(),
        }
    }

    fn take(&mut self, time: u64, message: Logged, drops: &mut DropCounts) {
        match message {
            Logged::Observation(o) => self.pending.push(o),
            Logged::Reward(r) => {
                if let Err(reason) = self.pairing.reward(r) {
                    drops.count(reason);
                }
            }
            Logged::Done(d) => self.pairing.done(d),
            Logged::Action(action) => {
                if let Some(obs) = self.awaiting_action.take() {
                    self.pairing.acted(obs, action);
                }
            }
            Logged::Command(command) => self.command(time, command, drops),
        }
    }

    /// A command: the tick that sent it took the newest state pending.
    fn command(&mut self, time: u64, command: Vec<f64>, drops: &mut DropCounts) {
        // The command before had no action recorded: it was a safe command.
        self.awaiting_action = None;
        let Some(newest) = self.pending.pop() else {
            return;
        };
        for _ in self.pending.drain(..) {
            drops.count(DropReason::Stale);
        }
        let Some(input) = self.read(newest, drops) else {
            return;
        };
        if self.pairing.repeats(input.stamp.as_ref()) {
            drops.count(DropReason::Duplicate);
            return;
        }
        if self
            .last_answered_at
            .is_some_and(|at| time.saturating_sub(at) >= self.log.watchdog_timeout_ns)
        {
            self.kept.extend(self.pairing.cut().map(|(t, _)| t));
        }
        self.last_answered_at = Some(time);
        let observed = self.pairing.observe(&input.obs, &header_at(time));
        self.kept.extend(observed.keep.into_iter().map(|(t, _)| t));
        self.pairing.answered(input.stamp);
        if !observed.acts {
            return;
        }
        if self.recorded_actions {
            self.awaiting_action = Some(input.obs);
        } else {
            match self.action_of(&command) {
                Ok(action) => self.pairing.acted(input.obs, action),
                Err(reason) => drops.count(reason),
            }
        }
    }

    /// The observation of a state message, if it makes one.
    fn read(&self, message: Observation, drops: &mut DropCounts) -> Option<Input> {
        let (input, size) = match (&self.log.observation, message) {
            (RobotObservation::Joints { joints, fields, .. }, Observation::Joints(m)) => (
                robot_state::joint_observation(&m, joints, *fields, None),
                fields.count() * joints.len(),
            ),
            (RobotObservation::Array { size, .. }, Observation::Array(m)) => {
                (Ok(robot_state::array_observation(&m)), *size)
            }
            _ => (Err(DropReason::WrongSize), 0),
        };
        match input.and_then(|i| robot_state::checked(i, size)) {
            Ok(input) => Some(input),
            Err(reason) => {
                drops.count(reason);
                None
            }
        }
    }

    /// A command in native units as an action in [-1, 1]: a value beyond the bounds (sent by
    /// another controller) is read as the bound, where the learner's actions end.
    fn action_of(&self, command: &[f64]) -> Result<Vec<f32>, DropReason> {
        if command.len() != self.log.action_low.len() {
            return Err(DropReason::WrongSize);
        }
        let action: Vec<f32> = command
            .iter()
            .zip(self.log.action_low.iter().zip(&self.log.action_high))
            .map(|(&c, (&low, &high))| {
                ((2.0 * (c - low) / (high - low) - 1.0) as f32).clamp(-1.0, 1.0)
            })
            .collect();
        if action.iter().all(|a| a.is_finite()) {
            Ok(action)
        } else {
            Err(DropReason::NotFinite)
        }
    }

    /// The transitions, the step still held kept as cut (the log ends mid-episode).
    fn finish(mut self) -> Vec<Transition> {
        self.kept.extend(self.pairing.cut().map(|(t, _)| t));
        self.kept
    }
}
