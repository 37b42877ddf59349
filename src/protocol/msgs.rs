//! Rust mirrors of the dac_msgs interfaces in msg/ and of the standard messages they use, as
//! plain serde structs (CDR serialises fields in declaration order, so the order is the wire
//! format). Each struct is declared through [`ros_message!`], which also records every field's
//! ROS type from its Rust type, so that a test can compare the structs with the .msg files.

use serde::de::{Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// The ROS interface type a Rust type serialises as.
pub trait RosType {
    fn ros_type() -> String;
}

macro_rules! primitive {
    ($($rust:ty => $ros:literal),* $(,)?) => {
        $(impl RosType for $rust {
            fn ros_type() -> String {
                $ros.to_string()
            }
        })*
    };
}

primitive!(bool => "bool", u32 => "uint32", u64 => "uint64", i32 => "int32", f32 => "float32", f64 => "float64", String => "string");

impl<T: RosType> RosType for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

/// A message type: its full ROS name and its fields (name, ROS type) in order.
pub trait RosMessage {
    const NAME: &'static str;
    fn fields() -> Vec<(&'static str, String)>;
}

thread_local! {
    static FLOATS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// A float32[] field, read into a Vec of exactly its length. A CDR sequence gives serde no
/// length hint, so a plain Vec would grow value by value (four reallocations for 17 values:
/// a third of a bag's rebuild); the values are gathered in a buffer each thread keeps instead.
fn float32_sequence<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<f32>, D::Error> {
    struct Floats;
    impl<'de> Visitor<'de> for Floats {
        type Value = Vec<f32>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a sequence of float32")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<f32>, A::Error> {
            FLOATS.with_borrow_mut(|values| {
                values.clear();
                while let Some(value) = seq.next_element()? {
                    values.push(value);
                }
                Ok(values.as_slice().to_vec())
            })
        }
    }
    deserializer.deserialize_seq(Floats)
}

macro_rules! ros_message {
    ($(#[$meta:meta])* $name:ident = $ros_name:literal { $($(#[$fmeta:meta])* $field:ident: $ty:ty),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        pub struct $name {
            $($(#[$fmeta])* pub $field: $ty),*
        }

        impl RosMessage for $name {
            const NAME: &'static str = $ros_name;
            fn fields() -> Vec<(&'static str, String)> {
                vec![$((stringify!($field), <$ty as RosType>::ros_type())),*]
            }
        }

        impl RosType for $name {
            fn ros_type() -> String {
                // Fields name other messages as pkg/Type.
                $ros_name.replace("/msg/", "/")
            }
        }
    };
}

ros_message!(
    /// builtin_interfaces/msg/Time.
    Time = "builtin_interfaces/msg/Time" { sec: i32, nanosec: u32 }
);

ros_message!(
    /// std_msgs/msg/Header.
    Header = "std_msgs/msg/Header" { stamp: Time, frame_id: String }
);

ros_message!(
    /// rosgraph_msgs/msg/Clock: sim time, on /clock.
    Clock = "rosgraph_msgs/msg/Clock" { clock: Time }
);

ros_message!(
    /// sensor_msgs/msg/JointState: a robot's joints by name, in any order.
    JointState = "sensor_msgs/msg/JointState" { header: Header, name: Vec<String>, position: Vec<f64>, velocity: Vec<f64>, effort: Vec<f64> }
);

ros_message!(
    /// std_msgs/msg/MultiArrayDimension.
    MultiArrayDimension = "std_msgs/msg/MultiArrayDimension" { label: String, size: u32, stride: u32 }
);

ros_message!(
    /// std_msgs/msg/MultiArrayLayout.
    MultiArrayLayout = "std_msgs/msg/MultiArrayLayout" { dim: Vec<MultiArrayDimension>, data_offset: u32 }
);

ros_message!(
    /// std_msgs/msg/Float64MultiArray: observations and commands of ros2_control-style stacks.
    Float64MultiArray = "std_msgs/msg/Float64MultiArray" { layout: MultiArrayLayout, data: Vec<f64> }
);

ros_message!(
    /// std_msgs/msg/Float64: a robot stack's reward.
    Float64 = "std_msgs/msg/Float64" { data: f64 }
);

ros_message!(
    /// std_msgs/msg/Bool: a robot stack's episode end.
    Bool = "std_msgs/msg/Bool" { data: bool }
);

ros_message!(
    /// One observation of one env after a reset or a step.
    Observation = "dac_msgs/msg/Observation" {
        header: Header,
        env_id: u32,
        episode: u64,
        step: u32,
        #[serde(deserialize_with = "float32_sequence")]
        data: Vec<f32>,
        /// In [-1, 1]: the action applied to reach this observation; empty at step 0.
        #[serde(deserialize_with = "float32_sequence")]
        applied_action: Vec<f32>,
        terminated: bool,
        truncated: bool,
    }
);

ros_message!(
    /// The reward of the step that led to the observation with the same (env_id, episode, step).
    Reward = "dac_msgs/msg/Reward" { header: Header, env_id: u32, episode: u64, step: u32, reward: f64 }
);

ros_message!(
    /// The learner's answer to an observation, in [-1, 1].
    Action = "dac_msgs/msg/Action" { header: Header, env_id: u32, episode: u64, step: u32, #[serde(deserialize_with = "float32_sequence")] data: Vec<f32> }
);

ros_message!(
    /// One transition the learner stored, as dac_msgs/Transition carries it (the learner's own
    /// form is [`crate::transition::Transition`]); `step` is that of `observation`.
    TransitionMsg = "dac_msgs/msg/Transition" {
        header: Header,
        env_id: u32,
        episode: u64,
        step: u32,
        #[serde(deserialize_with = "float32_sequence")]
        observation: Vec<f32>,
        #[serde(deserialize_with = "float32_sequence")]
        action: Vec<f32>,
        reward: f64,
        #[serde(deserialize_with = "float32_sequence")]
        next_observation: Vec<f32>,
        terminated: bool,
        truncated: bool,
    }
);

ros_message!(
    /// A sim's task and shapes, published once (transient-local).
    EnvInfo = "dac_msgs/msg/EnvInfo" {
        header: Header,
        task: String,
        env_id: u32,
        observation_size: u32,
        action_size: u32,
        action_low: Vec<f64>,
        action_high: Vec<f64>,
        /// Seconds of sim time per step.
        control_period: f64,
        /// 0 for no limit.
        max_episode_steps: u32,
    }
);

ros_message!(
    /// The learner's counters and learning figures.
    LearnerStats = "dac_msgs/msg/LearnerStats" {
        header: Header,
        env_steps: u64,
        updates: u64,
        episodes: u64,
        last_episode_return: f64,
        q1_loss: f64,
        q2_loss: f64,
        v_loss: f64,
        policy_loss: f64,
        ratio_loss: f64,
        alpha_loss: f64,
        alpha: f64,
        js_divergence: f64,
        policy_entropy: f64,
        updates_per_s: f64,
        dropped_lost: u64,
        dropped_late: u64,
        dropped_duplicate: u64,
        dropped_stale: u64,
        dropped_wrong_size: u64,
        dropped_not_finite: u64,
        updates_discarded: u64,
        transitions_removed: u64,
        learning_halted: bool,
        command_latency_p50_us: f64,
        command_latency_p99_us: f64,
        recording_dropped: u64,
        recording_stopped: bool,
        training_dropped: u64,
        checkpoints_failed: u64,
        dropped_malformed: u64,
    }
);

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn float_sequences_of_any_length_decode_whole_one_after_another() {
        for (n, m) in [(17, 6), (0, 0), (1, 200), (3, 1)] {
            let values = |k: usize, offset: f32| {
                (0..k)
                    .map(|i| i as f32 * 0.5 - offset)
                    .collect::<Vec<f32>>()
            };
            let t = TransitionMsg {
                observation: values(n, 1.0),
                action: values(m, 2.0),
                next_observation: values(n, 3.0),
                reward: 0.25,
                ..TransitionMsg::default()
            };
            let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&t).unwrap();
            assert_eq!(
                cdr_encoding::from_bytes::<TransitionMsg, byteorder::LittleEndian>(&bytes).unwrap(),
                (t.clone(), bytes.len())
            );
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(serde_json::from_str::<TransitionMsg>(&json).unwrap(), t);
        }
    }

    /// (name, type) of every field of a .msg file, comments and blank lines skipped.
    fn msg_fields(name: &str) -> Vec<(String, String)> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("msg/msg")
            .join(format!("{name}.msg"));
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        text.lines()
            .map(|line| line.split('#').next().unwrap().trim())
            .filter(|line| !line.is_empty())
            .map(|line| {
                let mut parts = line.split_whitespace();
                let (ty, field) = (
                    parts.next().unwrap(),
                    parts
                        .next()
                        .unwrap_or_else(|| panic!("{name}.msg: '{line}' has no field name")),
                );
                assert!(
                    parts.next().is_none(),
                    "{name}.msg: '{line}': defaults and constants are not used"
                );
                (field.to_string(), ty.to_string())
            })
            .collect()
    }

    fn check<M: RosMessage>() {
        let short = M::NAME.rsplit('/').next().unwrap();
        let rust: Vec<(String, String)> = M::fields()
            .into_iter()
            .map(|(n, t)| (n.to_string(), t))
            .collect();
        assert_eq!(
            rust,
            msg_fields(short),
            "{} differs from msg/msg/{short}.msg",
            M::NAME
        );
    }

    #[test]
    fn the_structs_mirror_the_msg_files_field_for_field() {
        check::<Observation>();
        check::<Reward>();
        check::<Action>();
        check::<TransitionMsg>();
        check::<EnvInfo>();
        check::<LearnerStats>();
    }

    #[test]
    fn every_msg_file_has_its_struct() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg/msg");
        let mut files: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        files.sort();
        let mut names = [
            Observation::NAME,
            Reward::NAME,
            Action::NAME,
            TransitionMsg::NAME,
            EnvInfo::NAME,
            LearnerStats::NAME,
        ]
        .map(|n| format!("{}.msg", n.rsplit('/').next().unwrap()));
        names.sort();
        assert_eq!(files, names);
    }

    #[test]
    fn the_standard_types_have_their_ros_layout() {
        assert_eq!(
            Header::fields(),
            vec![
                ("stamp", "builtin_interfaces/Time".to_string()),
                ("frame_id", "string".to_string())
            ]
        );
        assert_eq!(
            Time::fields(),
            vec![
                ("sec", "int32".to_string()),
                ("nanosec", "uint32".to_string())
            ]
        );
    }
}
