//! Robot-stack mode of the learner, for ros2_control-style stacks: at each control tick (every
//! 1 / `control_rate` s, on /clock under `use_sim_time`; or, with `control_trigger:
//! joint_state`, on each new observation message) it takes the latest observation
//! (sensor_msgs/JointState, the fields `joint_fields` names in `joint_names` order whatever
//! order the message uses, or std_msgs/Float64MultiArray), the reward received since the last
//! tick (std_msgs/Float64, summed), and an optional done flag (std_msgs/Bool); stores the
//! transition through the [`super::sink`], and commands the next action as
//! std_msgs/Float64MultiArray in native units.
//!
//! Safety first, for real hardware. The node will not start without `command_interface`
//! (position, velocity, effort) and a `safe_command` that suits it ([`super::command`]). Every
//! command goes through the limiter: finite, within [action_low, action_high], and within
//! `max_action_change` of the one before, from a start point (`command_start`: the measured
//! position, zero, or the last command seen on the command topic). The safe command, approached
//! within the rate limit, goes out while the watchdog holds (no observation for
//! `watchdog_timeout`: the episode is cut, recorded as truncated), from the tick that ends an
//! episode until the next one's first action, and while `enable_commands` is false; on every
//! exit path, errors and panics included, it is sent at once, and acknowledged by the robot
//! (waited for up to 1 s), before the checkpoint and the bag are finished. The policy acts from
//! the first tick (uniform random warm-up only with `random_warmup`); what is stored is the
//! action commanded: the policy's own where the limits left it as it was, else the limited
//! command's. The newest transition is held back one tick, so that an episode cut by the
//! watchdog or a stop ends with a transition marked truncated; in lockstep (`pacing:
//! lockstep`, for a stepped robot) each is stored at once and its updates run before the next
//! action, so that the run is `dac train`'s. Rewards and done flags count towards the next
//! observation taken, however the ticks fall between them; observations a newer one in the same
//! tick supersedes are counted as stale, and a JointState stamped as the last one a command
//! answered (a stepped robot publishes its state again when no command came in time: the
//! first may have gone out before this node matched it) is counted as a duplicate and not
//! answered twice (zero stamps are never taken for repeats). In real time training never makes
//! a tick wait.

use super::agent::{Agent, Counters, StatsTicker};
use super::bag_writer::RobotMessage;
use super::command::{CommandStart, Commander};
use super::options::{LearnerOptions, LearnerSummary, Pacing};
use super::robot_settings::{ControlTrigger, Interface, RobotCounts, RobotSettings};
use super::sink::{Sink, both};
use crate::protocol::join::{DropCounts, DropReason};
use crate::protocol::msgs::{
    Action, Bool, Float64, Float64MultiArray, Header, JointState, LearnerStats,
};
use crate::protocol::robot_pairing::RobotPairing;
use crate::protocol::robot_state::{Input, array_observation, checked, joint_observation};
use crate::record::now_ns;
use crate::ros::args::{Param, RosArgs};
use crate::ros::latency::Latencies;
use crate::ros::node::{RosNode, flush, publish, reliable};
use crate::ros::qos_events::IncompatibleQos;
use crate::ros::reader_events::ReaderEvents;
use crate::transition::Transition;
use anyhow::{Result, anyhow, bail};
use ros2_client::{Publisher, Subscription};
use serde::de::DeserializeOwned;
use std::panic::AssertUnwindSafe;
use std::time::{Duration, Instant};

/// Seconds after the start at which topics nobody publishes (or, for commands, nobody
/// subscribes) are warned about.
const UNMATCHED_WARNING: Duration = Duration::from_secs(5);

struct Robot<'a> {
    settings: &'a RobotSettings,
    commander: Commander,
    /// The policy acting and learning, the bag and the live transitions.
    sink: Sink,
    summary: LearnerSummary,
    counts: RobotCounts,
    drops: DropCounts,
    /// Which observation, action, rewards and done flag make each step.
    pairing: RobotPairing,
    /// An observation's arrival to its command's publication.
    latencies: Latencies,
    /// The safe command goes out (an episode ended, the watchdog holds, commands are off)
    /// until the policy's next action.
    safe_phase: bool,
    /// When the latest observation came (the watchdog is armed by the first).
    last_observation_at: Option<Instant>,
    tripped: bool,
}

