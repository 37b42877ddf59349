//! A recorded topic's offered QoS, written as rosbag2 writes it: a YAML list of profiles (as a
//! string, the metadata.yaml version 8 form that every rosbag2 reader and rosbags accept) in
//! the MCAP channel metadata "offered_qos_profiles" and in metadata.yaml. `ros2 bag play`
//! offers the topic again with this QoS.

/// The QoS a topic was published with (history keep-last, deadline, lifespan and liveliness at
/// their defaults, as every publisher of this project has them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local (else volatile): late joiners get the last samples.
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: u32,
}

impl Default for Qos {
    /// rclpy's default and the project's per-step topics: reliable, volatile, keep-last 10.
    fn default() -> Self {
        Self {
            reliable: true,
            transient_local: false,
            depth: 10,
        }
    }
}

impl Qos {
    /// The profile list as rosbag2 serialises it, with rmw's enum values (history 1 keep last;
    /// reliability 1 reliable, 2 best effort; durability 1 transient local, 2 volatile;
    /// liveliness 1 automatic) and rmw's infinite duration for deadline, lifespan and lease.
    pub fn to_rosbag2_yaml(&self) -> String {
        let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: 1\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: 1\n  liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable { 1 } else { 2 },
            if self.transient_local { 1 } else { 2 },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_yaml_parses_into_one_profile_with_the_rmw_values() {
        let text = Qos {
            reliable: false,
            transient_local: true,
            depth: 3,
        }
        .to_rosbag2_yaml();
        let docs = yaml_rust2::YamlLoader::load_from_str(&text).unwrap();
        let profile = &docs[0][0];
        assert_eq!(
            (profile["history"].as_i64(), profile["depth"].as_i64()),
            (Some(1), Some(3))
        );
        assert_eq!(
            (
                profile["reliability"].as_i64(),
                profile["durability"].as_i64()
            ),
            (Some(2), Some(1))
        );
        assert_eq!(profile["deadline"]["nsec"].as_i64(), Some(854775807));
        assert_eq!(
            profile["avoid_ros_namespace_conventions"].as_bool(),
            Some(false)
        );
    }
}
