//! Bags back into the transitions the learner stored, two ways:
//! - from the `transitions` topic (dac_msgs/msg/Transition, recognised by its type under any
//!   namespace): what the learner recorded, in recorded order;
//! - from the raw Observation and Reward topics (`from_topics`, e.g. a `ros2 bag record` of a
//!   sim and a learner, or of a robot stack): the messages of all files, ordered by log time
//!   (receive time; equal times keep file order), go through the learner's own [`Joiner`], so
//!   that a bag yields exactly the transitions the live node would have stored, drops counted by
//!   the same reasons. The shapes come from the bag's EnvInfo, else from the observations.
//!
//! A message that does not decode as its type counts as a `malformed` drop (as the node counts
//! it), never as an error; a recorded transition is checked as the join checks observations.

use super::bag::{self, FileRead};
use super::cdr;
use super::recorder::{RUN_INDEX, SEQUENCE_KEY};
use super::robot_rebuild::{RobotLog, from_robot_topics};
use super::scan::Message;
use super::time::TimeRange;
use crate::protocol::join::{DropCounts, DropReason, Joiner};
use crate::protocol::msgs::{self, RosMessage};
use crate::transition::Transition;
use anyhow::{Result, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

/// The transitions of some bags and what the rebuild made of them.
#[derive(Debug, Clone)]
pub struct Rebuilt {
    pub transitions: Vec<Transition>,
    /// Each transition's index in the run, from the transitions topic of bags that record it
    /// ([`super::recorder::RUN_INDEX`]); None where some bag does not (bags written before it
    /// did, or a rebuild from the raw topics).
    pub run_indices: Option<Vec<u64>>,
    pub summary: RebuildSummary,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RebuildSummary {
    pub transitions: u64,
    /// Episodes whose start (step 0) and end are both in the bag.
    pub episodes: u64,
    /// Their returns (the sum of their stored rewards), per env_id, in order.
    pub episode_returns: BTreeMap<u32, Vec<f64>>,
    pub return_mean: Option<f64>,
    /// The return of the episode that ended last.
    pub return_last: Option<f64>,
    pub drops: DropCounts,
    /// First and last log time (ns since the epoch) of every message read.
    pub time_range: TimeRange,
    pub files: Vec<FileRead>,
}

impl RebuildSummary {
    /// The files that could not be read to their end.
    pub fn truncated_files(&self) -> impl Iterator<Item = &FileRead> {
        self.files.iter().filter(|f| f.truncation.is_some())
    }
}

impl Rebuilt {
    /// The transitions recorded after a checkpoint of `from_checkpoint` transitions (what a
    /// resume stores again): those whose index in the run is past it. Bags that do not record
    /// the index (written before they did) are lined up by count instead, which is right unless
    /// a crash lost the end of a bag the checkpoint had already taken in.
    pub fn after(self, from_checkpoint: u64) -> Vec<Transition> {
        match self.run_indices {
            Some(indices) => self
                .transitions
                .into_iter()
                .zip(indices)
                .filter(|&(_, index)| index >= from_checkpoint)
                .map(|(transition, _)| transition)
                .collect(),
            None => self
                .transitions
                .into_iter()
                .skip(from_checkpoint as usize)
                .collect(),
        }
    }
}

/// Rebuilds the transitions of the bags at `paths` (folders or .mcap files) from the
/// transitions topic, or from the raw topics with `from_topics`.
pub fn rebuild(paths: &[PathBuf], from_topics: bool) -> Result<Rebuilt> {
    let ((transitions, drops, time_range, files), run_indices) = if from_topics {
        (from_raw_topics(paths)?, None)
    } else {
        from_transitions_topic(paths)?
    };
    Ok(Rebuilt {
        summary: summarise(&transitions, drops, time_range, files),
        transitions,
        run_indices,
    })
}

/// Rebuilds the transitions robot mode would have stored from a robot stack's log in the bags
/// at `paths` (its states, rewards, done flags and commands: [`super::robot_rebuild`]).
pub fn rebuild_robot(paths: &[PathBuf], log: &RobotLog) -> Result<Rebuilt> {
    let (transitions, drops, time_range, files) = from_robot_topics(paths, log)?;
    Ok(Rebuilt {
        summary: summarise(&transitions, drops, time_range, files),
        transitions,
        run_indices: None,
    })
}

/// What of a bag becomes transitions.
#[derive(Debug, Clone)]
pub enum Source {
    /// The transitions topic the learner records.
    Transitions,
    /// The raw dac_msgs Observation and Reward topics, joined as the learner joins them.
    RawTopics,
    /// A robot stack's log, paired as robot mode pairs it.
    Robot(Box<RobotLog>),
}

/// Rebuilds the transitions of the bags at `paths` from `source`.
pub fn rebuild_from(paths: &[PathBuf], source: &Source) -> Result<Rebuilt> {
    match source {
        Source::Transitions => rebuild(paths, false),
        Source::RawTopics => rebuild(paths, true),
        Source::Robot(log) => rebuild_robot(paths, log),
    }
}

type Parts = (Vec<Transition>, DropCounts, TimeRange, Vec<FileRead>);

/// Run indices from their low 32 bits (MCAP sequences), in recording order: each is taken as
/// the value with those bits nearest to the one before (indices grow by one a transition, and
/// fall back only where a resumed run records again from its checkpoint).
fn unwrap_run_indices(sequences: &[u32]) -> Vec<u64> {
    let mut previous = 0u64;
    sequences
        .iter()
        .map(|&low| {
            let base = (previous & !u64::from(u32::MAX)) | u64::from(low);
            let index = [
                base.checked_sub(1 << 32),
                Some(base),
                base.checked_add(1 << 32),
            ]
            .into_iter()
            .flatten()
            .min_by_key(|candidate| candidate.abs_diff(previous))
            .unwrap_or(base);
            previous = index;
            index
        })
        .collect()
}

/// The CDR bytes of a message of type M.
fn cdr_payload<'a, M: RosMessage>(message: &Message<'a>) -> Result<&'a [u8]> {
    if message.channel.message_encoding != "cdr" {
        bail!(
            "{} on {} is encoded as '{}', not cdr",
            M::NAME,
            message.channel.topic,
            message.channel.message_encoding
        );
    }
    Ok(message.data)
}

