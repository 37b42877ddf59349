//! DDS Security across virtual hosts (`dac::netns`), set up as SROS2 users do: a keystore from
//! `dac security`, ROS_SECURITY_ENABLE / STRATEGY / KEYSTORE, an enclave per node. Secured
//! nodes train as unsecured ones do; a participant without an identity of the keystore's CA, or
//! with permissions its CA did not sign, gets nothing into the learner, and the learner nothing
//! into it; the link carries no plaintext observation.

use crate::common::{BIN, Guard, domain, json, sim_args, spawn_on, summary};
use crate::ros_hosts::{RANGE, TASK, hosts, lockstep_across_hosts_equals_dac_train};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

type Env = Vec<(&'static str, String)>;

fn dac(args: &[&str]) {
    let output = Command::new(BIN).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "dac {args:?}: {stderr}");
}

/// A keystore in `dir` with the enclaves `names`.
fn keystore(dir: &Path, names: &[&str]) -> PathBuf {
    keystore_under(dir, names, "dac")
}

/// A keystore in `dir` with the enclaves `names`, under `governance` (dac or sros2).
fn keystore_under(dir: &Path, names: &[&str], governance: &str) -> PathBuf {
    let keystore = dir.to_str().unwrap();
    dac(&[
        "security",
        "create-keystore",
        keystore,
        "--governance",
        governance,
    ]);
    for name in names {
        dac(&["security", "create-enclave", keystore, name]);
    }
    dir.to_path_buf()
}

/// A secured node's environment: enforced, keystore `keystore`, enclave `enclave`, discovery by
/// multicast.
fn secured(keystore: &Path, enclave: &str) -> Env {
    vec![
        (RANGE, "SUBNET".into()),
        ("ROS_SECURITY_ENABLE", "true".into()),
        ("ROS_SECURITY_STRATEGY", "Enforce".into()),
        ("ROS_SECURITY_KEYSTORE", keystore.display().to_string()),
        ("ROS_SECURITY_ENCLAVE_OVERRIDE", enclave.into()),
    ]
}

/// A sim that must stay alone: env 7, so that anything it got through would show.
fn intruder(hosts: &dac::netns::VirtualHosts, env: &Env, domain: &str) -> Guard {
    spawn_on(hosts, 2, env, domain, &sim_args(TASK, &["--env-id", "7"]))
}

#[test]
fn secured_nodes_train_exactly_as_unsecured_ones_and_shut_out_every_intruder() {
    let scratch = tempfile::tempdir().unwrap();
    let ours = keystore(&scratch.path().join("ours"), &["/dac/learner", "/dac/sim"]);
    let theirs = keystore(&scratch.path().join("theirs"), &["/dac/sim"]);
    // A valid identity of ours with permissions that the other CA signed (granting all).
    let stolen = scratch.path().join("stolen");
    let stolen_dir = stolen.join("enclaves/dac/sim");
    std::fs::create_dir_all(&stolen_dir).unwrap();
    for (from, file) in [
        (&ours, "identity_ca.cert.pem"),
        (&ours, "cert.pem"),
        (&ours, "key.pem"),
        (&theirs, "permissions_ca.cert.pem"),
        (&theirs, "governance.p7s"),
        (&theirs, "permissions.p7s"),
    ] {
        std::fs::copy(
            from.join("enclaves/dac/sim").join(file),
            stolen_dir.join(file),
        )
        .unwrap();
    }
    let hosts = hosts(3, true);
    let domain = domain(5);
    let intruders = [
        intruder(&hosts, &vec![(RANGE, "SUBNET".into())], &domain),
        intruder(&hosts, &secured(&theirs, "/dac/sim"), &domain),
        intruder(&hosts, &secured(&stolen, "/dac/sim"), &domain),
    ];
    lockstep_across_hosts_equals_dac_train(
        &hosts,
        &secured(&ours, "/dac/learner"),
        &secured(&ours, "/dac/sim"),
        &domain,
        crate::common::LOCKSTEP_STEPS,
    );
    for (k, intruder) in intruders.into_iter().enumerate() {
        let summary = summary(
            &format!("intruder {k}"),
            &intruder.finish_by(Duration::ZERO),
        );
        assert_eq!(summary["steps"], 0, "intruder {k} got an action: {summary}");
    }
}

/// The error output of a secured `dac sim` with `keystore`'s enclave /dac/sim, which must fail.
fn sim_that_fails(keystore: &Path, domain: String) -> String {
    let output = Command::new(BIN)
        .args(sim_args(TASK, &[]))
        .envs(secured(keystore, "/dac/sim"))
        .env("ROS_DOMAIN_ID", domain)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).to_string();
    assert!(!output.status.success(), "{stderr}");
    stderr
}

