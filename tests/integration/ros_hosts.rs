//! The nodes on several hosts: network namespaces joined by veth links and a bridge
//! (`dac::netns`), so that DDS crosses a real link between interfaces of their own, and nothing
//! leaves this machine. Discovery by multicast (SUBNET) and by ROS_STATIC_PEERS, and
//! ROS_AUTOMATIC_DISCOVERY_RANGE honoured as rcl does. Each test makes hosts of its own.

use crate::common::{
    self, LOCKSTEP_STEPS, domain, json, learner_args, no_drops, sim_args, spawn_on,
};
use dac::netns::VirtualHosts;
use std::time::Duration;

pub const RANGE: &str = "ROS_AUTOMATIC_DISCOVERY_RANGE";
pub const PEERS: &str = "ROS_STATIC_PEERS";
pub const TASK: &str = "InvertedPendulum-v5";

/// `count` hosts; with `multicast` off, no interface can multicast, so only static peers can
/// discover one another.
pub fn hosts(count: usize, multicast: bool) -> VirtualHosts {
    let hosts = VirtualHosts::new(count).expect("virtual hosts need root: run the tests as root");
    for k in (0..count).filter(|_| !multicast) {
        hosts.run(k, "ip link set eth0 multicast off").unwrap();
    }
    hosts
}

/// A lockstep learner on host 0 and its sim on host 1 (each with its own environment), whose
/// run of `steps` steps must equal `dac train`'s.
pub fn lockstep_across_hosts_equals_dac_train(
    hosts: &VirtualHosts,
    learner_env: &[(&str, String)],
    sim_env: &[(&str, String)],
    domain: &str,
    steps: u64,
) {
    let limit = steps.to_string();
    let learner_args = learner_args(domain, &["--steps", &limit], Some(TASK), &[]);
    let learner = spawn_on(hosts, 0, learner_env, domain, &learner_args);
    let sim = spawn_on(
        hosts,
        1,
        sim_env,
        domain,
        &sim_args(TASK, &["--steps", &limit]),
    );
    let node = common::summary("learner", &learner.finish_by(Duration::from_secs(180)));
    let sim = common::summary("sim", &sim.finish_by(Duration::from_secs(30)));
    assert_eq!(node["transitions"], steps, "{node}");
    // Lost samples are sent again (reliable QoS). Only an observation the sim published again
    // (no action within its timeout) reaches the learner twice: it drops it as a duplicate
    // and does not act on it again.
    let mut expected = no_drops();
    expected["duplicate"] = sim["republished"].clone();
    assert_eq!(node["drops"], expected, "sim: {sim}");
    common::assert_equals_dac_train(&node, TASK, steps);
}

#[test]
fn lockstep_across_hosts_discovered_by_multicast_equals_dac_train() {
    let hosts = hosts(2, true);
    let subnet = vec![(RANGE, "SUBNET".into())];
    lockstep_across_hosts_equals_dac_train(&hosts, &subnet, &subnet, &domain(40), LOCKSTEP_STEPS);
}

#[test]
fn lockstep_across_hosts_discovered_by_static_peers_alone_equals_dac_train() {
    let hosts = hosts(2, false);
    let peer = |k: usize| {
        vec![
            (RANGE, "LOCALHOST".into()),
            (PEERS, hosts.address(k).to_string()),
        ]
    };
    lockstep_across_hosts_equals_dac_train(&hosts, &peer(1), &peer(0), &domain(41), LOCKSTEP_STEPS);
}

/// Two hosts whose links each drop every tenth packet they send: 10% loss each way, repaired
/// within a round trip (a writer asked for repairs sends an advisory HEARTBEAT after each write,
/// which prompts the reader's NACK) or a millisecond or two (the HEARTBEAT 1 ms after a write),
/// with none of the runs of losses that random loss brings now and then.
fn lossy_hosts() -> VirtualHosts {
    let hosts = hosts(2, true);
    for k in 0..2 {
        hosts.drop_every(k, 10).unwrap();
    }
    hosts
}

#[test]
fn lockstep_over_links_that_lose_10_percent_still_equals_dac_train() {
    let hosts = lossy_hosts();
    let subnet = vec![(RANGE, "SUBNET".to_string())];
    lockstep_across_hosts_equals_dac_train(&hosts, &subnet, &subnet, &domain(43), LOCKSTEP_STEPS);
}

#[test]
fn real_time_over_links_that_lose_10_percent_joins_every_step() {
    const STEPS: u64 = 400;
    let hosts = lossy_hosts();
    let domain = domain(44);
    let subnet = vec![(RANGE, "SUBNET".to_string())];
    let total = STEPS.to_string();
    let flags = ["--pacing", "realtime", "--steps", &total];
    let learner_args = learner_args(&domain, &flags, Some(TASK), &[]);
    let learner = spawn_on(&hosts, 0, &subnet, &domain, &learner_args);
    let extra = ["--rate", "200", "--steps", &total];
    let sim = spawn_on(&hosts, 1, &subnet, &domain, &sim_args(TASK, &extra));
    let sim = json(&sim.finish_by(Duration::from_secs(60)).stdout);
    assert_eq!(sim["steps"], STEPS, "{sim}");
    let node = json(&learner.finish_by(Duration::from_secs(30)).stdout);
    // Every observation and reward reached the learner (a lost one sent again), in time for the
    // join: none lost, late or stale.
    assert_eq!(node["transitions"], STEPS, "{node}");
    assert_eq!(node["drops"], no_drops(), "sim: {sim}");
}

