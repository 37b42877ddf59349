//! `dac sim -p interface:=joint_state`, the robot-stack sim, over loopback DDS: robot mode
//! learning against it in lockstep is `dac train` bit for bit (a built-in task and a model of
//! this project's own), commands of the wrong size or not finite are counted and never applied,
//! a state no command answers in time is published again unchanged,
//! and a command interface that does not fit the model's actuators is refused by name.

use crate::common::{
    BIN, SMALL_CONFIG, assert_equals_dac_train, checkpoint_dir, domain, json, no_drops, peer_node,
    run_dir, spawn,
};
use dac::protocol::msgs::{Float64MultiArray, JointState};
use dac::ros::node::{publish, reliable};
use std::process::Command;
use std::time::{Duration, Instant};

const STEPS: u64 = 400;

fn cartpole_task_file() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/robots/cartpole/task.toml").to_string()
}

/// The robot-stack sim of `task` (`--task ID` or `--task-file FILE`), stepped, seed 4.
pub fn robot_sim(domain: &str, task: &[&str], extra: &[&str]) -> crate::common::Guard {
    let args: Vec<String> = ["sim", "--seed", "4", "--json"]
        .iter()
        .chain(task)
        .chain(&["--ros-args", "-p", "interface:=joint_state"])
        .chain(extra)
        .map(|s| s.to_string())
        .collect();
    spawn(domain, &args)
}

/// `dac learner --json` in robot mode with `flags` (`--steps STEPS --out <scratch>` unless they
/// say otherwise), SMALL_CONFIG and the robot's parameters `robot`, then `params`.
fn robot_learner(
    domain: &str,
    flags: &[&str],
    robot: &Robot,
    params: &[(&str, &str)],
) -> crate::common::Guard {
    let mut args: Vec<String> = ["learner", "--json"].map(String::from).to_vec();
    if !flags.contains(&"--steps") {
        args.extend(["--steps".into(), STEPS.to_string()]);
    }
    args.extend(["--out".into(), run_dir(domain).display().to_string()]);
    args.extend(flags.iter().map(|f| f.to_string()));
    args.extend(robot_args(robot, params));
    spawn(domain, &args)
}

/// `--ros-args` and what follows for robot mode on `robot`: the remap of its command topic,
/// SMALL_CONFIG and the robot's parameters, then `params`.
pub fn robot_args(robot: &Robot, params: &[(&str, &str)]) -> Vec<String> {
    let mut args: Vec<String> = [
        "--ros-args",
        "-r",
        "robot_command:=forward_effort_controller/commands",
    ]
    .map(String::from)
    .to_vec();
    let bounds = [
        ("action_low", format!("[{:?}]", robot.bounds.0)),
        ("action_high", format!("[{:?}]", robot.bounds.1)),
    ];
    let fixed = [
        ("interface", "joint_state"),
        ("command_interface", "effort"),
        ("safe_command", "zero"),
        ("joint_names", robot.joints),
        (robot.task.0, robot.task.1),
    ];
    let all = SMALL_CONFIG
        .iter()
        .chain(&fixed)
        .map(|(k, v)| (*k, v.to_string()))
        .chain(bounds)
        .chain(params.iter().map(|(k, v)| (*k, v.to_string())));
    for (key, value) in all {
        args.extend(["-p".to_string(), format!("{key}:={value}")]);
    }
    args
}

/// What robot mode is told of a robot.
pub struct Robot<'a> {
    /// ("task", id) or ("task_file", path).
    task: (&'a str, &'a str),
    joints: &'a str,
    bounds: (f64, f64),
}

pub const PENDULUM: Robot = Robot {
    task: ("task", "InvertedPendulum-v5"),
    joints: "[slider, hinge]",
    bounds: (-3.0, 3.0),
};

/// Robot mode on each state, in lockstep: what makes it `dac train`'s run.
pub const LOCKSTEP: [(&str, &str); 3] = [
    ("control_trigger", "joint_state"),
    ("pacing", "lockstep"),
    ("random_warmup", "true"),
];

