//! Helpers of the tests that run `dac` nodes as processes over loopback DDS.

use dac::ros::args::RosArgs;
use dac::ros::node::{Discovery, RosNode};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};

pub const BIN: &str = env!("CARGO_BIN_EXE_dac");

/// Small networks and an early start, so that updates run within a few hundred steps.
pub const SMALL_CONFIG: [(&str, &str); 5] = [
    ("hidden", "[32, 32]"),
    ("batch_size", "32"),
    ("learning_starts", "100"),
    ("warmup_steps", "50"),
    ("seed", "4"),
];

/// A domain id of this test process's own: the tests run at once, each with an offset of its own.
/// They take 100-149, tests/python 150-199, so that the two suites can run at the same time.
pub fn domain(offset: u32) -> String {
    (100 + (std::process::id() + offset) % 50).to_string()
}

/// A node of the test's own in `domain`, over loopback, as a peer of the `dac` processes.
pub fn peer_node(name: &str, domain: &str) -> RosNode {
    let discovery = Discovery::localhost(domain.parse().unwrap());
    RosNode::open_with(&discovery, name, RosArgs::default(), &[]).unwrap()
}

/// A scratch folder of this test process.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dac-ros-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A `dac` process that is killed when the test ends, whatever happens.
pub struct Guard(Option<Child>);

impl Guard {
    pub fn wait_with_output(mut self) -> Output {
        self.0.take().unwrap().wait_with_output().unwrap()
    }

    pub fn id(&self) -> u32 {
        self.0.as_ref().unwrap().id()
    }

    pub fn signal(&self, signal: i32) {
        // SAFETY: signalling a child process of ours.
        assert_eq!(unsafe { libc::kill(self.id() as i32, signal) }, 0);
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(child) = self.0.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Starts `dac ARGS` in `domain` with its JSON summary on a pipe.
pub fn spawn(domain: &str, args: &[String]) -> Guard {
    Guard(Some(
        Command::new(BIN)
            .args(args)
            .env("ROS_DOMAIN_ID", domain)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap(),
    ))
}

/// `dac learner --json` with `flags`, its run folder a scratch folder of `domain`'s, and the
/// ROS parameters `task` (when given) and SMALL_CONFIG plus `params`.
pub fn learner(domain: &str, flags: &[&str], task: Option<&str>, params: &[(&str, &str)]) -> Guard {
    let mut args: Vec<String> = ["learner", "--json"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    if !flags.contains(&"--resume") {
        args.extend(["--out".to_string(), run_dir(domain).display().to_string()]);
    }
    args.extend(flags.iter().map(|s| s.to_string()));
    args.push("--ros-args".into());
    let task = task.map(|t| ("task", t));
    for (key, value) in task.iter().chain(&SMALL_CONFIG).chain(params) {
        args.extend(["-p".to_string(), format!("{key}:={value}")]);
    }
    spawn(domain, &args)
}

/// The run folder of `learner` in `domain`.
pub fn run_dir(domain: &str) -> PathBuf {
    scratch(&format!("learner-{domain}"))
}

/// Where `learner` in `domain` writes its checkpoint.
pub fn checkpoint_dir(domain: &str) -> PathBuf {
    run_dir(domain).join("checkpoint")
}

/// `dac sim --json` on `task` with seed 4, a generous action timeout, and `extra` flags.
pub fn sim(domain: &str, task: &str, extra: &[&str]) -> Guard {
    let base = ["sim", "--task", task, "--seed", "4", "--json"];
    let args: Vec<String> = base
        .iter()
        .chain(extra)
        .chain(&["--ros-args", "-p", "action_timeout:=5.0"])
        .map(|s| s.to_string())
        .collect();
    spawn(domain, &args)
}

pub fn json(output: &[u8]) -> serde_json::Value {
    serde_json::from_slice(output)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(output)))
}

pub fn no_drops() -> serde_json::Value {
    serde_json::json!({"lost": 0, "late": 0, "duplicate": 0, "stale": 0, "wrong_size": 0, "not_finite": 0})
}
