//! `dac sim`: a ROS 2 node that steps a task for the learner. It publishes EnvInfo (latched),
//! then Observation(e, 0); each step publishes Observation(e, t+1) and Reward(e, t+1), stamped
//! with sim time (also published on /clock by the sim that owns the clock); either flag resets
//! and starts the next episode by itself.
//!
//! Lockstep (rate 0): each step waits for Action(e, t); a timeout re-publishes the observation
//! a few times (counted), then ends the episode as truncated. Real time (rate > 0): the sim steps
//! at the rate with the latest action it holds for the episode; it waits for an episode's first
//! action, and cuts the episode when no action came for the timeout. It never steps with an
//! action it invented. Either way it measures how long each observation took to be answered.

use super::args::{Param, RosArgs, declared};
use super::latency::{Latencies, Latency};
use super::node::{RosNode, clock_qos, flush, latched, publish, reliable, stamped};
use super::qos_events::IncompatibleQos;
use super::reader_events::ReaderEvents;
use crate::env::{self, Env, EnvSpec};
use crate::protocol::msgs::{Action, Clock, EnvInfo, Observation, Reward, Time};
use anyhow::{Context as _, Result};
use ros2_client::{Publisher, Subscription};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The longest a real-time wait lasts (see `run_realtime_episode`).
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
    /// Publish /clock (default: only env_id 0 does).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub publish_clock: Option<bool>,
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
            publish_clock: None,
        }
    }
}

impl Settings {
    /// Settings from the node's parameters; unknown names and wrong types are errors.
    pub fn from_parameters(params: &[(String, Param)]) -> Result<Self> {
        let mut settings: Settings = super::args::to_table(params)
            .try_into()
            .context("dac sim parameters")?;
        settings.publish_clock.get_or_insert(settings.env_id == 0);
        anyhow::ensure!(
            settings.rate >= 0.0 && settings.rate.is_finite(),
            "rate must be 0 (lockstep) or a positive number of steps per second"
        );
        anyhow::ensure!(
            settings.action_timeout > 0.0,
            "action_timeout must be positive seconds"
        );
        Ok(settings)
    }
}

pub struct Options {
    pub settings: Settings,
    /// Stop after this many episodes (None: no limit).
    pub episodes: Option<u64>,
    /// Stop after this many env steps, mid-episode if so (None: no limit).
    pub steps: Option<u64>,
}

#[derive(Debug, Default, Clone, Serialize)]
pub struct Summary {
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

struct Sim {
    env: Box<dyn Env>,
    spec: EnvSpec,
    settings: Settings,
    observation: Publisher<Observation>,
    reward: Publisher<Reward>,
    action: Subscription<Action>,
    clock: Option<Publisher<Clock>>,
    /// Sim time since the node started, over every episode.
    sim_time: Duration,
    summary: Summary,
    /// When the observation awaiting its first answer was published.
    awaiting: Option<(u64, u32, Instant)>,
    latencies: Latencies,
    /// Wakes the sim when an action arrives.
    events: ReaderEvents,
}

pub fn run(options: &Options, args: RosArgs) -> Result<Summary> {
    let settings = options.settings.clone();
    let env = env::Task::resolve(
        &settings.task,
        settings.task_file.as_deref(),
        settings.model.as_deref(),
    )?
    .make(settings.seed)?;
    let spec = env.spec().clone();
    let mut node = RosNode::open(&node_name(settings.env_id), args, &declared(&settings)?)?;
    let info_pub: Publisher<EnvInfo> = node.publisher("env_info", "dac_msgs/EnvInfo", latched())?;
    let mut sim = Sim {
        observation: node.publisher("observation", "dac_msgs/Observation", reliable(10))?,
        reward: node.publisher("reward", "dac_msgs/Reward", reliable(10))?,
        // The action topic is shared by every sim and keep-last is per topic: deep enough that
        // a sim held up for a while does not lose its action under the others'.
        action: node.subscription("action", "dac_msgs/Action", reliable(1000))?,
        clock: if settings.publish_clock == Some(true) {
            Some(node.publisher("/clock", "rosgraph_msgs/Clock", clock_qos())?)
        } else {
            None
        },
        env,
        spec: spec.clone(),
        settings,
        sim_time: Duration::ZERO,
        summary: Summary {
            task: spec.task.clone(),
            ..Summary::default()
        },
        awaiting: None,
        latencies: Latencies::default(),
        events: ReaderEvents::new()?,
    };
    sim.events.watch(&mut sim.action)?;
    // SIGTERM from here on is a request to stop, also while waiting for a learner (else it
    // killed the process, and peers kept the sim's endpoints until its lease ran out).
    super::shutdown::install();
    // Wait for the learner's endpoints, so that neither the first observation nor its reward is
    // published into the void (saying why, where a peer's QoS keeps it from matching).
    let mut incompatible_qos = IncompatibleQos::default();
    while (sim.action.get_publisher_count(&node.node) == 0
        || sim.observation.get_subscription_count(&node.node) == 0
        || sim.reward.get_subscription_count(&node.node) == 0)
        && !super::shutdown::requested()
    {
        sim.warn_incompatible_qos(&node, &mut incompatible_qos);
        std::thread::sleep(Duration::from_millis(20));
    }
    let info = EnvInfo {
        header: stamped(sim.time()),
        task: spec.task.clone(),
        env_id: sim.settings.env_id,
        observation_size: spec.observation_size as u32,
        action_size: spec.action_size as u32,
        action_low: spec.action_low.iter().map(|&v| f64::from(v)).collect(),
        action_high: spec.action_high.iter().map(|&v| f64::from(v)).collect(),
        control_period: spec.control_period,
        max_episode_steps: spec.episode_step_limit,
    };
    publish(&info_pub, info)?;
    node.info(&format!(
        "stepping {} as env {} ({})",
        spec.task,
        sim.settings.env_id,
        if sim.settings.rate > 0.0 {
            format!("{} Hz", sim.settings.rate)
        } else {
            "lockstep".into()
        }
    ));

    let more = |s: &Summary| {
        options.episodes.is_none_or(|n| s.episodes < n)
            && options.steps.is_none_or(|n| s.steps < n)
            && !super::shutdown::requested()
    };
    while more(&sim.summary) {
        sim.warn_incompatible_qos(&node, &mut incompatible_qos);
        let episode = sim.summary.episodes;
        let finished = if sim.settings.rate > 0.0 {
            sim.run_realtime_episode(episode, options.steps)?
        } else {
            sim.run_lockstep_episode(episode, options.steps)?
        };
        if finished {
            sim.summary.episodes += 1;
        }
    }
    // The learner still needs the last observation and its reward.
    flush(&node, "observation", &sim.observation);
    flush(&node, "reward", &sim.reward);
    sim.summary.latency = sim.latencies.summary();
    Ok(sim.summary)
}

impl Sim {
    /// Warns of each peer endpoint DDS refused to match with one of ours for its QoS.
    fn warn_incompatible_qos(&self, node: &RosNode, log: &mut IncompatibleQos) {
        log.when_due(|log| {
            log.subscription(node, "action", &self.action);
            log.publisher(node, "observation", &self.observation);
            log.publisher(node, "reward", &self.reward);
        });
    }

