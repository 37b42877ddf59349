//! The learner node's other modes over loopback DDS: real-time pacing, evaluation of a
//! checkpoint, shapes taken from the sim's EnvInfo, periodic checkpoints that survive a crash,
//! and learning paused by its parameter. Each test uses a domain id of its own.

use crate::common::{checkpoint_dir, domain, json, learner, no_drops, sim};
use dac::replay::ReplayBuffer;

#[test]
fn in_real_time_the_learner_keeps_up_and_trains_without_holding_the_sim() {
    let domain = domain(10);
    let learner = learner(
        &domain,
        &["--pacing", "realtime"],
        Some("InvertedPendulum-v5"),
        &[("train_threads", "1")],
    );
    let output = sim(
        &domain,
        "InvertedPendulum-v5",
        &["--rate", "200", "--steps", "1500", "--report-every", "2"],
    )
    .wait_with_output()
    .stdout;
    // The reports of each 2 s come first, one JSON line each; the summary is the last line.
    let lines: Vec<serde_json::Value> = output
        .split(|&b| b == b'\n')
        .filter(|line| !line.is_empty())
        .map(json)
        .collect();
    let (sim, windows) = lines.split_last().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    learner.signal(libc::SIGTERM);
    let node = json(&learner.wait_with_output().stdout);
    // In real time a reward that comes too late is a counted drop, never a wait: every step is
    // stored or counted lost, but for the few still awaiting their reward at the stop (at most
    // the join's window of 8).
    let (stored, lost) = (
        node["transitions"].as_u64().unwrap(),
        node["drops"]["lost"].as_u64().unwrap(),
    );
    assert!((1500 - 8..=1500).contains(&(stored + lost)), "{node}");
    assert!(stored >= 1400, "{node}");
    assert!(
        node["updates"].as_u64().unwrap() > 0,
        "training ran beside acting: {node}"
    );
    // The sim stepped on its own clock: every step was taken at the rate, each with an action.
    assert_eq!(sim["steps"], 1500, "{sim}");
    assert_eq!(sim["timeouts"], 0, "{sim}");
    assert!(sim["latency"]["count"].as_u64().unwrap() > 1000, "{sim}");
    // Each report covers its own period: together they are the run but for its unreported end.
    assert!(!windows.is_empty(), "no reports: {sim}");
    let total = |pointer: &str| -> u64 {
        windows
            .iter()
            .map(|w| w.pointer(pointer).and_then(|v| v.as_u64()).unwrap())
            .sum()
    };
    let (steps, answered) = (total("/window/steps"), total("/window/latency/count"));
    assert!(steps > 0 && steps <= 1500, "{windows:?}");
    assert!(
        answered <= sim["latency"]["count"].as_u64().unwrap(),
        "{windows:?}"
    );
    // One after the other, each from where the one before it ended (a report comes at the
    // sim's first step past its time, so a window can be a little shorter or longer).
    let at = |w: &serde_json::Value| w["window"]["at_s"].as_f64().unwrap();
    let seconds: f64 = windows
        .iter()
        .map(|w| w["window"]["seconds"].as_f64().unwrap())
        .sum();
    assert!(
        windows.windows(2).all(|p| at(&p[0]) < at(&p[1])),
        "{windows:?}"
    );
    assert!(
        (seconds - at(windows.last().unwrap())).abs() < 1e-6,
        "{windows:?}"
    );
}

/// Trains briefly in lockstep and returns the checkpoint's folder.
fn trained_checkpoint(domain: &str) -> std::path::PathBuf {
    let learner = learner(
        domain,
        &["--steps", "300"],
        Some("InvertedPendulum-v5"),
        &[],
    );
    let _sim = sim(domain, "InvertedPendulum-v5", &[]);
    assert!(learner.wait_with_output().status.success());
    checkpoint_dir(domain)
}

#[test]
fn evaluation_acts_deterministically_and_stores_nothing() {
    let domain = domain(11);
    let checkpoint = trained_checkpoint(&domain);
    let before = std::fs::read(checkpoint.join("replay.safetensors")).unwrap();
    let evaluate = |seed: &str| {
        let eval = learner(
            &domain,
            &["--episodes", "3", "--eval", checkpoint.to_str().unwrap()],
            Some("InvertedPendulum-v5"),
            &[("seed", seed)],
        );
        let _sim = sim(&domain, "InvertedPendulum-v5", &[]);
        let output = eval.wait_with_output();
        assert!(output.status.success());
        json(&output.stdout)
    };
    let (first, second) = (evaluate("4"), evaluate("9"));
    assert_eq!(first["updates"], 0, "{first}");
    assert_eq!(first["episodes"], 3);
    // The same sim, and the learner's noise seeded otherwise: a policy that sampled (or a
    // random warm-up) would act otherwise; a deterministic one plays the same episodes.
    assert_eq!(
        (&first["transitions"], &first["last_episode_return"]),
        (&second["transitions"], &second["last_episode_return"])
    );
    // Evaluating writes no checkpoint: the one evaluated (where it would write) is left as it was.
    assert_eq!(
        std::fs::read(checkpoint.join("replay.safetensors")).unwrap(),
        before
    );
}

#[test]
fn without_a_task_the_learner_takes_its_shapes_from_env_info() {
    let domain = domain(12);
    let learner = learner(&domain, &["--steps", "200"], None, &[]);
    let _sim = sim(&domain, "Hopper-v5", &[]);
    let output = learner.wait_with_output();
    assert!(output.status.success());
    let node = json(&output.stdout);
    assert_eq!(node["transitions"], 200, "{node}");
    assert_eq!(
        node["drops"],
        no_drops(),
        "Hopper's 11 observation and 3 action values fit"
    );
    let replay =
        ReplayBuffer::load(&checkpoint_dir(&domain).join("replay.safetensors"), 1000).unwrap();
    assert_eq!(replay.len(), 200);
    // And the task's defaults: Hopper's reward scale, not the default task's.
    let dac = dac::algorithm::Dac::load(&checkpoint_dir(&domain)).unwrap();
    assert_eq!(
        dac.config.reward_scale,
        dac::config::tasks::task_defaults("Hopper-v5")
            .unwrap()
            .reward_scale
    );
    assert_ne!(
        dac.config.reward_scale,
        dac::config::tasks::task_defaults("InvertedPendulum-v5")
            .unwrap()
            .reward_scale
    );
}

#[test]
fn periodic_checkpoints_survive_a_crash() {
    let domain = domain(13);
    let learner = learner(
        &domain,
        &[],
        Some("InvertedPendulum-v5"),
        &[("checkpoint_interval", "100")],
    );
    let sim = sim(&domain, "InvertedPendulum-v5", &["--steps", "450"]);
    assert_eq!(json(&sim.wait_with_output().stdout)["steps"], 450);
    learner.signal(libc::SIGKILL);
    drop(learner);
    // The last checkpoint before the kill holds the first 400 transitions (a multiple of 100).
    let replay =
        ReplayBuffer::load(&checkpoint_dir(&domain).join("replay.safetensors"), 1000).unwrap();
    assert_eq!(replay.len(), 400);
}

#[test]
fn paused_learning_stores_but_does_not_update() {
    let domain = domain(14);
    let learner = learner(
        &domain,
        &["--steps", "300"],
        Some("InvertedPendulum-v5"),
        &[("pause_learning", "true")],
    );
    let _sim = sim(&domain, "InvertedPendulum-v5", &[]);
    let node = json(&learner.wait_with_output().stdout);
    assert_eq!(node["transitions"], 300, "{node}");
    assert_eq!(node["updates"], 0, "{node}");
}