#[test]
fn a_node_whose_permissions_do_not_grant_its_topics_does_not_start() {
    let scratch = tempfile::tempdir().unwrap();
    let keystore = keystore(scratch.path(), &[]);
    let ks = keystore.to_str().unwrap();
    // Everything a node needs but the dac topics.
    let mut args = vec!["security", "create-enclave", ks, "/dac/sim"];
    for topic in [
        "rt/rosout",
        "rt/parameter_events",
        "rt/clock",
        "rq/*",
        "rr/*",
        "ros_discovery_info",
    ] {
        args.extend(["--grant", topic]);
    }
    dac(&args);
    let stderr = sim_that_fails(&keystore, domain(6));
    assert!(stderr.contains("security"), "{stderr}");
}

#[test]
fn enforce_without_a_keystore_refuses_to_start_and_says_why() {
    let missing = std::env::temp_dir().join(format!("dac-no-keystore-{}", std::process::id()));
    let stderr = sim_that_fails(&missing, domain(7));
    let enclave = missing.join("enclaves/dac/sim");
    assert!(
        stderr.contains(&format!("'{}' does not exist", enclave.display())),
        "{stderr}"
    );
    assert!(stderr.contains("Enforce"), "{stderr}");
}

/// Every frame host `k`'s link carries while `run` runs, captured on its interface.
fn capture(hosts: &dac::netns::VirtualHosts, k: usize, run: impl FnOnce()) -> Vec<u8> {
    let file = tempfile::NamedTempFile::new().unwrap();
    let sniffer = "import socket, sys\n\
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(3))\n\
        s.bind(('eth0', 0))\n\
        out = open(sys.argv[1], 'wb', buffering=0)\n\
        print('ready', flush=True)\n\
        while True:\n    out.write(s.recv(65535))\n";
    let mut command = hosts.command(k, "python3");
    command.args(["-c", sniffer, file.path().to_str().unwrap()]);
    command.stdout(std::process::Stdio::piped());
    let mut child = command.spawn().unwrap();
    let mut ready = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut ready,
    )
    .unwrap();
    assert_eq!(ready.trim(), "ready");
    run();
    std::thread::sleep(Duration::from_millis(500));
    let _ = child.kill();
    let _ = child.wait();
    std::fs::read(file.path()).unwrap()
}

/// The sim's first observation (seed 4) as it travels: float32 little-endian.
fn first_observation() -> Vec<u8> {
    let actions = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(actions.path(), "0\n").unwrap();
    let output = Command::new(BIN)
        .args(["env", "rollout", "--task", TASK, "--seed", "4", "--actions"])
        .arg(actions.path())
        .output()
        .unwrap();
    let first = String::from_utf8_lossy(&output.stdout);
    let first = json(first.lines().next().unwrap().as_bytes());
    let obs = first["obs"].as_array().unwrap();
    obs.iter()
        .flat_map(|x| (x.as_f64().unwrap() as f32).to_le_bytes())
        .collect()
}

fn holds(haystack: &[u8], needle: &[u8]) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle)
}

#[test]
fn with_encryption_the_link_shows_no_observation_in_plaintext() {
    let scratch = tempfile::tempdir().unwrap();
    let ours = keystore(scratch.path(), &["/dac/learner", "/dac/sim"]);
    let pattern = first_observation();
    let hosts = hosts(2, true);
    let run = |learner: Env, sim: Env, domain: String| {
        capture(&hosts, 1, || {
            lockstep_across_hosts_equals_dac_train(&hosts, &learner, &sim, &domain, 100)
        })
    };
    let subnet = vec![(RANGE, "SUBNET".to_string())];
    // The control: unsecured, the observation is on the wire as it is.
    let plain = run(subnet.clone(), subnet, domain(8));
    assert!(
        holds(&plain, &pattern),
        "the control capture holds the observation"
    );
    assert!(holds(&plain, b"dac_msgs::msg::dds_::Observation_"));
    let learner = secured(&ours, "/dac/learner");
    let secret = run(learner, secured(&ours, "/dac/sim"), domain(9));
    assert!(
        secret.len() > plain.len() / 2,
        "the secured run was captured too"
    );
    assert!(
        !holds(&secret, &pattern),
        "an observation crossed in plaintext"
    );
    assert!(
        !holds(&secret, b"dac_msgs::msg::dds_::Observation_"),
        "types in plaintext"
    );
}

