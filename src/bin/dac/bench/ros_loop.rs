//! `dac bench loop`: the sim-learner loop over loopback DDS, end to end, with both nodes run as
//! they ship (child processes of this executable, `--json` summaries on stdout), next to Cyclone
//! DDS's `ddsperf` ping-pong measured in the same run (the round trip a DDS can reach on this
//! machine) and a bare RustDDS ping-pong ([`super::rustdds_floor`]: the floor of the stack the
//! nodes are built on). The sim's answer latency, observation published to action received, is
//! one round trip plus the learner's acting.
//!
//! Scenarios, each in a ROS domain of its own so that no run hears another: real time at the
//! sim's rate with training on and with updates off (target: p99 latency at most 2 ms), lockstep
//! with updates off and with one update per step, and several sims in lockstep feeding one
//! learner (target of the lockstep rows: no drops). Every run is bounded by step limits and a
//! deadline, and every child is killed and reaped whatever happens. The figures come from the
//! nodes' own summaries; the bench adds only the wall-clock step rate. It asserts no time: the
//! targets are printed beside the figures.

use super::timing::median;
use anyhow::{Context, Result, bail};
use dac::netns::VirtualHosts;
use dac::protocol::join::DropCounts;
pub use dac::ros::latency::Latency;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The real-time target: 99% of observations answered within 2 ms.
const P99_TARGET_US: f64 = 2000.0;
/// Allowed for start-up and discovery before the first step and for closing after the last.
const STARTUP: Duration = Duration::from_secs(30);
/// How long the learner may take to reach its step limit after the last sim stopped. A dropped
/// transition leaves it short of the limit for good: then it is asked to stop (SIGTERM, on
/// which it prints its summary), within LEARNER_STOP.
const LEARNER_GRACE: Duration = Duration::from_secs(5);
const LEARNER_STOP: Duration = Duration::from_secs(30);
const POLL: Duration = Duration::from_millis(20);
/// What the sim logs once discovery is over and it starts stepping (`[INFO] [time] [name]:
/// stepping ...`, ros::logging's format): step rates count from there.
const STEPPING_MARK: &str = "]: stepping ";
/// Cyclone DDS on loopback only (tests/python/conftest.py's LOOPBACK), as our nodes are by default.
const CYCLONE_LOOPBACK: &str = concat!(
    r#"<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><General><Interfaces>"#,
    r#"<NetworkInterface address="127.0.0.1" multicast="false"/></Interfaces>"#,
    r#"<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"#,
    r#"<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers>"#,
    r#"</Discovery></Domain></CycloneDDS>"#,
);

#[derive(Debug, Clone)]
pub struct Options {
    pub task: String,
    /// Steps per second of the real-time rows (the sim's and ddsperf's rate).
    pub rate: f64,
    pub realtime_steps: u64,
    /// Steps of the lockstep row with updates off.
    pub lockstep_steps: u64,
    /// Steps of the lockstep row with one update per step.
    pub training_steps: u64,
    /// Sims of the several-sims row, and the steps each takes.
    pub sims: u32,
    pub steps_per_sim: u64,
    pub ddsperf_seconds: u64,
    /// Scenario k runs in ROS domain `first_domain + k`, ddsperf in the one after the last, so
    /// that no run hears another (the integration tests use 100-229 too: do not run both at
    /// once on the same domains; Cyclone refuses 233 and up).
    pub first_domain: u16,
    /// Each scenario once more with the learner and the sims on virtual hosts of their own
    /// (`dac::netns`: a veth link each, through a bridge), discovered by multicast.
    pub across_hosts: bool,
    /// With `across_hosts`, each scenario once more across hosts whose links each drop this
    /// percentage of what they send, at random (0: no such row).
    pub loss: u32,
    /// Each scenario once more with both nodes secured (DDS Security, a fresh keystore).
    pub secured: bool,
    /// With `secured`, each scenario once more beside a participant that fails
    /// authentication over and over.
    pub intruder: bool,
}

/// Where a scenario's nodes run, and whether secured.
#[derive(Clone, Copy, Default)]
pub(super) struct Placement<'a> {
    /// None: all on this host, over loopback. Some: the learner on host 0, the sims shared out
    /// over the others.
    hosts: Option<&'a VirtualHosts>,
    /// The percentage of packets each host's link drops.
    loss: u32,
    /// DDS Security with this keystore's enclaves /dac/learner and /dac/sim, enforced.
    keystore: Option<&'a Path>,
    /// Beside the nodes, a participant of another keystore (another CA), started anew every
    /// INTRUDER_LIFE: it fails authentication over and over.
    intruder: Option<&'a Path>,
}

impl Placement<'_> {
    fn describe(&self, scenario: &str) -> String {
        let hosts = match (self.hosts.is_some(), self.loss) {
            (false, _) => String::new(),
            (true, 0) => ", across hosts".to_string(),
            (true, loss) => format!(", across hosts, {loss}% loss"),
        };
        let secured = match (self.keystore.is_some(), self.intruder.is_some()) {
            (false, _) => "",
            (true, false) => ", secured",
            (true, true) => ", secured, beside an intruder",
        };
        format!("{scenario}{hosts}{secured}")
    }
}