/// The robot's topics.
struct Topics {
    joint_states: Subscription<JointState>,
    arrays: Subscription<Float64MultiArray>,
    /// Wakes the control loop when an observation arrives (`control_trigger: joint_state`).
    events: ReaderEvents,
    rewards: Subscription<Float64>,
    dones: Subscription<Bool>,
    /// The command topic read back, for `command_start: command_topic`.
    commands_seen: Option<Subscription<Float64MultiArray>>,
    commands: Publisher<Float64MultiArray>,
    stats: Publisher<LearnerStats>,
}

impl Topics {
    /// Warns of each peer endpoint DDS refused to match with one of ours for its QoS.
    fn warn_incompatible_qos(&self, node: &RosNode, log: &mut IncompatibleQos) {
        log.when_due(|log| {
            log.subscription(node, "joint_states", &self.joint_states);
            log.subscription(node, "observation_array", &self.arrays);
            log.subscription(node, "robot_reward", &self.rewards);
            log.subscription(node, "robot_done", &self.dones);
            if let Some(seen) = &self.commands_seen {
                log.subscription(node, "robot_command", seen);
            }
            log.publisher(node, "robot_command", &self.commands);
            log.publisher(node, "stats", &self.stats);
        });
    }
}

pub fn run(options: &LearnerOptions, args: RosArgs) -> Result<LearnerSummary> {
    let settings = &options.robot;
    let interface = options.node.interface;
    let commander = settings.commander(interface)?;
    let lockstep = options.node.pacing() == Pacing::Lockstep;
    if lockstep && settings.control_trigger != ControlTrigger::JointState {
        bail!(
            "robot-stack lockstep (each observation waits for its updates) needs control_trigger joint_state: a timer would tick past a robot that waits for its command"
        );
    }
    let measured_joints = settings.measured_joints(interface, commander.limits.size())?;
    let mut node = RosNode::open("dac_learner", args, &options.declared()?)?;
    // Sensor data best effort (which matches publishers of either kind), rewards and done
    // flags reliable (a lost done corrupts an episode); qos_overrides.* parameters change them.
    let sensor = reliable(10).reliability_best_effort();
    let mut topics = Topics {
        joint_states: node.subscription(
            "joint_states",
            "sensor_msgs/JointState",
            sensor.clone(),
        )?,
        arrays: node.subscription("observation_array", "std_msgs/Float64MultiArray", sensor)?,
        events: ReaderEvents::new()?,
        rewards: node.subscription("robot_reward", "std_msgs/Float64", reliable(100))?,
        dones: node.subscription("robot_done", "std_msgs/Bool", reliable(10))?,
        commands_seen: match commander_start(settings) {
            Some(CommandStart::CommandTopic) => Some(node.subscription(
                "robot_command",
                "std_msgs/Float64MultiArray",
                reliable(10),
            )?),
            _ => None,
        },
        commands: node.publisher("robot_command", "std_msgs/Float64MultiArray", reliable(10))?,
        stats: node.publisher("stats", "dac_msgs/LearnerStats", reliable(10))?,
    };
    match settings.control_trigger {
        ControlTrigger::JointState => {
            topics.events.watch(&mut topics.joint_states)?;
            topics.events.watch(&mut topics.arrays)?;
        }
        // Under use_sim_time the timer runs on /clock.
        ControlTrigger::Timer => node.watch_clock(&mut topics.events)?,
    }
    let plan = options.learning_plan(lockstep, settings.random_warmup, &node)?;
    let (agent, started) = Agent::start(
        &options.config,
        settings.observation_size(interface),
        commander.limits.size(),
        options.eval().as_deref(),
        &plan,
    )?;
    if let Some(line) = started.describe() {
        node.info(&line);
    }
    let sink = Sink::open(agent, options, &mut node)?;
    let mut robot = Robot {
        settings,
        commander,
        sink,
        summary: LearnerSummary {
            started,
            ..LearnerSummary::default()
        },
        counts: RobotCounts::default(),
        drops: DropCounts::default(),
        pairing: RobotPairing::new(settings.max_episode_steps, lockstep),
        latencies: Latencies::default(),
        safe_phase: false,
        last_observation_at: None,
        tripped: false,
    };
    node.info(&format!(
        "robot-stack mode: {} observations on {}, {}; {} commands on {}; {}; reward scale {} ({})",
        match interface {
            Interface::JointState => "JointState",
            _ => "Float64MultiArray",
        },
        node.topic_name(match interface {
            Interface::JointState => "joint_states",
            _ => "observation_array",
        }),
        match settings.control_trigger {
            ControlTrigger::Timer => format!("a tick every {} s", 1.0 / settings.control_rate),
            ControlTrigger::JointState => "a tick on each observation".into(),
        },
        settings.command_interface.map_or("?", |c| c.name()),
        node.topic_name("robot_command"),
        if lockstep {
            "lockstep: each observation waits for its updates"
        } else {
            "real time: training never makes a tick wait"
        },
        options.config.dac.reward_scale,
        options.reward_scale_origin
    ));
    crate::ros::shutdown::hold_for_safe_command();
    let control = std::panic::catch_unwind(AssertUnwindSafe(|| {
        control_loop(
            &mut robot,
            &mut topics,
            &node,
            options,
            interface,
            measured_joints.as_deref(),
        )
    }));
    // Whatever ended the loop, the robot gets its safe command first, at once.
    if let Some(command) = robot.commander.exit_command() {
        let _ = topics.commands.publish(Float64MultiArray {
            data: command,
            ..Default::default()
        });
        robot.counts.safe_commands += 1;
        flush(&node, "robot_command", &topics.commands);
    }
    crate::ros::shutdown::safe_command_sent();
    let control = control.unwrap_or_else(|_| Err(anyhow!("the control loop panicked")));
    if let Err(e) = &control {
        node.error(&format!("stopping: {e:#}"));
    }
    both(control, robot.finish())
}

