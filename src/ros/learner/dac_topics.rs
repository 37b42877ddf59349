//! `dac learner` on the dac_msgs step protocol. It joins Observation and Reward messages into
//! transitions ([`crate::protocol::join`]) and answers observations with actions; training runs on a
//! thread of its own ([`super::updates`]), the same [`Learner`] `dac train` runs.
//!
//! Lockstep: an observation is answered once the transition that led to it is stored and its
//! scheduled updates are done, so a run equals `dac train`. Real time: every observation is
//! answered at once with the newest policy; rewards join when they come. Evaluation
//! (`--eval CHECKPOINT`): deterministic actions, no warm-up, nothing stored, no updates.
//! Whatever cannot be joined is dropped and counted. LearnerStats go out once a second.

use super::agent::{Agent, Counters, StatsTicker};
use super::options::{LearnerOptions, LearnerSummary, Pacing};
use super::sink::{Sink, both};
use crate::protocol::arrival::{ArrivalOrder, Arrived};
use crate::protocol::env_map::{EnvMap, MAX_ENVS};
use crate::protocol::join::{DropReason, Joined, Joiner};
use crate::protocol::msgs::{Action, EnvInfo, Header, LearnerStats, Observation, Reward};
use crate::ros::args::{Param, RosArgs};
use crate::ros::node::{RosNode, flush, latched, publish, reliable};
use crate::ros::qos_events::IncompatibleQos;
use crate::ros::reader_events::{IDLE_WAKE, ReaderEvents};
use crate::transition::Transition;
use anyhow::Result;
use ros2_client::{Publisher, ROSTime, Subscription};
use serde::de::DeserializeOwned;
use std::cell::Cell;

/// Deep enough that several sims bursting at once lose nothing (an unkeyed topic's keep-last
/// history is shared by all of its writers).
const SUBSCRIPTION_DEPTH: usize = 1000;

struct State {
    /// The policy acting and learning, the bag and the live transitions.
    sink: Sink,
    joiner: Joiner,
    summary: LearnerSummary,
    /// Observations still to answer, in arrival order (lockstep): each env's newest, of at
    /// most MAX_ENVS envs.
    pending: Vec<Observation>,
    /// The running return of each env's episode.
    returns: EnvMap<f64>,
    /// The last action sent to each env, sent again when a sim re-publishes its observation.
    last_action: EnvMap<Action>,
    pacing: Pacing,
}

pub fn run(options: &LearnerOptions, args: RosArgs) -> Result<LearnerSummary> {
    let mut node = RosNode::open("dac_learner", args, &options.declared()?)?;
    let mut topics = Topics {
        observations: node.subscription(
            "observation",
            "dac_msgs/Observation",
            reliable(SUBSCRIPTION_DEPTH),
        )?,
        rewards: node.subscription("reward", "dac_msgs/Reward", reliable(SUBSCRIPTION_DEPTH))?,
        env_info: node.subscription("env_info", "dac_msgs/EnvInfo", latched())?,
        actions: node.publisher("action", "dac_msgs/Action", reliable(10))?,
        stats: node.publisher("stats", "dac_msgs/LearnerStats", reliable(10))?,
    };
    // The loop waits on its readers rather than polling them.
    let mut events = ReaderEvents::new()?;
    events.watch(&mut topics.observations)?;
    events.watch(&mut topics.rewards)?;
    events.watch(&mut topics.env_info)?;
    let mut incompatible_qos = IncompatibleQos::default();
    let Some(Shapes {
        sizes: (observation_size, action_size),
        adopted,
        first_info,
        refused,
    }) = shapes(options, &topics, &node, &mut events, &mut incompatible_qos)?
    else {
        return Ok(LearnerSummary::default());
    };
    let options = adopted.as_ref().unwrap_or(options);
    let plan = options.learning_plan(options.node.pacing() == Pacing::Lockstep, true, &node)?;
    let (agent, started) = Agent::start(
        &options.config,
        observation_size,
        action_size,
        options.eval().as_deref(),
        &plan,
    )?;
    if let Some(line) = started.describe() {
        node.info(&line);
    }
    let sink = Sink::open(agent, options, &mut node)?;
    if let (Some(recording), Some(info)) = (&sink.recording, &first_info) {
        recording.env_info(info);
    }
    let mut state = State {
        sink,
        joiner: Joiner::new(observation_size, action_size),
        summary: LearnerSummary::default(),
        pending: Vec::new(),
        returns: EnvMap::default(),
        last_action: EnvMap::default(),
        pacing: options.node.pacing(),
    };
    state.summary.started = started;
    // EnvInfos refused while waiting for a good one are malformed messages like any other.
    state.joiner.drops.malformed += refused;
    let mut ticker = StatsTicker::new(options.steps, options.progress);
    let done = |s: &State| {
        options.steps.is_some_and(|n| s.sink.stored() >= n)
            || options.episodes.is_some_and(|n| s.summary.episodes >= n)
    };
    let mut serve = || -> Result<()> {
        while !done(&state) && !crate::ros::shutdown::requested() {
            let got = drain_in_arrival_order(&topics, &mut state, &done)?;
            state.answer(&topics.actions, &node)?;
            state.follow_env_info(&topics.env_info, &node)?;
            topics.warn_incompatible_qos(&node, &mut incompatible_qos);
            state
                .sink
                .agent
                .set_paused(node.parameter("pause_learning") == Some(Param::Bool(true)));
            ticker.tick(
                &node,
                &topics.stats,
                state.counters(),
                &state.sink.agent,
                state.sink.recording.as_ref(),
            )?;
            if !got {
                events.wait(IDLE_WAKE)?;
            }
        }
        // The sim waits on the last observation: answer what can be answered before leaving.
        state.answer(&topics.actions, &node)
    };
    let served = serve();
    flush(&node, "action", &topics.actions);
    if let Err(e) = &served {
        node.error(&format!("stopping: {e:#}"));
    }
    // Whatever ended the loop, the checkpoint and the bag are written.
    let State {
        sink,
        joiner,
        mut summary,
        ..
    } = state;
    summary.drops = joiner.drops;
    both(served, sink.finish(&mut summary))?;
    Ok(summary)
}

