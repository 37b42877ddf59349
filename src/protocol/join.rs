//! The step protocol's join: Observation and Reward messages, in whatever order they arrive,
//! into the transitions the learner stores. Shared by the learner node (live topics) and the
//! bag reader (recorded topics), so that both store exactly the same transitions.
//!
//! A transition is Observation(e, t).data, Observation(e, t+1).applied_action,
//! Reward(e, t+1).reward and Observation(e, t+1).data with its flags. An Observation with step 0
//! always starts a new episode for its env_id (a restarted sim starts over). Whatever cannot be
//! joined is dropped and counted by reason, never stored and never fatal.

use super::env_map::EnvMap;
use super::msgs::{Observation, Reward};
use crate::transition::Transition;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// Why a message was not stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// A step of the episode never arrived (an observation or reward is missing).
    Lost,
    /// A reward that arrived after its step was given up.
    Late,
    /// A second copy of a message already taken.
    Duplicate,
    /// A message from an episode or step older than the env's current one.
    Stale,
    /// Data of the wrong length for the env's shapes.
    WrongSize,
    /// NaN or infinite data, or data that overflows float32 (or the learner's reward scale).
    NotFinite,
    /// A message that does not decode as its type, or an EnvInfo the learner refuses.
    Malformed,
}

#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounts {
    pub lost: u64,
    pub late: u64,
    pub duplicate: u64,
    pub stale: u64,
    pub wrong_size: u64,
    pub not_finite: u64,
    /// Absent from summaries written before it was counted apart from `wrong_size`.
    #[serde(default)]
    pub malformed: u64,
}

impl DropCounts {
    pub fn count(&mut self, reason: DropReason) {
        let counter = match reason {
            DropReason::Lost => &mut self.lost,
            DropReason::Late => &mut self.late,
            DropReason::Duplicate => &mut self.duplicate,
            DropReason::Stale => &mut self.stale,
            DropReason::WrongSize => &mut self.wrong_size,
            DropReason::NotFinite => &mut self.not_finite,
            DropReason::Malformed => &mut self.malformed,
        };
        *counter += 1;
    }

    pub fn total(&self) -> u64 {
        self.lost
            + self.late
            + self.duplicate
            + self.stale
            + self.wrong_size
            + self.not_finite
            + self.malformed
    }
}

/// What the join made of one message.
#[derive(Debug, Clone, PartialEq)]
pub enum Joined {
    /// It completed this transition.
    Transition(Transition),
    /// It was taken and waits for the rest of its step.
    Taken,
    /// It was dropped (and counted), for this reason.
    Dropped(DropReason),
}

impl Joined {
    /// The transition the message completed, if it did.
    pub fn transition(self) -> Option<Transition> {
        match self {
            Joined::Transition(transition) => Some(transition),
            Joined::Taken | Joined::Dropped(_) => None,
        }
    }
}

/// The newest observation taken for an env.
#[derive(Debug, Clone)]
struct Latest {
    key: (u64, u32),
    data: Vec<f32>,
    /// The observation ended its episode: no transition starts from it.
    ended: bool,
}

#[derive(Debug, Default)]
struct EnvState {
    latest: Option<Latest>,
    /// Observations taken so far: the clock of the waiting window.
    taken: u64,
    /// Transitions whose observation came but whose reward has not, by (episode, step) of
    /// that observation, with `taken` when they began waiting.
    awaiting: BTreeMap<(u64, u32), (u64, Transition)>,
    /// Rewards that came before their observation, likewise.
    early_rewards: BTreeMap<(u64, u32), (u64, f64)>,
    /// The steps whose transitions were stored, the newest few (for telling duplicates).
    joined: BTreeSet<(u64, u32)>,
}

impl EnvState {
    /// Gives up whatever has waited for more than WINDOW observations; returns how many.
    fn expire(&mut self) -> u64 {
        let taken = self.taken;
        let before = self.awaiting.len() + self.early_rewards.len();
        self.awaiting
            .retain(|_, (since, _)| taken - *since <= WINDOW);
        self.early_rewards
            .retain(|_, (since, _)| taken - *since <= WINDOW);
        (before - self.awaiting.len() - self.early_rewards.len()) as u64
    }

    /// What waits in this env, all of it lost if the env is forgotten.
    fn waiting(&self) -> u64 {
        (self.awaiting.len() + self.early_rewards.len()) as u64
    }

