//! Robot-stack mode of the learner, for ros2_control-style stacks: at each control tick it takes
//! the latest observation (sensor_msgs/JointState, positions then velocities in `joint_names`
//! order whatever order the message uses, or std_msgs/Float64MultiArray), the reward received
//! since the last tick (std_msgs/Float64, summed), and an optional done flag (std_msgs/Bool);
//! stores the transition, and commands the next action as std_msgs/Float64MultiArray in native
//! units.
//!
//! Safety first, for real hardware: the policy acts from the first tick (uniform random
//! warm-up only with `random_warmup`), commands are clipped to [action_low, action_high] and
//! may change by at most `max_action_change` per tick, and a watchdog, armed by the first
//! observation, holds the command (or brings it to zero, within the rate limit) while
//! observations stop, ending the episode (counted). What is stored is the action actually
//! commanded, after the limits. Rewards and done flags count towards the next observation
//! taken, however the ticks fall between them. Training never makes a tick wait.

use super::join::{DropCounts, DropReason};
use super::learning::{Counters, Policy, StatsTicker};
use super::learner_node::{finish_recording, Options, Summary};
use super::msgs::{Bool, Float64, Float64MultiArray, Header, JointState, LearnerStats};
use super::recording::Recording;
use super::node::{publish, reliable, RosNode};
use super::args::{Param, RosArgs};
use crate::transition::Transition;
use anyhow::{ensure, Result};
use ros2_client::{Publisher, Subscription};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Watchdog {
    /// Keep commanding the last command.
    Hold,
    /// Command zeros.
    Zero,
}

/// Robot-stack settings, each a ROS parameter.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotSettings {
    /// Control ticks per second.
    pub control_rate: f64,
    /// The joints observed, in observation order (JointState interface).
    pub joint_names: Vec<String>,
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
    pub watchdog: Watchdog,
    /// Uniform random actions during warm-up (off by default on a robot).
    pub random_warmup: bool,
}

impl Default for RobotSettings {
    fn default() -> Self {
        Self {
            control_rate: 50.0,
            joint_names: Vec::new(),
            observation_size: 0,
            action_low: Vec::new(),
            action_high: Vec::new(),
            max_action_change: 0.0,
            max_episode_steps: 1000,
            watchdog_timeout: 0.5,
            watchdog: Watchdog::Hold,
            random_warmup: false,
        }
    }
}

impl RobotSettings {
    fn check(&self, interface: Interface) -> Result<()> {
        ensure!(self.control_rate > 0.0 && self.control_rate.is_finite(), "control_rate must be a positive number of ticks per second");
        ensure!(!self.action_low.is_empty() && self.action_low.len() == self.action_high.len(), "action_low and action_high must give the same number (> 0) of bounds");
        ensure!(self.action_low.iter().zip(&self.action_high).all(|(l, h)| l < h && l.is_finite() && h.is_finite()), "every action_low must be below its action_high");
        ensure!(self.max_action_change >= 0.0 && self.watchdog_timeout > 0.0, "max_action_change must be >= 0 and watchdog_timeout > 0");
        match interface {
            Interface::JointState => ensure!(!self.joint_names.is_empty(), "the joint_state interface needs joint_names"),
            Interface::Array => ensure!(self.observation_size > 0, "the array interface needs observation_size"),
            Interface::Dac => {}
        }
        Ok(())
    }

    fn observation_size(&self, interface: Interface) -> usize {
        if interface == Interface::JointState { 2 * self.joint_names.len() } else { self.observation_size as usize }
    }

    /// A command in native units from an action in [-1, 1].
    fn to_native(&self, action: &[f32]) -> Vec<f64> {
        action.iter().zip(self.action_low.iter().zip(&self.action_high)).map(|(&a, (l, h))| l + (f64::from(a) + 1.0) * 0.5 * (h - l)).collect()
    }

    /// The action in [-1, 1] a native command corresponds to.
    fn to_normalised(&self, command: &[f64]) -> Vec<f32> {
        command.iter().zip(self.action_low.iter().zip(&self.action_high)).map(|(c, (l, h))| (2.0 * (c - l) / (h - l) - 1.0) as f32).collect()
    }

