//! The learner node's recording thread: every transition the learner stores goes into a bag as
//! dac_msgs/Transition on `transitions`, with LearnerStats and the sims' EnvInfo, and with
//! `record_raw` the messages of the steps too: the dac_msgs observation, reward and action
//! messages, or in robot-stack mode the robot's (states, rewards, done flags), its commands and
//! the actions stored for them, each logged at the tick that took or sent it (so that a rebuild
//! pairs them as the node did: [`crate::protocol::robot_pairing`]). Writing, compressing and
//! flushing happen on this thread, off the act path, which only queues the messages (about
//! 1 us: `dac bench record`); the thread takes them in batches, so that it does not wake (and
//! take a core from acting) once a message. The open chunk reaches the disk at least every
//! `flush_interval`, and the bag is finished when the node stops.
//!
//! The act path never waits on the disk: the queue holds at most [`QUEUE`] messages, and what
//! finds it full is dropped and counted. A write that fails (a full disk) stops the recording
//! thread: what it wrote stays readable (up to the last chunk that reached the disk), the node
//! is told ([`Recording::failure`]) and goes on acting and learning, and what it hands over
//! after that is counted as dropped too.

use super::worker::Worker;
use crate::protocol::msgs::{
    self, Action, Bool, EnvInfo, Float64, Float64MultiArray, Header, JointState, LearnerStats,
    Observation, Reward,
};
use crate::record::{
    BagMetadata, Qos, Recorder, RecorderOptions, Stamped, Topic, now_ns, transition_message,
};
use crate::transition::Transition;
use anyhow::Result;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// How often the recording thread takes what was handed over.
const BATCH_PERIOD: Duration = Duration::from_millis(20);

/// The most messages waiting for the recording thread: seconds of the busiest node's traffic
/// (8 sims at 1 kHz hand over about 32k messages a second with `record_raw`), so that only a
/// disk that stalls for that long drops any.
pub const QUEUE: usize = 1 << 17;

/// What the node hands over, with the time it received or made it.
enum Item {
    /// With its index in the run.
    Transition(msgs::TransitionMsg, u64),
    Stats(LearnerStats),
    EnvInfo(EnvInfo),
    Observation(Observation),
    Reward(Reward),
    Action(Action),
    Robot(RobotMessage),
}

/// A robot stack's message that robot mode took or sent.
pub enum RobotMessage {
    JointState(JointState),
    ObservationArray(Float64MultiArray),
    Reward(Float64),
    Done(Bool),
    Command(Float64MultiArray),
    /// The action stored for the command before it (in [-1, 1]): the policy's own where the
    /// limits left it as it was, which the command alone tells only to float32's rounding.
    Action(Action),
}

/// Which step messages `record_raw` records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Raw {
    /// The dac_msgs observation, reward and action messages.
    Dac,
    /// A robot stack's states, rewards, done flags and commands, and the actions stored.
    Robot,
}

pub struct Recording {
    worker: Worker<(Item, u64), BagMetadata>,
    raw: Option<Raw>,
    dir: std::path::PathBuf,
    /// Messages handed over but not recorded: the queue was full, or the thread had stopped.
    dropped: AtomicU64,
    thread: Arc<ThreadState>,
}

/// What the recording thread tells the node as it goes.
#[derive(Default)]
struct ThreadState {
    /// Messages written into the bag.
    written: AtomicU64,
    /// Why the thread stopped before the node did.
    failure: OnceLock<String>,
}

/// What a recording left.
#[derive(Debug, Default)]
pub struct Recorded {
    /// Messages in the bag: all of its files' when it was finished, else those written before
    /// the failure (the last chunk's may not have reached the disk).
    pub messages: u64,
    /// Messages handed over that the bag did not get.
    pub dropped: u64,
    /// Why the recording stopped early, if it did.
    pub failure: Option<String>,
}

/// The bag's topics, named as the node's (namespace and remaps applied).
pub struct TopicNames {
    pub transitions: String,
    pub stats: String,
    pub env_info: String,
    pub observation: String,
    pub reward: String,
    pub action: String,
    pub joint_states: String,
    pub observation_array: String,
    pub robot_reward: String,
    pub robot_done: String,
    pub robot_command: String,
    pub robot_action: String,
}

