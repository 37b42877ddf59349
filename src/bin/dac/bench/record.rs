//! `dac bench record`: what recording costs and what rebuilding yields.
//!
//! - Writing: HalfCheetah-sized transitions (17 observation, 6 action values, episodes of 1000
//!   steps) made into dac_msgs/Transition messages and written by the [`Recorder`] with the
//!   learner's settings (zstd chunks, a flush at least every second), as its recording thread
//!   does; and the bag's bytes per transition.
//! - Rebuilding: [`rebuild`] of that bag, checked equal to what was written, next to
//!   mcap-ros2-support decoding the same bag in the same run (tests/python/mcap_decode_reference.py,
//!   a helper process whose rounds interleave with ours). Figures are medians, the ratio the
//!   median of per-round ratios. Time, here and for writing, is the thread's CPU time (both
//!   sides are single-threaded; the file is in the page cache after the writes), so that other
//!   tenants of a shared machine do not count; wall-clock rates varied ±40% from round to round.
//! - The act path's own part: the learner's hand-over of a transition to its recording thread,
//!   timed call by call next to a reference (the message made, not queued).
//! - The act path end to end: the real-time loop of `dac bench loop` (sim and learner as child processes,
//!   training on) with recording on and off, in alternating pairs (on-off, then off-on, ...)
//!   so that drift in the machine's load hits both alike; the sim's answer-latency p99 of each,
//!   medians over the pairs and the median of per-pair increases.
//!
//! Targets (printed, never asserted): recording adds under 5% to the act-path p99; rebuilding is
//! at least 20x the Python decoder and at least 1M transitions per second.

use super::learner::{ACTION_SIZE, OBS_SIZE};
use super::python_helper::PythonHelper;
use super::ros_loop::{self, Latency};
use super::timing::{median, thread_cpu_seconds};
use anyhow::{Context, Result, ensure};
use dac::protocol::msgs::{Header, Time};
use dac::record::{Qos, Recorder, RecorderOptions, rebuild, transition_message};
use dac::ros::latency::Latencies;
use dac::ros::learner::bag_writer::{Recording, TopicNames};
use dac::transition::Transition;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// HalfCheetah-v5's episode length.
const EPISODE_STEPS: u32 = 1000;
/// Where the log times of the written transitions start (2026-01-01), one each millisecond.
const FIRST_LOG_TIME_NS: u64 = 1_767_225_600_000_000_000;
/// Our side is quick: several rebuilds a round (the round's median goes into its ratio) make
/// its figure robust to a slow one on a shared machine.
const REBUILDS_PER_ROUND: usize = 5;
/// Transitions handed to a live recording thread, one per HANDOVER_PACE, to time the calls.
const HANDOVER_CALLS: usize = 20_000;
const HANDOVER_PACE: Duration = Duration::from_micros(100);
const TARGET_ACT_PATH_INCREASE: f64 = 0.05;
const TARGET_VS_PYTHON: f64 = 20.0;
const TARGET_REBUILD_PER_S: f64 = 1e6;

#[derive(Debug, Clone)]
pub struct Options {
    pub transitions: usize,
    pub rounds: usize,
    pub seed: u64,
    /// Leave out mcap-ros2-support (no Python needed).
    pub skip_python: bool,
    /// None: leave out the act-path runs.
    pub act_path: Option<ActPathOptions>,
}

#[derive(Debug, Clone)]
pub struct ActPathOptions {
    pub task: String,
    pub rate: f64,
    /// Steps of each run.
    pub steps: u64,
    /// Pairs of runs, one with recording and one without.
    pub pairs: usize,
    /// Run k goes in ROS domain `first_domain + k`.
    pub first_domain: u16,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub transitions: usize,
    pub rounds: usize,
    pub bag_bytes: u64,
    pub bytes_per_transition: f64,
    pub write_per_s: f64,
    pub rebuild_per_s: f64,
    /// mcap-ros2-support's messages per second (None: `python_note` says why).
    pub python_per_s: Option<f64>,
    pub rebuild_vs_python: Option<f64>,
    pub python_note: Option<String>,
    pub handover: Handover,
    pub act_path: Option<ActPath>,
    pub targets: Targets,
}