fn commander_start(settings: &RobotSettings) -> Option<CommandStart> {
    settings
        .command_start
        .or(settings.command_interface.map(CommandStart::default_for))
}

fn control_loop(
    robot: &mut Robot,
    topics: &mut Topics,
    node: &RosNode,
    options: &LearnerOptions,
    interface: Interface,
    measured_joints: Option<&[usize]>,
) -> Result<()> {
    let settings = robot.settings;
    let period = Duration::from_secs_f64(1.0 / settings.control_rate);
    let started = Instant::now();
    let (mut next_tick, mut ticker, mut unmatched_checked) = (
        started + period,
        StatsTicker::new(options.steps, options.progress),
        false,
    );
    // The timer's next tick in sim time, under use_sim_time (set by the first clock seen).
    let mut next_sim_tick: Option<Duration> = None;
    let mut incompatible_qos = IncompatibleQos::default();
    let done = |r: &Robot| {
        options.steps.is_some_and(|n| r.pairing.steps >= n)
            || options.episodes.is_some_and(|n| r.pairing.episodes >= n)
    };
    // On the observation trigger, a tick without one once the watchdog's time has passed.
    let idle = Duration::from_secs_f64(settings.watchdog_timeout);
    while !done(robot) && !crate::ros::shutdown::requested() {
        let triggered = match settings.control_trigger {
            ControlTrigger::Timer if node.uses_sim_time() => {
                let now = sim_seconds(node);
                let due = *next_sim_tick.get_or_insert(now);
                if now < due {
                    topics.events.wait(period)?;
                    continue;
                }
                // A clock that jumped past several periods ticks once, then on from there.
                let next = due + period;
                next_sim_tick = Some(if next <= now { now + period } else { next });
                None
            }
            ControlTrigger::Timer => {
                let now = Instant::now();
                if now < next_tick {
                    topics.events.wait(next_tick - now)?;
                    continue;
                }
                next_tick += period;
                if Instant::now() > next_tick {
                    next_tick = Instant::now() + period;
                }
                None
            }
            ControlTrigger::JointState => {
                let arrived = take_observations(topics, interface, &mut robot.drops);
                if arrived.is_empty() {
                    topics.events.wait(idle)?;
                }
                Some(if arrived.is_empty() {
                    take_observations(topics, interface, &mut robot.drops)
                } else {
                    arrived
                })
            }
        };
        let arrived_at = Instant::now();
        // Raw recording logs what this tick took and sent at the tick's time, rewards and done
        // flags before the observations, so that a rebuild pairs them as the tick did.
        let tick_ns = now_ns();
        let raw = robot.sink.recording.as_ref().filter(|r| r.records_robot());
        let record = |message: RobotMessage| {
            if let Some(raw) = raw {
                raw.robot(message, tick_ns);
            }
        };
        if !unmatched_checked && started.elapsed() >= UNMATCHED_WARNING {
            unmatched_checked = true;
            warn_unmatched(topics, node, interface);
        }
        topics.warn_incompatible_qos(node, &mut incompatible_qos);
        for reward in take_all(&topics.rewards, &mut robot.drops) {
            if raw.is_some() {
                record(RobotMessage::Reward(reward.clone()));
            }
            if let Err(reason) = robot.pairing.reward(reward.data) {
                robot.drops.count(reason);
            }
        }
        for done in take_all(&topics.dones, &mut robot.drops) {
            if raw.is_some() {
                record(RobotMessage::Done(done.clone()));
            }
            robot.pairing.done(done.data);
        }
        if let Some(command) = topics
            .commands_seen
            .as_ref()
            .and_then(|seen| take_all(seen, &mut robot.drops).pop())
        {
            robot.commander.seen(command.data);
        }
        let arrived =
            triggered.unwrap_or_else(|| take_observations(topics, interface, &mut robot.drops));
        if raw.is_some() {
            for message in &arrived {
                record(match message {
                    ObservationMessage::Joints(m) => RobotMessage::JointState(m.clone()),
                    ObservationMessage::Array(m) => RobotMessage::ObservationArray(m.clone()),
                });
            }
        }
        let input = newest(arrived, &mut robot.drops).map(|m| match m {
            ObservationMessage::Joints(m) => joint_observation(
                &m,
                &settings.joint_names,
                settings.joint_fields,
                measured_joints,
            ),
            ObservationMessage::Array(m) => Ok(array_observation(&m)),
        });
        let input = input.filter(|input| {
            let repeated = input
                .as_ref()
                .is_ok_and(|i| robot.pairing.repeats(i.stamp.as_ref()));
            if repeated {
                robot.drops.count(DropReason::Duplicate);
            }
            !repeated
        });
        let size = settings.observation_size(interface);
        let input = match input.map(|input| input.and_then(|input| checked(input, size))) {
            Some(Ok(input)) => Some(input),
            Some(Err(reason)) => {
                robot.drops.count(reason);
                None
            }
            None => None,
        };
        robot
            .sink
            .agent
            .set_paused(node.parameter("pause_learning") == Some(Param::Bool(true)));
        let enabled = node.parameter("enable_commands") != Some(Param::Bool(false));
        // Commands nobody receives yet are not sent: the robot would wait for them forever.
        let listened = topics.commands.get_subscription_count(&node.node) > 0;
        let observed = input.is_some() && listened;
        let stamp = input.as_ref().and_then(|i| i.stamp.clone());
        if let Some(command) = robot.tick(input.filter(|_| listened), enabled, node)? {
            let command = Float64MultiArray {
                data: command,
                ..Default::default()
            };
            publish(&topics.commands, command.clone())?;
            if observed {
                robot.latencies.record(arrived_at.elapsed());
                robot.pairing.answered(stamp);
            }
            if let Some(raw) = robot.sink.recording.as_ref().filter(|r| r.records_robot()) {
                raw.robot(RobotMessage::Command(command), tick_ns);
                // The action stored for the command, where the policy's made it.
                if let Some((episode, step, action)) = robot.pairing.pending().filter(|_| observed)
                {
                    let action = Action {
                        header: node.header(),
                        env_id: 0,
                        episode,
                        step,
                        data: action.to_vec(),
                    };
                    raw.robot(RobotMessage::Action(action), tick_ns);
                }
            }
        }
        let counters = Counters {
            env_steps: robot.pairing.steps,
            episodes: robot.pairing.episodes,
            last_episode_return: robot.pairing.last_episode_return,
            drops: &robot.drops,
            command_latency: Some(&robot.latencies),
        };
        ticker.tick(
            node,
            &topics.stats,
            counters,
            &robot.sink.agent,
            robot.sink.recording.as_ref(),
        )?;
    }
    Ok(())
}

