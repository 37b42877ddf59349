//! `dac learner`, the DAC learner as a ROS 2 node, in one of two modes its `interface`
//! parameter picks: the dac_msgs step protocol with sims ([`dac_topics`]), or robot-stack mode
//! behind a ros2_control-style stack ([`robot`], its settings in [`robot_settings`], its command
//! limiter in [`command`]). Both act through the same [`agent`] (its actor on the node's thread,
//! its learner on one of its own: [`learner_thread`]) and put what they learn from into one [`sink`]
//! (training, the bag through [`bag_writer`], the live topic); [`options`] holds what either
//! is configured with and reports.

pub mod agent;
pub mod bag_writer;
pub mod command;
mod dac_topics;
mod learner_thread;
pub mod options;
mod robot;
pub mod robot_settings;
mod sink;
mod worker;

pub use options::{LearnerOptions, LearnerSummary, Pacing, PretrainFrom};

use crate::ros::args::RosArgs;
use anyhow::Result;
use robot_settings::Interface;

/// Runs the node until its limits, a signal or an error; its summary.
pub fn run(options: &LearnerOptions, args: RosArgs) -> Result<LearnerSummary> {
    // A signal from here on is a request to stop, also while the node starts (a secured one
    // can take seconds) and waits for its sims.
    crate::ros::shutdown::install();
    match options.node.interface {
        Interface::Dac => dac_topics::run(options, args),
        Interface::JointState | Interface::Array => robot::run(options, args),
    }
}
