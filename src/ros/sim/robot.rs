//! `dac sim -p interface:=joint_state`: the task as a ros2_control robot with
//! joint_state_broadcaster and a forward command controller, so that robot mode can learn on a
//! MuJoCo model of one's own robot and then run the same policy on the real stack.
//!
//! It publishes sensor_msgs/JointState on `joint_states` (name, position, velocity, effort of
//! the model's hinge and slide joints), takes std_msgs/Float64MultiArray on
//! `<controller>/commands` (one value per actuator the task drives, in native units, written to
//! ctrl as they are: MuJoCo clamps them to ctrlrange), and, as a task node would, publishes each
//! step's reward (std_msgs/Float64 on `robot_reward`) and whether it ended the episode
//! (std_msgs/Bool on `robot_done`, true only for a termination, not for the time limit), both
//! before the state that step reached, and sim time on /clock. A command of the wrong length or
//! with a value that is not finite is counted and not applied: the last good one holds.
//!
//! Stepped (rate 0): one control period per command received, however long it takes. A state
//! no command answered within `action_timeout` is published again, stamp unchanged (a
//! best-effort reader drops what comes before it has matched the writer, which at the start
//! can be the first state; robot mode takes a repeated stamp for the same state, not a new
//! one). The command after an episode's last step resets the robot instead of stepping it
//! (robot mode sends its safe command then), and the new episode's first state goes out. Real time (rate > 0): the robot publishes its state every period and steps with the
//! newest command it holds, as hardware does; it waits for each episode's first command
//! (standing, its clock running), cuts
//! the episode when none came for `action_timeout`, and resets a period after an episode ends
//! (so that the last state is seen before the first of the next).

use super::reports::Reports;
use super::{SimClock, SimOptions, SimSummary, TICK_WAKE, node_name};
use crate::env::{CommandInterface, Env, EnvSpec};
use crate::protocol::msgs::{Bool, Float64, Float64MultiArray, JointState};
use crate::ros::args::{RosArgs, declared};
use crate::ros::latency::Latencies;
use crate::ros::node::{RosNode, flush, publish, reliable, stamped};
use crate::ros::qos_events::IncompatibleQos;
use crate::ros::reader_events::ReaderEvents;
use crate::ros::shutdown;
use anyhow::{Result, bail};
use ros2_client::{Publisher, Subscription};
use std::time::{Duration, Instant};

struct Robot {
    env: Box<dyn Env>,
    spec: EnvSpec,
    joint_states: Publisher<JointState>,
    reward: Publisher<Float64>,
    done: Publisher<Bool>,
    commands: Subscription<Float64MultiArray>,
    /// The command topic's name, for logs.
    command_topic: String,
    clock: SimClock,
    summary: SimSummary,
    /// When the state awaiting its first command went out.
    awaiting: Option<Instant>,
    /// The state published last, for publishing it again.
    last_state: Option<JointState>,
    latencies: Latencies,
    reports: Reports,
    events: ReaderEvents,
}

pub(super) fn run(options: &SimOptions, env: Box<dyn Env>, args: RosArgs) -> Result<SimSummary> {
    let settings = &options.settings;
    let interface = command_interface(env.as_ref(), settings.command_interface)?;
    let controller = if settings.controller.is_empty() {
        format!("forward_{}_controller", interface.name())
    } else {
        settings.controller.clone()
    };
    let mut node = RosNode::open(&node_name(settings.env_id), args, &declared(settings)?)?;
    let command_topic = format!("{controller}/commands");
    let spec = env.spec().clone();
    let mut robot = Robot {
        joint_states: node.publisher("joint_states", "sensor_msgs/JointState", reliable(10))?,
        reward: node.publisher("robot_reward", "std_msgs/Float64", reliable(10))?,
        done: node.publisher("robot_done", "std_msgs/Bool", reliable(10))?,
        commands: node.subscription(&command_topic, "std_msgs/Float64MultiArray", reliable(10))?,
        command_topic: node.topic_name(&command_topic),
        clock: SimClock::new(&mut node, settings)?,
        env,
        spec,
        summary: SimSummary::default(),
        awaiting: None,
        last_state: None,
        latencies: Latencies::default(),
        reports: Reports::new(settings.report_period, options.json),
        events: ReaderEvents::new()?,
    };
    robot.summary.task = robot.spec.task.clone();
    robot.events.watch(&mut robot.commands)?;
    let mut incompatible_qos = IncompatibleQos::default();
    while (robot.commands.get_publisher_count(&node.node) == 0
        || robot.joint_states.get_subscription_count(&node.node) == 0)
        && !shutdown::requested()
    {
        robot.warn_incompatible_qos(&node, &mut incompatible_qos);
        std::thread::sleep(Duration::from_millis(20));
    }
    let actuators: Vec<String> = robot.env.actuators().into_iter().map(|a| a.name).collect();
    node.info(&format!(
        "{} as a robot: joint_states {}, {} commands for [{}] on {} ({})",
        robot.spec.task,
        node.topic_name("joint_states"),
        interface.name(),
        actuators.join(", "),
        robot.command_topic,
        if settings.rate > 0.0 {
            format!("real time, {} Hz", settings.rate)
        } else {
            "stepped: one control period per command".into()
        }
    ));
    let result = if settings.rate > 0.0 {
        robot.run_realtime(options, &node, &mut incompatible_qos)
    } else {
        robot.run_stepped(options, &node, &mut incompatible_qos)
    };
    // The learner still needs the last state, its reward and its done flag.
    flush(&node, "robot_reward", &robot.reward);
    flush(&node, "robot_done", &robot.done);
    flush(&node, "joint_states", &robot.joint_states);
    robot.summary.latency = robot.latencies.summary();
    result.map(|()| robot.summary)
}