/// The dac_msgs topics of the learner (but the live transitions, which are optional).
struct Topics {
    observations: Subscription<Observation>,
    rewards: Subscription<Reward>,
    env_info: Subscription<EnvInfo>,
    actions: Publisher<Action>,
    stats: Publisher<LearnerStats>,
}

impl Topics {
    /// Warns of each peer endpoint DDS refused to match with one of ours for its QoS.
    fn warn_incompatible_qos(&self, node: &RosNode, log: &mut IncompatibleQos) {
        log.when_due(|log| {
            log.subscription(node, "observation", &self.observations);
            log.subscription(node, "reward", &self.rewards);
            log.subscription(node, "env_info", &self.env_info);
            log.publisher(node, "action", &self.actions);
            log.publisher(node, "stats", &self.stats);
        });
    }
}

/// What sizes the learner: the config task's shapes, or the first good EnvInfo's.
struct Shapes {
    /// (observation size, action size).
    sizes: (usize, usize),
    /// The settings for EnvInfo's task, when it names one.
    adopted: Option<LearnerOptions>,
    first_info: Option<EnvInfo>,
    /// EnvInfos refused before it: undecodable, or sizes past the limits.
    refused: u64,
}

/// The most observation and action values an EnvInfo may announce: the replay buffer is
/// allocated for them, so a malformed message must not size it.
pub const MAX_OBSERVATION_SIZE: usize = 4096;
pub const MAX_ACTION_SIZE: usize = 256;

/// An EnvInfo's (observation size, action size), when both are within 1 and their limits.
fn env_info_sizes(info: &EnvInfo) -> Result<(usize, usize)> {
    let sizes = (info.observation_size as usize, info.action_size as usize);
    let within = |size: usize, max: usize| (1..=max).contains(&size);
    anyhow::ensure!(
        within(sizes.0, MAX_OBSERVATION_SIZE) && within(sizes.1, MAX_ACTION_SIZE),
        "{} observation and {} action values: this learner takes 1-{MAX_OBSERVATION_SIZE} and 1-{MAX_ACTION_SIZE}",
        sizes.0,
        sizes.1
    );
    Ok(sizes)
}