    fn time(&self) -> Time {
        Time {
            sec: self.sim_time.as_secs() as i32,
            nanosec: self.sim_time.subsec_nanos(),
        }
    }

    fn publish_observation(&mut self, obs: &Observation) -> Result<()> {
        publish(&self.observation, obs.clone())?;
        if !(obs.terminated || obs.truncated) {
            self.awaiting = Some((obs.episode, obs.step, Instant::now()));
        }
        Ok(())
    }

    /// Resets the env and publishes Observation(episode, 0).
    fn reset(&mut self, episode: u64) -> Result<Observation> {
        let obs = Observation {
            header: stamped(self.time()),
            env_id: self.settings.env_id,
            episode,
            step: 0,
            data: to_f32(&self.env.reset(None)),
            ..Observation::default()
        };
        self.publish_observation(&obs)?;
        Ok(obs)
    }

    /// Applies `action` to reach the step after `current`; publishes /clock, the observation
    /// and its reward.
    fn step(&mut self, current: &Observation, action: Vec<f32>) -> Result<Observation> {
        let step = self.env.step(&self.spec.native_action(&action))?;
        self.summary.steps += 1;
        self.sim_time += Duration::from_secs_f64(self.spec.control_period);
        if let Some(clock) = &self.clock {
            publish(clock, Clock { clock: self.time() })?;
        }
        let next = Observation {
            header: stamped(self.time()),
            env_id: self.settings.env_id,
            episode: current.episode,
            step: current.step + 1,
            data: to_f32(&step.observation),
            applied_action: action,
            terminated: step.terminated,
            truncated: step.truncated,
        };
        self.publish_observation(&next)?;
        publish(
            &self.reward,
            Reward {
                header: next.header.clone(),
                env_id: next.env_id,
                episode: next.episode,
                step: next.step,
                reward: step.reward,
            },
        )?;
        Ok(next)
    }

    /// The next valid action for this env's `episode` at a step no later than `step`, if one
    /// is waiting; others are counted as ignored.
    fn take_action(&mut self, episode: u64, step: u32) -> Option<Action> {
        loop {
            match self.action.take() {
                Ok(Some((action, _))) => {
                    let valid = action.env_id == self.settings.env_id
                        && action.episode == episode
                        && action.step <= step
                        && action.data.len() == self.spec.action_size
                        && action.data.iter().all(|v| v.is_finite());
                    if !valid {
                        self.summary.ignored_actions += 1;
                        continue;
                    }
                    if let Some((e, t, sent)) = self.awaiting
                        && (e, t) == (action.episode, action.step)
                    {
                        self.latencies.record(sent.elapsed());
                        self.awaiting = None;
                    }
                    return Some(action);
                }
                Ok(None) => return None,
                Err(e) => {
                    eprintln!("dac sim: unreadable action: {e:?}");
                    self.summary.ignored_actions += 1;
                }
            }
        }
    }

