//! The learner node against a misbehaving sim over loopback DDS: this test is the peer, with
//! its own ros2-client node, and sends an observation of the wrong size, NaN and infinite
//! values and a duplicate reward between valid steps. Each is dropped and counted by reason, and every valid
//! step is still stored and answered. Then, to a learner with no task, EnvInfos that do not
//! decode or announce sizes past the limits before a good one: refused and counted, not fatal.

use crate::common::{domain, peer_node};
use dac::protocol::msgs::{Action, EnvInfo, Observation, Reward};
use dac::ros::node::{RosNode, latched, publish, reliable};
use ros2_client::Publisher;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn observation(step: u32, data: Vec<f32>) -> Observation {
    let applied_action = if step == 0 { vec![] } else { vec![0.5] };
    Observation {
        episode: 0,
        step,
        data,
        applied_action,
        ..Observation::default()
    }
}

fn reward(episode: u64, step: u32, reward: f64) -> Reward {
    Reward {
        episode,
        step,
        reward,
        ..Reward::default()
    }
}

#[test]
fn malformed_messages_are_counted_and_valid_steps_still_answered() {
    let domain = domain(30);
    malformed_steps(&domain);
    malformed_env_infos(&domain);
}

/// `dac learner --steps STEPS --json` in `domain` with `params`, into the run folder `out`.
fn learner(domain: &str, steps: &str, out: &Path, params: &[&str]) -> std::process::Child {
    Command::new(crate::common::BIN)
        .env("ROS_DOMAIN_ID", domain)
        .args(["learner", "--steps", steps, "--json", "--out"])
        .arg(out)
        .arg("--ros-args")
        .args(params.iter().flat_map(|p| ["-p", p]))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A sim's observation and reward publishers.
fn sim_publishers(node: &mut RosNode) -> (Publisher<Observation>, Publisher<Reward>) {
    let observations = node
        .publisher("observation", "dac_msgs/Observation", reliable(10))
        .unwrap();
    let rewards = node
        .publisher("reward", "dac_msgs/Reward", reliable(10))
        .unwrap();
    (observations, rewards)
}

/// Waits (at most 30 s) until the learner's endpoints are matched.
fn wait_for_learner(matched: impl Fn() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !matched() {
        assert!(Instant::now() < deadline, "the learner never appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn malformed_steps(domain: &str) {
    let run = tempfile::tempdir().unwrap();
    let learner = learner(domain, "3", run.path(), &["task:=InvertedPendulum-v5"]);
    let mut node = peer_node("bad_sim", domain);
    let (observations, rewards) = sim_publishers(&mut node);
    let actions = node
        .subscription::<Action>("action", "dac_msgs/Action", reliable(100))
        .unwrap();
    wait_for_learner(|| {
        actions.get_publisher_count(&node.node) > 0
            && observations.get_subscription_count(&node.node) > 0
    });
    let answer = |step: u32| -> Action {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Ok(Some((action, _))) = actions.take()
                && action.step == step
            {
                return action;
            }
            assert!(Instant::now() < deadline, "no action for step {step}");
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    let obs = [0.01f32, -0.02, 0.03, 0.0];

    publish(&observations, observation(0, obs.to_vec())).unwrap();
    assert_eq!(answer(0).data.len(), 1);
    publish(&observations, observation(1, vec![0.0; 5])).unwrap(); // wrong size
    publish(&observations, observation(1, vec![0.0, f32::NAN, 0.0, 0.0])).unwrap(); // not finite
    publish(&rewards, reward(0, 1, f64::INFINITY)).unwrap(); // not finite
    publish(&observations, observation(1, obs.to_vec())).unwrap();
    publish(&rewards, reward(0, 1, 1.0)).unwrap();
    assert!(
        answer(1)
            .data
            .iter()
            .all(|a| a.is_finite() && a.abs() <= 1.0)
    );
    publish(&rewards, reward(0, 1, 1.0)).unwrap(); // duplicate
    for step in 2..=3 {
        publish(&observations, observation(step, obs.to_vec())).unwrap();
        publish(&rewards, reward(0, step, 1.0)).unwrap();
        if step == 2 {
            answer(2);
        }
    }
    let output = learner.wait_with_output().unwrap();
    assert!(output.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(summary["transitions"], 3, "{summary}");
    assert_eq!(
        summary["drops"],
        serde_json::json!({"lost": 0, "late": 0, "duplicate": 1, "stale": 0, "wrong_size": 1, "not_finite": 2, "malformed": 0})
    );
}

fn malformed_env_infos(domain: &str) {
    let run = tempfile::tempdir().unwrap();
    let learner = learner(domain, "1", run.path(), &["hidden:=[16,16]"]);
    let mut node = peer_node("bad_info_sim", domain);
    let qos = latched().history(ros2_client::qos::History::KeepLast { depth: 10 });
    let infos = node
        .publisher::<EnvInfo>("env_info", "dac_msgs/EnvInfo", qos.clone())
        .unwrap();
    // A Reward under EnvInfo's type: its env_id, read as the task's length, runs past the end.
    let not_env_infos = node
        .publisher::<Reward>("env_info", "dac_msgs/EnvInfo", qos)
        .unwrap();
    let (observations, rewards) = sim_publishers(&mut node);
    wait_for_learner(|| {
        infos.get_subscription_count(&node.node) > 0
            && not_env_infos.get_subscription_count(&node.node) > 0
            && observations.get_subscription_count(&node.node) > 0
    });
    let info = |observation_size: u32| EnvInfo {
        task: "a robot".into(),
        observation_size,
        action_size: 1,
        action_low: vec![-1.0],
        action_high: vec![1.0],
        control_period: 0.02,
        ..EnvInfo::default()
    };
    let undecodable = Reward {
        env_id: u32::MAX - 1,
        ..Reward::default()
    };
    // One at a time: the learner's EnvInfo subscription keeps the last one only.
    let pause = || std::thread::sleep(Duration::from_millis(200));
    publish(&not_env_infos, undecodable).unwrap();
    pause();
    publish(&infos, info(1 << 30)).unwrap(); // would size a replay buffer of petabytes
    pause();
    publish(&infos, info(0)).unwrap();
    pause();
    publish(&infos, info(3)).unwrap();
    // Sized by the good one: a 3-value step is stored.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut step = 0;
    let mut learner = learner;
    while learner.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "the learner stored nothing");
        publish(&observations, observation(step % 2, vec![0.1, 0.2, 0.3])).unwrap();
        publish(&rewards, reward(0, step % 2, 1.0)).unwrap();
        step += 1;
        std::thread::sleep(Duration::from_millis(50));
    }
    let output = learner.wait_with_output().unwrap();
    assert!(output.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(summary["transitions"], 1, "{summary}");
    // The undecodable one, and the two refused.
    assert_eq!(summary["drops"]["malformed"], 3, "{summary}");
    assert_eq!(summary["drops"]["wrong_size"], 0, "{summary}");
}
