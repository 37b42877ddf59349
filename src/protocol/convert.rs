//! Between the one [`Transition`] type the learner stores and its dac_msgs message.

use crate::protocol::msgs::{self, Header};
use crate::transition::Transition;

/// The message of a transition, with the header the owner stamps it with.
pub fn transition_message(t: &Transition, header: Header) -> msgs::TransitionMsg {
    msgs::TransitionMsg {
        header,
        env_id: t.env_id,
        episode: t.episode,
        step: t.step,
        observation: t.observation.clone(),
        action: t.action.clone(),
        reward: t.reward,
        next_observation: t.next_observation.clone(),
        terminated: t.terminated,
        truncated: t.truncated,
    }
}

impl From<msgs::TransitionMsg> for Transition {
    fn from(m: msgs::TransitionMsg) -> Self {
        Self {
            env_id: m.env_id,
            episode: m.episode,
            step: m.step,
            observation: m.observation,
            action: m.action,
            reward: m.reward,
            next_observation: m.next_observation,
            terminated: m.terminated,
            truncated: m.truncated,
        }
    }
}
