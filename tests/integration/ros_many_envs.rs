//! The learner's state per env stays bounded whatever env ids the network brings: this test is
//! a peer that plays 150,000 one-step episodes, each under an env id never seen before, against
//! a real-time learner over loopback DDS. Every episode is answered and stored, and the
//! learner's resident memory grows by less than 8 MiB over the last 50,000 envs, where with the
//! per-env state unbounded it grows by about 60 MiB.
//!
//! Measured (2026-12-24): memory rises by about 30 MiB over the first 60,000-70,000 envs (with
//! recording on or off, and with the training queue a quarter of its size), then stays within
//! 40 KiB up to 130,000 envs; between 130,000 and 150,000, in 7 of 9 runs, it stepped once
//! more, by 1.5-5 MiB (with one malloc arena too). That step is not traced: nothing of ours
//! keeps per-env entries past 256 envs.

use crate::common::{domain, learner, peer_node};
use dac::protocol::msgs::{Action, Observation, Reward};
use dac::ros::node::{publish, reliable};
use std::time::{Duration, Instant};

const ENVS: u32 = 150_000;
/// Envs before the memory the rest is compared with.
const WARM_UP: u32 = 100_000;
/// Envs between two readings of the memory.
const READ_EVERY: u32 = 10_000;
/// Envs in flight at once: the peer sends their first observations, then waits for the answers
/// (two batches overlap in the learner, below the 256 envs it keeps state for).
const BATCH: u32 = 50;

#[test]
fn a_hundred_and_fifty_thousand_env_ids_leave_the_learner_s_memory_flat() {
    let domain = domain(17);
    // No updates and a small buffer: nothing but the per-env state could grow.
    let learner = learner(
        &domain,
        &[],
        Some("InvertedPendulum-v5"),
        &[
            ("pacing", "realtime"),
            ("learning_starts", "1000000000"),
            ("replay_capacity", "1000"),
        ],
    );
    let mut node = peer_node("many_envs_sim", &domain);
    let observations = node
        .publisher::<Observation>("observation", "dac_msgs/Observation", reliable(1000))
        .unwrap();
    let rewards = node
        .publisher::<Reward>("reward", "dac_msgs/Reward", reliable(1000))
        .unwrap();
    let actions = node
        .subscription::<Action>("action", "dac_msgs/Action", reliable(1000))
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    while actions.get_publisher_count(&node.node) == 0
        || observations.get_subscription_count(&node.node) == 0
        || rewards.get_subscription_count(&node.node) == 0
    {
        assert!(Instant::now() < deadline, "the learner never appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    let data = vec![0.01f32, -0.02, 0.03, 0.0];
    let mut rss_at = Vec::new();
    for first in (0..ENVS).step_by(BATCH as usize) {
        let envs = first..first + BATCH;
        for env_id in envs.clone() {
            let start = Observation {
                env_id,
                data: data.clone(),
                ..Observation::default()
            };
            publish(&observations, start).unwrap();
        }
        let mut answered = 0;
        let deadline = Instant::now() + Duration::from_secs(30);
        while answered < BATCH {
            match actions.take() {
                Ok(Some((action, _))) if envs.contains(&action.env_id) => {
                    answered += 1;
                    let reward = Reward {
                        env_id: action.env_id,
                        step: 1,
                        reward: 1.0,
                        ..Reward::default()
                    };
                    publish(&rewards, reward).unwrap();
                    let end = Observation {
                        env_id: action.env_id,
                        step: 1,
                        data: data.clone(),
                        applied_action: action.data,
                        terminated: true,
                        ..Observation::default()
                    };
                    publish(&observations, end).unwrap();
                }
                Ok(Some(_)) => {}
                _ => {
                    assert!(Instant::now() < deadline, "envs {first}.. not answered");
                    std::thread::sleep(Duration::from_micros(200));
                }
            }
        }
        if (first + BATCH).is_multiple_of(READ_EVERY) {
            // What is in flight is stored before the memory is read.
            std::thread::sleep(Duration::from_millis(500));
            rss_at.push(rss_kib(learner.id()));
        }
    }
    learner.signal(libc::SIGTERM);
    let summary = crate::common::json(&learner.wait_with_output().stdout);
    assert_eq!(summary["episodes"], u64::from(ENVS), "{summary}");
    assert_eq!(summary["transitions"], u64::from(ENVS), "{summary}");
    eprintln!("RSS every 10,000 envs: {rss_at:?} KiB");
    let warm_samples = (WARM_UP / READ_EVERY) as usize;
    let (warm, later) = (
        rss_at[warm_samples - 1],
        *rss_at[warm_samples..].iter().max().unwrap(),
    );
    assert!(
        later.saturating_sub(warm) < 8 * 1024,
        "RSS every 10,000 envs: {rss_at:?} KiB"
    );
}

/// The resident set of process `pid`, in KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}