    /// Keeps a reward that came before its observation; the oldest kept one is given up (and
    /// counted lost) past EARLY_REWARDS, so that rewards for steps that never come are bounded.
    fn keep_early_reward(&mut self, key: (u64, u32), reward: f64) -> u64 {
        self.early_rewards.insert(key, (self.taken, reward));
        let mut lost = 0;
        while self.early_rewards.len() > EARLY_REWARDS {
            self.early_rewards.pop_first();
            lost += 1;
        }
        lost
    }

    /// Records `key` as joined and hands the transition out.
    fn settle(&mut self, key: (u64, u32), transition: Transition) -> Transition {
        self.joined.insert(key);
        while self.joined.len() > 4 * WINDOW as usize {
            self.joined.pop_first();
        }
        transition
    }
}

/// How many observations a transition may wait for its reward (and a reward for its
/// observation) before it is given up as lost. In lockstep nothing waits past the next step.
const WINDOW: u64 = 8;

/// The most rewards one env may hold ahead of their observations.
const EARLY_REWARDS: usize = 4 * WINDOW as usize;

/// The join state of every env (at most [`super::env_map::MAX_ENVS`]: a forgotten env's waiting
/// messages are counted lost), with the shapes every message is checked against.
#[derive(Debug)]
pub struct Joiner {
    observation_size: usize,
    action_size: usize,
    envs: EnvMap<EnvState>,
    pub drops: DropCounts,
}

impl Joiner {
    pub fn new(observation_size: usize, action_size: usize) -> Self {
        Self {
            observation_size,
            action_size,
            envs: EnvMap::default(),
            drops: DropCounts::default(),
        }
    }

    /// (observation size, action size): what every message is checked against.
    pub fn sizes(&self) -> (usize, usize) {
        (self.observation_size, self.action_size)
    }

    pub fn on_observation(&mut self, obs: &Observation) -> Joined {
        let joined = self.join_observation(obs);
        self.tally(joined)
    }

    pub fn on_reward(&mut self, reward: &Reward) -> Joined {
        let joined = self.join_reward(reward);
        self.tally(joined)
    }

    /// Whether a transition of the env up to the observation (episode, step) still waits for
    /// its reward. In lockstep the learner answers that observation only once none does, so
    /// that it acts after storing every step before it, as `dac train` does.
    pub fn awaits_reward(&self, env_id: u32, episode: u64, step: u32) -> bool {
        self.envs
            .get(env_id)
            .is_some_and(|env| env.awaiting.range(..=(episode, step)).next().is_some())
    }

    /// The state of `env_id`, made if new (what the env forgotten for it had waiting is lost).
    fn env(&mut self, env_id: u32) -> &mut EnvState {
        let (env, forgotten) = self.envs.touch(env_id, EnvState::default);
        if let Some(forgotten) = forgotten {
            self.drops.lost += forgotten.waiting();
        }
        env
    }

    fn tally(&mut self, joined: Result<Option<Transition>, DropReason>) -> Joined {
        match joined {
            Ok(Some(transition)) => Joined::Transition(transition),
            Ok(None) => Joined::Taken,
            Err(reason) => {
                self.drops.count(reason);
                Joined::Dropped(reason)
            }
        }
    }