impl TopicNames {
    /// Each topic under the name `name` gives its node-relative name.
    pub fn new(name: impl Fn(&str) -> String) -> Self {
        Self {
            transitions: name("transitions"),
            stats: name("stats"),
            env_info: name("env_info"),
            observation: name("observation"),
            reward: name("reward"),
            action: name("action"),
            joint_states: name("joint_states"),
            observation_array: name("observation_array"),
            robot_reward: name("robot_reward"),
            robot_done: name("robot_done"),
            robot_command: name("robot_command"),
            robot_action: name("robot_action"),
        }
    }
}

impl Recording {
    /// Starts a bag in `dir`; with `raw`, those step messages are recorded too.
    pub fn start(
        dir: &Path,
        options: RecorderOptions,
        names: TopicNames,
        raw: Option<Raw>,
    ) -> Result<Self> {
        let flush_interval = options.flush_interval;
        let mut recorder = Recorder::create(dir, options)?;
        let topics = BagTopics {
            transitions: recorder.add_indexed_topic(&names.transitions, Qos::default())?,
            stats: recorder.add_topic(&names.stats, Qos::default())?,
            env_info: recorder.add_topic(
                &names.env_info,
                Qos {
                    reliable: true,
                    transient_local: true,
                    depth: 1,
                },
            )?,
            dac: match raw {
                Some(Raw::Dac) => Some((
                    recorder.add_topic(&names.observation, Qos::default())?,
                    recorder.add_topic(&names.reward, Qos::default())?,
                    recorder.add_topic(&names.action, Qos::default())?,
                )),
                _ => None,
            },
            robot: match raw {
                Some(Raw::Robot) => Some(RobotTopics {
                    joint_states: recorder.add_topic(&names.joint_states, Qos::default())?,
                    arrays: recorder.add_topic(&names.observation_array, Qos::default())?,
                    rewards: recorder.add_topic(&names.robot_reward, Qos::default())?,
                    dones: recorder.add_topic(&names.robot_done, Qos::default())?,
                    commands: recorder.add_topic(&names.robot_command, Qos::default())?,
                    actions: recorder.add_topic(&names.robot_action, Qos::default())?,
                }),
                _ => None,
            },
        };
        let thread = Arc::new(ThreadState::default());
        let state = Arc::clone(&thread);
        let worker = Worker::start("recording", QUEUE, move |receiver| {
            let recorded = record(recorder, topics, receiver, flush_interval, &state.written);
            if let Err(e) = &recorded {
                let _ = state.failure.set(format!("{e:#}"));
            }
            recorded
        })?;
        Ok(Self {
            worker,
            raw,
            dir: dir.to_path_buf(),
            dropped: AtomicU64::new(0),
            thread,
        })
    }

    /// Messages handed over that the bag did not get.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Why the recording stopped while the node goes on (a write failed), if it did.
    pub fn failure(&self) -> Option<&str> {
        self.thread.failure.get().map(String::as_str)
    }

    /// The bag folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Records a stored transition, the `index`-th of the run (counting from 0 over every start
    /// of a resumed run), which its MCAP sequence carries.
    pub fn transition(&self, transition: &Transition, header: Header, index: u64) {
        self.send(Item::Transition(
            transition_message(transition, header),
            index,
        ))
    }

    pub fn stats(&self, stats: &LearnerStats) {
        self.send(Item::Stats(stats.clone()))
    }

    pub fn env_info(&self, info: &EnvInfo) {
        self.send(Item::EnvInfo(info.clone()))
    }

    pub fn observation(&self, obs: &Observation) {
        if self.raw == Some(Raw::Dac) {
            self.send(Item::Observation(obs.clone()))
        }
    }

    pub fn reward(&self, reward: &Reward) {
        if self.raw == Some(Raw::Dac) {
            self.send(Item::Reward(reward.clone()))
        }
    }

    pub fn action(&self, action: &Action) {
        if self.raw == Some(Raw::Dac) {
            self.send(Item::Action(action.clone()))
        }
    }

    /// Whether robot-stack messages are recorded (`record_raw` in robot-stack mode).
    pub fn records_robot(&self) -> bool {
        self.raw == Some(Raw::Robot)
    }

