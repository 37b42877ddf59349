//! `dac env play`: a quick look at a task under uniform random actions (episode lengths and
//! returns), the smallest end-to-end run of a task.

use crate::env;
use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct Episode {
    pub steps: u32,
    pub episode_return: f64,
    pub terminated: bool,
}

/// Plays `episodes` episodes with actions drawn uniformly from the native box; calls `report`
/// after each.
pub fn play(task: &str, episodes: usize, seed: u64, mut report: impl FnMut(usize, &Episode)) -> Result<Vec<Episode>> {
    let mut env = env::make(task, seed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let (low, high) = (env.spec().action_low.clone(), env.spec().action_high.clone());
    let mut out = Vec::new();
    for index in 0..episodes {
        env.reset(None);
        let mut episode = Episode { steps: 0, episode_return: 0.0, terminated: false };
        loop {
            let action: Vec<f32> = low.iter().zip(&high).map(|(&lo, &hi)| rng.random_range(lo..=hi)).collect();
            let step = env.step(&action)?;
            episode.steps += 1;
            episode.episode_return += step.reward;
            if step.terminated || step.truncated {
                episode.terminated = step.terminated;
                break;
            }
        }
        report(index, &episode);
        out.push(episode);
    }
    Ok(out)
}