/// The config task's shapes, or the first good EnvInfo's with the settings for its task
/// (declared anew) when that is a task id; None when stopped before one came. EnvInfos that do
/// not decode or announce sizes past the limits are refused, logged, and waited past.
fn shapes(
    options: &LearnerOptions,
    topics: &Topics,
    node: &RosNode,
    events: &mut ReaderEvents,
    incompatible_qos: &mut IncompatibleQos,
) -> Result<Option<Shapes>> {
    if !options.shapes_from_env_info {
        let train = &options.config.train;
        let spec = train.env_task()?.make(train.seed)?.spec().clone();
        return Ok(Some(Shapes {
            sizes: (spec.observation_size, spec.action_size),
            adopted: None,
            first_info: None,
            refused: 0,
        }));
    }
    let mut refused = 0;
    while !crate::ros::shutdown::requested() {
        // A volatile EnvInfo publisher never matches this transient-local subscription.
        topics.warn_incompatible_qos(node, incompatible_qos);
        match topics
            .env_info
            .take()
            .map(|got| got.map(|(info, _)| (env_info_sizes(&info), info)))
        {
            Ok(Some((Err(e), info))) => {
                node.warn(&format!(
                    "EnvInfo from sim {} ({}) refused: {e:#}",
                    info.env_id, info.task
                ));
                refused += 1;
            }
            Ok(Some((Ok(sizes), info))) => {
                let adopted = match options.with_task(&info.task) {
                    Ok(adopted) => {
                        node.redeclare(&adopted.declared()?);
                        Some(adopted)
                    }
                    Err(e) => {
                        node.warn(&format!("EnvInfo's task '{}' has no defaults here ({e:#}); keeping the configured ones", info.task));
                        None
                    }
                };
                return Ok(Some(Shapes {
                    sizes,
                    adopted,
                    first_info: Some(info),
                    refused,
                }));
            }
            Ok(None) => events.wait(IDLE_WAKE)?,
            Err(e) => {
                node.warn(&format!("an EnvInfo that does not decode refused: {e:?}"));
                refused += 1;
            }
        }
    }
    Ok(None)
}

/// Hands the waiting observations and rewards to the join one by one, in the order they
/// arrived ([`ArrivalOrder`]: a backlog must not be taken one topic first), until none is left
/// or `done` (so that the limits are exact with several sims); whether any came. One that does
/// not decode is counted as malformed.
fn drain_in_arrival_order(
    topics: &Topics,
    state: &mut State,
    done: &impl Fn(&State) -> bool,
) -> Result<bool> {
    let mut order = ArrivalOrder::default();
    let undecodable = Cell::new(0);
    let mut any = false;
    while !done(state) {
        let next = order.next(
            || next_message(&topics.observations, &undecodable),
            || next_message(&topics.rewards, &undecodable),
        );
        match next {
            None => break,
            Some(Arrived::First(observation)) => {
                state.on_observation(observation, &topics.actions)?
            }
            Some(Arrived::Second(reward)) => state.on_reward(&reward)?,
        }
        any = true;
    }
    state.joiner.drops.malformed += undecodable.get();
    Ok(any || undecodable.get() > 0)
}

/// The next message waiting and when it arrived; those that do not decode are skipped and
/// counted in `undecodable`.
fn next_message<M: DeserializeOwned + 'static>(
    subscription: &Subscription<M>,
    undecodable: &Cell<u64>,
) -> Option<(M, Option<ROSTime>)> {
    loop {
        match subscription.take() {
            Ok(Some((message, info))) => return Some((message, info.received_timestamp())),
            Ok(None) => return None,
            Err(_) => undecodable.set(undecodable.get() + 1),
        }
    }
}