/// Warns of each topic the robot side should be matched on but is not (a publisher with
/// incompatible QoS never matches: a reliable subscription and a best-effort publisher).
fn warn_unmatched(topics: &Topics, node: &RosNode, interface: Interface) {
    let observation = match interface {
        Interface::JointState => (
            "joint_states",
            topics.joint_states.get_publisher_count(&node.node),
        ),
        _ => (
            "observation_array",
            topics.arrays.get_publisher_count(&node.node),
        ),
    };
    let subscribed = [
        observation,
        (
            "robot_reward",
            topics.rewards.get_publisher_count(&node.node),
        ),
    ];
    for (name, count) in subscribed.into_iter().filter(|(_, count)| *count == 0) {
        node.warn(&format!(
            "no publisher on {} after {} s: {count} matched (check the topic name and its QoS)",
            node.topic_name(name),
            UNMATCHED_WARNING.as_secs()
        ));
    }
    if topics.commands.get_subscription_count(&node.node) == 0 {
        node.warn(&format!(
            "nobody subscribes {} after {} s: no command is sent until someone does",
            node.topic_name("robot_command"),
            UNMATCHED_WARNING.as_secs()
        ));
    }
}

/// Every message waiting; undecodable ones are counted as wrong-sized.
fn take_all<M: DeserializeOwned + 'static>(
    subscription: &Subscription<M>,
    drops: &mut DropCounts,
) -> Vec<M> {
    let mut out = Vec::new();
    loop {
        match subscription.take() {
            Ok(Some((message, _))) => out.push(message),
            Ok(None) => return out,
            Err(_) => drops.count(DropReason::Malformed),
        }
    }
}

