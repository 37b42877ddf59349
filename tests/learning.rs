//! DAC learns: with the paper's networks (256-256, batch 256) on InvertedPendulum-v5 the
//! deterministic evaluation return reaches 950 within 20k env steps (fixed seed); the same run
//! with updates switched off does not, so the threshold measures learning.

use dac::train::config::{resolve, Overrides, Resolved};
use dac::train::Trainer;

const THRESHOLD: f64 = 950.0;
const BUDGET: u64 = 20_000;

fn pendulum(updates_per_step: u32) -> Resolved {
    let mut config = resolve(None, &Overrides { task: Some("InvertedPendulum-v5".into()), seed: Some(1), ..Default::default() }).unwrap();
    config.train.updates_per_step = updates_per_step;
    config
}

/// Trains in 1000-step slices until an evaluation reaches the threshold or the budget is spent;
/// returns the step at which it was reached and every evaluation return.
fn train_until_threshold(config: Resolved) -> (Option<u64>, Vec<f64>) {
    let mut trainer = Trainer::new(config).unwrap();
    while trainer.progress.env_steps < BUDGET {
        trainer.config.train.steps = trainer.progress.env_steps + 1000;
        trainer.run(|_| Ok(())).unwrap();
        let last = trainer.metrics.last().unwrap();
        if last.eval_return >= THRESHOLD {
            return (Some(last.env_steps), trainer.metrics.iter().map(|m| m.eval_return).collect());
        }
    }
    (None, trainer.metrics.iter().map(|m| m.eval_return).collect())
}

#[test]
fn dac_reaches_950_on_inverted_pendulum_within_20k_steps_and_needs_its_updates_to() {
    let (reached, evals) = train_until_threshold(pendulum(1));
    println!("with updates: reached {THRESHOLD} at {reached:?}; evaluations {evals:?}");
    assert!(reached.is_some(), "DAC did not reach {THRESHOLD} in {BUDGET} steps: {evals:?}");

    let (reached, evals) = train_until_threshold(pendulum(0));
    println!("without updates: evaluations {evals:?}");
    assert!(reached.is_none(), "the untrained policy reached the threshold: the test would not measure learning");
}
