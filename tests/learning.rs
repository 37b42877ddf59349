//! What the learner is for, measured: with the default networks (256-256, batch 256) and the
//! task's default config, DAC's deterministic evaluation return on InvertedPendulum-v5 reaches
//! 950 within 20k env steps (seed 0); the same run with updates switched off does not, so the
//! threshold measures learning rather than an easy task.

use dac::config::{Overrides, resolve};
use dac::train::EnvironmentLoop;

const STEPS: u64 = 20_000;
const THRESHOLD: f64 = 950.0;

/// The best evaluation return over the run (evaluations every 1000 steps), which stops at the
/// first evaluation that reaches the threshold (the rest of the run could not change the
/// verdict).
fn best_eval_return(updates_per_step: u32) -> f64 {
    let overrides = Overrides {
        task: Some("InvertedPendulum-v5".into()),
        steps: Some(STEPS),
        seed: Some(0),
        ..Overrides::default()
    };
    let mut config = resolve(None, &overrides).unwrap();
    assert_eq!(
        (config.dac.hidden.as_slice(), config.dac.batch_size),
        (&[256, 256][..], 256),
        "the default networks"
    );
    config.train.updates_per_step = updates_per_step;
    let mut trainer = EnvironmentLoop::new(config).unwrap();
    let best = |t: &EnvironmentLoop| {
        t.metrics
            .iter()
            .map(|m| m.eval_return)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let ran = trainer.run(|t| {
        if best(t) >= THRESHOLD {
            return Err(Reached.into());
        }
        Ok(())
    });
    if let Err(e) = ran {
        assert!(e.is::<Reached>(), "the run failed: {e:#}");
    }
    best(&trainer)
}

/// What stops a run early: the threshold is reached.
#[derive(Debug)]
struct Reached;

impl std::fmt::Display for Reached {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the threshold is reached")
    }
}

impl std::error::Error for Reached {}

#[test]
fn dac_learns_inverted_pendulum_within_20k_steps_and_not_without_updates() {
    let trained = best_eval_return(1);
    assert!(
        trained >= THRESHOLD,
        "best evaluation return {trained} within {STEPS} steps"
    );
    let untrained = best_eval_return(0);
    assert!(
        untrained < THRESHOLD,
        "without updates the policy must not balance: {untrained}"
    );
}
