//! Robot-stack pairing: which state, command, rewards and done flag make one step of a robot
//! that speaks ros2_control's topics (sensor_msgs/JointState or an observation array in,
//! std_msgs/Float64MultiArray commands out, std_msgs/Float64 rewards and std_msgs/Bool done
//! flags from a task node), none of which say which step they belong to. Robot mode pairs its
//! control ticks with it live; the same rule holds for a log of those topics.
//!
//! The rule:
//! - A tick takes the newest observation that came since the last one (the others are stale,
//!   counted by the caller). A JointState stamped as the last observation a command answered is
//!   that state published again: a duplicate, not a new step (zero stamps never repeat).
//! - The rewards (summed) and done flags that came since the last observation taken belong to
//!   the step that the next observation taken ends, however the ticks fall between them. A
//!   reward that is not finite as float32 (what the learner reads) is dropped.
//! - A step is the observation before, the action commanded for it, those rewards, the new
//!   observation, terminated by a done flag, truncated at `max_episode_steps` (0: no limit).
//!   The episode ends with it; the next observation starts the next episode without a step.
//! - An episode cut (the robot went silent, commands were disabled, the run stops) ends with
//!   its newest step marked truncated. For that the newest step is held back until the next
//!   observation shows the episode goes on, unless steps are kept at once (lockstep: their
//!   updates must run before the next action).

use super::join::DropReason;
use super::msgs::{Header, Time};
use crate::transition::Transition;

/// Robot-stack steps from ticks: [`RobotPairing::observe`] each observation taken,
/// [`RobotPairing::acted`] the action commanded for it.
#[derive(Debug)]
pub struct RobotPairing {
    max_episode_steps: u32,
    /// Each step is kept at once rather than held back a tick.
    at_once: bool,
    episode: u64,
    episode_step: u32,
    episode_return: f64,
    /// The observation the newest command answered and that command as an action in [-1, 1]:
    /// the next step's start.
    previous: Option<(Vec<f32>, Vec<f32>)>,
    /// The newest step, kept once the next observation shows its episode goes on (or, marked
    /// truncated, once the episode is cut), with its stamp.
    held: Option<(Transition, Header)>,
    reward_since_observation: f64,
    done_since_observation: bool,
    answered_stamp: Option<Time>,
    /// Steps made (kept or held).
    pub steps: u64,
    /// Episodes ended (done, the step limit or a cut).
    pub episodes: u64,
    pub last_episode_return: Option<f64>,
}

/// What an observation taken made of the steps.
#[derive(Debug, Default)]
pub struct Observed {
    /// Steps to keep now, oldest first.
    pub keep: Vec<(Transition, Header)>,
    /// The episode goes on from this observation: the policy acts on it. False when the step
    /// it completed ended the episode (the robot resets; the next observation starts anew).
    pub acts: bool,
}

impl RobotPairing {
    pub fn new(max_episode_steps: u32, at_once: bool) -> Self {
        Self {
            max_episode_steps,
            at_once,
            episode: 0,
            episode_step: 0,
            episode_return: 0.0,
            previous: None,
            held: None,
            reward_since_observation: 0.0,
            done_since_observation: false,
            answered_stamp: None,
            steps: 0,
            episodes: 0,
            last_episode_return: None,
        }
    }

    /// A reward message; one that is not finite as float32 is dropped.
    pub fn reward(&mut self, reward: f64) -> Result<(), DropReason> {
        if !(reward as f32).is_finite() {
            return Err(DropReason::NotFinite);
        }
        self.reward_since_observation += reward;
        Ok(())
    }

    /// A done flag message.
    pub fn done(&mut self, done: bool) {
        self.done_since_observation |= done;
    }

    /// Whether an observation stamped `stamp` (None: not stamped) is the one the last command
    /// answered, published again.
    pub fn repeats(&self, stamp: Option<&Time>) -> bool {
        stamp.is_some() && stamp == self.answered_stamp.as_ref()
    }

    /// The observation `obs` taken at a tick stamped `header`: the step it completes, if an
    /// action was commanded for the one before.
    pub fn observe(&mut self, obs: &[f32], header: &Header) -> Observed {
        let reward = std::mem::take(&mut self.reward_since_observation);
        let done = std::mem::take(&mut self.done_since_observation);
        let Some((observation, action)) = self.previous.take() else {
            return Observed {
                keep: Vec::new(),
                acts: true,
            };
        };
        let truncated =
            !done && self.max_episode_steps > 0 && self.episode_step + 1 >= self.max_episode_steps;
        let step = Transition {
            env_id: 0,
            episode: self.episode,
            step: self.episode_step,
            observation,
            action,
            reward,
            next_observation: obs.to_vec(),
            terminated: done,
            truncated,
        };
        self.steps += 1;
        self.episode_step += 1;
        self.episode_return += reward;
        let mut keep: Vec<_> = self.held.take().into_iter().collect();
        let ends = done || truncated;
        if ends {
            self.end_episode();
        }
        if ends || self.at_once {
            keep.push((step, header.clone()));
        } else {
            self.held = Some((step, header.clone()));
        }
        Observed { keep, acts: !ends }
    }

    /// The action commanded for `obs`, the observation just taken: the next step's start.
    pub fn acted(&mut self, obs: Vec<f32>, action: Vec<f32>) {
        self.previous = Some((obs, action));
    }

    /// The step under way: its episode, its index in it and the action commanded to start
    /// it, once acted on.
    pub fn pending(&self) -> Option<(u64, u32, &[f32])> {
        self.previous
            .as_ref()
            .map(|(_, action)| (self.episode, self.episode_step, action.as_slice()))
    }

