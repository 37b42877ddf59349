//! `dac bench robot`: env steps per second of robot mode learning against the stepped robot-stack
//! sim (`dac sim -p interface:=joint_state`, robot mode on each state, in lockstep: the same run
//! as `dac train`), beside `dac train` itself on the same task and config in the same round, with
//! one update per step and with updates off (the transport alone). Both nodes run as they ship,
//! child processes of this executable over loopback DDS, each round in a ROS domain of its own;
//! a round's time runs from the start of its processes to the learner's exit (discovery
//! included). Rounds alternate the two sides; the medians are reported.

use super::timing::{Side, median};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct Options {
    /// `--task ID` or `--task-file FILE`, as `dac train` takes them.
    pub task: Vec<String>,
    /// The robot's joints, bounds and command interface, as robot mode's parameters.
    pub robot: Vec<String>,
    pub steps: u64,
    pub rounds: usize,
    /// Round k runs in ROS domain `first_domain + k`.
    pub first_domain: u16,
}

#[derive(Debug, Serialize)]
pub struct Row {
    pub updates_per_step: u32,
    pub train_steps_per_s: f64,
    pub robot_steps_per_s: f64,
    /// Robot mode's time per step over `dac train`'s, per round (median).
    pub time_ratio: f64,
}

#[derive(Debug, Serialize)]
pub struct Report {
    pub task: String,
    pub steps: u64,
    pub rounds: usize,
    pub rows: Vec<Row>,
}

/// Kills and reaps a child whatever happens.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn exe() -> Result<PathBuf> {
    std::env::current_exe().context("cannot find this executable")
}

/// The paper's networks and batch; an early start, so that most steps update.
fn config(updates_per_step: u32) -> String {
    format!(
        "[train]\nlearning_starts = 200\nwarmup_steps = 200\nseed = 1\nupdates_per_step = {updates_per_step}\n"
    )
}

/// `dac train` of `steps` steps; its wall time.
fn train_round(options: &Options, config: &Path, out: &Path) -> Result<f64> {
    let start = Instant::now();
    let status = Command::new(exe()?)
        .arg("train")
        .args(&options.task)
        .args(["--steps", &options.steps.to_string(), "--json", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()?;
    if !status.success() {
        bail!("dac train failed ({status})");
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Robot mode against the stepped robot sim for `steps` transitions in `domain`; its wall time.
fn robot_round(options: &Options, config: &Path, out: &Path, domain: u16) -> Result<f64> {
    let start = Instant::now();
    let spawn = |args: Vec<String>| -> Result<Reaped> {
        Ok(Reaped(
            Command::new(exe()?)
                .args(args)
                .env("ROS_DOMAIN_ID", domain.to_string())
                .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()?,
        ))
    };
    let mut sim_args = vec!["sim".to_string(), "--seed".into(), "1".into()];
    sim_args.extend(options.task.iter().cloned());
    sim_args.extend(["--ros-args", "-p", "interface:=joint_state"].map(String::from));
    let _sim = spawn(sim_args)?;
    let mut learner_args = vec!["learner".to_string(), "--config".into()];
    learner_args.push(config.display().to_string());
    learner_args.extend(options.task.iter().cloned());
    learner_args.extend(["--steps".into(), options.steps.to_string(), "--out".into()]);
    learner_args.push(out.display().to_string());
    learner_args.extend(["--ros-args", "-p", "interface:=joint_state"].map(String::from));
    for param in [
        "control_trigger:=joint_state",
        "pacing:=lockstep",
        "random_warmup:=true",
        "record:=false",
    ]
    .iter()
    .map(|p| p.to_string())
    .chain(options.robot.iter().cloned())
    {
        learner_args.extend(["-p".to_string(), param]);
    }
    learner_args
        .extend(["-r", "robot_command:=forward_effort_controller/commands"].map(String::from));
    let mut learner = spawn(learner_args)?;
    let deadline = start + Duration::from_secs(600);
    loop {
        if let Some(status) = learner.0.try_wait()? {
            if !status.success() {
                bail!("dac learner failed ({status})");
            }
            return Ok(start.elapsed().as_secs_f64());
        }
        if Instant::now() > deadline {
            bail!("robot mode did not reach {} steps in 600 s", options.steps);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub fn run(options: &Options) -> Result<Report> {
    let scratch = std::env::temp_dir().join(format!("dac-bench-robot-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let report = measure(options, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    report
}

fn measure(options: &Options, scratch: &Path) -> Result<Report> {
    let mut rows = Vec::new();
    let mut round = 0u16;
    for updates in [1, 0] {
        let config = scratch.join(format!("config_{updates}.toml"));
        std::fs::write(&config, self::config(updates))?;
        let (mut train_times, mut robot) = (Vec::new(), Side::default());
        for _ in 0..options.rounds {
            let out = |side: &str| scratch.join(format!("{side}_{round}"));
            let train = train_round(options, &config, &out("train"))?;
            let domain = options.first_domain + round;
            let robot_time = robot_round(options, &config, &out("robot"), domain)?;
            round += 1;
            train_times.push(train);
            robot.record(robot_time, train);
        }
        let train = median(&mut train_times).unwrap_or(f64::NAN);
        let (robot_time, ratio) = robot.figures();
        rows.push(Row {
            updates_per_step: updates,
            train_steps_per_s: options.steps as f64 / train,
            robot_steps_per_s: options.steps as f64 / robot_time,
            time_ratio: ratio,
        });
    }
    Ok(Report {
        task: options.task.join(" "),
        steps: options.steps,
        rounds: options.rounds,
        rows,
    })
}

pub fn table(report: &Report) -> String {
    let mut out = format!(
        "{}: {} env steps a round, {} rounds (medians; wall time, start-up and discovery included)\n{:<16} {:>16} {:>20} {:>13}\n",
        report.task,
        report.steps,
        report.rounds,
        "updates/step",
        "dac train step/s",
        "robot mode step/s",
        "time ratio"
    );
    for row in &report.rows {
        out += &format!(
            "{:<16} {:>16.0} {:>20.0} {:>12.2}x\n",
            row.updates_per_step, row.train_steps_per_s, row.robot_steps_per_s, row.time_ratio
        );
    }
    out
}