/// The node's time (under use_sim_time, /clock's) as a duration since zero.
fn sim_seconds(node: &RosNode) -> Duration {
    let now = node.now();
    Duration::new(now.sec.max(0) as u64, now.nanosec.min(999_999_999))
}

/// An observation message of either interface.
enum ObservationMessage {
    Joints(JointState),
    Array(Float64MultiArray),
}

/// The interface's observation messages waiting, oldest first.
fn take_observations(
    topics: &Topics,
    interface: Interface,
    drops: &mut DropCounts,
) -> Vec<ObservationMessage> {
    match interface {
        Interface::JointState => take_all(&topics.joint_states, drops)
            .into_iter()
            .map(ObservationMessage::Joints)
            .collect(),
        _ => take_all(&topics.arrays, drops)
            .into_iter()
            .map(ObservationMessage::Array)
            .collect(),
    }
}

/// The newest of a tick's observations; those it supersedes are counted as stale.
fn newest<M>(mut messages: Vec<M>, drops: &mut DropCounts) -> Option<M> {
    let newest = messages.pop();
    for _ in messages {
        drops.count(DropReason::Stale);
    }
    newest
}

impl Robot<'_> {
    /// One control tick: the command to send, if any.
    fn tick(
        &mut self,
        input: Option<Input>,
        enabled: bool,
        node: &RosNode,
    ) -> Result<Option<Vec<f64>>> {
        self.counts.ticks += 1;
        let Some(input) = input else {
            self.counts.idle_ticks += 1;
            self.watch(node)?;
            // Nothing goes out before the robot is heard from.
            let heard = self.last_observation_at.is_some();
            return Ok(if heard && (self.safe_phase || !enabled) {
                self.safe_command()
            } else {
                None
            });
        };
        self.last_observation_at = Some(Instant::now());
        if let Some(measured) = input.measured {
            self.commander.measured(measured);
        }
        if std::mem::take(&mut self.tripped) {
            node.info("observations are back; a new episode starts");
        }
        if !enabled {
            // Observing goes on; the episode in progress is cut and nothing is stored.
            self.cut()?;
            self.safe_phase = true;
            return Ok(self.safe_command());
        }
        let observed = self.pairing.observe(&input.obs, &node.header());
        for (step, header) in observed.keep {
            self.store(step, header)?;
        }
        if !observed.acts {
            // The robot (or its operator) resets; the next observation starts the episode.
            self.safe_phase = true;
            return Ok(self.safe_command());
        }
        // Lockstep: the updates scheduled for what was stored come before the action.
        self.sink.agent.catch_up()?;
        let command = match self.sink.agent.act(&input.obs, self.summary.actions)? {
            Some(action) => self.commander.act(&action),
            None => {
                node.warn("the policy gave an action that is not finite: the safe command goes out instead");
                None
            }
        };
        let Some(command) = command else {
            // No start point yet (or no finite action): nothing is stored for this observation.
            return Ok(self.safe_command());
        };
        self.summary.actions += 1;
        self.safe_phase = false;
        let action = self
            .commander
            .last_as_action()
            .expect("a command was just made");
        self.pairing.acted(input.obs, action);
        Ok(Some(command))
    }

    fn safe_command(&mut self) -> Option<Vec<f64>> {
        let command = self.commander.safe();
        self.counts.safe_commands += u64::from(command.is_some());
        command
    }

    /// Ends the episode in progress as cut: its held transition is stored marked truncated.
    fn cut(&mut self) -> Result<()> {
        match self.pairing.cut() {
            Some((step, header)) => self.store(step, header),
            None => Ok(()),
        }
    }

    /// Hands a transition to training and the bag; one the learner cannot take (its reward
    /// overflows once scaled) is dropped as not finite.
    fn store(&mut self, transition: Transition, header: Header) -> Result<()> {
        self.sink
            .store(transition, header, &mut self.drops)
            .map(|_| ())
    }

    /// With no new observation: after the timeout the watchdog trips once, cutting the episode
    /// in progress (its last transition is stored as truncated) until observations return.
    fn watch(&mut self, node: &RosNode) -> Result<()> {
        let silent = self
            .last_observation_at
            .is_some_and(|at| at.elapsed().as_secs_f64() >= self.settings.watchdog_timeout);
        if silent && !self.tripped {
            self.tripped = true;
            self.safe_phase = true;
            self.counts.watchdog_trips += 1;
            node.warn(&format!(
                "no observation for {} s: the safe command goes out and the episode is cut",
                self.settings.watchdog_timeout
            ));
            self.cut()?;
        }
        Ok(())
    }

    /// Stores what is held (the run stops mid-episode: cut), stops training after its final
    /// checkpoint and finishes the bag.
    fn finish(mut self) -> Result<LearnerSummary> {
        let cut = self.cut();
        let Robot {
            sink,
            mut summary,
            counts,
            drops,
            latencies,
            pairing,
            ..
        } = self;
        summary.drops = drops;
        summary.episodes = pairing.episodes;
        summary.last_episode_return = pairing.last_episode_return;
        summary.robot = Some(RobotCounts {
            latency: latencies.summary(),
            ..counts
        });
        both(cut, sink.finish(&mut summary))?;
        Ok(summary)
    }
}

