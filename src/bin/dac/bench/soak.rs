//! `dac bench soak`: hours of the product's heaviest steady load, to show what the other benches
//! cannot: whether memory, drops and latency stay where they start. Several sims step in real
//! time into one learner that trains and records, each node its own process as it ships, over
//! loopback DDS. Every minute the bench samples each process's resident memory, the learner's
//! LearnerStats (heard on its `stats` topic, as any ROS tool would) and the sims' reports of
//! that minute (`dac sim --report-every`: steps, overruns, timeouts, answer latency). At the
//! end it stops the sims, then the learner, and checks the bag: rebuilt, it must hold every
//! transition the learner stored, in order, and its last ones must equal the replay buffer the
//! final checkpoint holds. It asserts no time; what it finds is printed.

use super::pauses::{PAUSE, PauseProbe, Pauses};
use super::ros_loop::{Exited, Placement, Process, node_command, summary, worst};
use anyhow::{Context, Result, ensure};
use dac::protocol::join::DropCounts;
use dac::protocol::msgs::LearnerStats;
use dac::replay::ReplayBuffer;
use dac::ros::args::RosArgs;
use dac::ros::latency::Latency;
use dac::ros::node::{Discovery, RosNode, reliable};
use dac::ros::security::Security;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

/// Allowed for each node's stop (the learner's includes its final checkpoint).
const STOP: Duration = Duration::from_secs(120);
/// How long after the bench's minute a sim's report of it may come.
const REPORT_GRACE: Duration = Duration::from_secs(10);
/// The learner's replay buffer (given to it, so that the bench reads its checkpoint alike).
const REPLAY_CAPACITY: usize = 1_000_000;

#[derive(Debug, Clone)]
pub struct Options {
    pub task: String,
    pub sims: u32,
    pub rate: f64,
    pub minutes: u64,
    pub domain: u16,
    /// The learner's run folder (kept); None: a scratch folder, removed at the end.
    pub out: Option<PathBuf>,
    /// Whether the learner trains (one update per step, as fast as one thread goes) or only
    /// acts and records.
    pub training: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub task: String,
    pub sims: u32,
    pub rate: f64,
    pub training: bool,
    pub cores: usize,
    pub minutes: Vec<Minute>,
    /// The warm-up: minutes until the learner's replay buffer was full (its pages are touched
    /// as it fills). After it, the learner's resident memory: (largest - smallest) / smallest.
    pub warm_up_minutes: Option<usize>,
    pub learner_rss_growth: Option<f64>,
    pub end: End,
}

/// One minute's sample.
#[derive(Debug, Clone, Serialize)]
pub struct Minute {
    pub minute: usize,
    pub learner_rss_kib: u64,
    /// All sims together.
    pub sims_rss_kib: u64,
    /// The learner's counters at the minute's end (its latest LearnerStats).
    pub env_steps: u64,
    pub updates: u64,
    pub join_drops: u64,
    pub recording_dropped: u64,
    pub training_dropped: u64,
    /// The sims' reports of the minute, summed (latency: the worst sim's of each figure).
    pub sim_steps: u64,
    pub overruns: u64,
    pub timeouts: u64,
    pub latency: Latency,
    /// The machine's own stalls in the minute (`pauses`), which every node shares.
    pub pauses: Pauses,
}

/// What the run left.
#[derive(Debug, Clone, Serialize)]
pub struct End {
    pub sim_steps: u64,
    pub transitions: u64,
    pub updates: u64,
    pub drops: DropCounts,
    pub recording_dropped: u64,
    pub training_dropped: u64,
    pub checkpoints_failed: u64,
    /// Transitions the bag rebuilt into, whether their run indices are 0, 1, 2, ... (none
    /// missing), and whether its last ones equal the final checkpoint's replay buffer.
    pub bag_transitions: u64,
    pub bag_in_order: bool,
    pub bag_equals_replay: bool,
    pub replay_len: u64,
}

/// The parts of `dac learner --json` the bench reads.
#[derive(Deserialize)]
struct LearnerSummary {
    transitions: u64,
    updates: u64,
    drops: DropCounts,
    recording_dropped: u64,
    training_dropped: u64,
    checkpoints_failed: u64,
    bag: Option<PathBuf>,
}