#[test]
fn robot_mode_against_the_stepped_robot_sim_equals_dac_train() {
    let domain = domain(22);
    let learner = robot_learner(&domain, &[], &PENDULUM, &LOCKSTEP);
    let sim = robot_sim(&domain, &["--task", "InvertedPendulum-v5"], &[]);
    let output = learner.finish_by(Duration::from_secs(120));
    assert!(output.status.success());
    let node = json(&output.stdout);
    sim.signal(libc::SIGTERM);
    let sim = json(&sim.finish_by(Duration::from_secs(20)).stdout);
    assert_eq!(node["drops"], no_drops(), "{node}");
    assert_eq!(node["transitions"], STEPS, "{node}");
    // One step per command, but for the commands that reset the robot after an episode.
    assert_eq!(sim["ignored_actions"], 0, "{sim}");
    assert_eq!(sim["episodes"], node["episodes"], "{sim} {node}");
    assert_eq!(node["robot"]["idle_ticks"], 0, "{node}");
    assert_equals_dac_train(&node, "InvertedPendulum-v5", STEPS);
}

/// The transitions of the bag `domain`'s learner recorded: from its transitions topic, and
/// rebuilt from its raw robot topics with robot mode's settings `robot_args`.
fn recorded_and_rebuilt(
    domain: &str,
    robot_args: &[String],
) -> (serde_json::Value, serde_json::Value) {
    let bag = run_dir(domain).join("bags").join("bag_000");
    let rebuild = |extra: &[String]| {
        let out = Command::new(BIN)
            .args([
                "bag",
                "rebuild",
                bag.to_str().unwrap(),
                "--json",
                "--transitions",
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        json(&out.stdout)
    };
    let robot: Vec<String> = std::iter::once("--robot".to_string())
        .chain(robot_args.iter().cloned())
        .collect();
    (rebuild(&[]), rebuild(&robot))
}

#[test]
fn a_robot_mode_raw_bag_rebuilds_into_exactly_the_transitions_it_stored() {
    // Stepped, in lockstep: every transition stored at once.
    let stepped = domain(28);
    let raw = [("record_raw", "true")];
    let params: Vec<(&str, &str)> = LOCKSTEP.iter().chain(&raw).copied().collect();
    let learner = robot_learner(&stepped, &[], &PENDULUM, &params);
    let sim = robot_sim(&stepped, &["--task", "InvertedPendulum-v5"], &[]);
    assert!(learner.finish_by(Duration::from_secs(120)).status.success());
    sim.signal(libc::SIGTERM);
    let (recorded, rebuilt) = recorded_and_rebuilt(&stepped, &robot_args(&PENDULUM, &params));
    assert_eq!(recorded["transitions"], STEPS, "{recorded}");
    assert_eq!(rebuilt["transition_list"], recorded["transition_list"]);
    assert_eq!(rebuilt["drops"], no_drops(), "{rebuilt}");
    // As a foreign bag (no record of the actions stored): each action is its command scaled
    // back, within float32's rounding of the policy's own; all else the same.
    let mut foreign_args = robot_args(&PENDULUM, &params);
    foreign_args.extend(["-r".into(), "robot_action:=/unrecorded".into()]);
    let (_, foreign) = recorded_and_rebuilt(&stepped, &foreign_args);
    let (ours, theirs) = (
        recorded["transition_list"].as_array().unwrap(),
        foreign["transition_list"].as_array().unwrap(),
    );
    assert_eq!(ours.len(), theirs.len());
    for (a, b) in ours.iter().zip(theirs) {
        let (mut a, mut b) = (a.clone(), b.clone());
        let action = |t: &mut serde_json::Value| t["action"].take()[0].as_f64().unwrap();
        assert!((action(&mut a) - action(&mut b)).abs() <= 1e-6, "{a} {b}");
        assert_eq!(a, b);
    }
    // In real time on a timer, against the robot stepping on its own clock: ticks fall
    // between steps (stale states, idle ticks), each transition held back a tick.
    let realtime = domain(29);
    let params = [("control_rate", "100"), ("record_raw", "true")];
    let learner = robot_learner(&realtime, &["--steps", "300"], &PENDULUM, &params);
    let sim = robot_sim(
        &realtime,
        &["--task", "InvertedPendulum-v5", "--rate", "100"],
        &[],
    );
    let node = json(&learner.finish_by(Duration::from_secs(60)).stdout);
    sim.signal(libc::SIGTERM);
    let (recorded, rebuilt) = recorded_and_rebuilt(&realtime, &robot_args(&PENDULUM, &params));
    assert_eq!(recorded["transitions"], node["transitions"], "{recorded}");
    assert_eq!(rebuilt["transition_list"], recorded["transition_list"]);
    assert_eq!(
        (&rebuilt["drops"]["stale"], &rebuilt["episodes"]),
        (&node["drops"]["stale"], &node["episodes"]),
        "{rebuilt} {node}"
    );
    // That log pretrains a fresh learner, read with the learner's own robot-mode settings.
    let pretrained = domain(15);
    let bag = run_dir(&realtime).join("bags").join("bag_000");
    let bag = bag.to_str().unwrap();
    let flags = [
        &["--pretrain", bag],
        &PRETRAIN_FROM_ROBOT[..],
        &["--steps", "40"],
    ]
    .concat();
    let learner = robot_learner(&pretrained, &flags, &PENDULUM, &LOCKSTEP);
    let sim = robot_sim(&pretrained, &["--task", "InvertedPendulum-v5"], &[]);
    let node = json(&learner.finish_by(Duration::from_secs(60)).stdout);
    sim.signal(libc::SIGTERM);
    let (_, read) = recorded_and_rebuilt(&realtime, &robot_args(&PENDULUM, &LOCKSTEP));
    assert_eq!(
        node["pretrained"]["transitions"], read["transitions"],
        "{node}"
    );
    // Lockstep past learning_starts: an update a step after the 20 of the pretraining.
    assert_eq!(node["updates"], 60, "{node}");
}

const PRETRAIN_FROM_ROBOT: [&str; 4] = ["--pretrain-from", "robot", "--pretrain-updates", "20"];

#[test]
fn a_model_of_ones_own_robot_learns_through_robot_mode_as_in_dac_train() {
    let domain = domain(23);
    let task_file = cartpole_task_file();
    let cartpole = Robot {
        task: ("task_file", &task_file),
        joints: "[cart_slider, pole_hinge]",
        bounds: (-1.0, 1.0),
    };
    let learner = robot_learner(&domain, &[], &cartpole, &LOCKSTEP);
    let sim = robot_sim(&domain, &["--task-file", &task_file], &[]);
    let output = learner.finish_by(Duration::from_secs(120));
    assert!(output.status.success());
    let node = json(&output.stdout);
    sim.signal(libc::SIGTERM);
    assert_eq!(node["drops"], no_drops(), "{node}");
    assert_equals_dac_train(&node, &task_file, STEPS);
}

#[test]
fn a_policy_trained_on_the_stepped_robot_runs_unchanged_on_the_real_time_one() {
    let train_domain = domain(25);
    let learner = robot_learner(&train_domain, &[], &PENDULUM, &LOCKSTEP);
    let sim = robot_sim(&train_domain, &["--task", "InvertedPendulum-v5"], &[]);
    assert!(learner.finish_by(Duration::from_secs(120)).status.success());
    sim.signal(libc::SIGTERM);
    let checkpoint = checkpoint_dir(&train_domain);
    // The same robot stepping on its own clock at 100 Hz, the learner ticking at 100 Hz.
    let domain = domain(26);
    let eval = robot_learner(
        &domain,
        &["--eval", checkpoint.to_str().unwrap(), "--steps", "150"],
        &PENDULUM,
        &[("control_rate", "100")],
    );
    let sim = robot_sim(
        &domain,
        &["--task", "InvertedPendulum-v5", "--rate", "100"],
        &[],
    );
    let node = json(&eval.finish_by(Duration::from_secs(60)).stdout);
    sim.signal(libc::SIGTERM);
    let sim = json(&sim.finish_by(Duration::from_secs(20)).stdout);
    // Evaluated: every state joined, nothing trained or recorded.
    assert_eq!(
        (&node["transitions"], &node["updates"]),
        (&150.into(), &0.into()),
        "{node}"
    );
    assert_eq!(node["bag"], serde_json::Value::Null, "{node}");
    for reason in ["wrong_size", "not_finite", "malformed", "lost"] {
        assert_eq!(node["drops"][reason], 0, "{node}");
    }
    // The robot stepped with the commands the policy sent, none refused (in real time a few
    // states come between steps: before an episode's first command the robot stands).
    assert!(sim["steps"].as_u64().unwrap() >= 120, "{sim}");
    assert_eq!(sim["ignored_actions"], 0, "{sim}");
}

#[test]
fn under_use_sim_time_the_timer_ticks_on_the_robots_clock() {
    let domain = domain(27);
    // InvertedPendulum-v5's period is 0.04 s: at 100 steps a second the robot's clock runs 4x
    // the wall clock, and a 25 Hz timer on sim time ticks once a step (on the wall clock it
    // would tick once every four).
    let learner = robot_learner(
        &domain,
        &["--steps", "100000"],
        &PENDULUM,
        &[
            ("control_rate", "25"),
            ("use_sim_time", "true"),
            ("record", "false"),
        ],
    );
    let sim = robot_sim(
        &domain,
        &[
            "--task",
            "InvertedPendulum-v5",
            "--rate",
            "100",
            "--steps",
            "300",
        ],
        &[],
    );
    let sim = json(&sim.finish_by(Duration::from_secs(60)).stdout);
    learner.signal(libc::SIGTERM);
    let node = json(&learner.finish_by(Duration::from_secs(20)).stdout);
    assert_eq!(sim["steps"], 300, "{sim}");
    let ticks = node["robot"]["ticks"].as_u64().unwrap();
    assert!(ticks >= 200, "{ticks} ticks over 300 steps: {node}");
}

#[test]
fn bad_commands_are_counted_and_never_applied() {
    let domain = domain(24);
    let sim = robot_sim(
        &domain,
        &["--task-file", &cartpole_task_file(), "--steps", "2"],
        &["-p", "action_timeout:=0.2"],
    );
    let mut node = peer_node("bad_controller", &domain);
    let commands = node
        .publisher::<Float64MultiArray>(
            "/dac/forward_effort_controller/commands",
            "std_msgs/Float64MultiArray",
            reliable(10),
        )
        .unwrap();
    let states = node
        .subscription::<JointState>("/dac/joint_states", "sensor_msgs/JointState", reliable(10))
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut seen: Vec<JointState> = Vec::new();
    // The next state published, a repeat of the last one among them.
    let next_message = |seen: &mut Vec<JointState>| loop {
        if let Ok(Some((state, _))) = states.take() {
            seen.push(state.clone());
            return state;
        }
        assert!(
            Instant::now() < deadline,
            "no joint state after {} of them",
            seen.len()
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    // The next new state: those the sim publishes again while no command comes are skipped.
    let next_state = |seen: &mut Vec<JointState>| loop {
        let last = seen.last().cloned();
        let state = next_message(seen);
        if last.as_ref() != Some(&state) {
            return state;
        }
    };
    let reset = next_state(&mut seen);
    // No command within action_timeout: the same state again, stamp and all.
    assert_eq!(next_message(&mut seen), reset);
    // Volatile: what is published before our writer has matched the sim's reader is lost.
    while commands.get_subscription_count(&node.node) == 0 {
        assert!(
            Instant::now() < deadline,
            "the sim's command reader never matched"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(reset.name, ["cart_slider", "pole_hinge"]);
    let command = |data: Vec<f64>| Float64MultiArray {
        data,
        ..Default::default()
    };
    for bad in [vec![0.5, 0.5], vec![f64::NAN], vec![f64::INFINITY], vec![]] {
        publish(&commands, command(bad)).unwrap();
    }
    // The bad ones did not step the robot: the next state is the first good command's.
    publish(&commands, command(vec![1.0])).unwrap();
    let first = next_state(&mut seen);
    publish(&commands, command(vec![1.0])).unwrap();
    next_state(&mut seen);
    // The answer that lets the sim go (not applied: the steps are done).
    publish(&commands, command(vec![1.0])).unwrap();
    let sim = json(&sim.finish_by(Duration::from_secs(20)).stdout);
    assert_eq!(
        (&sim["steps"], &sim["ignored_actions"]),
        (&2.into(), &4.into()),
        "{sim}"
    );
    assert!(sim["republished"].as_u64() >= Some(1), "{sim}");
    // Full effort for one period pushed the cart right: the command was applied as sent.
    assert!(first.velocity[0] > 0.0, "{first:?}");
    assert!(
        seen.iter()
            .flat_map(|s| s.position.iter().chain(&s.velocity).chain(&s.effort))
            .all(|v| v.is_finite())
    );
}

#[test]
fn a_command_interface_the_actuators_do_not_take_is_refused_by_name() {
    // Refused before any DDS traffic: `dac sim` with `task` and the parameters `params`.
    let refused = |task: &[&str], params: &[&str]| {
        let out = Command::new(BIN)
            .arg("sim")
            .args(task)
            .args(["--ros-args", "-p", "interface:=joint_state"])
            .args(params.iter().flat_map(|p| ["-p", p]))
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let task_file = cartpole_task_file();
    let err = refused(
        &["--task-file", &task_file],
        &["command_interface:=position"],
    );
    assert!(
        err.contains("command_interface position does not fit")
            && err.contains("cart_motor (effort)"),
        "{err}"
    );
    let err = refused(&["--task", "FourRoomMaze-v0"], &[]);
    assert!(err.contains("no MuJoCo actuators"), "{err}");
}