/// The command interface the task's actuators take: `wanted` if every actuator is of that kind,
/// else the one they all share; an error that names the actuators otherwise.
fn command_interface(env: &dyn Env, wanted: Option<CommandInterface>) -> Result<CommandInterface> {
    let actuators = env.actuators();
    if actuators.is_empty() || env.joints().is_none() {
        bail!(
            "task {} has no MuJoCo actuators to command: the joint_state interface serves MuJoCo tasks",
            env.spec().task
        );
    }
    let describe = |kind: Option<CommandInterface>| kind.map_or("neither", CommandInterface::name);
    let kinds: Vec<String> = actuators
        .iter()
        .map(|a| format!("{} ({})", a.name, describe(a.interface)))
        .collect();
    let first = actuators[0].interface;
    let shared = actuators
        .iter()
        .all(|a| a.interface == first)
        .then_some(first)
        .flatten();
    match (wanted, shared) {
        (Some(wanted), Some(shared)) if wanted == shared => Ok(wanted),
        (None, Some(shared)) => Ok(shared),
        (Some(wanted), _) => bail!(
            "command_interface {} does not fit the task's actuators: {} (a position actuator is a servo kp * (ctrl - q), velocity kv * (ctrl - qdot), effort a motor)",
            wanted.name(),
            kinds.join(", ")
        ),
        (None, None) => bail!(
            "the task's actuators are not all position, velocity or effort actuators of one kind: {}",
            kinds.join(", ")
        ),
    }
}

impl Robot {
    fn warn_incompatible_qos(&self, node: &RosNode, log: &mut IncompatibleQos) {
        log.when_due(|log| {
            log.subscription(node, &self.command_topic, &self.commands);
            log.publisher(node, "joint_states", &self.joint_states);
            log.publisher(node, "robot_reward", &self.reward);
            log.publisher(node, "robot_done", &self.done);
        });
    }

    /// Publishes the joint state now (stamped with sim time).
    fn publish_state(&mut self) -> Result<()> {
        let joints = self.env.joints().expect("checked at the start");
        let state = JointState {
            header: stamped(self.clock.now()),
            name: joints.names,
            position: joints.position,
            velocity: joints.velocity,
            effort: joints.effort,
        };
        publish(&self.joint_states, state.clone())?;
        self.last_state = Some(state);
        self.awaiting.get_or_insert_with(Instant::now);
        Ok(())
    }

    /// Resets the robot and publishes its first state. The reset takes a control period of sim
    /// time, so that the new state's stamp is not the last one's (which robot mode would take
    /// for that state published again).
    fn reset(&mut self) -> Result<()> {
        self.env.reset(None);
        self.clock.advance(self.spec.control_period)?;
        self.publish_state()
    }

    /// One control period with `command`; publishes /clock, the reward, done, then the state.
    /// True when the step ended the episode.
    fn step(&mut self, command: &[f32]) -> Result<bool> {
        let step = self.env.step(command)?;
        self.summary.steps += 1;
        self.clock.advance(self.spec.control_period)?;
        publish(&self.reward, Float64 { data: step.reward })?;
        publish(
            &self.done,
            Bool {
                data: step.terminated,
            },
        )?;
        self.publish_state()?;
        Ok(step.terminated || step.truncated)
    }

    /// The next valid command waiting, in arrival order; those of the wrong length or with a
    /// value that is not finite (as the float32 ctrl is written from) are counted and skipped.
    fn take_command(&mut self) -> Option<Vec<f32>> {
        loop {
            match self.commands.take() {
                Ok(Some((message, _))) => {
                    let command: Vec<f32> = message.data.iter().map(|&v| v as f32).collect();
                    if command.len() != self.spec.action_size
                        || !command.iter().all(|v| v.is_finite())
                    {
                        self.summary.ignored_actions += 1;
                        continue;
                    }
                    if let Some(sent) = self.awaiting.take() {
                        self.latencies.record(sent.elapsed());
                        self.reports.record(sent.elapsed());
                    }
                    return Some(command);
                }
                Ok(None) => return None,
                Err(_) => self.summary.ignored_actions += 1,
            }
        }
    }