/// The act path's figures with recording and without.
#[derive(Debug, Clone, Serialize)]
pub struct ActPath {
    pub task: String,
    pub rate: f64,
    pub steps: u64,
    pub runs: Vec<ActPathRun>,
    pub recording_p99_us: f64,
    pub no_recording_p99_us: f64,
    pub recording_p50_us: f64,
    pub no_recording_p50_us: f64,
    /// Median over the pairs of (p99 recording / p99 not recording - 1).
    pub p99_increase: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ActPathRun {
    pub recording: bool,
    pub latency: Latency,
    pub transitions: u64,
    /// Transitions in the run's bag.
    pub recorded: u64,
    pub drops: u64,
}

/// What handing a transition to the recording thread costs the acting thread, call by call
/// (microseconds), next to only making its message.
#[derive(Debug, Clone, Serialize)]
pub struct Handover {
    pub queued: Latency,
    pub made_only: Latency,
}

#[derive(Debug, Clone, Serialize)]
pub struct Targets {
    pub rebuild_per_s: bool,
    pub rebuild_vs_python: Option<bool>,
    pub act_path_p99_increase: Option<bool>,
}

#[derive(Deserialize)]
struct PythonReply {
    messages: u64,
    seconds: f64,
}

pub fn run(options: &Options) -> Result<Report> {
    ensure!(
        options.transitions > 0 && options.rounds > 0,
        "need at least one transition and one round"
    );
    let scratch = std::env::temp_dir().join(format!("dac-bench-record-{}", std::process::id()));
    let report = measure(options, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    report
}

fn measure(options: &Options, scratch: &Path) -> Result<Report> {
    let transitions = halfcheetah_transitions(options.transitions, options.seed);
    let mut write_rates = Vec::new();
    let mut bag = PathBuf::new();
    for round in 0..options.rounds {
        bag = scratch.join(format!("bag_{round}"));
        let start = thread_cpu_seconds();
        write(&bag, &transitions)?;
        write_rates.push(transitions.len() as f64 / (thread_cpu_seconds() - start));
    }
    let bag_bytes = mcap_bytes(&bag)?;

    let rebuilt = rebuild(std::slice::from_ref(&bag), false)?;
    ensure!(
        rebuilt.transitions == transitions,
        "the bag read back differs from what was written ({} of {} transitions)",
        rebuilt.transitions.len(),
        transitions.len()
    );
    let mut python = if options.skip_python {
        Err("left out (--skip-python)".to_string())
    } else {
        PythonHelper::start(
            "mcap_decode_reference.py",
            &["--bag".into(), bag.display().to_string()],
            "--skip-python",
        )
        .map_err(|e| format!("{e:#}"))
    };
    let (mut rebuild_rates, mut python_rates, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..options.rounds {
        let mut round: Vec<f64> = (0..REBUILDS_PER_ROUND)
            .map(|_| rebuild_rate(&bag))
            .collect::<Result<_>>()?;
        let rate = median(&mut round).unwrap_or(f64::NAN);
        rebuild_rates.extend(round);
        if let Ok(helper) = python.as_mut() {
            let reply: PythonReply = helper.round()?;
            ensure!(
                reply.messages == transitions.len() as u64,
                "mcap-ros2-support decoded {} messages of {}",
                reply.messages,
                transitions.len()
            );
            let python_rate = reply.messages as f64 / reply.seconds;
            python_rates.push(python_rate);
            ratios.push(rate / python_rate);
        }
    }
    let python_note = python.as_ref().err().cloned();
    drop(python); // and its decoded messages
    let handover = handover(
        &transitions[..transitions.len().min(HANDOVER_CALLS)],
        &scratch.join("handover"),
    )?;
    let act_path = options
        .act_path
        .as_ref()
        .map(|o| act_path(o, scratch))
        .transpose()?;

    let rebuild_per_s = median(&mut rebuild_rates).unwrap_or(f64::NAN);
    let rebuild_vs_python = median(&mut ratios);
    let targets = Targets {
        rebuild_per_s: rebuild_per_s >= TARGET_REBUILD_PER_S,
        rebuild_vs_python: rebuild_vs_python.map(|r| r >= TARGET_VS_PYTHON),
        act_path_p99_increase: act_path
            .as_ref()
            .map(|a| a.p99_increase < TARGET_ACT_PATH_INCREASE),
    };
    Ok(Report {
        transitions: transitions.len(),
        rounds: options.rounds,
        bag_bytes,
        bytes_per_transition: bag_bytes as f64 / transitions.len() as f64,
        write_per_s: median(&mut write_rates).unwrap_or(f64::NAN),
        rebuild_per_s,
        python_per_s: median(&mut python_rates),
        rebuild_vs_python,
        python_note,
        handover,
        act_path,
        targets,
    })
}

/// Transitions per second of CPU time rebuilt from `bag` (kept until counted, then dropped).
fn rebuild_rate(bag: &Path) -> Result<f64> {
    let start = thread_cpu_seconds();
    let rebuilt = rebuild(&[bag.to_path_buf()], false)?;
    Ok(rebuilt.transitions.len() as f64 / (thread_cpu_seconds() - start))
}

/// `count` transitions shaped like HalfCheetah's: standard-normal observations and rewards,
/// uniform actions, each episode cut (truncated) at 1000 steps.
fn halfcheetah_transitions(count: usize, seed: u64) -> Vec<Transition> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = |rng: &mut ChaCha8Rng, n: usize| -> Vec<f32> {
        (0..n).map(|_| StandardNormal.sample(rng)).collect()
    };
    let mut observation = normal(&mut rng, OBS_SIZE);
    (0..count)
        .map(|i| {
            let step = (i % EPISODE_STEPS as usize) as u32;
            let next_observation = normal(&mut rng, OBS_SIZE);
            Transition {
                env_id: 0,
                episode: (i / EPISODE_STEPS as usize) as u64,
                step,
                observation: std::mem::replace(&mut observation, next_observation.clone()),
                action: (0..ACTION_SIZE)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect(),
                reward: StandardNormal.sample(&mut rng),
                next_observation,
                terminated: false,
                truncated: step == EPISODE_STEPS - 1,
            }
        })
        .collect()
}

/// Writes `transitions` as the learner's recording thread does: made into messages stamped with
/// their step's time, written with that as their log time too, the bag finished at the end.
fn write(dir: &Path, transitions: &[Transition]) -> Result<()> {
    let mut recorder = Recorder::create(dir, RecorderOptions::default())?;
    let topic = recorder.add_topic("/dac/transitions", Qos::default())?;
    for (i, t) in transitions.iter().enumerate() {
        let log_time = FIRST_LOG_TIME_NS + i as u64 * 1_000_000;
        recorder.write(
            topic,
            &transition_message(t, dac::record::header_at(log_time)),
            log_time,
        )?;
    }
    recorder.finish()?;
    Ok(())
}

/// The bytes of a bag folder's .mcap files.
fn mcap_bytes(dir: &Path) -> Result<u64> {
    let mut bytes = 0;
    for entry in std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))? {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "mcap") {
            bytes += path
                .metadata()
                .with_context(|| format!("cannot stat {}", path.display()))?
                .len();
        }
    }
    Ok(bytes)
}

