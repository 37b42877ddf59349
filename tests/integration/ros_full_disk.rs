//! A learner whose disk fills up mid-run: its run folder is a small tmpfs in a mount namespace of
//! its own (`unshare --mount`), which this test fills once the first checkpoint is there. The
//! learner logs the error, stops recording (LearnerStats says so) and goes on acting and
//! learning (in robot mode, commanding the robot every step); every checkpoint after that
//! fails, counted, and leaves the one before it in place and loadable; the bag it left is
//! readable and holds what was stored.

use crate::common::{BIN, Guard, domain, learner_args, peer_node, sim, start};
use crate::ros_hosts::TASK;
use crate::ros_robot::{LOCKSTEP, PENDULUM, robot_args, robot_sim};
use dac::protocol::msgs::LearnerStats;
use dac::record::rebuild;
use dac::replay::ReplayBuffer;
use dac::ros::node::reliable;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Mounts a tmpfs on $RUN, runs the learner there (at most 120 s), then copies what it left to
/// $COPY: the tmpfs goes with the namespace.
const IN_OWN_TMPFS: &str = r#"mount -t tmpfs -o size=16m dac-full "$RUN" || exit 90
timeout -s TERM 120 "$@"
status=$?
cp -a "$RUN/." "$COPY/"
exit $status"#;

/// Enough for several LearnerStats (one a second) after the disk fills: with 6000, a loaded CI
/// machine heard one only, and could not tell that acting went on after it.
const STEPS: u64 = 20_000;

/// Checkpoints every 1000 transitions, the bag's chunks flushed often.
const OFTEN: [(&str, &str); 2] = [("checkpoint_interval", "1000"), ("flush_interval", "0.2")];

#[test]
fn a_full_disk_stops_recording_and_checkpoints_but_not_acting_or_learning() {
    let domain = domain(16);
    let args = learner_args(&domain, &[], Some(TASK), &OFTEN);
    let _sim = sim(&domain, TASK, &[]);
    fill_the_disk_under(&domain, args);
}

#[test]
fn in_robot_mode_a_full_disk_leaves_the_robot_commanded_every_step() {
    let domain = domain(19);
    let params: Vec<_> = LOCKSTEP.iter().chain(&OFTEN).copied().collect();
    let mut args: Vec<String> = ["learner", "--json", "--out", "-"]
        .map(String::from)
        .to_vec();
    args.extend(robot_args(&PENDULUM, &params));
    let robot = robot_sim(&domain, &["--task", TASK], &[]);
    let stats = fill_the_disk_under(&domain, args);
    robot.signal(libc::SIGTERM);
    let robot = crate::common::json(&robot.finish_by(Duration::from_secs(20)).stdout);
    // Every step the learner took was a command the robot applied: it was commanded throughout.
    let steps = stats.last().unwrap().env_steps;
    assert!(robot["steps"].as_u64().unwrap() >= steps, "{robot}");
    assert_eq!(robot["ignored_actions"], 0, "{robot}");
}