#[cfg(test)]
mod tests {
    use super::super::command::{Limits, SafeCommand};
    use super::super::robot_settings::JointFields;
    use super::*;
    use crate::env::CommandInterface;

    fn settings(interface: CommandInterface, safe: SafeCommand) -> RobotSettings {
        RobotSettings {
            joint_names: vec!["slider".into(), "hinge".into()],
            action_low: vec![-3.0],
            action_high: vec![3.0],
            command_interface: Some(interface),
            safe_command: Some(safe),
            ..RobotSettings::default()
        }
    }

    #[test]
    fn the_node_refuses_to_start_without_a_safe_setup() {
        let error = |s: &RobotSettings, interface| {
            s.commander(interface).map(|_| ()).unwrap_err().to_string()
        };
        let none = RobotSettings {
            command_interface: None,
            ..settings(CommandInterface::Effort, SafeCommand::Zero)
        };
        assert!(error(&none, Interface::JointState).contains("position, velocity or effort"));
        let no_safe = RobotSettings {
            safe_command: None,
            ..settings(CommandInterface::Effort, SafeCommand::Zero)
        };
        assert!(error(&no_safe, Interface::JointState).contains("hold_measured (position"));
        assert!(
            error(
                &settings(CommandInterface::Effort, SafeCommand::HoldLast),
                Interface::JointState
            )
            .contains("keeps pushing")
        );
        // hold_measured needs to know which joint is commanded: two joints, one action.
        let position = settings(CommandInterface::Position, SafeCommand::HoldMeasured);
        assert!(error(&position, Interface::JointState).contains("not known"));
        let named = RobotSettings {
            command_joints: vec!["slider".into()],
            ..position.clone()
        };
        assert!(named.commander(Interface::JointState).is_ok());
        let unknown = RobotSettings {
            command_joints: vec!["elbow".into()],
            ..position
        };
        assert!(error(&unknown, Interface::JointState).contains("not among joint_names"));
        // Array observations carry no measured positions: a position start must be chosen.
        let array = RobotSettings {
            observation_size: 4,
            ..settings(CommandInterface::Position, SafeCommand::HoldLast)
        };
        assert!(error(&array, Interface::Array).contains("command_start measured"));
        let array = RobotSettings {
            command_start: Some(CommandStart::CommandTopic),
            ..array
        };
        assert!(array.commander(Interface::Array).is_ok());
        assert!(
            settings(CommandInterface::Velocity, SafeCommand::Zero)
                .commander(Interface::JointState)
                .is_ok()
        );
    }

