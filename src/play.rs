//! `dac env play`: a quick look at a task under uniform random actions (episode lengths and
//! returns), the smallest end-to-end run of a task. With a bag folder it also records what a sim
//! and a learner would exchange over those episodes — EnvInfo, Observation, Action and Reward on
//! /dac/env_info, /dac/observation, /dac/action and /dac/reward, and the joined transitions on
//! /dac/transitions — which makes small sample bags for `dac bag rebuild` (bags/ holds one).

use crate::env;
use crate::protocol::join::{Joined, Joiner};
use crate::protocol::msgs::{Action, EnvInfo, Header, Observation, Reward, Time, TransitionMsg};
use crate::record::{Qos, Recorder, RecorderOptions, Topic, now_ns, transition_message};
use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, Serialize)]
pub struct Episode {
    pub steps: u32,
    pub episode_return: f64,
    pub terminated: bool,
}

/// Plays `episodes` episodes with actions drawn uniformly from [-1, 1] (the learner's range)
/// and mapped onto the native box; records them into a new bag folder `record` if given; calls
/// `report` after each episode.
pub fn play(
    task: &str,
    episodes: usize,
    seed: u64,
    record: Option<&Path>,
    mut report: impl FnMut(usize, &Episode),
) -> Result<Vec<Episode>> {
    let mut env = env::make(task, seed)?;
    let spec = env.spec().clone();
    let mut recording = record
        .map(|dir| Recording::create(dir, &spec))
        .transpose()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let mut out = Vec::new();
    for index in 0..episodes {
        let episode_id = index as u64;
        let mut observation = Observation {
            env_id: 0,
            episode: episode_id,
            step: 0,
            data: to_f32(&env.reset(None)),
            ..Observation::default()
        };
        if let Some(r) = recording.as_mut() {
            r.start(&mut observation)?;
        }
        let mut episode = Episode {
            steps: 0,
            episode_return: 0.0,
            terminated: false,
        };
        loop {
            let action: Vec<f32> = (0..spec.action_size)
                .map(|_| rng.random_range(-1.0f32..=1.0))
                .collect();
            let step = env.step(&spec.native_action(&action))?;
            episode.steps += 1;
            episode.episode_return += step.reward;
            let next = Observation {
                env_id: 0,
                episode: episode_id,
                step: episode.steps,
                data: to_f32(&step.observation),
                applied_action: action,
                terminated: step.terminated,
                truncated: step.truncated,
                ..Observation::default()
            };
            let mut next = next;
            if let Some(r) = recording.as_mut() {
                r.step(&observation, &mut next, step.reward)?;
            }
            observation = next;
            if step.terminated || step.truncated {
                episode.terminated = step.terminated;
                break;
            }
        }
        report(index, &episode);
        out.push(episode);
    }
    if let Some(r) = recording {
        r.recorder.finish()?;
    }
    Ok(out)
}

fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&v| v as f32).collect()
}

/// A play's bag: the topics a sim and a learner would use, stamped with sim time.
struct Recording {
    recorder: Recorder,
    control_period: f64,
    /// Env steps so far: the sim clock.
    steps: u64,
    observation: Topic<Observation>,
    reward: Topic<Reward>,
    action: Topic<Action>,
    transitions: Topic<TransitionMsg>,
    joiner: Joiner,
}

impl Recording {
    fn create(dir: &Path, spec: &env::EnvSpec) -> Result<Self> {
        let mut recorder = Recorder::create(dir, RecorderOptions::default())?;
        let info_topic = recorder.add_topic::<EnvInfo>(
            "/dac/env_info",
            Qos {
                transient_local: true,
                depth: 1,
                ..Qos::default()
            },
        )?;
        let mut recording = Self {
            observation: recorder.add_topic("/dac/observation", Qos::default())?,
            reward: recorder.add_topic("/dac/reward", Qos::default())?,
            action: recorder.add_topic("/dac/action", Qos::default())?,
            transitions: recorder.add_topic("/dac/transitions", Qos::default())?,
            recorder,
            control_period: spec.control_period,
            steps: 0,
            joiner: Joiner::new(spec.observation_size, spec.action_size),
        };
        let info = EnvInfo {
            header: recording.header(),
            task: spec.task.clone(),
            env_id: 0,
            observation_size: spec.observation_size as u32,
            action_size: spec.action_size as u32,
            action_low: spec.action_low.iter().map(|&v| v.into()).collect(),
            action_high: spec.action_high.iter().map(|&v| v.into()).collect(),
            control_period: spec.control_period,
            max_episode_steps: spec.episode_step_limit,
        };
        recording.recorder.write(info_topic, &info, now_ns())?;
        Ok(recording)
    }

    /// Sim time now.
    fn header(&self) -> Header {
        let t = std::time::Duration::from_secs_f64(self.steps as f64 * self.control_period);
        Header {
            stamp: Time {
                sec: t.as_secs() as i32,
                nanosec: t.subsec_nanos(),
            },
            frame_id: String::new(),
        }
    }

    fn observation(&mut self, observation: &mut Observation) -> Result<()> {
        observation.header = self.header();
        self.recorder.write(self.observation, observation, now_ns())
    }

    /// An episode's first observation.
    fn start(&mut self, observation: &mut Observation) -> Result<()> {
        self.observation(observation)?;
        self.joiner.on_observation(observation);
        Ok(())
    }

    /// One step from `from`: the action the learner sent, the observation and reward the sim
    /// answered with, and the transition the learner's join made of them.
    fn step(&mut self, from: &Observation, next: &mut Observation, reward: f64) -> Result<()> {
        let action = Action {
            header: self.header(),
            env_id: from.env_id,
            episode: from.episode,
            step: from.step,
            data: next.applied_action.clone(),
        };
        self.recorder.write(self.action, &action, now_ns())?;
        self.steps += 1;
        self.observation(next)?;
        let reward = Reward {
            header: next.header.clone(),
            env_id: next.env_id,
            episode: next.episode,
            step: next.step,
            reward,
        };
        self.recorder.write(self.reward, &reward, now_ns())?;
        let joined = [
            self.joiner.on_observation(next),
            self.joiner.on_reward(&reward),
        ];
        for transition in joined.into_iter().filter_map(Joined::transition) {
            self.recorder.write(
                self.transitions,
                &transition_message(&transition, reward.header.clone()),
                now_ns(),
            )?;
        }
        Ok(())
    }
}
