//! `--ros-args` end to end, with this test as the peer on loopback DDS: a learner in a
//! remapped namespace publishes its stats where a fully qualified remap rule sends them (and
//! not where a later rule for the same topic would), logs under rcl's logger name on /rosout
//! (reliable, transient-local, so a late subscriber still gets it) and on standard error in
//! rcutils' format, and a first SIGINT stops it cleanly.

use crate::common::{BIN, domain, peer_node};
use dac::protocol::msgs::LearnerStats;
use dac::ros::logging::rosout_qos;
use dac::ros::node::reliable;
use ros2_client::log::Log;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn remaps_and_the_log_are_as_rcl_has_them() {
    let domain = domain(31);
    let out = tempfile::tempdir().unwrap();
    let mut learner = Command::new(BIN)
        .env("ROS_DOMAIN_ID", &domain)
        .args(["learner", "--json", "--out"])
        .arg(out.path())
        .args([
            "--ros-args",
            "-p",
            "task:=InvertedPendulum-v5",
            "-r",
            "__ns:=/argtest",
        ])
        .args([
            "-r",
            "/argtest/stats:=/elsewhere/learner_stats",
            "-r",
            "stats:=/wrong",
        ])
        .args(["--log-file-name", "some_file"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stopped = |learner: &mut std::process::Child| learner.try_wait().unwrap().is_some();

    let mut probe = peer_node("probe", &domain);
    let rosout = probe
        .subscription::<Log>("/rosout", "rcl_interfaces/Log", rosout_qos())
        .unwrap();
    let stats = probe
        .subscription::<LearnerStats>(
            "/elsewhere/learner_stats",
            "dac_msgs/LearnerStats",
            reliable(10),
        )
        .unwrap();
    let wrong = probe
        .subscription::<LearnerStats>("/wrong", "dac_msgs/LearnerStats", reliable(10))
        .unwrap();
    let (mut logged, mut got_stats) = (None, false);
    let deadline = Instant::now() + Duration::from_secs(30);
    while logged.is_none() || !got_stats {
        assert!(
            Instant::now() < deadline && !stopped(&mut learner),
            "no log ({logged:?}) or stats ({got_stats}) from the learner"
        );
        while let Ok(Some((log, _))) = rosout.take() {
            if log.name == "argtest.dac_learner" && log.msg.starts_with("ignored") {
                logged = Some(log);
            }
        }
        got_stats |= matches!(stats.take(), Ok(Some(_)));
        std::thread::sleep(Duration::from_millis(20));
    }
    let log = logged.unwrap();
    assert_eq!(
        (log.level, log.msg.as_str()),
        (
            Log::INFO,
            "ignored --log-file-name: these nodes write no log files"
        )
    );
    assert!(
        log.file.ends_with("node.rs") || log.file.ends_with("logging.rs"),
        "{}",
        log.file
    );
    assert!(
        matches!(wrong.take(), Ok(None)),
        "the first matching rule wins"
    );

    // SAFETY: signalling our own child.
    assert_eq!(unsafe { libc::kill(learner.id() as i32, libc::SIGINT) }, 0);
    let output = learner.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.contains("ignored --log-file-name"))
        .unwrap_or_else(|| panic!("{stderr}"));
    assert!(
        line.starts_with("[INFO] [")
            && line.ends_with(
                "] [argtest.dac_learner]: ignored --log-file-name: these nodes write no log files"
            ),
        "{line}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
