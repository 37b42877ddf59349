//! The ROS 2 side of the product: message types mirroring msg/ (dac_msgs) and the standard
//! packages the nodes speak, the step protocol's join of observations and rewards, and the
//! standard `--ros-args` command-line section.

pub mod args;
pub mod command;
pub mod latency;
pub mod learner_node;
pub mod learning;
pub mod logging;
pub mod node;
pub mod qos_events;
pub mod recording;
pub mod robot;
pub mod shutdown;
pub mod sim;
pub mod training;
pub mod type_description;
pub mod type_hash;
