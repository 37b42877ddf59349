//! `dac env list` and `dac env rollout` as the command-line contract states them, and the clear
//! errors bad input gets.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output};

fn dac(args: &[&str]) -> Output {
    Command::new(crate::common::BIN)
        .args(args)
        .output()
        .expect("run dac")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// That `out` is a failure whose error output says each of `texts`.
fn fails_saying(out: &Output, texts: &[&str]) {
    let err = stderr(out);
    assert!(!out.status.success(), "{err}");
    for text in texts {
        assert!(err.contains(text), "no {text:?} in: {err}");
    }
}

/// A file holding `contents`, removed when the returned guard drops.
fn scratch(contents: &str) -> tempfile::TempPath {
    let mut file = tempfile::NamedTempFile::new().unwrap();
    file.write_all(contents.as_bytes()).unwrap();
    file.into_temp_path()
}

fn rollout(task: &str, actions: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "env",
        "rollout",
        "--task",
        task,
        "--actions",
        actions.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    dac(&args)
}

#[test]
fn env_list_prints_every_task_id() {
    let out = dac(&["env", "list"]);
    assert!(out.status.success());
    let ids: Vec<String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    for id in [
        "HalfCheetah-v5",
        "Humanoid-v5",
        "InvertedDoublePendulum-v5",
        "SparseAnt-v5",
        "DelayedHumanoidStandup-v5",
        "FourRoomMaze-v0",
    ] {
        assert!(ids.iter().any(|i| i == id), "{id} missing from {ids:?}");
    }
    assert_eq!(ids.len(), 18);
}

#[test]
fn rollout_prints_json_lines_and_stops_at_the_time_limit() {
    let actions = scratch(&"0.5,-0.5,1,-1,0.25,1.5\n".repeat(1005));
    let out = rollout("HalfCheetah-v5", &actions, &["--seed", "4"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        lines.len(),
        1001,
        "step 0 and 1000 steps, then the truncation stops it"
    );
    assert_eq!(
        lines[0].as_object().unwrap().len(),
        2,
        "step 0 has step and obs only"
    );
    assert_eq!(lines[0]["obs"].as_array().unwrap().len(), 17);
    assert_eq!(lines[1000]["step"], 1000);
    assert_eq!(lines[1000]["truncated"], true);
    assert_eq!(lines[999]["truncated"], false);
    assert!(lines[1]["reward"].is_f64());
}

#[test]
fn rollout_stops_after_a_terminal_step() {
    let actions = scratch(&"1,1,1\n".repeat(500));
    let out = rollout("Hopper-v5", &actions, &[]);
    let text = String::from_utf8(out.stdout).unwrap();
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(last["terminated"], true, "the hopper falls under full push");
    assert!(text.lines().count() < 501);
}

#[test]
fn init_state_replaces_the_reset_noise() {
    let actions = scratch("0\n");
    let init = scratch(r#"{"qpos":[0.1,0.02],"qvel":[0.5,0.6]}"#);
    for seed in ["1", "2"] {
        let out = rollout(
            "InvertedPendulum-v5",
            &actions,
            &["--init-state", init.to_str().unwrap(), "--seed", seed],
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let first: serde_json::Value = serde_json::from_str(
            String::from_utf8(out.stdout)
                .unwrap()
                .lines()
                .next()
                .unwrap(),
        )
        .unwrap();
        // InvertedPendulum's observation is qpos then qvel: exactly the given state, whatever the seed.
        assert_eq!(first["obs"], serde_json::json!([0.1, 0.02, 0.5, 0.6]));
    }
}

#[test]
fn an_unknown_task_lists_the_valid_ids() {
    let actions = scratch("0\n");
    fails_saying(
        &rollout("Hopper-v4", &actions, &[]),
        &[
            "unknown task id 'Hopper-v4'",
            "Hopper-v5",
            "FourRoomMaze-v0",
        ],
    );
}

#[test]
fn a_bad_action_row_names_its_line() {
    let wrong_length = scratch("0,0,0\n0,0\n");
    let err = stderr(&rollout("Hopper-v5", &wrong_length, &[]));
    assert!(
        err.contains("line 2") && err.contains("2 values") && err.contains("3"),
        "{err}"
    );
    let not_a_number = scratch("0,0,0\n0,0,0\n0,x1,0\n");
    let err = stderr(&rollout("Hopper-v5", &not_a_number, &[]));
    assert!(
        err.contains("line 3") && err.contains("'x1' is not a number"),
        "{err}"
    );
}

#[test]
fn an_init_state_of_the_wrong_size_is_refused() {
    let actions = scratch("0,0,0\n");
    let init = scratch(r#"{"qpos":[0,1.25,0,0,0,0],"qvel":[0,0,0]}"#);
    fails_saying(
        &rollout(
            "Hopper-v5",
            &actions,
            &["--init-state", init.to_str().unwrap()],
        ),
        &["qvel has 3 values but Hopper-v5 expects 6"],
    );
    let malformed = scratch(r#"{"qpos":[0]}"#);
    let err = stderr(&rollout(
        "Hopper-v5",
        &actions,
        &["--init-state", malformed.to_str().unwrap()],
    ));
    assert!(err.contains("init-state") && err.contains("qvel"), "{err}");
}

#[test]
fn missing_files_are_named() {
    let out = dac(&[
        "env",
        "rollout",
        "--task",
        "Hopper-v5",
        "--actions",
        "/nonexistent/actions.csv",
    ]);
    fails_saying(&out, &["/nonexistent/actions.csv", "No such file"]);
    let actions = scratch("0,0,0\n");
    let err = stderr(&rollout(
        "Hopper-v5",
        &actions,
        &["--init-state", "/nonexistent/init.json"],
    ));
    assert!(err.contains("/nonexistent/init.json"), "{err}");
}

/// `dac train` on a small config for 300 steps into a scratch folder, with `env` set.
fn train(extra: &[&str], env: &[(&str, &str)]) -> Output {
    let config = scratch(
        "[train]\nlearning_starts = 100\nwarmup_steps = 50\neval_interval = 300\n\
         [dac]\nhidden = [32, 32]\nbatch_size = 32\n",
    );
    let out = tempfile::tempdir().unwrap();
    let mut args = vec![
        "train",
        "--config",
        config.to_str().unwrap(),
        "--steps",
        "300",
    ];
    args.extend(["--out", out.path().to_str().unwrap()]);
    args.extend_from_slice(extra);
    Command::new(crate::common::BIN)
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("run dac")
}

#[test]
fn away_from_a_terminal_train_prints_progress_lines_unless_quiet() {
    // stderr is a pipe here: no bar, a line every DAC_PROGRESS_SECONDS (0: at every step).
    let every_step = [("DAC_PROGRESS_SECONDS", "0")];
    let shown = train(&[], &every_step);
    assert!(shown.status.success(), "{}", stderr(&shown));
    let lines = stderr(&shown);
    for expected in ["150/300 steps (50%), ", "300/300 steps (100%), "] {
        assert!(lines.contains(expected), "no {expected:?} in:\n{lines}");
    }
    assert!(lines.contains("/s, eta "), "{lines}");
    for flag in ["--quiet", "--json"] {
        let quiet = train(&[flag], &every_step);
        assert!(quiet.status.success(), "{}", stderr(&quiet));
        assert!(
            !stderr(&quiet).contains(" steps ("),
            "{flag}: {}",
            stderr(&quiet)
        );
    }
    fails_saying(
        &train(&[], &[("DAC_PROGRESS_SECONDS", "soon")]),
        &["DAC_PROGRESS_SECONDS=soon: not a number of seconds"],
    );
}

/// A reader that goes away (`dac ... | head`) ends a command as it ends Unix tools, by
/// SIGPIPE, not with a panic. 1000 steps of JSON lines outgrow the pipe's buffer, so the
/// write that fails comes whenever the read end is closed.
#[test]
fn a_closed_pipe_ends_a_command_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let actions = scratch(&"0,0,0\n".repeat(1000));
    let mut child = Command::new(crate::common::BIN)
        .args(["env", "rollout", "--task", "Hopper-v5", "--actions"])
        .arg(actions.to_str().unwrap())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{}", stderr(&out));
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
}

#[test]
fn probe_names_what_it_cannot_read() {
    let out = dac(&["debug", "probe", "/nonexistent/run", "--out", "/tmp/x.csv"]);
    fails_saying(&out, &["/nonexistent/run"]);
}

/// `dac --version` names the commit the binary was built from, so that a run or a bag can be
/// traced to its code (a seed retrains a run bit for bit only on the same build).
#[test]
fn the_version_names_the_commit_checked_out() {
    let out = dac(&["--version"]);
    let version = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let head = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output();
    let build = match head {
        Ok(head) if head.status.success() => {
            String::from_utf8_lossy(&head.stdout).trim().to_string()
        }
        _ => "unknown".into(), // no git here: a source archive's build
    };
    let expected = format!("dac {} (build {build}", env!("CARGO_PKG_VERSION"));
    assert!(
        version.starts_with(&expected),
        "{version} against {expected}"
    );
    assert!(
        version.ends_with(&format!("{build})")) || version.ends_with(&format!("{build}-modified)")),
        "{version}"
    );
}