impl State {
    fn on_observation(&mut self, obs: Observation, actions: &Publisher<Action>) -> Result<()> {
        if let Some(recording) = &self.sink.recording {
            recording.observation(&obs);
        }
        let dropped = match self.joiner.on_observation(&obs) {
            Joined::Transition(transition) => {
                self.store(transition, &obs.header)?;
                None
            }
            Joined::Taken => None,
            Joined::Dropped(reason) => Some(reason),
        };
        let ends = obs.terminated || obs.truncated;
        match dropped {
            // Taken (a gap before it is counted, but the observation itself is good).
            None | Some(DropReason::Lost) if !ends => self.wait_for_answer(obs),
            // The sim did not get our answer and asks again: the same answer.
            Some(DropReason::Duplicate) => {
                if let Some(action) = self
                    .last_action
                    .get(obs.env_id)
                    .filter(|a| (a.episode, a.step) == (obs.episode, obs.step))
                {
                    publish(actions, action.clone())?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Queues `obs` to be answered, in place of an older one of its env (which its sim no
    /// longer waits on); past MAX_ENVS envs waiting, the oldest is given up (its sim asks again).
    fn wait_for_answer(&mut self, obs: Observation) {
        self.pending.retain(|o| o.env_id != obs.env_id);
        if self.pending.len() >= MAX_ENVS {
            self.pending.remove(0);
        }
        self.pending.push(obs);
    }

    fn on_reward(&mut self, reward: &Reward) -> Result<()> {
        if let Some(recording) = &self.sink.recording {
            recording.reward(reward);
        }
        if let Some(transition) = self.joiner.on_reward(reward).transition() {
            self.store(transition, &reward.header)?;
        }
        Ok(())
    }

    /// Records every EnvInfo (a sim's shapes, for the bag's readers); warns of one whose shapes
    /// are not this learner's (its messages will be dropped as wrong-sized).
    fn follow_env_info(&mut self, env_info: &Subscription<EnvInfo>, node: &RosNode) -> Result<()> {
        loop {
            let info = match env_info.take() {
                Ok(Some((info, _))) => info,
                Ok(None) => return Ok(()),
                Err(_) => {
                    self.joiner.drops.count(DropReason::Malformed);
                    continue;
                }
            };
            if (info.observation_size as usize, info.action_size as usize) != self.joiner.sizes() {
                node.warn(&format!(
                    "sim {} ({}) has {} observation and {} action values, this learner {:?}",
                    info.env_id,
                    info.task,
                    info.observation_size,
                    info.action_size,
                    self.joiner.sizes()
                ));
            }
            if let Some(recording) = &self.sink.recording {
                recording.env_info(&info);
            }
        }
    }

    /// Stores a transition: to training, the bag and (on request) the transitions topic,
    /// stamped with the step's time (`header` of the message that completed it). One the
    /// learner cannot take (its reward overflows once scaled) is dropped as not finite.
    fn store(&mut self, transition: Transition, header: &Header) -> Result<()> {
        let (env_id, reward) = (transition.env_id, transition.reward);
        let ends = transition.terminated || transition.truncated;
        if !self
            .sink
            .store(transition, header.clone(), &mut self.joiner.drops)?
        {
            return Ok(());
        }
        let (episode_return, _) = self.returns.touch(env_id, f64::default);
        *episode_return += reward;
        if ends {
            self.summary.last_episode_return = Some(std::mem::take(episode_return));
            self.summary.episodes += 1;
        }
        Ok(())
    }

    /// Answers the pending observations that can be: all of them in real time; in lockstep
    /// those whose transition is stored and trained on (or that start an episode).
    fn answer(&mut self, actions: &Publisher<Action>, node: &RosNode) -> Result<()> {
        // A sim can see our action writer before the writer sees the sim's reader (each side
        // discovers on its own); an answer written then would reach no one.
        if self.pending.is_empty() || actions.get_subscription_count(&node.node) == 0 {
            return Ok(());
        }
        let (ready, waiting): (Vec<Observation>, Vec<Observation>) = match self.pacing {
            Pacing::Realtime => (std::mem::take(&mut self.pending), Vec::new()),
            Pacing::Lockstep => std::mem::take(&mut self.pending)
                .into_iter()
                .partition(|o| !self.joiner.awaits_reward(o.env_id, o.episode, o.step)),
        };
        self.pending = waiting;
        if ready.is_empty() {
            return Ok(());
        }
        self.sink.agent.catch_up()?;
        for obs in ready {
            let Some(data) = self.sink.agent.act(&obs.data, self.summary.actions)? else {
                node.warn(&format!(
                    "the policy gave an action that is not finite for env {} step {}: not sent",
                    obs.env_id, obs.step
                ));
                continue;
            };
            self.summary.actions += 1;
            let action = Action {
                header: node.header(),
                env_id: obs.env_id,
                episode: obs.episode,
                step: obs.step,
                data,
            };
            publish(actions, action.clone())?;
            if let Some(recording) = &self.sink.recording {
                recording.action(&action);
            }
            self.last_action.insert(obs.env_id, action);
        }
        Ok(())
    }

    fn counters(&self) -> Counters<'_> {
        Counters {
            env_steps: self.sink.stored(),
            episodes: self.summary.episodes,
            last_episode_return: self.summary.last_episode_return,
            drops: &self.joiner.drops,
            command_latency: None,
        }
    }
}