pub(super) fn decode<M: RosMessage + DeserializeOwned>(message: &Message) -> Result<M> {
    cdr::decode(cdr_payload::<M>(message)?)
}

fn from_transitions_topic(paths: &[PathBuf]) -> Result<(Parts, Option<Vec<u64>>)> {
    let mut transitions = Vec::new();
    // Each transition's MCAP sequence, while every one kept has its index in the run there.
    let mut sequences = Some(Vec::new());
    let mut drops = DropCounts::default();
    let mut times = TimeRange::default();
    // (observation, action) sizes, from the first transition.
    let mut shape = None;
    let files = bag::read(paths, |message| {
        times.add(message.log_time);
        if message.channel.schema_name == msgs::TransitionMsg::NAME {
            match cdr_payload::<msgs::TransitionMsg>(&message)
                .and_then(cdr::decode_transition)
                .map(Transition::from)
            {
                Ok(t) => match check(
                    &t,
                    *shape.get_or_insert((t.observation.len(), t.action.len())),
                ) {
                    Ok(()) => {
                        transitions.push(t);
                        let indexed = message
                            .channel
                            .metadata
                            .get(SEQUENCE_KEY)
                            .is_some_and(|v| v == RUN_INDEX);
                        match sequences.as_mut() {
                            Some(sequences) if indexed => sequences.push(message.sequence),
                            _ => sequences = None,
                        }
                    }
                    Err(reason) => drops.count(reason),
                },
                Err(_) => drops.count(DropReason::Malformed),
            }
        }
        Ok(())
    })?;
    let run_indices = sequences.map(|sequences| unwrap_run_indices(&sequences));
    Ok(((transitions, drops, times, files), run_indices))
}

/// Refuses a recorded transition the learner could not have stored.
fn check(
    t: &Transition,
    (observation_size, action_size): (usize, usize),
) -> Result<(), DropReason> {
    if t.observation.len() != observation_size
        || t.next_observation.len() != observation_size
        || t.action.len() != action_size
    {
        return Err(DropReason::WrongSize);
    }
    if !(t
        .observation
        .iter()
        .chain(&t.action)
        .chain(&t.next_observation)
        .all(|v| v.is_finite())
        && t.reward.is_finite())
    {
        return Err(DropReason::NotFinite);
    }
    Ok(())
}

/// A raw step message, in the order it is joined.
enum Step {
    Observation(msgs::Observation),
    Reward(msgs::Reward),
}

fn from_raw_topics(paths: &[PathBuf]) -> Result<Parts> {
    let mut steps: Vec<(u64, Step)> = Vec::new();
    let mut env_info: Option<msgs::EnvInfo> = None;
    let mut undecodable = 0;
    let mut times = TimeRange::default();
    let files = bag::read(paths, |message| {
        times.add(message.log_time);
        let step = match message.channel.schema_name.as_str() {
            msgs::Observation::NAME => decode(&message).map(Step::Observation),
            msgs::Reward::NAME => decode(&message).map(Step::Reward),
            msgs::EnvInfo::NAME => {
                match decode::<msgs::EnvInfo>(&message) {
                    Ok(info) => _ = env_info.get_or_insert(info),
                    Err(_) => undecodable += 1,
                }
                return Ok(());
            }
            _ => return Ok(()),
        };
        match step {
            Ok(step) => steps.push((message.log_time, step)),
            Err(_) => undecodable += 1,
        }
        Ok(())
    })?;
    // Stable: messages received at the same time keep their recorded order.
    steps.sort_by_key(|(log_time, _)| *log_time);
    let (observation_size, action_size) = match &env_info {
        Some(info) => (info.observation_size as usize, info.action_size as usize),
        None => inferred_shapes(&steps),
    };
    let mut joiner = Joiner::new(observation_size, action_size);
    let mut transitions = Vec::new();
    for (_, step) in &steps {
        let joined = match step {
            Step::Observation(o) => joiner.on_observation(o),
            Step::Reward(r) => joiner.on_reward(r),
        };
        transitions.extend(joined.transition());
    }
    let mut drops = joiner.drops;
    drops.malformed += undecodable;
    Ok((transitions, drops, times, files))
}

