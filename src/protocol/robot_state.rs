//! A robot's state messages read into observations: sensor_msgs/JointState by joint name
//! (the `JointFields` named, in the configured joint order, whatever order the message uses),
//! or a std_msgs/Float64MultiArray as it is; each checked for its size and for values finite as
//! float32. Robot mode reads its live messages so, and a rebuild the messages of a log.

use super::join::DropReason;
use super::msgs::{Float64MultiArray, JointState, Time};
use serde::{Deserialize, Serialize};

/// The JointState fields an observation is made of, each in `joint_names` order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointFields {
    Positions,
    PositionsVelocities,
    PositionsVelocitiesEfforts,
}

impl JointFields {
    pub fn count(self) -> usize {
        match self {
            JointFields::Positions => 1,
            JointFields::PositionsVelocities => 2,
            JointFields::PositionsVelocitiesEfforts => 3,
        }
    }
}

/// An observation read from a robot's state message.
pub struct Input {
    pub obs: Vec<f32>,
    /// The measured positions of the commanded joints.
    pub measured: Option<Vec<f64>>,
    /// The JointState's stamp, where it has one (not zero).
    pub stamp: Option<Time>,
}

/// The observation of an array message, as it is.
pub fn array_observation(message: &Float64MultiArray) -> Input {
    Input {
        obs: message.data.iter().map(|&v| v as f32).collect(),
        measured: None,
        stamp: None,
    }
}

/// The observation (`fields` of `joints`, looked up by name) and the measured positions of the
/// commanded joints (`measured`: their indices in `joints`).
pub fn joint_observation(
    message: &JointState,
    joints: &[String],
    fields: JointFields,
    measured: Option<&[usize]>,
) -> Result<Input, DropReason> {
    let mut indices = Vec::with_capacity(joints.len());
    for joint in joints {
        let mut named = message
            .name
            .iter()
            .enumerate()
            .filter(|(_, n)| *n == joint)
            .map(|(i, _)| i);
        match (named.next(), named.next()) {
            (Some(i), None) => indices.push(i),
            // Missing, or named twice: which value is the joint's cannot be told.
            _ => return Err(DropReason::WrongSize),
        }
    }
    let pick = |values: &[f64]| {
        indices
            .iter()
            .map(|&i| values.get(i).copied().ok_or(DropReason::WrongSize))
            .collect::<Result<Vec<f64>, _>>()
    };
    let positions = pick(&message.position)?;
    let mut obs: Vec<f32> = positions.iter().map(|&v| v as f32).collect();
    if fields != JointFields::Positions {
        obs.extend(pick(&message.velocity)?.iter().map(|&v| v as f32));
    }
    if fields == JointFields::PositionsVelocitiesEfforts {
        obs.extend(pick(&message.effort)?.iter().map(|&v| v as f32));
    }
    let measured = measured.map(|m| m.iter().map(|&i| positions[i]).collect());
    let stamp = message.header.stamp.clone();
    let stamped = stamp != Time::default();
    Ok(Input {
        obs,
        measured,
        stamp: stamped.then_some(stamp),
    })
}

/// The input if its observation has `size` values, all finite as float32.
pub fn checked(input: Input, size: usize) -> Result<Input, DropReason> {
    if input.obs.len() != size {
        Err(DropReason::WrongSize)
    } else if !input.obs.iter().all(|v| v.is_finite()) {
        Err(DropReason::NotFinite)
    } else {
        Ok(input)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message() -> JointState {
        JointState {
            name: vec!["b".into(), "a".into()],
            position: vec![2.0, 1.0],
            velocity: vec![20.0, 10.0],
            effort: vec![200.0, 100.0],
            ..JointState::default()
        }
    }

    #[test]
    fn joints_are_read_by_name_whatever_their_order() {
        let joints = ["a".to_string(), "b".to_string()];
        let read = |m: &JointState, fields| {
            joint_observation(m, &joints, fields, Some(&[1])).map(|i| (i.obs, i.measured))
        };
        assert_eq!(
            read(&message(), JointFields::PositionsVelocities),
            Ok((vec![1.0, 2.0, 10.0, 20.0], Some(vec![2.0])))
        );
        assert_eq!(
            read(&message(), JointFields::Positions),
            Ok((vec![1.0, 2.0], Some(vec![2.0])))
        );
        assert_eq!(
            read(&message(), JointFields::PositionsVelocitiesEfforts),
            Ok((vec![1.0, 2.0, 10.0, 20.0, 100.0, 200.0], Some(vec![2.0])))
        );
        // Positions only: fine when only positions are observed, short otherwise.
        let positions_only = JointState {
            velocity: vec![],
            effort: vec![],
            ..message()
        };
        assert_eq!(
            read(&positions_only, JointFields::Positions),
            Ok((vec![1.0, 2.0], Some(vec![2.0])))
        );
        assert_eq!(
            read(&positions_only, JointFields::PositionsVelocities),
            Err(DropReason::WrongSize)
        );
    }

    #[test]
    fn missing_and_twice_named_joints_are_dropped() {
        let joints = ["a".to_string(), "c".to_string()];
        assert_eq!(
            joint_observation(&message(), &joints, JointFields::Positions, None).map(|i| i.obs),
            Err(DropReason::WrongSize)
        );
        let twice = JointState {
            name: vec!["a".into(), "a".into()],
            ..message()
        };
        assert_eq!(
            joint_observation(&twice, &["a".to_string()], JointFields::Positions, None)
                .map(|i| i.obs),
            Err(DropReason::WrongSize)
        );
    }
}