    /// Bytes from the network, down the path a robot's observation takes (CDR decode, the
    /// JointState read, the checks, the limiter, with an action made of the observation so
    /// that whatever got through reaches the commander): nothing panics, and every command is
    /// finite, in bounds and within the rate limit. Inputs: random bytes, and valid messages
    /// with random bytes overwritten, cut, or special values (NaN, infinities, 1e300).
    #[test]
    fn no_bytes_from_the_network_panic_or_make_a_bad_command() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let joints = ["a".to_string(), "b".to_string()];
        let limits = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0], 0.1).unwrap();
        let (mut commands, mut dropped) = (0, 0);
        for fields in [
            JointFields::Positions,
            JointFields::PositionsVelocities,
            JointFields::PositionsVelocitiesEfforts,
        ] {
            let mut commander = Commander::new(
                limits.clone(),
                SafeCommand::HoldMeasured,
                CommandStart::Measured,
            );
            let mut last: Option<Vec<f64>> = None;
            for _ in 0..20_000 {
                let mut value = || crate::protocol::hostile::value(&mut rng, 0.2, 5.0);
                let valid = JointState {
                    name: vec!["b".into(), "a".into()],
                    position: vec![value(), value()],
                    velocity: vec![value(), value()],
                    effort: vec![value(), value()],
                    ..JointState::default()
                };
                let bytes = crate::protocol::hostile::damaged(
                    cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&valid).unwrap(),
                    &mut rng,
                    // Three messages in four damaged.
                    1,
                    200,
                );
                let Ok((message, _)) =
                    cdr_encoding::from_bytes::<JointState, byteorder::LittleEndian>(&bytes)
                else {
                    dropped += 1;
                    continue;
                };
                let input = joint_observation(&message, &joints, fields, Some(&[0, 1]))
                    .and_then(|input| checked(input, fields.count() * 2));
                let Ok(input) = input else {
                    dropped += 1;
                    continue;
                };
                commander.measured(input.measured.unwrap());
                let action: Vec<f32> = input.obs[..2].iter().map(|v| v / 3.0).collect();
                let command = if rng.random_bool(0.1) {
                    commander.safe()
                } else {
                    commander.act(&action)
                };
                let Some(command) = command else { continue };
                commands += 1;
                for (i, v) in command.iter().enumerate() {
                    assert!(
                        v.is_finite() && limits.low[i] <= *v && *v <= limits.high[i],
                        "{command:?}"
                    );
                    assert!(
                        last.as_ref()
                            .is_none_or(|l| (v - l[i]).abs() <= 0.1 + 1e-12),
                        "{last:?} -> {command:?}"
                    );
                }
                last = Some(command);
            }
        }
        // Both paths were taken many times.
        assert!(
            commands > 10_000 && dropped > 10_000,
            "{commands} commands, {dropped} dropped"
        );
    }
}