#[test]
fn two_sims_on_two_hosts_feed_one_learner_in_real_time_without_drops() {
    const STEPS_PER_SIM: u64 = 300;
    let hosts = hosts(3, false);
    let domain = domain(42);
    // Only the learner names its peers; the sims answer it whatever their own range.
    let peers = format!("{};{}", hosts.address(1), hosts.address(2));
    let learner_env = vec![(RANGE, "LOCALHOST".into()), (PEERS, peers)];
    let sim_env = vec![(RANGE, "SUBNET".into())];
    // The learner stops by itself once it holds every step of both sims.
    let total = (2 * STEPS_PER_SIM).to_string();
    let flags = ["--pacing", "realtime", "--steps", &total];
    let learner = spawn_on(
        &hosts,
        0,
        &learner_env,
        &domain,
        &learner_args(&domain, &flags, Some(TASK), &[]),
    );
    let steps = STEPS_PER_SIM.to_string();
    let sims: Vec<common::Guard> = (1..3)
        .map(|k| {
            let id = k.to_string();
            let extra = ["--env-id", &id, "--rate", "200", "--steps", &steps];
            spawn_on(&hosts, k, &sim_env, &domain, &sim_args(TASK, &extra))
        })
        .collect();
    for sim in sims {
        let summary = json(&sim.finish_by(Duration::from_secs(60)).stdout);
        assert_eq!(summary["steps"], STEPS_PER_SIM, "{summary}");
    }
    // Whatever it has not joined within 30 s of the sims' end never reached it.
    let node = json(&learner.finish_by(Duration::from_secs(30)).stdout);
    assert_eq!(node["transitions"], 2 * STEPS_PER_SIM, "{node}");
    assert_eq!(node["drops"], no_drops());
}

/// One pairing of settings: the learner's on host 0, the sim's on `sim_host`, and whether rcl's
/// nodes would discover each other so.
struct Cell {
    learner: Vec<(&'static str, String)>,
    sim: Vec<(&'static str, String)>,
    sim_host: usize,
    connects: bool,
}

#[test]
fn discovery_ranges_and_static_peers_decide_who_meets_as_in_rcl() {
    let hosts = hosts(2, true);
    let range = |r: &str| (RANGE, r.to_string());
    let peer = |k: usize| (PEERS, hosts.address(k).to_string());
    let cell = |learner: &[(&'static str, String)],
                sim: &[(&'static str, String)],
                sim_host,
                connects| Cell {
        learner: learner.to_vec(),
        sim: sim.to_vec(),
        sim_host,
        connects,
    };
    // rcl's table of different hosts (docs.ros.org, "Improved Dynamic Discovery"), one line a
    // cell, and the same host's OFF.
    let cells = [
        cell(&[range("SUBNET")], &[range("SUBNET")], 1, true),
        cell(&[range("LOCALHOST")], &[range("LOCALHOST")], 1, false),
        cell(&[range("SUBNET")], &[range("LOCALHOST")], 1, false),
        cell(&[range("LOCALHOST"), peer(1)], &[range("SUBNET")], 1, true),
        cell(
            &[range("LOCALHOST"), peer(1)],
            &[range("LOCALHOST"), peer(0)],
            1,
            true,
        ),
        cell(&[range("OFF")], &[range("SUBNET"), peer(0)], 1, false),
        cell(&[range("SUBNET"), peer(1)], &[range("OFF")], 1, false),
        cell(&[range("OFF")], &[range("LOCALHOST")], 0, false),
        // Where this differs from rcl, by design: a LOCALHOST node without static peers of its
        // own stays on loopback, so a remote node naming it does not reach it (rcl's would).
        cell(
            &[range("LOCALHOST")],
            &[range("LOCALHOST"), peer(0)],
            1,
            false,
        ),
    ];
    const STEPS: u64 = 50;
    let steps = STEPS.to_string();
    let results: Vec<(usize, u64)> = std::thread::scope(|scope| {
        let runs: Vec<_> = cells
            .iter()
            .enumerate()
            .map(|(k, cell)| {
                // Offsets no other test takes (domain ids repeat every 50).
                let domain = domain([32, 33, 34, 35, 36, 37, 38, 39, 46][k]);
                let hosts = &hosts;
                let steps = &steps;
                scope.spawn(move || {
                    let args = learner_args(&domain, &["--steps", steps], Some(TASK), &[]);
                    let learner = spawn_on(hosts, 0, &cell.learner, &domain, &args);
                    let _sim = spawn_on(
                        hosts,
                        cell.sim_host,
                        &cell.sim,
                        &domain,
                        &sim_args(TASK, &[]),
                    );
                    // Discovery takes well under a second here; nodes that have not met in 8 s
                    // never will (SPDP is announced at start and every few seconds after).
                    let wait = if cell.connects { 60 } else { 8 };
                    let node = json(&learner.finish_by(Duration::from_secs(wait)).stdout);
                    (k, node["transitions"].as_u64().unwrap())
                })
            })
            .collect();
        runs.into_iter().map(|run| run.join().unwrap()).collect()
    });
    for (k, transitions) in results {
        let expected = if cells[k].connects { STEPS } else { 0 };
        let Cell { learner, sim, .. } = &cells[k];
        assert_eq!(transitions, expected, "learner {learner:?}, sim {sim:?}");
    }
}