/// Times the acting thread's part of recording: the learner node's `Recording::transition` call
/// (the message made, stamped and queued), paced so that the recording thread works beside it
/// as it does in a run; interleaved call by call with the reference, the same message made and
/// dropped, so that what the machine does to short timings shows in both.
fn handover(transitions: &[Transition], bag: &Path) -> Result<Handover> {
    let names = TopicNames::new(|topic| format!("/dac/{topic}"));
    let recording = Recording::start(bag, RecorderOptions::default(), names, None)?;
    let (mut queued, mut made) = (Latencies::default(), Latencies::default());
    for (i, t) in transitions.iter().enumerate() {
        let header = Header {
            stamp: Time {
                sec: i as i32,
                nanosec: 0,
            },
            frame_id: String::new(),
        };
        let start = Instant::now();
        std::hint::black_box(transition_message(t, header.clone()));
        made.record(start.elapsed());
        std::thread::sleep(HANDOVER_PACE);
        let start = Instant::now();
        recording.transition(t, header, i as u64);
        queued.record(start.elapsed());
        std::thread::sleep(HANDOVER_PACE);
    }
    let recorded = recording.finish()?.messages;
    ensure!(
        recorded == transitions.len() as u64,
        "the recording thread wrote {recorded} of {} transitions",
        transitions.len()
    );
    Ok(Handover {
        queued: queued.summary(),
        made_only: made.summary(),
    })
}

