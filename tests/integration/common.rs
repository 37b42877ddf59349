//! Helpers of the tests that run `dac` nodes as processes over loopback DDS.

use dac::netns::VirtualHosts;
use dac::ros::args::RosArgs;
use dac::ros::node::{Discovery, RosNode};
use dac::ros::security::Security;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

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
/// Offsets must differ below 50 (the ids repeat every 50): a learner's run folder is named by
/// its domain, so two tests on one id share it too. Taken: 0-43, 45, 46.
pub fn domain(offset: u32) -> String {
    (100 + (std::process::id() + offset) % 50).to_string()
}

/// A node of the test's own in `domain`, over loopback, as a peer of the `dac` processes.
pub fn peer_node(name: &str, domain: &str) -> RosNode {
    let discovery = Discovery::localhost(domain.parse().unwrap());
    RosNode::open_with(&discovery, &Security::Off, name, RosArgs::default(), &[]).unwrap()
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

    /// The output once the process exits, or once it is past `limit` from now: then it is
    /// asked to stop (SIGTERM, on which a node prints its summary), and killed 10 s later.
    pub fn finish_by(mut self, limit: Duration) -> Output {
        if !self.exits_within(limit) {
            self.signal(libc::SIGTERM);
            if !self.exits_within(Duration::from_secs(10)) {
                let _ = self.0.as_mut().unwrap().kill();
            }
        }
        self.wait_with_output()
    }

    /// Whether the process has exited, or does within `limit`.
    pub fn exits_within(&mut self, limit: Duration) -> bool {
        let child = self.0.as_mut().unwrap();
        let deadline = Instant::now() + limit;
        loop {
            if child.try_wait().unwrap().is_some() {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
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
    start(Command::new(BIN), domain, args)
}

/// As `spawn`, on virtual host `host` of `hosts`, with the variables `env` set too.
pub fn spawn_on(
    hosts: &VirtualHosts,
    host: usize,
    env: &[(&str, String)],
    domain: &str,
    args: &[String],
) -> Guard {
    let mut command = hosts.command(host, BIN);
    command.envs(env.iter().map(|(key, value)| (key, value)));
    start(command, domain, args)
}

/// Starts `command` with `args` in `domain`, its stdout on a pipe.
pub fn start(mut command: Command, domain: &str, args: &[String]) -> Guard {
    let child = command
        .args(args)
        .env("ROS_DOMAIN_ID", domain)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    Guard(Some(child))
}

/// `dac learner --json` with `flags`, its run folder a scratch folder of `domain`'s, and the
/// ROS parameters `task` (when given) and SMALL_CONFIG plus `params`.
pub fn learner(domain: &str, flags: &[&str], task: Option<&str>, params: &[(&str, &str)]) -> Guard {
    spawn(domain, &learner_args(domain, flags, task, params))
}

/// The command line of `learner`.
pub fn learner_args(
    domain: &str,
    flags: &[&str],
    task: Option<&str>,
    params: &[(&str, &str)],
) -> Vec<String> {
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
    args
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
    spawn(domain, &sim_args(task, extra))
}

/// The command line of `sim`.
pub fn sim_args(task: &str, extra: &[&str]) -> Vec<String> {
    let base = ["sim", "--task", task, "--seed", "4", "--json"];
    base.iter()
        .chain(extra)
        .chain(&["--ros-args", "-p", "action_timeout:=5.0"])
        .map(|s| s.to_string())
        .collect()
}

pub fn json(output: &[u8]) -> serde_json::Value {
    serde_json::from_slice(output)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(output)))
}

/// The summary a node printed, once it exited successfully (else how it exited, e.g. killed
/// by a signal, before a summary it never printed).
pub fn summary(who: &str, output: &Output) -> serde_json::Value {
    assert!(output.status.success(), "{who}: {}", output.status);
    json(&output.stdout)
}

pub fn no_drops() -> serde_json::Value {
    serde_json::json!({"lost": 0, "late": 0, "duplicate": 0, "stale": 0, "wrong_size": 0, "not_finite": 0, "malformed": 0})
}

/// Steps of the lockstep runs that are compared with `dac train`.
pub const LOCKSTEP_STEPS: u64 = 400;

/// That `node`, the summary of a lockstep `learner` run of `steps` steps on `task` (an id or a
/// task file) beside a `sim` of seed 4, learned exactly what `dac train` learns with the same
/// seed and config: only the transport differs.
pub fn assert_equals_dac_train(node: &serde_json::Value, task: &str, steps: u64) {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let config: PathBuf = dir.join("config.toml");
    let train_keys: Vec<String> = SMALL_CONFIG
        .iter()
        .filter(|(k, _)| ["learning_starts", "warmup_steps", "seed"].contains(k))
        .map(|(k, v)| format!("{k} = {v}"))
        .collect();
    let dac_keys: Vec<String> = SMALL_CONFIG
        .iter()
        .filter(|(k, _)| ["hidden", "batch_size"].contains(k))
        .map(|(k, v)| format!("{k} = {v}"))
        .collect();
    std::fs::write(
        &config,
        format!(
            "[train]\neval_interval = {steps}\n{}\n[dac]\n{}\n",
            train_keys.join("\n"),
            dac_keys.join("\n")
        ),
    )
    .unwrap();
    let out = dir.join("run");
    // A task file (`*.toml`) or a task id.
    let task_flag = if task.ends_with(".toml") {
        "--task-file"
    } else {
        "--task"
    };
    let train = Command::new(BIN)
        .args([
            "train",
            task_flag,
            task,
            "--steps",
            &steps.to_string(),
            "--json",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        train.status.success(),
        "{}",
        String::from_utf8_lossy(&train.stderr)
    );
    let train = json(&train.stdout);
    assert_eq!(
        (&node["updates"], &node["episodes"]),
        (&train["updates"], &train["episodes"])
    );
    assert_eq!(node["last_episode_return"], train["last_train_return"]);
    // The last update's losses, bit for bit: the same transitions, minibatches and noise.
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let header: Vec<&str> = metrics.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = metrics.lines().last().unwrap().split(',').collect();
    for key in [
        "q1_loss",
        "q2_loss",
        "v_loss",
        "policy_loss",
        "ratio_loss",
        "policy_entropy",
    ] {
        let column = header.iter().position(|h| *h == key).unwrap();
        let from_train: f64 = last[column].parse().unwrap();
        assert_eq!(
            node["last_stats"][key].as_f64().unwrap(),
            from_train,
            "{key}"
        );
    }
}