/// The parts of a sim's report line (`{"window": ...}`) the bench reads.
#[derive(Deserialize)]
struct Window {
    steps: u64,
    overruns: u64,
    timeouts: u64,
    latency: Latency,
}

/// Runs the soak; `each_minute` sees every minute's sample as it is taken.
pub fn run(options: &Options, mut each_minute: impl FnMut(&Minute)) -> Result<Report> {
    ensure!(options.sims > 0, "soak needs at least one sim");
    let scratch = std::env::temp_dir().join(format!("dac-bench-soak-{}", std::process::id()));
    let run = options.out.clone().unwrap_or_else(|| scratch.clone());
    let domain = options.domain.to_string();
    let learner = learner_command(options, &run)?;
    let mut learner = Process::spawn("dac learner", learner)?;
    let mut sims = (0..options.sims)
        .map(|id| {
            let command = node_command(
                options.domain,
                &sim_args(options, id),
                Placement::default(),
                (0, ""),
            )?;
            Process::spawn(&format!("dac sim {id}"), command)
        })
        .collect::<Result<Vec<_>>>()?;
    let reports: Vec<Receiver<String>> = sims.iter_mut().map(Process::stdout_lines).collect();
    let watcher = Watcher::open(options.domain)
        .with_context(|| format!("cannot listen to the learner's stats in domain {domain}"))?;

    // The first minute includes start-up and discovery.
    let mut minutes = Vec::new();
    let mut probe = PauseProbe::start();
    let start = Instant::now();
    for minute in 1..=options.minutes as usize {
        let due = start + Duration::from_secs(60 * minute as u64);
        while Instant::now() < due {
            ensure!(
                learner.exit_status()?.is_none(),
                "the learner stopped at minute {minute}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
        let stats = watcher.latest();
        let windows: Vec<Window> = reports.iter().filter_map(next_window).collect();
        minutes.push(Minute {
            minute,
            learner_rss_kib: rss_kib(learner.id()),
            sims_rss_kib: sims.iter().map(|s| rss_kib(s.id())).sum(),
            env_steps: stats.as_ref().map_or(0, |s| s.env_steps),
            updates: stats.as_ref().map_or(0, |s| s.updates),
            join_drops: stats.as_ref().map_or(0, join_drops),
            recording_dropped: stats.as_ref().map_or(0, |s| s.recording_dropped),
            training_dropped: stats.as_ref().map_or(0, |s| s.training_dropped),
            sim_steps: windows.iter().map(|w| w.steps).sum(),
            overruns: windows.iter().map(|w| w.overruns).sum(),
            timeouts: windows.iter().map(|w| w.timeouts).sum(),
            latency: worst(windows.iter().map(|w| &w.latency)),
            pauses: probe.take(),
        });
        each_minute(minutes.last().expect("just pushed"));
    }
    // The sims first, so that the learner has every step they took before it stops.
    for sim in &sims {
        sim.terminate();
    }
    let deadline = Instant::now() + STOP;
    let sims: Vec<Exited> = sims
        .iter_mut()
        .map(|s| s.wait(deadline))
        .collect::<Result<_>>()?;
    learner.terminate();
    let learner: LearnerSummary = summary(&learner.wait(Instant::now() + STOP)?, "dac learner")?;
    let sim_steps = sims
        .iter()
        .map(|s| {
            Ok(summary::<serde_json::Value>(s, "dac sim")?["steps"]
                .as_u64()
                .unwrap_or(0))
        })
        .sum::<Result<u64>>()?;
    let end = check_bag(&learner, sim_steps, &run);
    if options.out.is_none() {
        let _ = std::fs::remove_dir_all(&scratch);
    }
    let end = end?;
    let warm = warm_up(&minutes);
    Ok(Report {
        task: options.task.clone(),
        sims: options.sims,
        rate: options.rate,
        training: options.training,
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        warm_up_minutes: warm,
        learner_rss_growth: warm.and_then(|warm| growth(&minutes[warm..])),
        minutes,
        end,
    })
}

/// The learner in real time, training (one thread, so that acting and the sims keep a core)
/// and recording, run until asked to stop.
fn learner_command(options: &Options, run: &Path) -> Result<std::process::Command> {
    let mut args = [
        "learner",
        "--task",
        &options.task,
        "--pacing",
        "realtime",
        "--json",
        "--out",
    ]
    .map(String::from)
    .to_vec();
    args.push(run.display().to_string());
    args.push("--ros-args".into());
    let capacity = format!("replay_capacity:={REPLAY_CAPACITY}");
    let updates = if options.training {
        "updates_per_step:=1"
    } else {
        "updates_per_step:=0"
    };
    for param in ["train_threads:=1", "record:=true", &capacity, updates] {
        args.extend(["-p".to_string(), param.to_string()]);
    }
    node_command(options.domain, &args, Placement::default(), (0, ""))
}

fn sim_args(options: &Options, env_id: u32) -> Vec<String> {
    let (id, rate) = (env_id.to_string(), options.rate.to_string());
    [
        "sim",
        "--task",
        &options.task,
        "--env-id",
        &id,
        "--seed",
        &id,
        "--rate",
        &rate,
        "--report-every",
        "60",
        "--json",
    ]
    .map(String::from)
    .to_vec()
}

/// The bag against what the learner stored and what its final checkpoint holds.
fn check_bag(learner: &LearnerSummary, sim_steps: u64, run: &Path) -> Result<End> {
    let bag = learner.bag.clone().context("the learner recorded no bag")?;
    let rebuilt = dac::record::rebuild(&[bag], false)?;
    let bag_in_order = rebuilt
        .run_indices
        .as_ref()
        .is_some_and(|indices| indices.iter().copied().eq(0..indices.len() as u64));
    let checkpoint = run.join("checkpoint").join("replay.safetensors");
    let replay = ReplayBuffer::load(&checkpoint, REPLAY_CAPACITY)
        .with_context(|| format!("cannot read {}", checkpoint.display()))?;
    let tail = rebuilt.transitions.len().saturating_sub(replay.len());
    let bag_equals_replay = rebuilt.transitions.len() >= replay.len()
        && rebuilt.transitions[tail..]
            .iter()
            .enumerate()
            .all(|(i, t)| replay.get(i).as_ref() == Some(t));
    Ok(End {
        sim_steps,
        transitions: learner.transitions,
        updates: learner.updates,
        drops: learner.drops.clone(),
        recording_dropped: learner.recording_dropped,
        training_dropped: learner.training_dropped,
        checkpoints_failed: learner.checkpoints_failed,
        bag_transitions: rebuilt.transitions.len() as u64,
        bag_in_order,
        bag_equals_replay,
        replay_len: replay.len() as u64,
    })
}

/// The learner's stats as a ROS tool hears them: a node of its own in the soak's domain.
struct Watcher {
    _node: RosNode,
    stats: ros2_client::Subscription<LearnerStats>,
}

impl Watcher {
    fn open(domain: u16) -> Result<Self> {
        let discovery = Discovery::localhost(domain);
        let mut node = RosNode::open_with(
            &discovery,
            &Security::Off,
            "soak_watcher",
            RosArgs::default(),
            &[],
        )?;
        let stats = node.subscription("stats", "dac_msgs/LearnerStats", reliable(100))?;
        Ok(Self { _node: node, stats })
    }

    /// The newest stats heard (None before the first).
    fn latest(&self) -> Option<LearnerStats> {
        let mut latest = None;
        while let Ok(Some((stats, _))) = self.stats.take() {
            latest = Some(stats);
        }
        latest
    }
}

fn join_drops(s: &LearnerStats) -> u64 {
    s.dropped_lost
        + s.dropped_late
        + s.dropped_duplicate
        + s.dropped_stale
        + s.dropped_wrong_size
        + s.dropped_not_finite
        + s.dropped_malformed
}

/// A sim's next report: its minutes start with its process, a moment after the bench's, and
/// a sim reports at its first step past the minute (None: none came within REPORT_GRACE).
fn next_window(lines: &Receiver<String>) -> Option<Window> {
    #[derive(Deserialize)]
    struct Line {
        window: Window,
    }
    let deadline = Instant::now() + REPORT_GRACE;
    while let Ok(line) = lines.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
        if let Ok(line) = serde_json::from_str::<Line>(&line) {
            return Some(line.window);
        }
    }
    None
}

/// VmRSS of a process, in KiB (0 once it is gone).
fn rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|status| {
            let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
            line.split_whitespace().nth(1)?.parse().ok()
        })
        .unwrap_or(0)
}