/// A keystore in `dir` with the bench's two enclaves.
#[cfg(feature = "security")]
fn bench_keystore(dir: &Path) -> Result<PathBuf> {
    use dac::ros::keystore::{DEFAULT_GRANT, Governance, create_enclave, create_keystore};
    create_keystore(dir, Governance::Dac)?;
    for enclave in ["/dac/learner", "/dac/sim"] {
        create_enclave(dir, enclave, &DEFAULT_GRANT.map(String::from))?;
    }
    Ok(dir.to_path_buf())
}

#[cfg(not(feature = "security"))]
fn bench_keystore(_: &Path) -> Result<PathBuf> {
    bail!("--secured: this dac was built without the `security` feature")
}

/// Hosts of the sims in the across-hosts rows.
const SIM_HOSTS: usize = 2;

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub task: String,
    pub cores: usize,
    pub scenarios: Vec<Row>,
    /// ddsperf's round trip at the same rate (None: `ddsperf_note` says why).
    pub ddsperf: Option<DdsperfFigures>,
    pub ddsperf_note: Option<String>,
    /// A bare RustDDS ping-pong at the same rate: the floor this stack can reach (None:
    /// `rustdds_floor_note` says why).
    pub rustdds_floor: Option<Latency>,
    pub rustdds_floor_note: Option<String>,
}

/// One scenario's figures.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub scenario: String,
    pub sims: u32,
    /// Steps of all sims together.
    pub steps: u64,
    /// All sims together, from the first sim's first step to the last sim's summary, which
    /// includes its close (a node lingers ~0.3 s for its last samples). None: a sim never
    /// logged its start.
    pub steps_per_s: Option<f64>,
    /// From starting the sims (the learner a moment before) to the last one's first step: the
    /// nodes' discovery (and, secured, authentication). None: a sim never logged its start.
    pub discovery_s: Option<f64>,
    /// The sim's answer latency; with several sims, the worst sim's of each figure.
    pub latency: Latency,
    /// Sums over the sims. In real time every episode's start costs a tick without a step (the
    /// sim waits for its first action), so short episodes lower the step rate.
    pub episodes: u64,
    pub overruns: u64,
    pub held_actions: u64,
    pub timeouts: u64,
    pub republished: u64,
    pub ignored_actions: u64,
    pub transitions: u64,
    pub updates: u64,
    pub drops: DropCounts,
    /// The learner fell short of its step limit and had to be asked to stop.
    pub learner_stopped: bool,
    pub target: String,
    pub met: bool,
}

/// ddsperf ping's round trip. It reports percentiles per one-second window only, so these are
/// medians over the windows (and the worst window's p99, and the overall maximum).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DdsperfFigures {
    pub windows: usize,
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub worst_p99_us: f64,
    pub max_us: f64,
}

/// The parts of `dac sim --json` the bench reads.
#[derive(Deserialize)]
struct SimSummary {
    episodes: u64,
    steps: u64,
    republished: u64,
    timeouts: u64,
    ignored_actions: u64,
    overruns: u64,
    held_actions: u64,
    latency: Latency,
}

/// The parts of `dac learner --json` the bench reads.
#[derive(Deserialize)]
struct LearnerSummary {
    transitions: u64,
    updates: u64,
    drops: DropCounts,
}

