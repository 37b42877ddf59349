//! Recording to MCAP and reading it back: rosbag2-style bag folders (the "ros2" MCAP profile,
//! CDR messages with ros2msg schemas, metadata.yaml) that ROS 2 tooling opens, and the rebuild of
//! a bag into the transitions the learner stored.
//!
//! - [`Recorder`] writes a bag: topics of dac_msgs types (and the robot-stack types robot
//!   mode records), file splits by size or duration, the open chunk flushed on a time bound so
//!   that a crash loses at most that much;
//! - [`rebuild`] reads bags back into [`Transition`](crate::transition::Transition)s, from the
//!   transitions topic or from the raw observation/reward topics through the learner's own join,
//!   reading a file a crash cut off up to its last complete chunk; [`rebuild_robot`] from a
//!   robot stack's topics through robot mode's own pairing;
//! - [`info`] tells what a bag holds.
//!
//! Nothing in `dac`, `env` or `replay` knows of this module; it builds on `protocol`'s message
//! types, join and pairing.

mod bag;
mod cdr;
mod chunk;
mod info;
mod metadata;
mod qos;
mod rebuild;
mod recorder;
mod robot_rebuild;
mod scan;
mod schema;
mod time;

pub use crate::protocol::convert::transition_message;
pub use bag::FileRead;
pub use info::{BagInfo, TopicInfo, info};
pub use metadata::{BagMetadata, FileEntry, TopicEntry};
pub use qos::Qos;
pub use rebuild::{
    EndedEpisode, RebuildSummary, Rebuilt, Source, ended_episodes, rebuild, rebuild_from,
    rebuild_robot,
};
pub use recorder::{Compression, Recorder, RecorderOptions, Stamped, Topic};
pub use robot_rebuild::{RobotLog, RobotObservation};
pub use scan::Truncation;
pub use time::{TimeRange, header_at, now_ns};
