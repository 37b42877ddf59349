//! `dac train`'s guarantees on small networks (so that they run in seconds): the same seed
//! gives the same run, save/load gives the same actions, and a run resumed from a mid-episode
//! checkpoint continues exactly like the uninterrupted one.

use dac::algorithm::policy_copy::PolicyCopy;
use dac::algorithm::{Alpha, Backend};
use dac::config::{Overrides, RunConfig, resolve};
use dac::learner::{Actor, Learner};
use dac::train::EnvironmentLoop;
use dac::train::metrics::MetricsRow;

fn small(task: &str, steps: u64, alpha: Alpha) -> RunConfig {
    let mut config = resolve(
        None,
        &Overrides {
            task: Some(task.into()),
            steps: Some(steps),
            seed: Some(3),
            alpha: Some(alpha),
            ..Overrides::default()
        },
    )
    .unwrap();
    config.dac.hidden = vec![32, 32];
    config.dac.batch_size = 32;
    config.train.warmup_steps = Some(300);
    config.train.learning_starts = 300;
    config.train.eval_interval = 250;
    config
}

/// Metrics without the wall-clock column.
pub fn timeless(rows: &[MetricsRow]) -> Vec<MetricsRow> {
    rows.iter()
        .cloned()
        .map(|r| MetricsRow {
            updates_per_s: 0.0,
            ..r
        })
        .collect()
}

/// The trained policy's actions at fixed observations (sampled ones draw on the actor's noise).
pub fn probe_actions(t: &mut EnvironmentLoop, deterministic: bool) -> Vec<Vec<f32>> {
    t.actor.policy.sync(&t.learner.dac);
    probe(&mut t.actor.policy, t.learner.dac.obs_size(), deterministic)
}

fn probe(actor: &mut PolicyCopy, obs_size: usize, deterministic: bool) -> Vec<Vec<f32>> {
    (0..10)
        .map(|i| {
            actor
                .act(
                    &(0..obs_size)
                        .map(|j| 0.1 * i as f32 - 0.05 * j as f32)
                        .collect::<Vec<_>>(),
                    deterministic,
                )
                .unwrap()
        })
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_run() {
    for alpha in [
        Alpha::Fixed(0.5),
        Alpha::Adaptive,
        Alpha::Fixed(1.0),
        Alpha::Fixed(0.0),
    ] {
        let run = || {
            let mut t = EnvironmentLoop::new(small("InvertedPendulum-v5", 800, alpha)).unwrap();
            t.run(|_| Ok(())).unwrap();
            t
        };
        let (mut a, mut b) = (run(), run());
        assert_eq!(timeless(&a.metrics), timeless(&b.metrics), "{alpha:?}");
        assert!(
            a.metrics
                .iter()
                .all(|m| m.stats.q1_loss.is_finite() && m.stats.policy_loss.is_finite()),
            "{alpha:?}: {:?}",
            a.metrics
        );
        assert_eq!(probe_actions(&mut a, false), probe_actions(&mut b, false));
        let mut other = EnvironmentLoop::new(RunConfig {
            train: dac::config::TrainConfig {
                seed: 4,
                ..small("InvertedPendulum-v5", 800, alpha).train
            },
            ..small("InvertedPendulum-v5", 800, alpha)
        })
        .unwrap();
        other.run(|_| Ok(())).unwrap();
        assert_ne!(
            timeless(&other.metrics),
            timeless(&a.metrics),
            "{alpha:?}: another seed, another run"
        );
    }
}

#[test]
fn save_and_load_give_identical_actions() {
    let mut t = EnvironmentLoop::new(small("InvertedPendulum-v5", 600, Alpha::Adaptive)).unwrap();
    t.run(|_| Ok(())).unwrap();
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    t.learner.save(dir).unwrap();
    t.actor.save(dir).unwrap();
    let loaded = Learner::load(dir, &t.config).unwrap();
    let mut actor = Actor::load(dir, &loaded.dac, &t.config).unwrap();
    assert_eq!(
        probe(&mut actor.policy, 4, true),
        probe_actions(&mut t, true)
    );
    // The noise generator is saved too: sampled actions agree as well.
    assert_eq!(
        probe(&mut actor.policy, 4, false),
        probe_actions(&mut t, false)
    );
    assert_eq!(loaded.dac.updates(), t.learner.dac.updates());
}

#[test]
fn a_resumed_run_continues_exactly() {
    for (task, alpha) in [
        ("InvertedPendulum-v5", Alpha::Fixed(0.5)),
        ("DelayedHopper-v5", Alpha::Adaptive),
        ("FourRoomMaze-v0", Alpha::Fixed(0.5)),
    ] {
        let mut straight = EnvironmentLoop::new(small(task, 900, alpha)).unwrap();
        straight.run(|_| Ok(())).unwrap();

        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let mut first = EnvironmentLoop::new(small(task, 613, alpha)).unwrap();
        first.run(|_| Ok(())).unwrap();
        assert!(
            first.progress.episode_step > 0,
            "{task}: the checkpoint must fall mid-episode"
        );
        assert!(
            first.learner.dac.updates() > 0,
            "{task}: and after training started"
        );
        first.save(dir).unwrap();
        drop(first);

        let mut resumed = EnvironmentLoop::resume(dir, Some(900), None).unwrap();
        resumed.run(|_| Ok(())).unwrap();
        assert_eq!(
            timeless(&resumed.metrics),
            timeless(&straight.metrics),
            "{task}"
        );
        assert_eq!(resumed.progress, straight.progress, "{task}");
        assert_eq!(resumed.visits, straight.visits, "{task}");
        assert_eq!(
            probe_actions(&mut resumed, false),
            probe_actions(&mut straight, false),
            "{task}"
        );
    }
}

/// `dac train --resume <run> --backend candle`: a run checkpointed on the native backend trains
/// on to its end on candle, with the same update schedule, and its checkpoint says candle.
#[test]
fn a_run_resumes_on_the_other_backend() {
    let dir = tempfile::tempdir().unwrap();
    let mut first =
        EnvironmentLoop::new(small("InvertedPendulum-v5", 613, Alpha::Fixed(0.5))).unwrap();
    first.run(|_| Ok(())).unwrap();
    first.save(dir.path()).unwrap();
    let updates_before = first.learner.dac.updates();
    drop(first);

    let mut resumed =
        EnvironmentLoop::resume(dir.path(), Some(900), Some(Backend::Candle)).unwrap();
    assert_eq!(resumed.learner.dac.config.backend, Backend::Candle);
    assert_eq!(resumed.learner.dac.updates(), updates_before);
    resumed.run(|_| Ok(())).unwrap();
    assert_eq!(resumed.progress.env_steps, 900);
    assert_eq!(resumed.learner.dac.updates(), updates_before + 900 - 613);
    resumed.save(dir.path()).unwrap();
    let again = EnvironmentLoop::resume(dir.path(), None, None).unwrap();
    assert_eq!(again.learner.dac.config.backend, Backend::Candle);
    assert_eq!(
        again.learner.dac.named_params().unwrap(),
        resumed.learner.dac.named_params().unwrap()
    );
}