pub fn run(options: &Options) -> Result<Report> {
    let scenarios = scenarios(options);
    let ddsperf_domain = options.first_domain.saturating_add(scenarios.len() as u16);
    let floor_domain = ddsperf_domain + 1;
    anyhow::ensure!(
        floor_domain <= 232,
        "domains {}-{floor_domain}: Cyclone's ddsperf refuses 233 and up",
        options.first_domain
    );
    let (ddsperf, ddsperf_note) = match ddsperf(options, ddsperf_domain) {
        Ok(figures) => (Some(figures), None),
        Err(note) => (None, Some(note)),
    };
    let pings = (options.rate * options.ddsperf_seconds.max(1) as f64) as u64;
    let (rustdds_floor, rustdds_floor_note) =
        match super::rustdds_floor::run(floor_domain, options.rate, pings) {
            Ok(latency) => (Some(latency), None),
            Err(e) => (None, Some(format!("{e:#}"))),
        };
    let scratch = std::env::temp_dir().join(format!("dac-bench-loop-{}", std::process::id()));
    let hosts = match options.across_hosts {
        true => Some(VirtualHosts::new(1 + SIM_HOSTS)?),
        false => None,
    };
    anyhow::ensure!(
        options.loss == 0 || options.across_hosts,
        "--loss impairs the links between hosts: give --across-hosts too"
    );
    let lossy_hosts = match options.loss {
        0 => None,
        loss => {
            let lossy = VirtualHosts::new(1 + SIM_HOSTS)?;
            for k in 0..1 + SIM_HOSTS {
                lossy.drop_randomly(k, loss)?;
            }
            Some(lossy)
        }
    };
    let keystore = match options.secured {
        true => Some(bench_keystore(&scratch.join("keystore"))?),
        false => None,
    };
    anyhow::ensure!(
        !options.intruder || options.secured,
        "--intruder fails to authenticate against secured nodes: give --secured too"
    );
    let foreign = match options.intruder {
        true => Some(bench_keystore(&scratch.join("foreign"))?),
        false => None,
    };
    // Each scenario on loopback, then secured (and beside an intruder), then across hosts (in
    // namespaces of their own: the same domain hears nothing of the other rows'), alike.
    let mut placements = Vec::new();
    let networks = std::iter::once((None, 0))
        .chain(hosts.as_ref().map(|h| (Some(h), 0)))
        .chain(lossy_hosts.as_ref().map(|h| (Some(h), options.loss)));
    for (hosts, loss) in networks {
        let security = std::iter::once((None, None))
            .chain(keystore.as_deref().map(|k| (Some(k), None)))
            .chain(
                keystore
                    .as_deref()
                    .zip(foreign.as_deref())
                    .map(|(k, f)| (Some(k), Some(f))),
            );
        for (keystore, intruder) in security {
            placements.push(Placement {
                hosts,
                loss,
                keystore,
                intruder,
            });
        }
    }
    let rows: Result<Vec<Row>> = scenarios
        .iter()
        .zip(options.first_domain..)
        .flat_map(|(scenario, domain)| {
            placements
                .iter()
                .enumerate()
                .map(move |p| (scenario, domain, p))
        })
        .map(|(scenario, domain, (k, placement))| {
            measure(
                scenario,
                &options.task,
                domain,
                &scratch.join(format!("run-{domain}-{k}")),
                *placement,
            )
            .with_context(|| format!("scenario '{}'", scenario.name))
        })
        .collect();
    let _ = std::fs::remove_dir_all(&scratch); // the learners' run folders
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    Ok(Report {
        task: options.task.clone(),
        cores,
        scenarios: rows?,
        ddsperf,
        ddsperf_note,
        rustdds_floor,
        rustdds_floor_note,
    })
}

/// One loop to run: `sims` sims of `steps` steps each at `rate` (0: lockstep) against one
/// learner paced alike, training (from 1000 steps on, one update per step) or with updates off,
/// recording its bag or not.
struct Scenario {
    name: String,
    sims: u32,
    steps: u64,
    rate: f64,
    training: bool,
    record: bool,
    target: Target,
}

#[derive(Clone, Copy)]
enum Target {
    P99AtMost(f64),
    NoDrops,
}

fn scenarios(o: &Options) -> Vec<Scenario> {
    // No recording: `dac bench record` measures what it costs.
    let scenario = |name: String, sims, steps, rate, training, target| Scenario {
        name,
        sims,
        steps,
        rate,
        training,
        record: false,
        target,
    };
    let realtime = format!("real time {} Hz", o.rate);
    vec![
        scenario(
            format!("{realtime}, training"),
            1,
            o.realtime_steps,
            o.rate,
            true,
            Target::P99AtMost(P99_TARGET_US),
        ),
        scenario(
            format!("{realtime}, no updates"),
            1,
            o.realtime_steps,
            o.rate,
            false,
            Target::P99AtMost(P99_TARGET_US),
        ),
        scenario(
            "lockstep, no updates".into(),
            1,
            o.lockstep_steps,
            0.0,
            false,
            Target::NoDrops,
        ),
        scenario(
            "lockstep, 1 update/step".into(),
            1,
            o.training_steps,
            0.0,
            true,
            Target::NoDrops,
        ),
        scenario(
            format!("{} sims lockstep, no updates", o.sims),
            o.sims,
            o.steps_per_sim,
            0.0,
            false,
            Target::NoDrops,
        ),
    ]
}

impl Scenario {
    /// All sims' steps: the learner's limit.
    fn total_steps(&self) -> u64 {
        self.steps * u64::from(self.sims)
    }

    /// Generous: twice the period in real time; in lockstep 500 steps/s, or 50 with training;
    /// on links losing `loss`% of their packets, 30 ms a step more for each percent (a lost
    /// sample can wait for a heartbeat).
    fn deadline(&self, loss: u32) -> Instant {
        let per_step = if self.rate > 0.0 {
            2.0 / self.rate
        } else if self.training {
            0.02
        } else {
            0.002
        } + 0.03 * f64::from(loss);
        Instant::now() + STARTUP + Duration::from_secs_f64(per_step * self.total_steps() as f64)
    }

