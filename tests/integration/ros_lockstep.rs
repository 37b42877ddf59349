//! `dac sim` and `dac learner` as two processes over loopback DDS, in lockstep: every step
//! joins with no drop, and the run learns exactly what `dac train` learns with the same seed
//! and config (only the transport differs). Each test uses a domain id of its own.

use crate::common::{self, domain, json, learner, no_drops, sim};

const STEPS: u64 = common::LOCKSTEP_STEPS;

#[test]
fn a_lockstep_run_over_dds_equals_dac_train() {
    let domain = domain(0);
    let learner = learner(
        &domain,
        &["--steps", &STEPS.to_string()],
        Some("InvertedPendulum-v5"),
        &[],
    );
    let sim_args = [
        "sim",
        "--task",
        "InvertedPendulum-v5",
        "--seed",
        "4",
        "--ros-args",
        "-p",
        "action_timeout:=5.0",
        "-r",
        "__node:=sim_under_test",
    ];
    let _sim = common::spawn(&domain, &sim_args.map(String::from));
    let output = learner.wait_with_output();
    assert!(output.status.success());
    let node = json(&output.stdout);
    assert_eq!(node["transitions"], STEPS);
    assert_eq!(node["drops"], no_drops());

    common::assert_equals_dac_train(&node, "InvertedPendulum-v5", STEPS);
}

#[test]
fn fifty_hopper_episodes_in_lockstep_with_training_lose_nothing() {
    let domain = domain(1);
    let learner = learner(&domain, &["--episodes", "50"], Some("Hopper-v5"), &[]);
    let _sim = sim(&domain, "Hopper-v5", &[]);
    let output = learner.wait_with_output();
    assert!(output.status.success());
    let node = json(&output.stdout);
    assert_eq!(node["episodes"], 50);
    assert!(
        node["updates"].as_u64().unwrap() > 0,
        "training ran: {node}"
    );
    assert_eq!(node["drops"], no_drops());
}

#[test]
fn a_sim_restarted_mid_run_is_picked_up() {
    let domain = domain(2);
    let learner = learner(
        &domain,
        &["--steps", "400"],
        Some("InvertedPendulum-v5"),
        &[],
    );
    // The first sim stops after 137 steps, in the middle of an episode, and never finishes it.
    let first = sim(&domain, "InvertedPendulum-v5", &["--steps", "137"]);
    let first = first.wait_with_output();
    assert_eq!(json(&first.stdout)["steps"], 137);
    let _second = sim(&domain, "InvertedPendulum-v5", &[]);
    let output = learner.wait_with_output();
    assert!(output.status.success());
    let node = json(&output.stdout);
    assert_eq!(node["transitions"], 400, "{node}");
    // Only the first sim's last step can be lost (its reward may not have been joined); its
    // episode is cut short, and the restarted sim's episodes join from their start.
    let drops = &node["drops"];
    assert!(drops["lost"].as_u64().unwrap() <= 1, "{node}");
    for reason in [
        "late",
        "duplicate",
        "stale",
        "wrong_size",
        "not_finite",
        "malformed",
    ] {
        assert_eq!(drops[reason], 0, "{reason}: {node}");
    }
}

#[test]
fn sigterm_stops_the_learner_cleanly_and_leaves_a_checkpoint() {
    let domain = domain(3);
    let learner = learner(&domain, &[], Some("InvertedPendulum-v5"), &[]);
    let _sim = sim(&domain, "InvertedPendulum-v5", &[]);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    learner.signal(libc::SIGTERM);
    let output = learner.wait_with_output();
    assert!(output.status.success(), "a clean exit on SIGTERM");
    let node = json(&output.stdout);
    let transitions = node["transitions"].as_u64().unwrap();
    assert!(transitions > 0, "{node}");
    let checkpoint = common::checkpoint_dir(&domain);
    let dac = dac::algorithm::Dac::load(&checkpoint).unwrap();
    assert_eq!(dac.updates(), node["updates"].as_u64().unwrap());
    let replay =
        dac::replay::ReplayBuffer::load(&checkpoint.join("replay.safetensors"), 1_000_000).unwrap();
    assert_eq!(
        replay.len() as u64,
        transitions,
        "every stored transition is in the checkpoint"
    );
}

#[test]
fn several_sims_feed_one_learner_without_drops() {
    let domain = domain(4);
    let learner = learner(
        &domain,
        &["--steps", "900"],
        Some("InvertedPendulum-v5"),
        &[],
    );
    let _sims: Vec<common::Guard> = (0..3)
        .map(|id| {
            sim(
                &domain,
                "InvertedPendulum-v5",
                &["--env-id", &id.to_string()],
            )
        })
        .collect();
    let output = learner.wait_with_output();
    assert!(output.status.success());
    let node = json(&output.stdout);
    assert_eq!(node["transitions"], 900, "{node}");
    assert_eq!(node["drops"], no_drops());
    assert!(node["episodes"].as_u64().unwrap() >= 3, "{node}");
}
