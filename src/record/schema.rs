//! The MCAP schemas of the recorded types, in the "ros2msg" encoding that rosbag2 writes and that
//! rosbags, mcap-ros2-support and Foxglove parse: the type's .msg text, then for every type it
//! uses (depth first, each once) a line of 80 '=', a line "MSG: pkg/Type" and that definition.
//!
//! The dac_msgs texts are the msg/ files themselves (so a schema can never drift from the
//! package); the standard types they use, and those of a robot stack that robot mode records
//! (ros_msgs/), are copied from their ROS 2 Jazzy packages.

use anyhow::{Result, bail};

/// std_msgs/msg/Header.msg as ROS 2 ships it.
const HEADER: &str = "\
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
";

/// builtin_interfaces/msg/Time.msg as ROS 2 ships it.
const TIME: &str = "\
# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component.
# e.g.
# The time -1.5 seconds is represented as {sec: -2, nanosec: 5e8}
# The time 1.5 seconds is represented as {sec: 1, nanosec: 5e8}
uint32 nanosec
";

/// Every definition a recorded type may need, by full name.
const DEFINITIONS: &[(&str, &str)] = &[
    (
        "dac_msgs/msg/Observation",
        include_str!("../../msg/msg/Observation.msg"),
    ),
    (
        "dac_msgs/msg/Reward",
        include_str!("../../msg/msg/Reward.msg"),
    ),
    (
        "dac_msgs/msg/Action",
        include_str!("../../msg/msg/Action.msg"),
    ),
    (
        "dac_msgs/msg/Transition",
        include_str!("../../msg/msg/Transition.msg"),
    ),
    (
        "dac_msgs/msg/EnvInfo",
        include_str!("../../msg/msg/EnvInfo.msg"),
    ),
    (
        "dac_msgs/msg/LearnerStats",
        include_str!("../../msg/msg/LearnerStats.msg"),
    ),
    ("std_msgs/msg/Header", HEADER),
    ("builtin_interfaces/msg/Time", TIME),
    // A robot stack's topics, which robot mode records raw.
    (
        "sensor_msgs/msg/JointState",
        include_str!("ros_msgs/sensor_msgs_JointState.msg"),
    ),
    (
        "std_msgs/msg/Float64MultiArray",
        include_str!("ros_msgs/std_msgs_Float64MultiArray.msg"),
    ),
    (
        "std_msgs/msg/MultiArrayLayout",
        include_str!("ros_msgs/std_msgs_MultiArrayLayout.msg"),
    ),
    (
        "std_msgs/msg/MultiArrayDimension",
        include_str!("ros_msgs/std_msgs_MultiArrayDimension.msg"),
    ),
    (
        "std_msgs/msg/Float64",
        include_str!("ros_msgs/std_msgs_Float64.msg"),
    ),
    (
        "std_msgs/msg/Bool",
        include_str!("ros_msgs/std_msgs_Bool.msg"),
    ),
];

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// The ros2msg schema text of `type_name` ("pkg/msg/Type").
pub fn ros2msg(type_name: &str) -> Result<String> {
    let mut text = definition(type_name)?.to_string();
    let mut seen = vec![type_name.to_string()];
    for dependency in dependencies(type_name, &mut seen)? {
        text.push_str(&format!(
            "\n{}\nMSG: {}\n{}",
            "=".repeat(80),
            dependency.replace("/msg/", "/"),
            definition(&dependency)?
        ));
    }
    Ok(text)
}

fn definition(type_name: &str) -> Result<&'static str> {
    match DEFINITIONS.iter().find(|(name, _)| *name == type_name) {
        Some((_, text)) => Ok(text),
        None => bail!("no message definition for {type_name}"),
    }
}

/// The types `type_name` uses, depth first, leaving out those in `seen` (and adding them).
fn dependencies(type_name: &str, seen: &mut Vec<String>) -> Result<Vec<String>> {
    let package = type_name.split('/').next().unwrap_or_default();
    let mut out = Vec::new();
    for line in definition(type_name)?.lines() {
        let Some(field_type) = line
            .split('#')
            .next()
            .and_then(|l| l.split_whitespace().next())
        else {
            continue;
        };
        // "float32[]", "int32[3]", "string<=8": the element type is what names a message.
        let base = field_type.split(['[', '<']).next().unwrap_or(field_type);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let full = match base.split_once('/') {
            Some((pkg, name)) => format!("{pkg}/msg/{name}"),
            None => format!("{package}/msg/{base}"),
        };
        if !seen.contains(&full) {
            seen.push(full.clone());
            out.push(full.clone());
            out.extend(dependencies(&full, seen)?);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schema_holds_the_msg_text_then_each_dependency_once() {
        let schema = ros2msg("dac_msgs/msg/Transition").unwrap();
        let sections: Vec<&str> = schema.split(&format!("\n{}\n", "=".repeat(80))).collect();
        assert_eq!(sections.len(), 3);
        assert_eq!(sections[0], include_str!("../../msg/msg/Transition.msg"));
        assert!(
            sections[1].starts_with("MSG: std_msgs/Header\n")
                && sections[1].contains("builtin_interfaces/Time stamp")
        );
        assert!(
            sections[2].starts_with("MSG: builtin_interfaces/Time\n")
                && sections[2].ends_with("uint32 nanosec\n")
        );
    }

    #[test]
    fn every_dac_message_has_a_schema_and_unknown_types_are_an_error() {
        for (name, _) in DEFINITIONS {
            assert!(ros2msg(name).is_ok(), "{name}");
        }
        assert!(
            ros2msg("sensor_msgs/msg/Imu")
                .unwrap_err()
                .to_string()
                .contains("sensor_msgs/msg/Imu")
        );
    }
}
