//! The one transition type shared by the trainer, the nodes, the recorder and the bag reader.

use serde::{Deserialize, Serialize};

/// Observation(e, t), the action applied after it (in [-1, 1]), the reward of that step, and
/// Observation(e, t + 1) with its flags.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    pub env_id: u32,
    pub episode: u64,
    /// The step of `observation` (0 right after a reset).
    pub step: u32,
    pub observation: Vec<f32>,
    pub action: Vec<f32>,
    pub reward: f64,
    pub next_observation: Vec<f32>,
    /// The task ended: no bootstrapping from `next_observation`.
    pub terminated: bool,
    /// The episode was cut (time limit or a lost link): bootstrapping continues.
    pub truncated: bool,
}
