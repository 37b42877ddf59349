//! Diversity Actor-Critic (DAC) for ROS 2: the tasks, the learner, and the tools around them.
//!
//! Layout: [`env`] holds the tasks and [`dac`] the learner, neither knowing of the other (nor of
//! ROS); [`replay`] and [`transition`] are shared by everything that learns; [`record`] writes
//! and reads MCAP bags; [`rollout`], [`play`] and [`bench`] are command-line tools built on them.

pub mod bench;
pub mod config;
pub mod dac;
pub mod env;
pub mod learner;
pub mod play;
pub mod protocol;
pub mod record;
pub mod replay;
pub mod rollout;
pub mod ros;
pub mod train;
pub mod transition;
