//! The learner node's recording over loopback DDS: its bag holds exactly the transitions it
//! stored; killed with SIGKILL mid-run, the bag still gives back every transition up to its last
//! flush, and `--resume` continues from the checkpoint plus what the bag holds after it.

use crate::common::{checkpoint_dir, domain, json, learner, run_dir, sim};
use dac::record::rebuild;
use dac::replay::ReplayBuffer;
use dac::transition::Transition;

fn replay_contents(domain: &str) -> Vec<Transition> {
    let replay = ReplayBuffer::load(
        &checkpoint_dir(domain).join("replay.safetensors"),
        1_000_000,
    )
    .unwrap();
    (0..replay.len()).map(|i| replay.get(i).unwrap()).collect()
}

#[test]
fn the_bag_holds_every_stored_transition_bit_for_bit() {
    let domain = domain(20);
    let learner = learner(
        &domain,
        &["--steps", "300"],
        Some("InvertedPendulum-v5"),
        &[("record_raw", "true")],
    );
    let _sim = sim(&domain, "InvertedPendulum-v5", &[]);
    let node = json(&learner.wait_with_output().stdout);
    assert_eq!(node["transitions"], 300, "{node}");
    let bag = run_dir(&domain).join("bags").join("bag_000");
    assert_eq!(node["bag"], bag.display().to_string());
    let recorded = rebuild(std::slice::from_ref(&bag), false).unwrap();
    assert_eq!(
        recorded.transitions,
        replay_contents(&domain),
        "what the learner stored, in order"
    );
    // The raw topics, joined again, give the same transitions.
    let from_topics = rebuild(&[bag], true).unwrap();
    assert_eq!(from_topics.transitions, recorded.transitions);
}

#[test]
fn after_a_sigkill_the_bag_and_resume_recover_every_flushed_transition() {
    let domain = domain(21);
    let flush = [("flush_interval", "0.2"), ("checkpoint_interval", "100")];
    let first = learner(&domain, &[], Some("InvertedPendulum-v5"), &flush);
    let sim_run = sim(&domain, "InvertedPendulum-v5", &["--steps", "450"]);
    let published = json(&sim_run.wait_with_output().stdout)["steps"]
        .as_u64()
        .unwrap();
    assert_eq!(published, 450);
    // Every step the sim took was answered, so stored; past a flush interval it is on disk.
    std::thread::sleep(std::time::Duration::from_millis(600));
    first.signal(libc::SIGKILL);
    drop(first);
    let bag = run_dir(&domain).join("bags").join("bag_000");
    let rebuilt = rebuild(&[bag], false).unwrap();
    assert_eq!(
        rebuilt.transitions.len() as u64,
        published,
        "{:?}",
        rebuilt.summary
    );
    assert!(
        rebuilt.summary.truncated_files().count() == 1,
        "the killed learner never finished its file"
    );
    assert_eq!(
        replay_contents(&domain),
        rebuilt.transitions[..400],
        "the last checkpoint, at 400"
    );

    let resumed = learner(
        &domain,
        &[
            "--resume",
            run_dir(&domain).to_str().unwrap(),
            "--steps",
            "100",
        ],
        Some("InvertedPendulum-v5"),
        &[],
    );
    let _sim = sim(&domain, "InvertedPendulum-v5", &[]);
    let node = json(&resumed.wait_with_output().stdout);
    assert_eq!(
        node["resumed"],
        serde_json::json!({"from_checkpoint": 400, "from_bags": 50, "bags": 1}),
        "{node}"
    );
    assert_eq!(node["transitions"], 100);
    assert!(
        node["updates"].as_u64().unwrap() > 0,
        "learning goes on: {node}"
    );
    let contents = replay_contents(&domain);
    assert_eq!(contents.len(), 550);
    assert_eq!(
        contents[..450],
        rebuilt.transitions[..],
        "the run so far, then the new steps"
    );
    // A row per start: the fresh one at 0, the resume at the 450 transitions it restored.
    let builds = std::fs::read_to_string(run_dir(&domain).join(dac::learner::BUILDS_FILE));
    let build = format!("{},{}", env!("CARGO_PKG_VERSION"), dac::BUILD);
    assert_eq!(
        builds.unwrap(),
        format!("from_env_steps,version,build\n0,{build}\n450,{build}\n")
    );
}

#[test]
fn pretrain_fills_a_fresh_buffer_from_bags_trains_on_it_then_learns_on() {
    // Not 5: ros_hosts takes 50 + k for its cells, the same domains (and run folders) mod 50.
    let domain = domain(45);
    let played_root = tempfile::tempdir().unwrap();
    let played = played_root.path().join("played");
    dac::play::play("InvertedPendulum-v5", 40, 9, Some(&played), |_, _| {}).unwrap();
    let bag = rebuild(std::slice::from_ref(&played), false).unwrap();
    let n = bag.transitions.len() as u64;
    assert!(n > 100, "more than learning_starts: {n}");

    let played_flag = played.display().to_string();
    let flags = ["--pretrain", &played_flag, "--pretrain-updates", "30"];
    let learner = learner(
        &domain,
        &[&flags[..], &["--steps", "60"]].concat(),
        Some("InvertedPendulum-v5"),
        &[],
    );
    let _sim = sim(&domain, "InvertedPendulum-v5", &[]);
    let node = json(&learner.wait_with_output().stdout);
    let pretrained = &node["pretrained"];
    assert_eq!(
        (
            &pretrained["bags"],
            &pretrained["transitions"],
            &pretrained["skipped"],
            &pretrained["episodes"],
            &pretrained["updates"]
        ),
        (
            &1.into(),
            &n.into(),
            &0.into(),
            &bag.summary.episodes.into(),
            &30.into()
        ),
        "{node}"
    );
    // Lockstep, with the buffer past learning_starts from the first step: one update for
    // each of the 60 steps after the 30 of the pretraining.
    assert_eq!(
        (&node["transitions"], &node["updates"]),
        (&60.into(), &90.into()),
        "{node}"
    );
    let contents = replay_contents(&domain);
    assert_eq!(
        contents[..n as usize],
        bag.transitions[..],
        "the bag's, then the run's"
    );
    assert_eq!(contents.len() as u64, n + 60);
    // The run's own bag counts its transitions on from the pretrained ones.
    let own_bag = std::path::PathBuf::from(node["bag"].as_str().unwrap());
    let own = rebuild(&[own_bag], false).unwrap();
    assert_eq!(own.transitions[..], contents[n as usize..]);
    assert_eq!(own.run_indices.unwrap()[0], n);
}
