//! Transitions out to Python's offline-RL tools: a D4RL-style `.npz` ([`npz`]) and a Minari
//! dataset ([`minari`]).

pub mod minari;
pub mod npz;

use crate::transition::Transition;
use anyhow::{Result, bail};

/// The observation and action sizes all of `transitions` share; an error if there are none or
/// they differ.
fn shapes(transitions: &[Transition]) -> Result<(usize, usize)> {
    let Some(first) = transitions.first() else {
        bail!("no transitions to export")
    };
    let (o, a) = (first.observation.len(), first.action.len());
    if let Some(t) = transitions
        .iter()
        .find(|t| t.observation.len() != o || t.next_observation.len() != o || t.action.len() != a)
    {
        bail!(
            "transitions of two shapes ({o} and {} observation, {a} and {} action values): one env's at a time",
            t.observation.len(),
            t.action.len()
        );
    }
    Ok((o, a))
}
