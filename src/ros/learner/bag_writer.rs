//! The learner node's recording thread: every transition the learner stores goes into a bag as
//! dac_msgs/Transition on `transitions`, with LearnerStats and the sims' EnvInfo, and with
//! `record_raw` the observation, reward and action messages too. Writing, compressing and
//! flushing happen on this thread, off the act path, which only queues the messages (about
//! 1 us: `dac bench record`); the thread takes them in batches, so that it does not wake (and
//! take a core from acting) once a message. The open chunk reaches the disk at least every
//! `flush_interval`, and the bag is finished when the node stops.

use crate::protocol::msgs::{self, Action, EnvInfo, Header, LearnerStats, Observation, Reward};
use crate::record::{
    BagMetadata, Qos, Recorder, RecorderOptions, Stamped, Topic, now_ns, transition_message,
};
use crate::transition::Transition;
use anyhow::{Result, anyhow};
use std::path::Path;
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the recording thread takes what was handed over.
const BATCH_PERIOD: Duration = Duration::from_millis(20);

/// What the node hands over, with the time it received or made it.
enum Item {
    /// With its index in the run.
    Transition(msgs::Transition, u64),
    Stats(LearnerStats),
    EnvInfo(EnvInfo),
    Observation(Observation),
    Reward(Reward),
    Action(Action),
}

pub struct Recording {
    sender: Option<Sender<(Item, u64)>>,
    handle: Option<JoinHandle<Result<BagMetadata>>>,
    raw: bool,
    dir: std::path::PathBuf,
}

/// The bag's topics, named as the node's (namespace and remaps applied).
pub struct TopicNames {
    pub transitions: String,
    pub stats: String,
    pub env_info: String,
    pub observation: String,
    pub reward: String,
    pub action: String,
}

impl Recording {
    /// Starts a bag in `dir`; with `raw`, the per-step messages are recorded too.
    pub fn start(
        dir: &Path,
        options: RecorderOptions,
        names: TopicNames,
        raw: bool,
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
            raw: if raw {
                Some((
                    recorder.add_topic(&names.observation, Qos::default())?,
                    recorder.add_topic(&names.reward, Qos::default())?,
                    recorder.add_topic(&names.action, Qos::default())?,
                ))
            } else {
                None
            },
        };
        let (sender, receiver) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("dac-recording".into())
            .spawn(move || record(recorder, topics, receiver, flush_interval))?;
        Ok(Self {
            sender: Some(sender),
            handle: Some(handle),
            raw,
            dir: dir.to_path_buf(),
        })
    }

    /// The bag folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Records a stored transition, the `index`-th of the run (counting from 0 over every start
    /// of a resumed run), which its MCAP sequence carries.
    pub fn transition(&self, transition: &Transition, header: Header, index: u64) -> Result<()> {
        self.send(Item::Transition(
            transition_message(transition, header),
            index,
        ))
    }

    pub fn stats(&self, stats: &LearnerStats) -> Result<()> {
        self.send(Item::Stats(stats.clone()))
    }

    pub fn env_info(&self, info: &EnvInfo) -> Result<()> {
        self.send(Item::EnvInfo(info.clone()))
    }

    pub fn observation(&self, obs: &Observation) -> Result<()> {
        if self.raw {
            self.send(Item::Observation(obs.clone()))
        } else {
            Ok(())
        }
    }

    pub fn reward(&self, reward: &Reward) -> Result<()> {
        if self.raw {
            self.send(Item::Reward(reward.clone()))
        } else {
            Ok(())
        }
    }

    pub fn action(&self, action: &Action) -> Result<()> {
        if self.raw {
            self.send(Item::Action(action.clone()))
        } else {
            Ok(())
        }
    }

    fn send(&self, item: Item) -> Result<()> {
        let sender = self.sender.as_ref().expect("sending before finish");
        sender.send((item, now_ns())).map_err(|_| {
            anyhow!("the recording thread stopped (its error comes when the node stops)")
        })
    }

    /// Records what was sent, finishes the bag, and returns what it holds.
    pub fn finish(mut self) -> Result<BagMetadata> {
        drop(self.sender.take());
        self.handle
            .take()
            .expect("finished once")
            .join()
            .map_err(|_| anyhow!("the recording thread panicked"))?
    }
}

impl Drop for Recording {
    /// Finishes the bag as [`Recording::finish`] does, so that a node that stops by an error
    /// still leaves a finished bag.
    fn drop(&mut self) {
        drop(self.sender.take());
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}

struct BagTopics {
    transitions: Topic<msgs::Transition>,
    stats: Topic<LearnerStats>,
    env_info: Topic<EnvInfo>,
    raw: Option<(Topic<Observation>, Topic<Reward>, Topic<Action>)>,
}

fn record(
    mut recorder: Recorder,
    topics: BagTopics,
    receiver: Receiver<(Item, u64)>,
    flush_interval: Duration,
) -> Result<BagMetadata> {
    // Polled, not waited on: a send never has to wake this thread, which wakes once a
    // BATCH_PERIOD rather than once a message.
    let period = BATCH_PERIOD.min(flush_interval / 4);
    loop {
        match receiver.try_recv() {
            Ok((item, time)) => write(&mut recorder, &topics, item, time)?,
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
    let raw_topics = topics.raw;
    match item {
        Item::Transition(m, index) => recorder.write_indexed(topics.transitions, &m, time, index),
        Item::Stats(m) => recorder.write(topics.stats, &m, time),
        Item::EnvInfo(m) => recorder.write(topics.env_info, &m, time),
        Item::Observation(m) => raw(recorder, raw_topics.map(|t| t.0), &m, time),
        Item::Reward(m) => raw(recorder, raw_topics.map(|t| t.1), &m, time),
        Item::Action(m) => raw(recorder, raw_topics.map(|t| t.2), &m, time),
    }
}
