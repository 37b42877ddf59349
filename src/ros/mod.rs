//! The ROS 2 side of the product: the nodes (`dac sim` in [`sim`], on dac_msgs or as a ros2_control robot, `dac learner` in
//! [`learner`]) and what they share — a node with its parameters, QoS overrides and graph
//! conformance ([`node`], [`qos_events`], [`type_description`], [`type_hash`]), rcl's
//! `--ros-args` ([`args`]), DDS Security as SROS2 sets it up ([`security`], and its keystores,
//! `keystore`), logging to stderr and /rosout ([`logging`]), signals ([`shutdown`]) and latency
//! statistics ([`latency`]). The messages themselves are in [`crate::protocol`].

pub mod args;
#[cfg(feature = "security")]
pub mod keystore;
pub mod latency;
pub mod learner;
pub mod logging;
pub mod node;
pub mod qos_events;
pub mod reader_events;
pub mod security;
pub mod shutdown;
pub mod sim;
pub mod type_description;
pub mod type_hash;