/// Runs the learner of `args` (its `--out` replaced by a tmpfs of its own, `--steps STEPS`
/// added) beside its peer, fills the tmpfs once the first checkpoint is there, and checks what
/// the module says; the LearnerStats it published.
fn fill_the_disk_under(domain: &str, mut args: Vec<String>) -> Vec<LearnerStats> {
    let scratch = tempfile::tempdir().unwrap();
    let (run, copy) = (scratch.path().join("run"), scratch.path().join("copy"));
    std::fs::create_dir_all(&run).unwrap();
    std::fs::create_dir_all(&copy).unwrap();
    let out = args.iter().position(|a| a == "--out").unwrap() + 1;
    args[out] = run.display().to_string();
    args.splice(out + 1..out + 1, ["--steps".to_string(), STEPS.to_string()]);
    let mut command = Command::new("unshare");
    command
        .args(["--mount", "--propagation", "private", "sh", "-c"])
        .args([IN_OWN_TMPFS, "sh", BIN])
        .env("RUN", &run)
        .env("COPY", &copy)
        .stderr(Stdio::piped());
    let learner: Guard = start(command, domain, &args);
    let mut watcher = peer_node("full_disk_watcher", domain);
    let stats = watcher
        .subscription::<LearnerStats>("stats", "dac_msgs/LearnerStats", reliable(100))
        .unwrap();
    let mut seen: Vec<LearnerStats> = Vec::new();
    let take_stats = |seen: &mut Vec<LearnerStats>| {
        while let Ok(Some((s, _))) = stats.take() {
            seen.push(s);
        }
    };

    // The run folder as the learner sees it, inside its namespace.
    let inside = PathBuf::from(format!("/proc/{}/root{}", learner.id(), run.display()));
    let deadline = Instant::now() + Duration::from_secs(90);
    while !inside
        .join("checkpoint")
        .join("replay.safetensors")
        .exists()
    {
        assert!(Instant::now() < deadline, "no first checkpoint");
        std::thread::sleep(Duration::from_millis(10));
    }
    fill(&inside.join("filler"));
    // A checkpoint failed: any save in flight when the disk filled is over.
    while !seen.iter().any(|s| s.checkpoints_failed > 0) {
        assert!(Instant::now() < deadline, "no failed checkpoint: {seen:?}");
        take_stats(&mut seen);
        std::thread::sleep(Duration::from_millis(20));
    }
    let kept = replay_len(&inside.join("checkpoint"));
    assert!((1000..STEPS).contains(&kept), "{kept}");

    let mut learner = learner;
    while !learner.exits_within(Duration::from_millis(20)) {
        assert!(Instant::now() < deadline + Duration::from_secs(60));
        take_stats(&mut seen);
    }
    let output = learner.wait_with_output();
    let stderr = String::from_utf8_lossy(&output.stderr);
    // The final checkpoint could not be written either: the run's last state is not saved.
    assert!(!output.status.success(), "{stderr}");
    for said in [
        "recording stopped",
        "No space left on device",
        "a checkpoint could not be written",
        "the final checkpoint could not be written",
    ] {
        assert!(stderr.contains(said), "{said:?} not in {stderr}");
    }
    // Recording stopped and checkpoints failed, and acting and learning went on after.
    let stopped = seen
        .iter()
        .find(|s| s.recording_stopped && s.checkpoints_failed > 0)
        .unwrap_or_else(|| panic!("{seen:?}"));
    let last = seen.last().unwrap();
    let progress: Vec<_> = seen
        .iter()
        .map(|s| {
            (
                s.env_steps,
                s.updates,
                s.recording_stopped,
                s.checkpoints_failed,
            )
        })
        .collect();
    assert!(
        last.env_steps > stopped.env_steps && last.updates > stopped.updates,
        "{progress:?} {stderr}"
    );
    assert!(last.recording_dropped > 0, "{last:?}");

    // What the learner left: the checkpoint from before the disk filled, loadable, and a bag
    // that reads (up to its last whole chunk) into a prefix of what that checkpoint stored.
    let checkpoint = copy.join("checkpoint");
    assert_eq!(replay_len(&checkpoint), kept);
    dac::algorithm::Dac::load(&checkpoint).unwrap();
    let replay = ReplayBuffer::load(&checkpoint.join("replay.safetensors"), 1_000_000).unwrap();
    let bag = rebuild(&[copy.join("bags").join("bag_000")], false).unwrap();
    assert!(!bag.transitions.is_empty());
    let common = bag.transitions.len().min(replay.len());
    for (i, t) in bag.transitions.iter().take(common).enumerate() {
        assert_eq!(*t, replay.get(i).unwrap(), "transition {i}");
    }
    seen
}

/// Writes zeros to `path` until the filesystem is full.
fn fill(path: &Path) {
    let mut file = std::fs::File::create(path).unwrap();
    let block = vec![0u8; 1 << 16];
    loop {
        match file.write_all(&block).and_then(|()| file.flush()) {
            Ok(()) => {}
            Err(e) if e.raw_os_error() == Some(libc::ENOSPC) => return,
            Err(e) => panic!("filling {}: {e}", path.display()),
        }
    }
}

fn replay_len(checkpoint: &Path) -> u64 {
    ReplayBuffer::load(&checkpoint.join("replay.safetensors"), 1_000_000)
        .unwrap()
        .len() as u64
}