/// The minutes before the first one that ended with the replay buffer full.
fn warm_up(minutes: &[Minute]) -> Option<usize> {
    minutes
        .iter()
        .position(|m| m.env_steps >= REPLAY_CAPACITY as u64)
        .map(|full| full + 1)
}

/// (largest - smallest) / smallest of the learner's memory over `minutes`.
fn growth(minutes: &[Minute]) -> Option<f64> {
    let rss = || minutes.iter().map(|m| m.learner_rss_kib);
    let (min, max) = (rss().min()?, rss().max()?);
    (min > 0).then(|| (max - min) as f64 / min as f64)
}

/// The columns of [`minute_row`].
pub fn header() -> String {
    let mut out = format!(
        "per minute: resident memory (KiB), the learner's counters, the sims' minute (latency in us: observation published -> action received, worst sim), the machine's pauses (a 1 ms sleep woken {} ms or more late: count, longest ms) and steal time (ms)\n",
        PAUSE.as_millis()
    );
    out += &format!(
        "{:>6} {:>11} {:>10} {:>10} {:>9} {:>10} {:>8} {:>8} {:>8} {:>9} {:>8} {:>6} {:>7} {:>7} {:>8} {:>6} {:>7} {:>6}\n",
        "minute",
        "learner_rss",
        "sims_rss",
        "env_steps",
        "updates",
        "join_drop",
        "rec_drop",
        "trn_drop",
        "steps",
        "overruns",
        "timeout",
        "p50",
        "p99",
        "p99.9",
        "max",
        "pauses",
        "longest",
        "steal"
    );
    out
}

