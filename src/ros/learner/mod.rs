//! `dac learner`, the DAC learner as a ROS 2 node, in one of two modes its `interface`
//! parameter picks: the dac_msgs step protocol with sims ([`dac_topics`]), or robot-stack mode
//! behind a ros2_control-style stack ([`robot`], its settings in [`robot_settings`], its command
//! limiter in [`command`]). Both act through the same [`policy`] (acting on the node's thread,
//! training on one of its own: [`updates`]) and put what they learn from into one [`sink`]
//! (training, the bag through [`bag_writer`], the live topic); [`options`] holds what either
//! is configured with and reports.

pub mod bag_writer;
pub mod command;
mod dac_topics;
pub mod options;
pub mod policy;
mod robot;
pub mod robot_settings;
mod sink;
mod updates;
mod worker;

pub use options::{Options, Pacing, PretrainFrom, Summary};

use crate::ros::args::RosArgs;
use anyhow::Result;
use robot_settings::Interface;

/// Runs the node until its limits, a signal or an error; its summary.
pub fn run(options: &Options, args: RosArgs) -> Result<Summary> {
    match options.node.interface {
        Interface::Dac => dac_topics::run(options, args),
        Interface::JointState | Interface::Array => robot::run(options, args),
    }
}