    /// One lockstep episode; false when it stopped at the step limit before its end.
    fn run_lockstep_episode(&mut self, episode: u64, max_steps: Option<u64>) -> Result<bool> {
        let mut pending = self.reset(episode)?;
        loop {
            let Some(action) = self.wait_for_action(&pending)? else {
                if super::shutdown::requested() {
                    return Ok(false);
                }
                // No answer: cut the episode and start the next one.
                self.summary.timeouts += 1;
                return Ok(true);
            };
            let next = self.step(&pending, action)?;
            if next.terminated || next.truncated {
                return Ok(true);
            }
            if super::shutdown::requested() {
                return Ok(false);
            }
            if max_steps.is_some_and(|n| self.summary.steps >= n) {
                // The answer proves the learner has the last observation and its reward (it
                // answers once the step is stored): then they need not outlive this process.
                self.wait_for_answer(&next)?;
                return Ok(false);
            }
            pending = next;
        }
    }

    /// The action answering `pending`, re-publishing it on timeouts; None when the retries ran
    /// out or the node is stopping.
    fn wait_for_action(&mut self, pending: &Observation) -> Result<Option<Vec<f32>>> {
        let timeout = Duration::from_secs_f64(self.settings.action_timeout);
        for attempt in 0..=self.settings.retries {
            if super::shutdown::requested() {
                break;
            }
            if attempt > 0 {
                self.summary.republished += 1;
                publish(&self.observation, pending.clone())?;
            }
            let deadline = Instant::now() + timeout;
            while Instant::now() < deadline && !super::shutdown::requested() {
                match self.take_action(pending.episode, pending.step) {
                    Some(action) if action.step == pending.step => return Ok(Some(action.data)),
                    // An answer to an earlier step, late: not this step's.
                    Some(_) => self.summary.ignored_actions += 1,
                    None => self.events.wait_until(deadline)?,
                }
            }
        }
        Ok(None)
    }

    /// Waits (up to the action timeout) for the answer to `last`, without stepping.
    fn wait_for_answer(&mut self, last: &Observation) -> Result<()> {
        let deadline = Instant::now() + Duration::from_secs_f64(self.settings.action_timeout);
        while Instant::now() < deadline && !super::shutdown::requested() {
            match self.take_action(last.episode, last.step) {
                Some(action) if action.step == last.step => return Ok(()),
                Some(_) => {}
                None => self.events.wait_until(deadline)?,
            }
        }
        Ok(())
    }

    /// One real-time episode: a step every period with the newest action held; false when it
    /// stopped at the step limit before its end.
    fn run_realtime_episode(&mut self, episode: u64, max_steps: Option<u64>) -> Result<bool> {
        let period = Duration::from_secs_f64(1.0 / self.settings.rate);
        let timeout = Duration::from_secs_f64(self.settings.action_timeout);
        let mut current = self.reset(episode)?;
        let (mut held, mut held_step, mut last_action_at) = (None::<Vec<f32>>, 0, Instant::now());
        let mut next_tick = Instant::now() + period;
        loop {
            // Take actions until the tick.
            loop {
                while let Some(action) = self.take_action(episode, current.step) {
                    (held, held_step, last_action_at) =
                        (Some(action.data), action.step, Instant::now());
                }
                let now = Instant::now();
                if now >= next_tick || super::shutdown::requested() {
                    break;
                }
                // Woken by an action (taken at once, for its latency) or at the tick, and at
                // least every TICK_WAKE: on a VM a vCPU left idle for most of a period wakes
                // late for its tick (measured at 1 kHz: p99 2.0-2.6 ms and 3x the overruns
                // with waits to the tick, 1.0-1.3 ms capped).
                self.events.wait((next_tick - now).min(TICK_WAKE))?;
            }
            if super::shutdown::requested() {
                return Ok(false);
            }
            if last_action_at.elapsed() > timeout {
                self.summary.timeouts += 1;
                return Ok(true);
            }
            next_tick += period;
            if Instant::now() > next_tick {
                self.summary.overruns += 1;
                next_tick = Instant::now() + period;
            }
            // Before the episode's first action there is nothing to step with.
            let Some(action) = held.clone() else { continue };
            if held_step < current.step {
                self.summary.held_actions += 1;
            }
            current = self.step(&current, action)?;
            if current.terminated || current.truncated {
                return Ok(true);
            }
            if max_steps.is_some_and(|n| self.summary.steps >= n) {
                return Ok(false);
            }
        }
    }
}

fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&x| x as f32).collect()
}