#[test]
fn under_sros2_s_governance_payloads_are_encrypted_and_secured_nodes_train() {
    let scratch = tempfile::tempdir().unwrap();
    let ours = keystore_under(scratch.path(), &["/dac/learner", "/dac/sim"], "sros2");
    let governance = std::fs::read_to_string(ours.join("enclaves/governance.xml")).unwrap();
    assert!(governance.contains("<data_protection_kind>ENCRYPT</data_protection_kind>"));
    let hosts = hosts(2, true);
    let (learner, sim) = (secured(&ours, "/dac/learner"), secured(&ours, "/dac/sim"));
    let secret = capture(&hosts, 1, || {
        lockstep_across_hosts_equals_dac_train(&hosts, &learner, &sim, &domain(18), 100)
    });
    assert!(
        !holds(&secret, &first_observation()),
        "an observation crossed in plaintext"
    );
    assert!(
        !holds(&secret, b"dac_msgs::msg::dds_::Observation_"),
        "types in plaintext"
    );
}

/// Fresh secured participants, each creating topics on some threads and readers and writers on
/// others, as a node does when its spinner starts (ros2-client's graph reader) while the node
/// makes its topics: all finish. RustDDS took the participant's lock inside the security
/// plugins' lock to create an endpoint, and the plugins' lock inside the participant's to create
/// a topic, and two such threads deadlocked for good
/// (vendor/patches/rustdds-security-lock-order.patch): a node stuck in its start, seen as a
/// secured lockstep run that never began.
#[test]
fn secured_participants_create_topics_and_endpoints_on_several_threads_at_once() {
    const PARTICIPANTS: usize = 8;
    let scratch = tempfile::tempdir().unwrap();
    let keystore = keystore(scratch.path(), &["/dac/sim"]);
    let discovery = dac::ros::node::Discovery::localhost(domain(19).parse().unwrap());
    let security = dac::ros::security::Security::Enclave(keystore.join("enclaves/dac/sim"));
    for k in 0..PARTICIPANTS {
        let participant = discovery.participant(&security).build().unwrap();
        assert!(
            creates_at_once(&participant),
            "participant {k}: secured topic and endpoint creation deadlocked"
        );
    }
}

/// Whether two threads creating topics and two creating endpoints of `participant` all finish
/// (within 60 s: a deadlock never does).
fn creates_at_once(participant: &rustdds::DomainParticipant) -> bool {
    const THREADS_OF_EACH: usize = 2;
    const ROUNDS: usize = 200;
    let qos = rustdds::QosPolicyBuilder::new().build();
    let (pub_sub_qos, topic_qos) = (qos.clone(), qos);
    let topic = move |participant: &rustdds::DomainParticipant, name: String| {
        let type_name = "std_msgs::msg::dds_::String_".to_string();
        participant
            .create_topic(name, type_name, &topic_qos, rustdds::TopicKind::NoKey)
            .unwrap()
    };
    // Readers of one topic, writers of another: no two of them match, and each stays until the
    // end (fewer than the 1024 commands discovery's queue holds; a flood of endpoints created
    // and dropped can fill it, and RustDDS's event loop and discovery then wait on each other).
    let (readers_topic, writers_topic) = (
        topic(participant, "rt/readers".into()),
        topic(participant, "rt/writers".into()),
    );
    let (done, finished) = std::sync::mpsc::channel();
    // Not scoped: deadlocked threads would never end, and the test must still fail.
    for t in 0..THREADS_OF_EACH {
        let (done_topics, of_topics, topic) = (done.clone(), participant.clone(), topic.clone());
        std::thread::spawn(move || {
            for k in 0..ROUNDS {
                topic(&of_topics, format!("rt/topic_{t}_{k}"));
            }
            let _ = done_topics.send(());
        });
        let (done, participant, qos) = (done.clone(), participant.clone(), pub_sub_qos.clone());
        let (readers_topic, writers_topic) = (readers_topic.clone(), writers_topic.clone());
        std::thread::spawn(move || {
            let subscriber = participant.create_subscriber(&qos).unwrap();
            let publisher = participant.create_publisher(&qos).unwrap();
            let mut endpoints = Vec::new();
            for _ in 0..ROUNDS {
                let reader =
                    subscriber.create_datareader_no_key_cdr::<String>(&readers_topic, None);
                let writer = publisher.create_datawriter_no_key_cdr::<String>(&writers_topic, None);
                endpoints.push((reader.unwrap(), writer.unwrap()));
            }
            let _ = done.send(());
        });
    }
    (0..2 * THREADS_OF_EACH).all(|_| finished.recv_timeout(Duration::from_secs(60)).is_ok())
}