/// The real-time loop with recording on and off, in alternating pairs.
fn act_path(options: &ActPathOptions, scratch: &Path) -> Result<ActPath> {
    let mut runs = Vec::new();
    let mut domain = options.first_domain;
    for pair in 0..options.pairs {
        let order = if pair % 2 == 0 {
            [true, false]
        } else {
            [false, true]
        };
        for recording in order {
            let run = scratch.join(format!("run-{domain}"));
            let row = ros_loop::realtime_run(
                &options.task,
                options.rate,
                options.steps,
                recording,
                domain,
                &run,
            )
            .with_context(|| {
                format!(
                    "act-path run {} ({}recording)",
                    runs.len() + 1,
                    if recording { "" } else { "no " }
                )
            })?;
            let recorded = if recording {
                rebuild(&[run.join("bags/bag_000")], false)?
                    .transitions
                    .len() as u64
            } else {
                0
            };
            runs.push(ActPathRun {
                recording,
                latency: row.latency,
                transitions: row.transitions,
                recorded,
                drops: row.drops.total(),
            });
            domain += 1;
        }
    }
    let figure = |recording: bool, of: fn(&Latency) -> f64| {
        let mut values: Vec<f64> = runs
            .iter()
            .filter(|r| r.recording == recording)
            .map(|r| of(&r.latency))
            .collect();
        median(&mut values).unwrap_or(f64::NAN)
    };
    let mut increases: Vec<f64> = runs
        .chunks(2)
        .map(|pair| {
            let (on, off) = if pair[0].recording {
                (&pair[0], &pair[1])
            } else {
                (&pair[1], &pair[0])
            };
            on.latency.p99_us / off.latency.p99_us - 1.0
        })
        .collect();
    Ok(ActPath {
        task: options.task.clone(),
        rate: options.rate,
        steps: options.steps,
        recording_p99_us: figure(true, |l| l.p99_us),
        no_recording_p99_us: figure(false, |l| l.p99_us),
        recording_p50_us: figure(true, |l| l.p50_us),
        no_recording_p50_us: figure(false, |l| l.p50_us),
        p99_increase: median(&mut increases).unwrap_or(f64::NAN),
        runs,
    })
}

/// The human-readable report.
pub fn table(report: &Report) -> String {
    let met = |m: bool| if m { "yes" } else { "NO" };
    let mut out = format!(
        "dac bench record: {} HalfCheetah-sized transitions, medians over {} rounds\n",
        report.transitions, report.rounds
    );
    out += &format!(
        "bag: {} bytes, {:.1} bytes/transition (zstd chunks)\n",
        report.bag_bytes, report.bytes_per_transition
    );
    out += &format!("{:<40} {:>14}\n", "", "transitions/s");
    out += &format!(
        "{:<40} {:>14.0}\n",
        "written (Recorder)", report.write_per_s
    );
    out += &format!(
        "{:<40} {:>14.0}   target >= 1M: {}\n",
        "rebuilt (dac bag rebuild)",
        report.rebuild_per_s,
        met(report.targets.rebuild_per_s)
    );
    match (
        report.python_per_s,
        report.rebuild_vs_python,
        report.targets.rebuild_vs_python,
    ) {
        (Some(python), Some(ratio), Some(ratio_met)) => {
            out += &format!(
                "{:<40} {:>14.0}   (reference)\n",
                "decoded (mcap-ros2-support, Python)", python
            );
            out += &format!(
                "rebuild vs mcap-ros2-support: {ratio:.1}x   target >= 20x: {}\n",
                met(ratio_met)
            );
        }
        _ => {
            out += &format!(
                "mcap-ros2-support: none ({})\n",
                report.python_note.as_deref().unwrap_or("no rounds")
            )
        }
    }
    out += &format!(
        "\nthe acting thread's part, {} calls each (us):   p50     p99     max\n",
        report.handover.queued.count
    );
    for (what, l) in [
        (
            "message made and queued (Recording)",
            &report.handover.queued,
        ),
        ("message made only (reference)", &report.handover.made_only),
    ] {
        out += &format!(
            "{what:<40} {:>7.2} {:>7.2} {:>7.0}\n",
            l.p50_us, l.p99_us, l.max_us
        );
    }
    if let Some(a) = &report.act_path {
        out += &format!(
            "\nact path: {} at {} Hz with training, {} steps a run; latency (us): observation published -> action received, at the sim\n",
            a.task, a.rate, a.steps
        );
        out += &format!(
            "{:<4} {:<10} {:>7} {:>7} {:>7} {:>12} {:>9} {:>6}\n",
            "run", "recording", "p50", "p99", "max", "transitions", "recorded", "drops"
        );
        for (i, r) in a.runs.iter().enumerate() {
            let recorded = if r.recording {
                r.recorded.to_string()
            } else {
                "-".into()
            };
            out += &format!(
                "{:<4} {:<10} {:>7.0} {:>7.0} {:>7.0} {:>12} {:>9} {:>6}\n",
                i + 1,
                if r.recording { "on" } else { "off" },
                r.latency.p50_us,
                r.latency.p99_us,
                r.latency.max_us,
                r.transitions,
                recorded,
                r.drops
            );
        }
        out += &format!(
            "medians: p99 {:.0} us recording, {:.0} us not (p50 {:.0} / {:.0})\n",
            a.recording_p99_us, a.no_recording_p99_us, a.recording_p50_us, a.no_recording_p50_us
        );
        let increase_met = report.targets.act_path_p99_increase.is_some_and(|m| m);
        out += &format!(
            "recording adds {:+.1}% to the p99 (median over pairs)   target < 5%: {}\n",
            a.p99_increase * 100.0,
            met(increase_met)
        );
    }
    out
}