    /// `desired` clipped to the bounds and to `max_action_change` from `last`.
    fn limit(&self, desired: &[f64], last: Option<&[f64]>) -> Vec<f64> {
        desired
            .iter()
            .enumerate()
            .map(|(i, &d)| {
                let d = match last {
                    Some(last) if self.max_action_change > 0.0 => d.clamp(last[i] - self.max_action_change, last[i] + self.max_action_change),
                    _ => d,
                };
                d.clamp(self.action_low[i], self.action_high[i])
            })
            .collect()
    }
}

#[derive(Debug, Default, Clone, PartialEq, Serialize)]
pub struct RobotCounts {
    pub ticks: u64,
    /// Ticks with no new observation.
    pub idle_ticks: u64,
    pub watchdog_trips: u64,
}

/// The previous tick's observation and the command sent for it.
struct Previous {
    obs: Vec<f32>,
    action: Vec<f32>,
}

struct Robot<'a> {
    settings: &'a RobotSettings,
    interface: Interface,
    policy: Policy,
    summary: Summary,
    counts: RobotCounts,
    drops: DropCounts,
    episode: u64,
    episode_step: u32,
    episode_return: f64,
    previous: Option<Previous>,
    last_command: Option<Vec<f64>>,
    /// When the latest observation came (the watchdog is armed by the first).
    last_observation_at: Option<Instant>,
    tripped: bool,
    /// Rewards and the done flag received since the last observation was taken: they belong
    /// to the step that observation ends, however the ticks fall between them.
    reward_since_observation: f64,
    done_since_observation: bool,
    recording: Option<Recording>,
}

pub fn run(options: &Options, args: RosArgs) -> Result<Summary> {
    let settings = &options.robot;
    let interface = options.node.interface;
    settings.check(interface)?;
    let mut node = RosNode::open("dac_learner", args, &options.declared()?)?;
    let joint_states = node.subscription::<JointState>("joint_states", "sensor_msgs/JointState", reliable(10))?;
    let arrays = node.subscription::<Float64MultiArray>("observation_array", "std_msgs/Float64MultiArray", reliable(10))?;
    let rewards = node.subscription::<Float64>("robot_reward", "std_msgs/Float64", reliable(100))?;
    let dones = node.subscription::<Bool>("robot_done", "std_msgs/Bool", reliable(10))?;
    let commands: Publisher<Float64MultiArray> = node.publisher("robot_command", "std_msgs/Float64MultiArray", reliable(10))?;
    let stats: Publisher<LearnerStats> = node.publisher("stats", "dac_msgs/LearnerStats", reliable(10))?;
    let plan = options.learning_plan(false, settings.random_warmup);
    let (policy, resumed) = Policy::start(&options.config, settings.observation_size(interface), settings.action_low.len(), options.eval().as_deref(), &plan)?;
    let recording = options.start_recording(&node)?;
    let mut robot = Robot {
        settings,
        interface,
        policy,
        summary: Summary::default(),
        counts: RobotCounts::default(),
        drops: DropCounts::default(),
        episode: 0,
        episode_step: 0,
        episode_return: 0.0,
        previous: None,
        last_command: None,
        last_observation_at: None,
        tripped: false,
        reward_since_observation: 0.0,
        done_since_observation: false,
        recording,
    };
    robot.summary.resumed = resumed;
    node.info(&format!("robot-stack mode: {:?} observations at {} Hz, commands on robot_command", interface, settings.control_rate));
    super::shutdown::install();
    let period = Duration::from_secs_f64(1.0 / settings.control_rate);
    let (mut next_tick, mut ticker) = (Instant::now() + period, StatsTicker::new(options.steps));
    let done = |s: &Summary| options.steps.is_some_and(|n| s.transitions >= n) || options.episodes.is_some_and(|n| s.episodes >= n);
    while !done(&robot.summary) && !super::shutdown::requested() {
        let now = Instant::now();
        if now < next_tick {
            std::thread::sleep((next_tick - now).min(Duration::from_micros(500)));
            continue;
        }
        next_tick += period;
        if Instant::now() > next_tick {
            next_tick = Instant::now() + period;
        }
        for reward in take_all(&rewards, &mut robot.drops) {
            if reward.data.is_finite() { robot.reward_since_observation += reward.data } else { robot.drops.count(DropReason::NotFinite) }
        }
        robot.done_since_observation |= take_all(&dones, &mut robot.drops).iter().any(|d| d.data);
        let observation = match interface {
            Interface::JointState => take_all(&joint_states, &mut robot.drops).last().map(|m| joint_observation(m, &settings.joint_names)),
            _ => take_all(&arrays, &mut robot.drops).last().map(|m| Ok(m.data.iter().map(|&v| v as f32).collect())),
        };
        let observation = match observation {
            Some(Ok(obs)) => robot.checked(obs),
            Some(Err(reason)) => {
                robot.drops.count(reason);
                None
            }
            None => None,
        };
        robot.policy.set_paused(node.parameter("pause_learning") == Some(Param::Bool(true)));
        // Commands nobody receives yet are not sent: the robot would wait for them forever.
        let listened = commands.get_subscription_count(&node.node) > 0;
        let command = robot.tick(observation.filter(|_| listened), &node)?;
        if let Some(command) = command {
            publish(&commands, Float64MultiArray { data: command, ..Default::default() })?;
        }
        let counters = Counters { env_steps: robot.summary.transitions, episodes: robot.summary.episodes, last_episode_return: robot.summary.last_episode_return, drops: &robot.drops };
        ticker.tick(&node, &stats, counters, &robot.policy, robot.recording.as_ref())?;
    }
    robot.summary.drops = robot.drops.clone();
    (robot.summary.updates, robot.summary.last_stats) = robot.policy.finish()?;
    (robot.summary.bag, robot.summary.recorded) = finish_recording(robot.recording.take())?;
    robot.summary.robot = Some(robot.counts);
    Ok(robot.summary)
}