    /// A command (the policy's or a safe one) answered the observation stamped `stamp`.
    pub fn answered(&mut self, stamp: Option<Time>) {
        self.answered_stamp = stamp;
    }

    /// Ends the episode in progress as cut: the step held back, if any, to keep marked
    /// truncated. Rewards and done flags that come before the next observation belong to no
    /// step: that observation starts the next episode.
    pub fn cut(&mut self) -> Option<(Transition, Header)> {
        self.previous = None;
        let (held, header) = self.held.take()?;
        self.end_episode();
        Some((
            Transition {
                truncated: true,
                ..held
            },
            header,
        ))
    }

    fn end_episode(&mut self) {
        self.last_episode_return = Some(std::mem::take(&mut self.episode_return));
        self.episodes += 1;
        self.episode += 1;
        self.episode_step = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(sec: i32) -> Header {
        Header {
            stamp: Time { sec, nanosec: 0 },
            frame_id: String::new(),
        }
    }

    /// Observes `obs` at second `sec` and, if the episode goes on, acts `obs * 10`.
    fn tick(p: &mut RobotPairing, obs: f32, sec: i32) -> Vec<Transition> {
        let observed = p.observe(&[obs], &header(sec));
        if observed.acts {
            p.acted(vec![obs], vec![obs * 10.0]);
        }
        p.answered(Some(header(sec).stamp));
        observed.keep.into_iter().map(|(t, _)| t).collect()
    }

    #[test]
    fn rewards_and_done_count_towards_the_next_observation_and_steps_are_held_a_tick() {
        let mut p = RobotPairing::new(0, false);
        assert!(tick(&mut p, 1.0, 1).is_empty());
        p.reward(0.5).unwrap();
        p.reward(0.25).unwrap();
        // The step 1 -> 2 is held until observation 3 shows the episode goes on.
        assert!(tick(&mut p, 2.0, 2).is_empty());
        p.reward(1.0).unwrap();
        let kept = tick(&mut p, 3.0, 3);
        assert_eq!(kept.len(), 1);
        let first = &kept[0];
        assert_eq!(
            (
                &first.observation,
                &first.action,
                first.reward,
                &first.next_observation
            ),
            (&vec![1.0], &vec![10.0], 0.75, &vec![2.0])
        );
        p.reward(2.0).unwrap();
        p.done(true);
        // The terminal step comes at once, after the held one; no action for its observation.
        let observed = p.observe(&[4.0], &header(4));
        assert!(!observed.acts);
        let kept: Vec<_> = observed.keep.into_iter().map(|(t, _)| t).collect();
        assert_eq!(kept.len(), 2);
        assert_eq!((kept[0].reward, kept[0].terminated), (1.0, false));
        assert_eq!(
            (kept[1].reward, kept[1].terminated, kept[1].step),
            (2.0, true, 2)
        );
        assert_eq!(
            (p.episodes, p.last_episode_return, p.steps),
            (1, Some(3.75), 3)
        );
        // The next observation starts episode 1 without a step.
        assert!(tick(&mut p, 5.0, 5).is_empty());
        assert!(tick(&mut p, 6.0, 6).is_empty());
        let kept = tick(&mut p, 7.0, 7);
        assert_eq!((kept[0].episode, kept[0].step), (1, 0));
    }

    #[test]
    fn a_cut_keeps_the_held_step_truncated_and_the_step_limit_truncates() {
        let mut p = RobotPairing::new(0, false);
        tick(&mut p, 1.0, 1);
        tick(&mut p, 2.0, 2);
        let (cut, _) = p.cut().expect("the held step");
        assert!(cut.truncated && !cut.terminated);
        assert_eq!(p.episodes, 1);
        assert!(p.cut().is_none());
        // At once, with a limit of two steps.
        let mut p = RobotPairing::new(2, true);
        tick(&mut p, 1.0, 1);
        assert_eq!(tick(&mut p, 2.0, 2).len(), 1);
        let last = p.observe(&[3.0], &header(3));
        assert!(!last.acts && last.keep[0].0.truncated && !last.keep[0].0.terminated);
    }

    #[test]
    fn a_repeated_stamp_is_the_answered_state_again_but_zero_stamps_never_repeat() {
        let mut p = RobotPairing::new(0, false);
        tick(&mut p, 1.0, 1);
        assert!(p.repeats(Some(&header(1).stamp)));
        assert!(!p.repeats(Some(&header(2).stamp)) && !p.repeats(None));
    }

    #[test]
    fn rewards_not_finite_as_float32_are_dropped_and_those_after_a_cut_belong_to_no_step() {
        let mut p = RobotPairing::new(0, false);
        for bad in [f64::NAN, f64::INFINITY, 1e300] {
            assert_eq!(p.reward(bad), Err(DropReason::NotFinite));
        }
        tick(&mut p, 1.0, 1);
        p.cut();
        p.reward(1.0).unwrap();
        p.done(true);
        // Observation 2 starts the next episode: no step, and the reward and done are gone.
        assert!(tick(&mut p, 2.0, 2).is_empty());
        assert!(tick(&mut p, 3.0, 3).is_empty());
        let (held, _) = p.cut().expect("the step 2 -> 3");
        assert_eq!(
            (held.reward, held.terminated, held.truncated),
            (0.0, false, true)
        );
        assert_eq!(p.episodes, 1);
    }
}