    fn learner_args(&self, task: &str, run: &Path) -> Vec<String> {
        let pacing = if self.rate > 0.0 {
            "realtime"
        } else {
            "lockstep"
        };
        let steps = self.total_steps().to_string();
        let mut args = [
            "learner", "--task", task, "--pacing", pacing, "--steps", &steps, "--json",
        ]
        .map(String::from)
        .to_vec();
        args.extend(["--out".into(), run.display().to_string()]);
        // One training thread, so that acting, the sims and DDS keep a core on a 2-core machine.
        let updates: &[&str] = if self.training {
            &["warmup_steps:=1000", "learning_starts:=1000"]
        } else {
            &["updates_per_step:=0"]
        };
        let record = format!("record:={}", self.record);
        args.push("--ros-args".into());
        for param in ["train_threads:=1", &record].iter().chain(updates) {
            args.extend(["-p".to_string(), param.to_string()]);
        }
        args
    }

    fn sim_args(&self, task: &str, env_id: u32) -> Vec<String> {
        let (env_id, steps, rate) = (
            env_id.to_string(),
            self.steps.to_string(),
            self.rate.to_string(),
        );
        [
            "sim", "--task", task, "--env-id", &env_id, "--seed", &env_id, "--steps", &steps,
            "--rate", &rate, "--json",
        ]
        .map(String::from)
        .to_vec()
    }
}

impl Target {
    fn describe(self) -> String {
        match self {
            Target::P99AtMost(us) => format!("p99 <= {} ms", us / 1000.0),
            Target::NoDrops => "no drops".into(),
        }
    }

    /// No drops means every step the sims took reached the learner as a transition: a sample
    /// lost for good (the learner fell short of its limit) is no drop it can count, but a miss.
    fn met(self, row: &Row) -> bool {
        match self {
            Target::P99AtMost(us) => row.latency.count > 0 && row.latency.p99_us <= us,
            Target::NoDrops => row.drops.total() == 0 && row.transitions == row.steps,
        }
    }
}

/// One sim at `rate` against a learner training on it (as the first real-time scenario), in
/// `domain`, recording or not; the learner's run folder is `run`.
pub(super) fn realtime_run(
    task: &str,
    rate: f64,
    steps: u64,
    record: bool,
    domain: u16,
    run: &Path,
) -> Result<Row> {
    let name = format!(
        "real time {rate} Hz, training, {}recording",
        if record { "" } else { "no " }
    );
    let scenario = Scenario {
        name,
        sims: 1,
        steps,
        rate,
        training: true,
        record,
        target: Target::P99AtMost(P99_TARGET_US),
    };
    measure(&scenario, task, domain, run, Placement::default())
}

