//! Diversity Actor-Critic (DAC) for ROS 2: the tasks, the learner, and the tools around them.
//!
//! Layout: [`env`] holds the tasks (no ROS, no learner); [`rollout`], [`play`] and [`bench`] are
//! the command-line tools built on them.

pub mod bench;
pub mod env;
pub mod play;
pub mod rollout;
