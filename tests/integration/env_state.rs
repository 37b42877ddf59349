//! Exact save/restore and seeding, for every task: a snapshot taken mid-episode continues exactly
//! like the uninterrupted env, in the same instance or a fresh one, reset-noise stream included.

use dac::env::{Env, Step, TASK_IDS, make};

/// A deterministic action sweeping the native box, different on every step and dimension.
fn action(env: &dyn Env, t: usize) -> Vec<f32> {
    let spec = env.spec();
    (0..spec.action_size)
        .map(|i| {
            let phase = ((t * 7 + i * 3) % 11) as f32 / 10.0;
            spec.action_low[i] + phase * (spec.action_high[i] - spec.action_low[i])
        })
        .collect()
}

/// Steps `n` times from step index `from`, resetting on episode end, and records everything.
fn play(env: &mut dyn Env, from: usize, n: usize) -> Vec<Step> {
    let mut steps = Vec::new();
    for t in from..from + n {
        let step = env.step(&action(env, t)).unwrap();
        let done = step.terminated || step.truncated;
        steps.push(step);
        if done {
            steps.push(Step {
                observation: env.reset(None),
                reward: f64::NAN,
                terminated: false,
                truncated: false,
            });
        }
    }
    steps
}

fn same(a: &[Step], b: &[Step]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.observation == y.observation
                && x.reward.to_bits() == y.reward.to_bits()
                && (x.terminated, x.truncated) == (y.terminated, y.truncated)
        })
}

#[test]
fn a_mid_episode_snapshot_continues_exactly() {
    for &task in TASK_IDS {
        let mut env = make(task, 3).unwrap();
        env.reset(None);
        play(env.as_mut(), 0, 37); // mid-episode, and between two delayed payouts
        let snapshot = env.snapshot();
        let uninterrupted = play(env.as_mut(), 37, 120);

        env.restore(&snapshot).unwrap();
        assert!(
            same(&play(env.as_mut(), 37, 120), &uninterrupted),
            "{task}: restore into the same env"
        );

        let mut fresh = make(task, 999).unwrap();
        fresh.restore(&snapshot).unwrap();
        assert!(
            same(&play(fresh.as_mut(), 37, 120), &uninterrupted),
            "{task}: restore into a fresh env"
        );

        // The snapshot survives serialisation (checkpoints store it as JSON).
        let text = serde_json::to_string(&snapshot).unwrap();
        let mut thawed = make(task, 0).unwrap();
        thawed
            .restore(&serde_json::from_str(&text).unwrap())
            .unwrap();
        assert!(
            same(&play(thawed.as_mut(), 37, 120), &uninterrupted),
            "{task}: restore after JSON"
        );
    }
}

#[test]
fn snapshots_of_another_task_are_refused() {
    let hopper = make("Hopper-v5", 0).unwrap();
    let mut walker = make("Walker2d-v5", 0).unwrap();
    let err = walker.restore(&hopper.snapshot()).unwrap_err().to_string();
    assert!(
        err.contains("Hopper-v5") && err.contains("Walker2d-v5"),
        "{err}"
    );
}

#[test]
fn the_same_seed_gives_the_same_episodes_and_another_seed_does_not() {
    for task in ["HalfCheetah-v5", "Ant-v5", "InvertedDoublePendulum-v5"] {
        let run = |seed| {
            let mut env = make(task, seed).unwrap();
            let first = env.reset(None);
            (first, play(env.as_mut(), 0, 30), env.reset(None))
        };
        let (a, b, c) = (run(5), run(5), run(6));
        assert_eq!(a.0, b.0);
        assert!(same(&a.1, &b.1));
        assert_eq!(a.2, b.2);
        assert_ne!(
            a.0, c.0,
            "{task}: a different seed gives different reset noise"
        );
    }
}

#[test]
fn stepping_before_reset_is_an_error_not_a_panic() {
    let mut env = make("Hopper-v5", 0).unwrap();
    assert!(env.step(&[0.0; 3]).is_err());
    env.reset(None);
    let err = env.step(&[0.0; 2]).unwrap_err().to_string();
    assert!(err.contains("2") && err.contains("3"), "{err}");
}