    fn join_observation(&mut self, obs: &Observation) -> Result<Option<Transition>, DropReason> {
        let expected_action = if obs.step == 0 { 0 } else { self.action_size };
        if obs.data.len() != self.observation_size || obs.applied_action.len() != expected_action {
            return Err(DropReason::WrongSize);
        }
        if !obs
            .data
            .iter()
            .chain(&obs.applied_action)
            .all(|v| v.is_finite())
        {
            return Err(DropReason::NotFinite);
        }
        let key = (obs.episode, obs.step);
        let latest = Latest {
            key,
            data: obs.data.clone(),
            ended: obs.terminated || obs.truncated,
        };
        let env = self.env(obs.env_id);
        if env
            .latest
            .as_ref()
            .is_some_and(|previous| key == previous.key)
        {
            return Err(DropReason::Duplicate);
        }
        if obs.step > 0
            && env
                .latest
                .as_ref()
                .is_some_and(|previous| key < previous.key)
        {
            return Err(DropReason::Stale);
        }
        if obs.step == 0
            && env
                .latest
                .as_ref()
                .is_some_and(|previous| obs.episode <= previous.key.0)
        {
            // A restarted sim counts episodes from its own start: forget the old run.
            let lost = std::mem::take(env).waiting();
            self.drops.lost += lost;
        }
        let env = self.envs.get_mut(obs.env_id).expect("made above");
        env.taken += 1;
        self.drops.lost += env.expire();
        let Some(previous) = env.latest.replace(latest) else {
            // The env's first message: a start, or a join in the middle of an episode.
            return if obs.step == 0 {
                Ok(None)
            } else {
                Err(DropReason::Lost)
            };
        };
        if obs.step == 0 {
            return Ok(None);
        }
        // (A step past u32::MAX follows nothing.)
        let follows = previous.key.1.checked_add(1) == Some(key.1) && previous.key.0 == key.0;
        if previous.ended || !follows {
            // A step in between, or the episode's start, went missing.
            return Err(DropReason::Lost);
        }
        let transition = Transition {
            env_id: obs.env_id,
            episode: obs.episode,
            step: previous.key.1,
            observation: previous.data,
            action: obs.applied_action.clone(),
            reward: 0.0,
            next_observation: obs.data.clone(),
            terminated: obs.terminated,
            truncated: obs.truncated,
        };
        match env.early_rewards.remove(&key) {
            Some((_, reward)) => Ok(Some(env.settle(
                key,
                Transition {
                    reward,
                    ..transition
                },
            ))),
            None => {
                env.awaiting.insert(key, (env.taken, transition));
                Ok(None)
            }
        }
    }