/// Every message waiting; undecodable ones are counted as wrong-sized.
fn take_all<M: DeserializeOwned + 'static>(subscription: &Subscription<M>, drops: &mut DropCounts) -> Vec<M> {
    let mut out = Vec::new();
    loop {
        match subscription.take() {
            Ok(Some((message, _))) => out.push(message),
            Ok(None) => return out,
            Err(_) => drops.count(DropReason::WrongSize),
        }
    }
}

/// Positions then velocities of `joints`, looked up by name.
fn joint_observation(message: &JointState, joints: &[String]) -> Result<Vec<f32>, DropReason> {
    let index = |joint: &String| message.name.iter().position(|n| n == joint).ok_or(DropReason::WrongSize);
    let indices = joints.iter().map(index).collect::<Result<Vec<usize>, _>>()?;
    let pick = |values: &[f64]| indices.iter().map(|&i| values.get(i).map(|&v| v as f32).ok_or(DropReason::WrongSize)).collect::<Result<Vec<f32>, _>>();
    let mut obs = pick(&message.position)?;
    obs.extend(pick(&message.velocity)?);
    Ok(obs)
}

impl Robot<'_> {
    /// The observation if it has the configured size and finite values; else counted.
    fn checked(&mut self, obs: Vec<f32>) -> Option<Vec<f32>> {
        if obs.len() != self.settings.observation_size(self.interface) {
            self.drops.count(DropReason::WrongSize);
            None
        } else if !obs.iter().all(|v| v.is_finite()) {
            self.drops.count(DropReason::NotFinite);
            None
        } else {
            Some(obs)
        }
    }

    /// One control tick: the command to send, if any.
    fn tick(&mut self, observation: Option<Vec<f32>>, node: &RosNode) -> Result<Option<Vec<f64>>> {
        self.counts.ticks += 1;
        let Some(obs) = observation else {
            self.counts.idle_ticks += 1;
            return Ok(self.watch(node));
        };
        self.last_observation_at = Some(Instant::now());
        let reward = std::mem::take(&mut self.reward_since_observation);
        let done = std::mem::take(&mut self.done_since_observation);
        if std::mem::take(&mut self.tripped) {
            node.info("observations are back; a new episode starts");
        }
        if let Some(previous) = self.previous.take() {
            let truncated = !done && self.settings.max_episode_steps > 0 && self.episode_step + 1 >= self.settings.max_episode_steps;
            self.store(previous, reward, obs.clone(), done, truncated, node.header())?;
            if done || truncated {
                // The robot (or its operator) resets; the next observation starts the episode.
                return Ok(None);
            }
        }
        let action = self.policy.act(&obs, self.summary.actions)?;
        self.summary.actions += 1;
        let command = self.settings.limit(&self.settings.to_native(&action), self.last_command.as_deref());
        self.previous = Some(Previous { obs, action: self.settings.to_normalised(&command) });
        self.last_command = Some(command.clone());
        Ok(Some(command))
    }

    fn store(&mut self, previous: Previous, reward: f64, next_observation: Vec<f32>, terminated: bool, truncated: bool, header: Header) -> Result<()> {
        let transition = Transition {
            env_id: 0,
            episode: self.episode,
            step: self.episode_step,
            observation: previous.obs,
            action: previous.action,
            reward,
            next_observation,
            terminated,
            truncated,
        };
        if let Some(recording) = &self.recording {
            recording.transition(&transition, header)?;
        }
        self.policy.store(transition)?;
        self.summary.transitions += 1;
        self.episode_return += reward;
        self.episode_step += 1;
        if terminated || truncated {
            self.end_episode();
        }
        Ok(())
    }

    fn end_episode(&mut self) {
        self.summary.last_episode_return = Some(std::mem::take(&mut self.episode_return));
        self.summary.episodes += 1;
        self.episode += 1;
        self.episode_step = 0;
    }

    /// With no new observation: after the timeout the watchdog holds or zeroes the command and
    /// the episode in progress is abandoned (nothing is stored across the gap).
    fn watch(&mut self, node: &RosNode) -> Option<Vec<f64>> {
        let silent = self.last_observation_at.is_some_and(|at| at.elapsed().as_secs_f64() >= self.settings.watchdog_timeout);
        if !silent {
            return None;
        }
        if !self.tripped {
            self.tripped = true;
            self.counts.watchdog_trips += 1;
            node.warn(&format!("no observation for {} s: {} the command", self.settings.watchdog_timeout, if self.settings.watchdog == Watchdog::Hold { "holding" } else { "zeroing" }));
            // Its stored transitions stand; its last step never came.
            if self.previous.take().is_some() && self.episode_step > 0 {
                self.end_episode();
            }
            (self.reward_since_observation, self.done_since_observation) = (0.0, false);
        }
        match self.settings.watchdog {
            Watchdog::Hold => self.last_command.clone(),
            // Towards zero within the bounds, as fast as the rate limit allows.
            Watchdog::Zero => {
                let zero = self.settings.limit(&vec![0.0; self.settings.action_low.len()], self.last_command.as_deref());
                self.last_command = Some(zero.clone());
                Some(zero)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> RobotSettings {
        RobotSettings { action_low: vec![-2.0, 0.0], action_high: vec![2.0, 10.0], max_action_change: 1.0, ..RobotSettings::default() }
    }

    #[test]
    fn commands_are_native_clipped_and_rate_limited() {
        let s = settings();
        assert_eq!(s.to_native(&[-1.0, 1.0]), vec![-2.0, 10.0]);
        assert_eq!(s.to_native(&[0.0, 0.0]), vec![0.0, 5.0]);
        assert_eq!(s.to_normalised(&[1.0, 2.5]), vec![0.5, -0.5]);
        // From (0, 5), at most 1 unit a tick.
        assert_eq!(s.limit(&[2.0, 0.0], Some(&[0.0, 5.0])), vec![1.0, 4.0]);
        // Bounds hold even when the last command was outside them.
        assert_eq!(s.limit(&[3.0, 12.0], Some(&[2.5, 11.5])), vec![2.0, 10.0]);
        assert_eq!(s.limit(&[3.0, -1.0], None), vec![2.0, 0.0]);
    }

    #[test]
    fn joints_are_read_by_name_whatever_their_order() {
        let message = JointState {
            name: vec!["b".into(), "a".into()],
            position: vec![2.0, 1.0],
            velocity: vec![20.0, 10.0],
            ..JointState::default()
        };
        assert_eq!(joint_observation(&message, &["a".into(), "b".into()]), Ok(vec![1.0, 2.0, 10.0, 20.0]));
        assert_eq!(joint_observation(&message, &["a".into(), "c".into()]), Err(DropReason::WrongSize));
        let no_velocity = JointState { velocity: vec![], ..message };
        assert_eq!(joint_observation(&no_velocity, &["a".into()]), Err(DropReason::WrongSize));
    }
}
