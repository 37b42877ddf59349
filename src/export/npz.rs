//! A D4RL-style dict of arrays in one `.npz` (numpy's zip of `.npy` files), the layout d3rlpy,
//! CORL and D4RL's `qlearning_dataset` read.

use super::shapes;
use crate::transition::Transition;
use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use std::path::Path;

/// The arrays, by name, in the order they are written: N transitions of O observation and A
/// action values.
/// - `observations`, `next_observations`: (N, O) float32; `actions`: (N, A) float32, in
///   [-1, 1] as the learner stores them.
/// - `rewards`: (N,) float64, as the bags hold them (the learner reads them as float32).
/// - `terminals`, `timeouts`: (N,) uint8, 0 or 1: terminated, truncated (D4RL's names).
/// - `env_ids` (N,) uint32, `episodes` (N,) int64, `steps` (N,) uint32: where each came from.
pub const NPZ_ARRAYS: [&str; 9] = [
    "observations",
    "actions",
    "rewards",
    "next_observations",
    "terminals",
    "timeouts",
    "env_ids",
    "episodes",
    "steps",
];

/// Writes `transitions` into the `.npz` file `path` (replaced if it exists).
pub fn write_npz(transitions: &[Transition], path: &Path) -> Result<()> {
    let (o, a) = shapes(transitions)?;
    let n = transitions.len();
    let rows = |values: fn(&Transition) -> &[f32], width: usize| {
        let flat: Vec<f32> = transitions
            .iter()
            .flat_map(|t| values(t).to_vec())
            .collect();
        Tensor::from_vec(flat, (n, width), &Device::Cpu)
    };
    let column = |value: fn(&Transition) -> u8| {
        Tensor::from_vec(transitions.iter().map(value).collect(), n, &Device::Cpu)
    };
    let episodes = transitions
        .iter()
        .map(|t| i64::try_from(t.episode))
        .collect::<Result<Vec<i64>, _>>()
        .context("an episode index past int64's range")?;
    let arrays = [
        rows(|t| &t.observation, o)?,
        rows(|t| &t.action, a)?,
        Tensor::from_vec(
            transitions.iter().map(|t| t.reward).collect::<Vec<f64>>(),
            n,
            &Device::Cpu,
        )?,
        rows(|t| &t.next_observation, o)?,
        column(|t| t.terminated.into())?,
        column(|t| t.truncated.into())?,
        Tensor::from_vec(
            transitions.iter().map(|t| t.env_id).collect::<Vec<u32>>(),
            n,
            &Device::Cpu,
        )?,
        Tensor::from_vec(episodes, n, &Device::Cpu)?,
        Tensor::from_vec(
            transitions.iter().map(|t| t.step).collect::<Vec<u32>>(),
            n,
            &Device::Cpu,
        )?,
    ];
    let named: Vec<(&str, &Tensor)> = NPZ_ARRAYS.iter().copied().zip(&arrays).collect();
    Tensor::write_npz(&named, path).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transition(i: u32) -> Transition {
        Transition {
            env_id: i % 2,
            episode: u64::from(i / 3),
            step: i % 3,
            observation: vec![i as f32, -0.5],
            action: vec![0.25 * i as f32],
            reward: 1.0 / 3.0 + f64::from(i),
            next_observation: vec![i as f32 + 1.0, f32::MIN_POSITIVE],
            terminated: i == 2,
            truncated: i == 4,
        }
    }

    #[test]
    fn every_value_reads_back_from_the_npz() {
        let ts: Vec<Transition> = (0..5).map(transition).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.npz");
        write_npz(&ts, &path).unwrap();
        let read: std::collections::HashMap<String, Tensor> =
            Tensor::read_npz(&path).unwrap().into_iter().collect();
        assert_eq!(read.len(), NPZ_ARRAYS.len());
        let f32s = |name: &str| read[name].to_vec2::<f32>().unwrap();
        let obs: Vec<Vec<f32>> = ts.iter().map(|t| t.observation.clone()).collect();
        assert_eq!(f32s("observations"), obs);
        let next: Vec<Vec<f32>> = ts.iter().map(|t| t.next_observation.clone()).collect();
        assert_eq!(f32s("next_observations"), next);
        let actions: Vec<Vec<f32>> = ts.iter().map(|t| t.action.clone()).collect();
        assert_eq!(f32s("actions"), actions);
        let rewards: Vec<f64> = ts.iter().map(|t| t.reward).collect();
        assert_eq!(read["rewards"].to_vec1::<f64>().unwrap(), rewards);
        assert_eq!(read["terminals"].to_vec1::<u8>().unwrap(), [0, 0, 1, 0, 0]);
        assert_eq!(read["timeouts"].to_vec1::<u8>().unwrap(), [0, 0, 0, 0, 1]);
        assert_eq!(read["env_ids"].to_vec1::<u32>().unwrap(), [0, 1, 0, 1, 0]);
        assert_eq!(read["episodes"].to_vec1::<i64>().unwrap(), [0, 0, 0, 1, 1]);
        assert_eq!(read["steps"].to_vec1::<u32>().unwrap(), [0, 1, 2, 0, 1]);
    }

    #[test]
    fn nothing_or_two_shapes_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.npz");
        assert!(write_npz(&[], &path).is_err());
        let mut other = transition(1);
        other.observation.push(0.0);
        let error = write_npz(&[transition(0), other], &path).unwrap_err();
        assert!(format!("{error}").contains("two shapes"), "{error}");
        assert!(!path.exists());
    }
}