pub fn minute_row(m: &Minute) -> String {
    let l = &m.latency;
    format!(
        "{:>6} {:>11} {:>10} {:>10} {:>9} {:>10} {:>8} {:>8} {:>8} {:>9} {:>8} {:>6.0} {:>7.0} {:>7.0} {:>8.0} {:>6} {:>7.1} {:>6}\n",
        m.minute,
        m.learner_rss_kib,
        m.sims_rss_kib,
        m.env_steps,
        m.updates,
        m.join_drops,
        m.recording_dropped,
        m.training_dropped,
        m.sim_steps,
        m.overruns,
        m.timeouts,
        l.p50_us,
        l.p99_us,
        l.p999_us,
        l.max_us,
        m.pauses.count,
        m.pauses.longest_ms,
        m.pauses.steal_ms
    )
}

pub fn table(report: &Report) -> String {
    let mut out = format!(
        "dac bench soak: {} sims of {} at {} Hz into one learner ({}, recording), {} cores\n",
        report.sims,
        report.task,
        report.rate,
        if report.training {
            "training"
        } else {
            "no updates"
        },
        report.cores
    );
    out += &header();
    for m in &report.minutes {
        out += &minute_row(m);
    }
    match (report.warm_up_minutes, report.learner_rss_growth) {
        (Some(warm), Some(g)) => {
            out += &format!(
                "learner memory after minute {warm} (the replay buffer full): {:.1}% from smallest to largest (target: within 5%)\n",
                100.0 * g
            )
        }
        _ => {
            out += &format!(
                "learner memory: no minute after the replay buffer ({REPLAY_CAPACITY} transitions) was full\n"
            )
        }
    }
    let e = &report.end;
    out += &format!(
        "end: sims stepped {}, learner stored {} ({} updates); drops: join {:?}, recording {}, training {}; checkpoints failed {}\n",
        e.sim_steps,
        e.transitions,
        e.updates,
        e.drops,
        e.recording_dropped,
        e.training_dropped,
        e.checkpoints_failed
    );
    out += &format!(
        "bag: {} transitions rebuilt ({} stored), run indices {}, last {} {} the final checkpoint's replay buffer\n",
        e.bag_transitions,
        e.transitions,
        if e.bag_in_order {
            "0..n, none missing"
        } else {
            "NOT 0..n"
        },
        e.replay_len,
        if e.bag_equals_replay {
            "equal"
        } else {
            "DIFFER from"
        }
    );
    out
}
