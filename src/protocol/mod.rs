//! What the nodes say to each other, below both the nodes and the bags: the dac_msgs and
//! standard messages as serde mirrors of their ROS definitions ([`msgs`]), the join of a sim's
//! messages into the transitions the learner stores ([`join`]), the pairing of a robot stack's
//! states, commands, rewards and done flags into steps ([`robot_pairing`]) after reading the
//! states into observations ([`robot_state`]), and the conversion
//! of a stored transition to its dac_msgs/Transition ([`convert`]); per-env state kept bounded
//! ([`env_map`]); two readers' messages taken in the order they arrived ([`arrival`]). Knows no
//! DDS, no bag and no learner.

pub mod arrival;
pub mod convert;
pub mod env_map;
#[cfg(test)]
pub(crate) mod hostile;
pub mod join;
pub mod msgs;
pub mod robot_pairing;
pub mod robot_state;