    fn join_reward(&mut self, reward: &Reward) -> Result<Option<Transition>, DropReason> {
        // The learner reads rewards as float32: 1e300 is finite only as a float64.
        if !(reward.reward as f32).is_finite() {
            return Err(DropReason::NotFinite);
        }
        let key = (reward.episode, reward.step);
        let env = self.env(reward.env_id);
        if let Some((_, transition)) = env.awaiting.remove(&key) {
            return Ok(Some(env.settle(
                key,
                Transition {
                    reward: reward.reward,
                    ..transition
                },
            )));
        }
        if env.joined.contains(&key) || env.early_rewards.contains_key(&key) {
            return Err(DropReason::Duplicate);
        }
        match &env.latest {
            // A step-0 reward belongs to no step; an old episode's reward to no current one.
            _ if reward.step == 0 => Err(DropReason::Stale),
            Some(latest) if reward.episode < latest.key.0 => Err(DropReason::Stale),
            // Its observation came and its transition was given up (or never formed).
            Some(latest) if key <= latest.key => Err(DropReason::Late),
            _ => {
                self.drops.lost += env.keep_early_reward(key, reward.reward);
                Ok(None)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(env_id: u32, episode: u64, step: u32, x: f32) -> Observation {
        let applied_action = if step == 0 { vec![] } else { vec![x / 10.0] };
        Observation {
            env_id,
            episode,
            step,
            data: vec![x, -x],
            applied_action,
            ..Observation::default()
        }
    }

    fn ended(mut o: Observation, terminated: bool, truncated: bool) -> Observation {
        (o.terminated, o.truncated) = (terminated, truncated);
        o
    }

    fn reward(env_id: u32, episode: u64, step: u32, r: f64) -> Reward {
        Reward {
            env_id,
            episode,
            step,
            reward: r,
            ..Reward::default()
        }
    }

    /// Feeds messages in order; returns the transitions as (episode, step, reward) and the drops.
    fn run(messages: &[Msg]) -> (Vec<Transition>, DropCounts) {
        let mut joiner = Joiner::new(2, 1);
        let mut out = Vec::new();
        for m in messages {
            let joined = match m {
                Msg::O(o) => joiner.on_observation(o),
                Msg::R(r) => joiner.on_reward(r),
            };
            out.extend(joined.transition());
        }
        (out, joiner.drops)
    }

    enum Msg {
        O(Observation),
        R(Reward),
    }
    use Msg::{O, R};

    fn keys(transitions: &[Transition]) -> Vec<(u32, u64, u32, f64)> {
        transitions
            .iter()
            .map(|t| (t.env_id, t.episode, t.step, t.reward))
            .collect()
    }

    #[test]
    fn a_lockstep_episode_joins_into_its_transitions() {
        let (t, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            O(obs(0, 0, 1, 2.0)),
            R(reward(0, 0, 1, 0.5)),
            O(ended(obs(0, 0, 2, 3.0), true, false)),
            R(reward(0, 0, 2, -1.0)),
        ]);
        assert_eq!(drops, DropCounts::default());
        assert_eq!(keys(&t), vec![(0, 0, 0, 0.5), (0, 0, 1, -1.0)]);
        assert_eq!(
            (
                t[0].observation.clone(),
                t[0].action.clone(),
                t[0].next_observation.clone()
            ),
            (vec![1.0, -1.0], vec![0.2], vec![2.0, -2.0])
        );
        assert!(t[1].terminated && !t[1].truncated && !t[0].terminated);
    }

    #[test]
    fn a_reward_may_come_before_its_observation() {
        let (t, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            R(reward(0, 0, 1, 0.5)),
            O(obs(0, 0, 1, 2.0)),
        ]);
        assert_eq!((keys(&t), drops.total()), (vec![(0, 0, 0, 0.5)], 0));
    }

    #[test]
    fn duplicates_are_counted_and_stored_once() {
        let (t, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            O(obs(0, 0, 0, 1.0)),
            O(obs(0, 0, 1, 2.0)),
            O(obs(0, 0, 1, 2.0)),
            R(reward(0, 0, 1, 0.5)),
            R(reward(0, 0, 1, 0.5)),
        ]);
        assert_eq!(keys(&t), vec![(0, 0, 0, 0.5)]);
        assert_eq!(
            drops,
            DropCounts {
                duplicate: 3,
                ..DropCounts::default()
            }
        );
        let (_, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            R(reward(0, 0, 1, 0.5)),
            R(reward(0, 0, 1, 0.5)),
        ]);
        assert_eq!(
            drops,
            DropCounts {
                duplicate: 1,
                ..DropCounts::default()
            }
        );
    }

    #[test]
    fn a_missing_step_is_lost_and_the_episode_goes_on() {
        let (t, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            O(obs(0, 0, 2, 3.0)),
            R(reward(0, 0, 2, 9.0)),
            O(obs(0, 0, 3, 4.0)),
            R(reward(0, 0, 3, 0.25)),
        ]);
        assert_eq!(keys(&t), vec![(0, 0, 2, 0.25)]);
        // The gap, and the reward of the step that could not be formed.
        assert_eq!(
            drops,
            DropCounts {
                lost: 1,
                late: 1,
                ..DropCounts::default()
            }
        );
    }

    #[test]
    fn a_reward_that_never_comes_is_lost_and_one_that_comes_too_late_is_late() {
        let mut messages = vec![O(obs(0, 0, 0, 0.0)), O(obs(0, 0, 1, 1.0))];
        for step in 2..=10 {
            messages.push(O(obs(0, 0, step, step as f32)));
            messages.push(R(reward(0, 0, step, 1.0)));
        }
        messages.push(R(reward(0, 0, 1, 1.0)));
        let (t, drops) = run(&messages);
        assert_eq!(t.len(), 9, "every step but the first joined");
        assert_eq!(
            drops,
            DropCounts {
                lost: 1,
                late: 1,
                ..DropCounts::default()
            }
        );
    }

    #[test]
    fn old_messages_are_stale() {
        let (t, drops) = run(&[
            O(obs(0, 1, 0, 1.0)),
            O(obs(0, 1, 1, 2.0)),
            R(reward(0, 1, 1, 0.5)),
            O(obs(0, 1, 2, 3.0)),
            O(obs(0, 1, 1, 2.0)),
            R(reward(0, 0, 7, 1.0)),
            R(reward(0, 1, 0, 1.0)),
        ]);
        assert_eq!(keys(&t), vec![(0, 1, 0, 0.5)]);
        assert_eq!(
            drops,
            DropCounts {
                stale: 3,
                ..DropCounts::default()
            }
        );
    }

    #[test]
    fn wrong_sizes_and_non_finite_values_are_refused() {
        let mut wide = obs(0, 0, 1, 2.0);
        wide.data.push(0.0);
        let mut no_action = obs(0, 0, 1, 2.0);
        no_action.applied_action.clear();
        let mut start_with_action = obs(0, 0, 0, 1.0);
        start_with_action.applied_action = vec![0.0];
        let mut nan = obs(0, 0, 1, 2.0);
        nan.data[1] = f32::NAN;
        let mut infinite_action = obs(0, 0, 1, 2.0);
        infinite_action.applied_action[0] = f32::INFINITY;
        let (t, drops) = run(&[
            O(start_with_action),
            O(obs(0, 0, 0, 1.0)),
            O(wide),
            O(no_action),
            O(nan),
            O(infinite_action),
            R(reward(0, 0, 1, f64::NAN)),
            // Finite as float64, not as the float32 the learner reads.
            R(reward(0, 0, 1, 1e300)),
            R(reward(0, 0, 1, -4e38)),
            O(obs(0, 0, 1, 2.0)),
            R(reward(0, 0, 1, 0.5)),
        ]);
        assert_eq!(
            keys(&t),
            vec![(0, 0, 0, 0.5)],
            "the valid messages still join"
        );
        assert_eq!(
            drops,
            DropCounts {
                wrong_size: 3,
                not_finite: 5,
                ..DropCounts::default()
            }
        );
    }

    #[test]
    fn both_flags_end_the_episode_and_the_next_one_starts_at_step_zero() {
        let (t, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            O(ended(obs(0, 0, 1, 2.0), true, true)),
            R(reward(0, 0, 1, 0.5)),
            O(obs(0, 1, 0, 5.0)),
            O(obs(0, 1, 1, 6.0)),
            R(reward(0, 1, 1, 0.75)),
        ]);
        assert_eq!(keys(&t), vec![(0, 0, 0, 0.5), (0, 1, 0, 0.75)]);
        assert!(t[0].terminated && t[0].truncated);
        assert_eq!(
            t[1].observation,
            vec![5.0, -5.0],
            "no transition across the reset"
        );
        assert_eq!(drops.total(), 0);
    }

    #[test]
    fn a_restarted_sim_starts_over_and_its_unfinished_step_is_lost() {
        let (t, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            O(obs(0, 0, 1, 2.0)),
            R(reward(0, 0, 1, 0.5)),
            O(obs(0, 1, 0, 1.0)),
            O(obs(0, 1, 1, 2.0)),
            // The sim restarts before the reward of (1, 1) is out; it counts from episode 0.
            O(obs(0, 0, 0, 7.0)),
            O(obs(0, 0, 1, 8.0)),
            R(reward(0, 0, 1, 0.25)),
        ]);
        assert_eq!(keys(&t), vec![(0, 0, 0, 0.5), (0, 0, 0, 0.25)]);
        assert_eq!(t[1].observation, vec![7.0, -7.0]);
        assert_eq!(
            drops,
            DropCounts {
                lost: 1,
                ..DropCounts::default()
            }
        );
    }

    #[test]
    fn envs_join_independently() {
        let (t, drops) = run(&[
            O(obs(0, 0, 0, 1.0)),
            O(obs(1, 4, 0, 10.0)),
            O(obs(1, 4, 1, 11.0)),
            O(obs(0, 0, 1, 2.0)),
            R(reward(0, 0, 1, 0.5)),
            R(reward(1, 4, 1, 5.0)),
        ]);
        assert_eq!(keys(&t), vec![(0, 0, 0, 0.5), (1, 4, 0, 5.0)]);
        assert_eq!(drops.total(), 0);
    }

    #[test]
    fn a_joiner_reports_which_observation_waits_for_a_reward() {
        let mut joiner = Joiner::new(2, 1);
        joiner.on_observation(&obs(0, 0, 0, 1.0));
        joiner.on_observation(&ended(obs(0, 0, 1, 2.0), true, false));
        // The next episode's start came before the last reward of the previous one.
        joiner.on_observation(&obs(0, 1, 0, 3.0));
        assert!(joiner.awaits_reward(0, 0, 1) && joiner.awaits_reward(0, 1, 0));
        assert!(!joiner.awaits_reward(1, 1, 0), "other envs are not held up");
        joiner.on_reward(&reward(0, 0, 1, 0.5));
        assert!(!joiner.awaits_reward(0, 0, 1) && !joiner.awaits_reward(0, 1, 0));
    }

    #[test]
    fn a_step_at_u32_max_is_followed_by_nothing() {
        let (t, drops) = run(&[
            O(obs(0, 0, u32::MAX, 1.0)),
            O(obs(0, 0, 0, 2.0)),
            O(obs(0, 0, u32::MAX, 1.0)),
            O(obs(0, 1, 1, 3.0)),
        ]);
        assert!(t.is_empty());
        // The first comes mid-episode, the third after a start with nothing between, the last
        // from another episode's middle.
        assert_eq!(drops.lost, 3, "{drops:?}");
    }

    #[test]
    fn rewards_ahead_of_their_observations_are_bounded_per_env() {
        let mut joiner = Joiner::new(2, 1);
        joiner.on_observation(&obs(0, 0, 0, 1.0));
        for step in 1..=1000 {
            joiner.on_reward(&reward(0, 0, step, 1.0));
        }
        let env = joiner.envs.get(0).unwrap();
        assert_eq!(env.early_rewards.len(), EARLY_REWARDS);
        assert_eq!(joiner.drops.lost, 1000 - EARLY_REWARDS as u64);
        // The newest are kept: the next step's reward is still there.
        let last = 1000 - EARLY_REWARDS as u32 + 1;
        assert!(env.early_rewards.contains_key(&(0, last)));
    }

    #[test]
    fn ever_new_env_ids_forget_the_least_recently_heard_env() {
        use crate::protocol::env_map::MAX_ENVS;
        let mut joiner = Joiner::new(2, 1);
        joiner.on_observation(&obs(7, 0, 0, 1.0));
        for env_id in 1000..1000 + 10 * MAX_ENVS as u32 {
            joiner.on_reward(&reward(env_id, 0, 1, 1.0));
            if env_id % 64 == 0 {
                // Env 7 stays in touch: it is never the one forgotten.
                joiner.on_observation(&obs(7, 0, 1, 2.0));
                joiner.on_observation(&obs(7, 0, 0, 1.0));
            }
        }
        assert_eq!(joiner.envs.len(), MAX_ENVS);
        assert!(joiner.envs.get(7).is_some());
        // Each forgotten env had its one early reward waiting.
        assert!(
            joiner.drops.lost >= (9 * MAX_ENVS) as u64,
            "{:?}",
            joiner.drops
        );
    }

    /// Bytes from the network into the join (CDR decode of Observation and Reward, then the
    /// join): random bytes and valid messages overwritten, cut, or holding NaN, infinities and
    /// values past float32 never panic, and every transition that comes out is finite as the
    /// learner reads it.
    #[test]
    fn no_bytes_from_the_network_panic_the_join_or_reach_it_not_finite() {
        use crate::protocol::hostile::damaged;
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut joiner = Joiner::new(2, 1);
        let (mut joined, mut decoded) = (0, 0);
        // One message in four damaged: the others keep episodes going, so that joins happen.
        let mutate = |bytes, rng: &mut _| damaged(bytes, rng, 9, 120);
        for i in 0..40_000u32 {
            let (episode, step) = (u64::from(i / 50), i % 50);
            let value = |rng: &mut _| crate::protocol::hostile::value(rng, 0.1, 5.0);
            let mut o = obs(0, episode, step, value(&mut rng) as f32);
            o.data[1] = value(&mut rng) as f32;
            let r = reward(0, episode, step, value(&mut rng));
            let o_bytes = mutate(
                cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&o).unwrap(),
                &mut rng,
            );
            let r_bytes = mutate(
                cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&r).unwrap(),
                &mut rng,
            );
            let mut out = Vec::new();
            if let Ok((o, _)) =
                cdr_encoding::from_bytes::<Observation, byteorder::LittleEndian>(&o_bytes)
            {
                decoded += 1;
                out.extend(joiner.on_observation(&o).transition());
            }
            if let Ok((r, _)) =
                cdr_encoding::from_bytes::<Reward, byteorder::LittleEndian>(&r_bytes)
            {
                decoded += 1;
                out.extend(joiner.on_reward(&r).transition());
            }
            for t in out {
                joined += 1;
                let finite = t
                    .observation
                    .iter()
                    .chain(&t.action)
                    .chain(&t.next_observation)
                    .all(|v| v.is_finite());
                assert!(finite && (t.reward as f32).is_finite(), "{t:?}");
            }
        }
        assert!(
            joined > 5_000 && decoded > 60_000 && joiner.drops.not_finite > 1_000,
            "{joined} joined, {decoded} decoded, {:?}",
            joiner.drops
        );
    }
}