/// Runs one scenario in `domain`: the learner (its run folder `run`), then the sims, until all
/// have stopped.
fn measure(
    scenario: &Scenario,
    task: &str,
    domain: u16,
    run: &Path,
    placement: Placement,
) -> Result<Row> {
    let _intruder = placement
        .intruder
        .map(|keystore| Intruder::start(domain, task, placement, keystore))
        .transpose()?;
    let learner_args = scenario.learner_args(task, run);
    let mut learner = Process::spawn(
        "dac learner",
        node_command(domain, &learner_args, placement, (0, "/dac/learner"))?,
    )?;
    let spawned = Instant::now();
    let sims = (0..scenario.sims)
        .map(|id| {
            let host = 1 + id as usize % SIM_HOSTS;
            let args = scenario.sim_args(task, id);
            Process::spawn(
                &format!("dac sim {id}"),
                node_command(domain, &args, placement, (host, "/dac/sim"))?,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let sims = wait_for_sims(sims, &mut learner, scenario.deadline(placement.loss))?;
    let (learner, learner_stopped) = finish_learner(&mut learner)?;
    let learner: LearnerSummary = summary(&learner, "dac learner")?;
    let summaries = sims
        .iter()
        .map(|sim| summary::<SimSummary>(sim, "dac sim"))
        .collect::<Result<Vec<_>>>()?;
    let sum = |field: fn(&SimSummary) -> u64| summaries.iter().map(field).sum::<u64>();
    let steps = sum(|s| s.steps);
    let latency = worst(summaries.iter().map(|s| &s.latency));
    let mut row = Row {
        scenario: placement.describe(&scenario.name),
        sims: scenario.sims,
        steps,
        steps_per_s: stepping_seconds(&sims).map(|seconds| steps as f64 / seconds),
        discovery_s: discovery_seconds(&sims, spawned),
        latency,
        episodes: sum(|s| s.episodes),
        overruns: sum(|s| s.overruns),
        held_actions: sum(|s| s.held_actions),
        timeouts: sum(|s| s.timeouts),
        republished: sum(|s| s.republished),
        ignored_actions: sum(|s| s.ignored_actions),
        transitions: learner.transitions,
        updates: learner.updates,
        drops: learner.drops,
        learner_stopped,
        target: scenario.target.describe(),
        met: false,
    };
    row.met = scenario.target.met(&row);
    Ok(row)
}

/// `dac ARGS` in `domain`: on loopback whatever this shell's ROS_AUTOMATIC_DISCOVERY_RANGE says
/// (ddsperf is held to loopback too), or on virtual host `host`, discovering by multicast; with
/// `enclave` when secured, and never secured otherwise whatever this shell's ROS_SECURITY_*.
pub(super) fn node_command(
    domain: u16,
    args: &[String],
    placement: Placement,
    (host, enclave): (usize, &str),
) -> Result<Command> {
    let exe = std::env::current_exe().context("cannot find this executable")?;
    let (mut command, range) = match placement.hosts {
        None => (Command::new(exe), "LOCALHOST"),
        Some(hosts) => (hosts.command(host, exe), "SUBNET"),
    };
    command
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", range)
        .env_remove("ROS_STATIC_PEERS");
    match placement.keystore {
        Some(keystore) => command
            .env("ROS_SECURITY_ENABLE", "true")
            .env("ROS_SECURITY_STRATEGY", "Enforce")
            .env("ROS_SECURITY_KEYSTORE", keystore)
            .env("ROS_SECURITY_ENCLAVE_OVERRIDE", enclave),
        None => command.env_remove("ROS_SECURITY_ENABLE"),
    };
    Ok(command)
}

/// Waits for every sim to exit by `deadline`; gives up at once if the learner fails first,
/// rather than leave the sims waiting for it until the deadline.
fn wait_for_sims(
    mut sims: Vec<Process>,
    learner: &mut Process,
    deadline: Instant,
) -> Result<Vec<Exited>> {
    while Instant::now() < deadline {
        let mut running = 0;
        for sim in &mut sims {
            running += usize::from(sim.exit_status()?.is_none());
        }
        if running == 0 {
            break;
        }
        if learner
            .exit_status()?
            .is_some_and(|status| !status.success())
        {
            learner.wait(Instant::now())?; // fails, with the learner's last words
        }
        std::thread::sleep(POLL);
    }
    sims.iter_mut().map(|sim| sim.wait(deadline)).collect()
}

/// The learner's output, and whether it had to be asked to stop (see LEARNER_GRACE).
fn finish_learner(learner: &mut Process) -> Result<(Exited, bool)> {
    let grace = Instant::now() + LEARNER_GRACE;
    while learner.exit_status()?.is_none() && Instant::now() < grace {
        std::thread::sleep(POLL);
    }
    let asked = learner.exit_status()?.is_none();
    if asked {
        learner.terminate();
    }
    Ok((learner.wait(Instant::now() + LEARNER_STOP)?, asked))
}

/// The one JSON line a node prints on stdout when it stops.
pub(super) fn summary<T: DeserializeOwned>(exited: &Exited, label: &str) -> Result<T> {
    let line = exited
        .stdout
        .text
        .lines()
        .rfind(|l| !l.trim().is_empty())
        .unwrap_or_default();
    serde_json::from_str(line).with_context(|| format!("{label} printed no summary: '{line}'"))
}

/// Seconds from the first sim's first step to the last sim's exit.
fn stepping_seconds(sims: &[Exited]) -> Option<f64> {
    let start = sims
        .iter()
        .map(|s| s.stderr.marked_at)
        .collect::<Option<Vec<_>>>()?
        .into_iter()
        .min()?;
    let end = sims.iter().map(|s| s.stdout.closed_at).max()?;
    Some((end - start).as_secs_f64())
}

/// Seconds from `spawned` to the last sim's first step.
fn discovery_seconds(sims: &[Exited], spawned: Instant) -> Option<f64> {
    let marks = sims.iter().map(|s| s.stderr.marked_at);
    let last = marks.collect::<Option<Vec<_>>>()?.into_iter().max()?;
    Some((last - spawned).as_secs_f64())
}

/// How long each intruding participant lives before the next takes its place.
const INTRUDER_LIFE: Duration = Duration::from_secs(1);

/// A `dac sim` with a keystore of another CA, in the nodes' domain and network, started anew
/// every INTRUDER_LIFE (a new participant, new handshakes that fail) until dropped.
struct Intruder {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Intruder {
    fn start(domain: u16, task: &str, placement: Placement, keystore: &Path) -> Result<Self> {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let placement = Placement {
            keystore: Some(keystore),
            intruder: None,
            ..placement
        };
        let args: Vec<String> = ["sim", "--task", task, "--env-id", "999", "--json"]
            .map(String::from)
            .to_vec();
        let command = node_command(domain, &args, placement, (1, "/dac/sim"))?;
        let thread = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    // A new participant each time; dropping the process kills it.
                    let _intruder = Process::spawn("intruder", copy_of(&command));
                    std::thread::sleep(INTRUDER_LIFE);
                }
            })
        };
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for Intruder {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A command like `command`: its program, arguments, environment and folder.
fn copy_of(command: &Command) -> Command {
    let mut copy = Command::new(command.get_program());
    copy.args(command.get_args());
    for (key, value) in command.get_envs() {
        match value {
            Some(value) => copy.env(key, value),
            None => copy.env_remove(key),
        };
    }
    if let Some(dir) = command.get_current_dir() {
        copy.current_dir(dir);
    }
    copy
}

/// The worst of several sims' figures (percentiles of different runs do not combine).
pub(super) fn worst<'a>(latencies: impl Iterator<Item = &'a Latency>) -> Latency {
    latencies.fold(Latency::default(), |w, l| Latency {
        count: w.count + l.count,
        p50_us: w.p50_us.max(l.p50_us),
        p99_us: w.p99_us.max(l.p99_us),
        p999_us: w.p999_us.max(l.p999_us),
        max_us: w.max_us.max(l.max_us),
    })
}

/// The reference: `ddsperf ping` at the sim's rate against `ddsperf pong` in another process,
/// on loopback in a domain of its own. Err says why there is none.
fn ddsperf(options: &Options, domain: u16) -> Result<DdsperfFigures, String> {
    let command = |args: &[String]| {
        let mut command = Command::new("ddsperf");
        command
            .args(["-i".to_string(), domain.to_string()])
            .args(args)
            .env("CYCLONEDDS_URI", CYCLONE_LOOPBACK);
        command
    };
    let seconds = options.ddsperf_seconds.max(1);
    let pong = Process::spawn(
        "ddsperf pong",
        command(&["-D".into(), (seconds + 15).to_string(), "pong".into()]),
    );
    let _pong = match pong {
        Err(e)
            if e.root_cause()
                .downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::NotFound) =>
        {
            return Err(
                "ddsperf not found: install cyclonedds-tools (Debian/Ubuntu) for the reference"
                    .into(),
            );
        }
        other => other.map_err(|e| format!("{e:#}"))?,
    };
    // Pinging starts once the pong is matched (within 10 s), so discovery stays out of it.
    let args = [
        "-D".into(),
        seconds.to_string(),
        "-Qminmatch:1".into(),
        "-Qinitwait:10".into(),
        "ping".into(),
        format!("{}Hz", options.rate),
    ];
    let ping = Process::spawn("ddsperf ping", command(&args))
        .and_then(|mut p| p.wait(Instant::now() + Duration::from_secs(seconds + 20)))
        .map_err(|e| format!("{e:#}"))?;
    let output = format!("{}{}", ping.stdout.text, ping.stderr.text);
    parse_ddsperf_ping(&output).ok_or_else(|| {
        format!(
            "cannot parse ddsperf's output (no '50% ... 99% ... max ... cnt' lines): {}",
            tail(&output)
        )
    })
}

/// ddsperf ping's figures from its output: one line per second such as
/// `[15063] 2.000  vm:15035 size 12 mean 41.1us min 7.8us 50% 33.5us 90% 73.4us 99% 106.4us max 2735.0us cnt 976`;
/// other lines are skipped. None when no such line is there.
pub fn parse_ddsperf_ping(output: &str) -> Option<DdsperfFigures> {
    let windows: Vec<[f64; 4]> = output.lines().filter_map(parse_window).collect();
    let column = |i: usize| windows.iter().map(|w| w[i]).collect::<Vec<f64>>();
    let (mut p50, mut p99, max, count) = (column(0), column(1), column(2), column(3));
    Some(DdsperfFigures {
        windows: windows.len(),
        samples: count.iter().sum::<f64>() as u64,
        p50_us: median(&mut p50)?,
        p99_us: median(&mut p99)?,
        worst_p99_us: p99.iter().copied().fold(f64::MIN, f64::max),
        max_us: max.iter().copied().fold(f64::MIN, f64::max),
    })
}

/// [50%, 99%, max, cnt] of one window line, in microseconds.
fn parse_window(line: &str) -> Option<[f64; 4]> {
    let tokens: Vec<&str> = line.split_whitespace().collect();
    let after = |key: &str| {
        tokens
            .iter()
            .position(|t| *t == key)
            .and_then(|i| tokens.get(i + 1))
    };
    let us = |key: &str| after(key)?.strip_suffix("us")?.parse::<f64>().ok();
    Some([
        us("50%")?,
        us("99%")?,
        us("max")?,
        after("cnt")?.parse().ok()?,
    ])
}

/// A child process whose stdout and stderr are read on threads of their own (so that neither
/// pipe fills and blocks it). Dropping it kills and reaps the process: no child outlives the
/// bench, whatever error cut a scenario short.
pub(super) struct Process {
    label: String,
    child: std::process::Child,
    stdout: Option<JoinHandle<Captured>>,
    stderr: Option<JoinHandle<Captured>>,
    /// Each line of stdout as it comes, until taken by [`Process::stdout_lines`].
    lines: Option<Receiver<String>>,
}

/// What one pipe of a process carried.
struct Captured {
    text: String,
    /// When the first line holding STEPPING_MARK came.
    marked_at: Option<Instant>,
    /// When the pipe closed: the process had exited.
    closed_at: Instant,
}

/// Both pipes of a process that exited successfully.
pub(super) struct Exited {
    stdout: Captured,
    stderr: Captured,
}

impl Process {
    pub(super) fn spawn(label: &str, mut command: Command) -> Result<Self> {
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start {label}"))?;
        let (forward, lines) = mpsc::channel();
        let stdout = child
            .stdout
            .take()
            .map(|pipe| read_pipe(pipe, Some(forward)));
        let stderr = child.stderr.take().map(|pipe| read_pipe(pipe, None));
        Ok(Self {
            label: label.to_string(),
            child,
            stdout,
            stderr,
            lines: Some(lines),
        })
    }

    pub(super) fn id(&self) -> u32 {
        self.child.id()
    }

    /// Its stdout line by line, as the lines come (all of them are in [`Exited`] too); taken
    /// once (a second call gets none).
    pub(super) fn stdout_lines(&mut self) -> Receiver<String> {
        self.lines.take().unwrap_or_else(|| mpsc::channel().1)
    }

    /// None while it runs.
    pub(super) fn exit_status(&mut self) -> Result<Option<ExitStatus>> {
        self.child
            .try_wait()
            .with_context(|| format!("cannot watch {}", self.label))
    }

    /// Asks it to stop: the nodes finish, checkpoint and print their summary on SIGTERM.
    pub(super) fn terminate(&self) {
        // SAFETY: kill(2) on our own child's pid, which is not reaped yet (so not reused).
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
    }

    /// Its output once it has exited, by `deadline`; an error (with the end of its stderr) if
    /// it failed or was still running, in which case it is killed.
    pub(super) fn wait(&mut self, deadline: Instant) -> Result<Exited> {
        let status = loop {
            match self.exit_status()? {
                Some(status) => break Some(status),
                None if Instant::now() >= deadline => break None,
                None => std::thread::sleep(POLL),
            }
        };
        if status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        let join = |handle: Option<JoinHandle<Captured>>| {
            handle
                .and_then(|h| h.join().ok())
                .unwrap_or_else(|| Captured {
                    text: String::new(),
                    marked_at: None,
                    closed_at: Instant::now(),
                })
        };
        let exited = Exited {
            stdout: join(self.stdout.take()),
            stderr: join(self.stderr.take()),
        };
        match status {
            None => bail!(
                "{} did not finish in time (killed): {}",
                self.label,
                tail(&exited.stderr.text)
            ),
            Some(status) if !status.success() => bail!(
                "{} failed ({status}): {}",
                self.label,
                tail(&exited.stderr.text)
            ),
            Some(_) => Ok(exited),
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Reads a pipe to its end on a thread of its own, noting when the stepping mark came, and
/// passing each line on to `forward` if there is one (and it still listens).
fn read_pipe(
    pipe: impl Read + Send + 'static,
    forward: Option<Sender<String>>,
) -> JoinHandle<Captured> {
    std::thread::spawn(move || {
        let (mut text, mut marked_at) = (String::new(), None);
        for line in BufReader::new(pipe).lines().map_while(std::io::Result::ok) {
            if marked_at.is_none() && line.contains(STEPPING_MARK) {
                marked_at = Some(Instant::now());
            }
            if let Some(forward) = &forward {
                let _ = forward.send(line.clone());
            }
            text += &line;
            text.push('\n');
        }
        Captured {
            text,
            marked_at,
            closed_at: Instant::now(),
        }
    })
}

/// The last lines of a process's output, for error messages.
fn tail(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(5)..].join(" | ")
}

/// The human-readable table: our rows, then ddsperf's in the same latency columns.
pub fn table(report: &Report) -> String {
    let mut out = format!(
        "dac bench loop: {}, {} cores; latency (us): observation published -> action received, at the sim\n",
        report.task, report.cores
    );
    out += "steps/s: first step to the sims' exit (which includes a node's ~0.3 s linger on close); disc_s: sims started to the last one's first step\n";
    out += &format!(
        "{:<52} {:>7} {:>8} {:>6} {:>6} {:>6} {:>6} {:>7} {:>8} {:>8} {:>5} {:>6} {:>8} {:>7} {:>5}  {:<12} {}\n",
        "scenario",
        "steps",
        "steps/s",
        "disc_s",
        "p50",
        "p99",
        "p99.9",
        "max",
        "episodes",
        "overruns",
        "held",
        "resent",
        "timeouts",
        "updates",
        "drops",
        "target",
        "met"
    );
    for r in &report.scenarios {
        let rate = r.steps_per_s.map_or("-".into(), |v| format!("{v:.0}"));
        let discovery = r.discovery_s.map_or("-".into(), |v| format!("{v:.1}"));
        let l = &r.latency;
        out += &format!(
            "{:<52} {:>7} {:>8} {:>6} {:>6.0} {:>6.0} {:>6.0} {:>7.0} {:>8} {:>8} {:>5} {:>6} {:>8} {:>7} {:>5}  {:<12} {}\n",
            r.scenario,
            r.steps,
            rate,
            discovery,
            l.p50_us,
            l.p99_us,
            l.p999_us,
            l.max_us,
            r.episodes,
            r.overruns,
            r.held_actions,
            r.republished,
            r.timeouts,
            r.updates,
            r.drops.total(),
            r.target,
            if r.met { "yes" } else { "NO" },
        );
    }
    match (&report.ddsperf, &report.ddsperf_note) {
        (Some(d), _) => {
            out += &format!(
                "{:<52} {:>7} {:>8} {:>6} {:>6.0} {:>6.0} {:>6} {:>7.0}  (reference)\n",
                "ddsperf ping/pong round trip",
                d.samples,
                "-",
                "-",
                d.p50_us,
                d.p99_us,
                "-",
                d.max_us
            );
            out += &format!(
                "ddsperf: medians over {} one-second windows; worst window p99 {:.0} us\n",
                d.windows, d.worst_p99_us
            );
        }
        (None, Some(note)) => out += &format!("ddsperf: none ({note})\n"),
        (None, None) => {}
    }
    match (&report.rustdds_floor, &report.rustdds_floor_note) {
        (Some(f), _) => {
            out += &format!(
                "{:<52} {:>7} {:>8} {:>6} {:>6.0} {:>6.0} {:>6.0} {:>7.0}  (floor)\n",
                "RustDDS ping/pong round trip",
                f.count,
                "-",
                "-",
                f.p50_us,
                f.p99_us,
                f.p999_us,
                f.max_us
            );
        }
        (None, Some(note)) => out += &format!("RustDDS floor: none ({note})\n"),
        (None, None) => {}
    }
    for r in report
        .scenarios
        .iter()
        .filter(|r| r.scenario.starts_with("real time"))
    {
        let ratio = |reference: Option<f64>, goal: f64| {
            reference.map_or("-".to_string(), |p50| {
                format!("{:.2}x (goal <= {goal}x)", r.latency.p50_us / p50)
            })
        };
        out += &format!(
            "{}: p50 {} the RustDDS floor's, {} ddsperf's\n",
            r.scenario,
            ratio(report.rustdds_floor.as_ref().map(|f| f.p50_us), 1.5),
            ratio(report.ddsperf.as_ref().map(|d| d.p50_us), 3.0),
        );
    }
    for r in report.scenarios.iter().filter(|r| r.learner_stopped) {
        out += &format!(
            "{}: the learner stopped short of its step limit ({} transitions) and was asked to stop\n",
            r.scenario, r.transitions
        );
    }
    for r in report.scenarios.iter().filter(|r| r.drops.total() > 0) {
        out += &format!("{}: drops {:?}\n", r.scenario, r.drops);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Captured from `ddsperf -i 168 -D 4 ping 1000Hz` (cyclonedds-tools 0.10.2) against a pong.
    const PING: &str = "\
[15063] participant vm:15063: new (self)
[15063] participant vm:15035: new
[15063] 1.015  vm:15035 size 12 mean 41.103us min 7.811us 50% 33.530us 90% 73.427us 99% 106.395us max 2735.012us cnt 976
[15063] 1.015  rss:7.4MB vcsw:1963 ivcsw:401 ddsperf:0%+7% recvUC:1%+0%
[15063] 2.076  vm:15035 size 12 mean 88.097us min 13.102us 50% 56.837us 90% 91.482us 99% 247.330us max 8598.334us cnt 852
[15063] 2.076  rss:7.4MB vcsw:1612 ivcsw:364 ddsperf:5%+14% recvUC:2%+1%
[15063] 3.000  vm:15035 size 12 mean 114.569us min 8.195us 50% 55.220us 90% 91.896us 99% 2402.514us max 4870.349us cnt 876
[15063] 3.000  rss:7.4MB vcsw:1885 ivcsw:404 ddsperf:3%+8% recvUC:3%+0%
[15063] ping timed out (total 30 times) ... sending new ping
[15063] 4.000  vm:15035 size 12 mean 46.351us min 7.422us 50% 30.094us 90% 79.500us 99% 154.412us max 2546.027us cnt 943
[15063] 4.000  rss:7.4MB vcsw:1895 ivcsw:320 ddsperf:1%+6% recvUC:2%+0%
";

    #[test]
    fn ddsperf_windows_combine_into_medians_and_maxima() {
        let figures = parse_ddsperf_ping(PING).unwrap();
        assert_eq!(
            figures,
            DdsperfFigures {
                windows: 4,
                samples: 976 + 852 + 876 + 943,
                p50_us: (33.530 + 55.220) / 2.0,
                p99_us: (154.412 + 247.330) / 2.0,
                worst_p99_us: 2402.514,
                max_us: 8598.334,
            }
        );
    }

    #[test]
    fn output_without_window_lines_is_not_understood() {
        assert_eq!(
            parse_ddsperf_ping("[1] participant vm:1: new (self)\n[1] 1.000  rss:7.2MB vcsw:606\n"),
            None
        );
        assert_eq!(
            parse_ddsperf_ping(
                "[1] 1.0 vm:2 size 12 mean 4.1ms min 1ms 50% 3ms 90% 4ms 99% 5ms max 6ms cnt 9\n"
            ),
            None
        );
    }
}