    /// Records a robot stack's message (with `record_raw` in robot-stack mode), logged at
    /// `tick_ns`, the time of the tick that took or sent it.
    pub fn robot(&self, message: RobotMessage, tick_ns: u64) {
        if self.records_robot() {
            self.send_at(Item::Robot(message), tick_ns)
        }
    }

    fn send(&self, item: Item) {
        self.send_at(item, now_ns())
    }

    /// Queues `item` for the thread, or counts it dropped (the queue full, or the thread
    /// stopped): never waits.
    fn send_at(&self, item: Item, time: u64) {
        if self.worker.sender().try_send((item, time)).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Records what was sent and finishes the bag; what it holds. A recording that stopped on
    /// a failed write is not an error here: the node said so when it happened.
    pub fn finish(mut self) -> Result<Recorded> {
        let finished = self.worker.finish()?;
        // The thread's error is its failure, which it set.
        let messages = match finished {
            Ok(metadata) => metadata.files.iter().map(|f| f.message_count).sum(),
            Err(_) => self.thread.written.load(Ordering::Relaxed),
        };
        Ok(Recorded {
            messages,
            dropped: self.dropped(),
            failure: self.failure().map(str::to_string),
        })
    }
}

struct BagTopics {
    transitions: Topic<msgs::TransitionMsg>,
    stats: Topic<LearnerStats>,
    env_info: Topic<EnvInfo>,
    dac: Option<(Topic<Observation>, Topic<Reward>, Topic<Action>)>,
    robot: Option<RobotTopics>,
}

#[derive(Clone, Copy)]
struct RobotTopics {
    joint_states: Topic<JointState>,
    arrays: Topic<Float64MultiArray>,
    rewards: Topic<Float64>,
    dones: Topic<Bool>,
    commands: Topic<Float64MultiArray>,
    actions: Topic<Action>,
}

fn record(
    mut recorder: Recorder,
    topics: BagTopics,
    receiver: Receiver<(Item, u64)>,
    flush_interval: Duration,
    written: &AtomicU64,
) -> Result<BagMetadata> {
    // Polled, not waited on: a send never has to wake this thread, which wakes once a
    // BATCH_PERIOD rather than once a message.
    let period = BATCH_PERIOD.min(flush_interval / 4);
    loop {
        match receiver.try_recv() {
            Ok((item, time)) => {
                write(&mut recorder, &topics, item, time)?;
                written.fetch_add(1, Ordering::Relaxed);
            }
            Err(TryRecvError::Empty) => {
                recorder.tick()?;
                std::thread::sleep(period);
            }
            Err(TryRecvError::Disconnected) => return recorder.finish(),
        }
    }
}

fn write(recorder: &mut Recorder, topics: &BagTopics, item: Item, time: u64) -> Result<()> {
    fn raw<M: Stamped>(
        recorder: &mut Recorder,
        topic: Option<Topic<M>>,
        message: &M,
        time: u64,
    ) -> Result<()> {
        topic.map_or(Ok(()), |t| recorder.write(t, message, time))
    }
    let (dac, robot) = (topics.dac, topics.robot);
    match item {
        Item::Transition(m, index) => recorder.write_indexed(topics.transitions, &m, time, index),
        Item::Stats(m) => recorder.write(topics.stats, &m, time),
        Item::EnvInfo(m) => recorder.write(topics.env_info, &m, time),
        Item::Observation(m) => raw(recorder, dac.map(|t| t.0), &m, time),
        Item::Reward(m) => raw(recorder, dac.map(|t| t.1), &m, time),
        Item::Action(m) => raw(recorder, dac.map(|t| t.2), &m, time),
        Item::Robot(m) => match m {
            RobotMessage::JointState(m) => raw(recorder, robot.map(|t| t.joint_states), &m, time),
            RobotMessage::ObservationArray(m) => raw(recorder, robot.map(|t| t.arrays), &m, time),
            RobotMessage::Reward(m) => raw(recorder, robot.map(|t| t.rewards), &m, time),
            RobotMessage::Done(m) => raw(recorder, robot.map(|t| t.dones), &m, time),
            RobotMessage::Command(m) => raw(recorder, robot.map(|t| t.commands), &m, time),
            RobotMessage::Action(m) => raw(recorder, robot.map(|t| t.actions), &m, time),
        },
    }
}
