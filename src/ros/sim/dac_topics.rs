//! `dac sim` with dac_msgs: it publishes EnvInfo (latched), then Observation(e, 0); each step
//! publishes Observation(e, t+1) and Reward(e, t+1), stamped with sim time (also published on
//! /clock by the sim that owns the clock); either flag resets and starts the next episode by
//! itself.
//!
//! Lockstep (rate 0): each step waits for Action(e, t); a timeout re-publishes the observation
//! a few times (counted), then ends the episode as truncated. Real time (rate > 0): the sim steps
//! at the rate with the latest action it holds for the episode; it waits for an episode's first
//! action, and cuts the episode when no action came for the timeout. It never steps with an
//! action it invented. Either way it measures how long each observation took to be answered.

use super::reports::Reports;
use super::{Settings, SimClock, SimOptions, SimSummary, TICK_WAKE, node_name, to_f32};
use crate::env::{Env, EnvSpec};
use crate::protocol::msgs::{Action, EnvInfo, Observation, Reward};
use crate::ros::args::{RosArgs, declared};
use crate::ros::latency::Latencies;
use crate::ros::node::{RosNode, flush, latched, publish, reliable, stamped};
use crate::ros::qos_events::IncompatibleQos;
use crate::ros::reader_events::ReaderEvents;
use crate::ros::shutdown;
use anyhow::{Context, Result};
use ros2_client::{Publisher, Subscription};
use std::time::{Duration, Instant};

struct Sim {
    node: RosNode,
    env: Box<dyn Env>,
    spec: EnvSpec,
    settings: Settings,
    observation: Publisher<Observation>,
    reward: Publisher<Reward>,
    action: Subscription<Action>,
    clock: SimClock,
    summary: SimSummary,
    /// When the observation awaiting its first answer was published.
    awaiting: Option<(u64, u32, Instant)>,
    latencies: Latencies,
    reports: Reports,
    /// Wakes the sim when an action arrives.
    events: ReaderEvents,
}

pub(super) fn run(options: &SimOptions, env: Box<dyn Env>, args: RosArgs) -> Result<SimSummary> {
    let settings = options.settings.clone();
    let spec = env.spec().clone();
    let mut node = RosNode::open(&node_name(settings.env_id), args, &declared(&settings)?)?;
    let info_pub: Publisher<EnvInfo> = node.publisher("env_info", "dac_msgs/EnvInfo", latched())?;
    let mut sim = Sim {
        observation: node.publisher("observation", "dac_msgs/Observation", reliable(10))?,
        reward: node.publisher("reward", "dac_msgs/Reward", reliable(10))?,
        // The action topic is shared by every sim and keep-last is per topic: deep enough that
        // a sim held up for a while does not lose its action under the others'.
        action: node.subscription("action", "dac_msgs/Action", reliable(1000))?,
        clock: SimClock::new(&mut node, &settings)?,
        env,
        spec: spec.clone(),
        settings,
        summary: SimSummary {
            task: spec.task.clone(),
            ..SimSummary::default()
        },
        awaiting: None,
        latencies: Latencies::default(),
        reports: Reports::new(options.settings.report_period, options.json),
        events: ReaderEvents::new()?,
        node,
    };
    sim.events.watch(&mut sim.action)?;
    // Wait for the learner's endpoints, so that neither the first observation nor its reward is
    // published into the void (saying why, where a peer's QoS keeps it from matching).
    let mut incompatible_qos = IncompatibleQos::default();
    while (sim.action.get_publisher_count(&sim.node.node) == 0
        || sim.observation.get_subscription_count(&sim.node.node) == 0
        || sim.reward.get_subscription_count(&sim.node.node) == 0)
        && !shutdown::requested()
    {
        sim.warn_incompatible_qos(&mut incompatible_qos);
        std::thread::sleep(Duration::from_millis(20));
    }
    if shutdown::requested() {
        // Stopped before a learner was found: nothing was stepped, nothing to announce.
        return Ok(sim.summary);
    }
    let info = EnvInfo {
        header: stamped(sim.clock.now()),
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
    sim.node.info(&format!(
        "stepping {} as env {} ({})",
        spec.task,
        sim.settings.env_id,
        if sim.settings.rate > 0.0 {
            format!("{} Hz", sim.settings.rate)
        } else {
            "lockstep".into()
        }
    ));

    let more = |s: &SimSummary| {
        options.episodes.is_none_or(|n| s.episodes < n)
            && options.steps.is_none_or(|n| s.steps < n)
            && !shutdown::requested()
    };
    while more(&sim.summary) {
        sim.warn_incompatible_qos(&mut incompatible_qos);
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
    flush(&sim.node, "observation", &sim.observation);
    flush(&sim.node, "reward", &sim.reward);
    sim.summary.latency = sim.latencies.summary();
    Ok(sim.summary)
}

impl Sim {
    /// Warns of each peer endpoint DDS refused to match with one of ours for its QoS.
    fn warn_incompatible_qos(&self, log: &mut IncompatibleQos) {
        let node = &self.node;
        log.when_due(|log| {
            log.subscription(node, "action", &self.action);
            log.publisher(node, "observation", &self.observation);
            log.publisher(node, "reward", &self.reward);
        });
    }

    fn publish_observation(&mut self, obs: &Observation) -> Result<()> {
        publish(&self.observation, obs.clone()).context("observation")?;
        if !(obs.terminated || obs.truncated) {
            self.awaiting = Some((obs.episode, obs.step, Instant::now()));
        }
        Ok(())
    }

    /// Resets the env and publishes Observation(episode, 0).
    fn reset(&mut self, episode: u64) -> Result<Observation> {
        let obs = Observation {
            header: stamped(self.clock.now()),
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
        self.reports.report_if_due(&self.node, &self.summary);
        self.clock.advance(self.spec.control_period)?;
        let next = Observation {
            header: stamped(self.clock.now()),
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
        )
        .context("reward")?;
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
                        self.reports.record(sent.elapsed());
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
                if shutdown::requested() {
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
            if shutdown::requested() {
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
            if shutdown::requested() {
                break;
            }
            if attempt > 0 {
                self.summary.republished += 1;
                publish(&self.observation, pending.clone())?;
            }
            let deadline = Instant::now() + timeout;
            while Instant::now() < deadline && !shutdown::requested() {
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
        while Instant::now() < deadline && !shutdown::requested() {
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
                if now >= next_tick || shutdown::requested() {
                    break;
                }
                // Woken by an action (taken at once, for its latency) or at the tick, and at
                // least every TICK_WAKE.
                self.events.wait((next_tick - now).min(TICK_WAKE))?;
            }
            if shutdown::requested() {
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
                // As in lockstep: the answer proves the learner has the last observation (an
                // acknowledgement alone can come before the sample is delivered).
                self.wait_for_answer(&current)?;
                return Ok(false);
            }
        }
    }
}