/// The sizes most observations have (of data, and of applied_action after a step), for a bag
/// without EnvInfo: a few malformed messages cannot make every good one a drop.
fn inferred_shapes(steps: &[(u64, Step)]) -> (usize, usize) {
    let mut data: HashMap<usize, u64> = HashMap::new();
    let mut actions: HashMap<usize, u64> = HashMap::new();
    for (_, step) in steps {
        if let Step::Observation(o) = step {
            *data.entry(o.data.len()).or_default() += 1;
            if o.step > 0 {
                *actions.entry(o.applied_action.len()).or_default() += 1;
            }
        }
    }
    let most_common = |counts: HashMap<usize, u64>| {
        counts
            .into_iter()
            .max_by_key(|&(size, n)| (n, std::cmp::Reverse(size)))
            .map_or(0, |(size, _)| size)
    };
    (most_common(data), most_common(actions))
}

fn summarise(
    transitions: &[Transition],
    drops: DropCounts,
    time_range: TimeRange,
    files: Vec<FileRead>,
) -> RebuildSummary {
    let ended = ended_episodes(transitions);
    let mut episode_returns: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
    for e in &ended {
        episode_returns
            .entry(e.env_id)
            .or_default()
            .push(e.episode_return);
    }
    let return_mean = (!ended.is_empty())
        .then(|| ended.iter().map(|e| e.episode_return).sum::<f64>() / ended.len() as f64);
    RebuildSummary {
        transitions: transitions.len() as u64,
        episodes: ended.len() as u64,
        episode_returns,
        return_mean,
        return_last: ended.last().map(|e| e.episode_return),
        drops,
        time_range,
        files,
    }
}

/// An episode that started and ended in a bag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndedEpisode {
    pub env_id: u32,
    /// Transitions in the bag up to and including its last one.
    pub ended_at: u64,
    pub episode_return: f64,
}

/// Every episode that starts and ends in `transitions`, in the order they end. An episode
/// starts at a step-0 transition (a restarted sim counts its episodes anew).
pub fn ended_episodes(transitions: &[Transition]) -> Vec<EndedEpisode> {
    // Per env: the episode under way, and its return so far if its start was seen.
    let mut running: HashMap<u32, (u64, Option<f64>)> = HashMap::new();
    let mut out = Vec::new();
    for (i, t) in transitions.iter().enumerate() {
        let current = running.entry(t.env_id).or_insert((t.episode, None));
        if t.step == 0 {
            *current = (t.episode, Some(0.0));
        } else if current.0 != t.episode {
            *current = (t.episode, None);
        }
        if let Some(sum) = current.1.as_mut() {
            *sum += t.reward;
        }
        if t.terminated || t.truncated {
            out.extend(current.1.map(|sum| EndedEpisode {
                env_id: t.env_id,
                ended_at: i as u64 + 1,
                episode_return: sum,
            }));
            running.remove(&t.env_id);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(env_id: u32, episode: u64, step: u32, reward: f64, end: bool) -> Transition {
        Transition {
            env_id,
            episode,
            step,
            observation: vec![0.0],
            action: vec![0.0],
            reward,
            next_observation: vec![0.0],
            terminated: end,
            truncated: false,
        }
    }

    #[test]
    fn episodes_count_from_their_start_to_their_end_per_env() {
        let transitions = [
            t(0, 3, 7, 100.0, false), // joined mid-episode: not counted
            t(0, 3, 8, 100.0, true),
            t(0, 4, 0, 1.0, false),
            t(1, 0, 0, 10.0, true),
            t(0, 4, 1, 2.0, true),
            t(0, 5, 0, 1.0, false), // restarted sim: episode 0 again
            t(0, 0, 0, 5.0, true),
        ];
        let ended: Vec<(u32, u64, f64)> = ended_episodes(&transitions)
            .iter()
            .map(|e| (e.env_id, e.ended_at, e.episode_return))
            .collect();
        assert_eq!(ended, vec![(1, 4, 10.0), (0, 5, 3.0), (0, 7, 5.0)]);
        let summary = summarise(
            &transitions,
            DropCounts::default(),
            TimeRange::default(),
            vec![],
        );
        assert_eq!(
            (summary.episodes, summary.return_last, summary.return_mean),
            (3, Some(5.0), Some(6.0))
        );
        assert_eq!(
            summary.episode_returns,
            BTreeMap::from([(0, vec![3.0, 5.0]), (1, vec![10.0])])
        );
    }

    #[test]
    fn recorded_transitions_are_checked_like_observations() {
        let shape = (1, 1);
        assert_eq!(check(&t(0, 0, 0, 1.0, false), shape), Ok(()));
        let mut wide = t(0, 0, 0, 1.0, false);
        wide.next_observation.push(0.0);
        assert_eq!(check(&wide, shape), Err(DropReason::WrongSize));
        assert_eq!(
            check(&t(0, 0, 0, f64::NAN, false), shape),
            Err(DropReason::NotFinite)
        );
    }
}