    /// The next command (stepped: each command is one step), however long it takes: a stepped
    /// robot stands still until told, publishing its state again each `timeout` without one.
    /// None once the node is stopping.
    fn next_command(&mut self, timeout: Duration) -> Result<Option<Vec<f32>>> {
        let mut deadline = Instant::now() + timeout;
        while !shutdown::requested() {
            if let Some(command) = self.take_command() {
                return Ok(Some(command));
            }
            if Instant::now() >= deadline {
                if let Some(state) = &self.last_state {
                    publish(&self.joint_states, state.clone())?;
                    self.summary.republished += 1;
                }
                deadline = Instant::now() + timeout;
            }
            self.events.wait_until(deadline)?;
        }
        Ok(None)
    }

    /// At the step limit, waits (up to `action_timeout`) for a command answering the last
    /// state, not applied: it proves the learner has that state and its reward, which then need
    /// not outlive this process (acknowledgements alone came too early to prove it).
    fn wait_for_answer(&mut self, options: &SimOptions) -> Result<()> {
        if options.steps.is_none_or(|n| self.summary.steps < n) {
            return Ok(());
        }
        let deadline = Instant::now() + Duration::from_secs_f64(options.settings.action_timeout);
        while Instant::now() < deadline && !shutdown::requested() {
            if self.take_command().is_some() {
                break;
            }
            self.events.wait_until(deadline)?;
        }
        Ok(())
    }

    fn more(&self, options: &SimOptions) -> bool {
        options.episodes.is_none_or(|n| self.summary.episodes < n)
            && options.steps.is_none_or(|n| self.summary.steps < n)
            && !shutdown::requested()
    }

    fn run_stepped(
        &mut self,
        options: &SimOptions,
        node: &RosNode,
        log: &mut IncompatibleQos,
    ) -> Result<()> {
        let timeout = Duration::from_secs_f64(options.settings.action_timeout);
        self.reset()?;
        let mut ended = false;
        while self.more(options) {
            self.warn_incompatible_qos(node, log);
            self.reports.report_if_due(node, &self.summary);
            let Some(command) = self.next_command(timeout)? else {
                break;
            };
            if std::mem::take(&mut ended) {
                self.reset()?;
                continue;
            }
            ended = self.step(&command)?;
            if ended {
                self.summary.episodes += 1;
            }
        }
        self.wait_for_answer(options)
    }

    fn run_realtime(
        &mut self,
        options: &SimOptions,
        node: &RosNode,
        log: &mut IncompatibleQos,
    ) -> Result<()> {
        let period = Duration::from_secs_f64(1.0 / options.settings.rate);
        let timeout = Duration::from_secs_f64(options.settings.action_timeout);
        self.reset()?;
        // The command held, whether a step used it already, and when it came.
        let (mut held, mut used, mut last_command_at) = (None::<Vec<f32>>, false, Instant::now());
        let mut reset_due = false;
        let mut next_tick = Instant::now() + period;
        while self.more(options) {
            self.warn_incompatible_qos(node, log);
            self.reports.report_if_due(node, &self.summary);
            loop {
                // The newest command holds.
                while let Some(command) = self.take_command() {
                    (held, used, last_command_at) = (Some(command), false, Instant::now());
                }
                let now = Instant::now();
                if now >= next_tick || shutdown::requested() {
                    break;
                }
                self.events.wait((next_tick - now).min(TICK_WAKE))?;
            }
            next_tick += period;
            if Instant::now() > next_tick {
                self.summary.overruns += 1;
                next_tick = Instant::now() + period;
            }
            if std::mem::take(&mut reset_due) {
                held = None;
                self.reset()?;
                continue;
            }
            let Some(command) = held.clone() else {
                // Before the episode's first command the robot stands and reports, and its
                // clock runs (a learner on sim time ticks on it).
                self.clock.advance(self.spec.control_period)?;
                self.publish_state()?;
                last_command_at = Instant::now();
                continue;
            };
            if last_command_at.elapsed() > timeout {
                self.summary.timeouts += 1;
                held = None;
                self.reset()?;
                continue;
            }
            if std::mem::replace(&mut used, true) {
                self.summary.held_actions += 1;
            }
            if self.step(&command)? {
                self.summary.episodes += 1;
                reset_due = true;
            }
        }
        self.wait_for_answer(options)
    }
}
