//! `dac bench train`: env steps per second of `dac train --algo sac` on HalfCheetah-v5 at 1 and
//! 2 threads, next to Stable-Baselines3's SAC (PyTorch) and SBX's (JAX) training with the same
//! settings in the same run (tests/python/sac_peers.py, helper processes kept alive between
//! rounds).
//!
//! Every side first trains untimed to `start_at` env steps, past `learning_starts`, so that every
//! timed step acts with the policy and updates once, and the peers' JIT has compiled. Then each
//! round runs `steps_per_round` more steps on every side in turn, ours at each thread count and
//! the peers', so that machine noise hits all of them; after its steps each side also times a
//! quarter as many updates alone, to show how much of a step is the update. Figures are medians
//! over rounds and ratios the medians of per-round ratios. Time is wall-clock, since every side
//! may use two threads. No side evaluates during the timed steps.

use super::flops::gemm_peak;
use super::python_helper::PythonHelper;
use super::timing::{Side, median, ms_per_call};
use anyhow::{Context, Result};
use dac::config::{self, Overrides, RunConfig};
use dac::train::EnvironmentLoop;
use serde::{Deserialize, Serialize};

pub const TASK: &str = "HalfCheetah-v5";
/// Random actions and no updates before this many env steps, on every side.
const LEARNING_STARTS: u64 = 1000;
/// What each side trains per update.
const OUR_NETWORKS: &str = "policy, Q1, Q2, V; EMA target of V (the authors' SAC)";
const PEER_NETWORKS: &str = "policy, Q1, Q2; EMA targets of Q1 and Q2";
/// The peers, by sac_peers.py's --library name.
const PEERS: [&str; 2] = ["sbx", "sb3"];

#[derive(Debug, Clone)]
pub struct Options {
    pub rounds: usize,
    pub steps_per_round: u64,
    /// Env steps each side trains before the timed rounds.
    pub start_at: u64,
    pub threads: Vec<usize>,
    /// Leave out the Python peers, SB3 and SBX (no Python needed).
    pub skip_peers: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub task: &'static str,
    pub rounds: usize,
    pub steps_per_round: u64,
    pub start_at: u64,
    /// The 2-thread GEMM peak over the 1-thread one: the 2-thread goals apply where two threads
    /// can run products at least 1.6x as fast as one.
    pub gemm_two_thread_scaling: Option<f64>,
    pub our_networks: &'static str,
    pub peer_networks: &'static str,
    pub figures: Vec<Figures>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Figures {
    pub threads: usize,
    pub ours: Rates,
    /// Our time per step at the first thread count measured over the time at this one.
    pub speedup_vs_first_thread_count: f64,
    pub sbx: Option<PeerFigures>,
    pub sb3: Option<PeerFigures>,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Rates {
    pub steps_per_s: f64,
    /// One update alone (minibatch sampling included), timed after the round's steps.
    pub ms_per_update: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct PeerFigures {
    #[serde(flatten)]
    pub rates: Rates,
    /// Their time per step over ours (median over rounds): above 1 means we are faster.
    pub speedup: f64,
}

#[derive(Deserialize)]
struct PeerReply {
    ms_per_step: f64,
    ms_per_update: f64,
}

/// A peer's per-round times: its steps against ours, and its updates alone.
#[derive(Default)]
struct PeerTimes {
    steps: Side,
    update_ms: Vec<f64>,
}

/// One thread count: our trainer on its own pool and the peers on as many threads, with the
/// times of each round.
struct Contestants {
    threads: usize,
    pool: rayon::ThreadPool,
    trainer: EnvironmentLoop,
    step_ms: Vec<f64>,
    update_ms: Vec<f64>,
    /// The first thread count's time per step against this one's.
    versus_first: Side,
    peers: Vec<(PythonHelper, PeerTimes)>,
}

pub fn run(options: &Options) -> Result<Report> {
    anyhow::ensure!(
        options.start_at > LEARNING_STARTS,
        "--start-at must be past learning_starts ({LEARNING_STARTS})"
    );
    let config = sac_config()?;
    let gemm_two_thread_scaling = if options.threads.contains(&2) {
        Some(gemm_peak(2, 5)?.gflops / gemm_peak(1, 5)?.gflops)
    } else {
        None
    };
    let mut contestants = options
        .threads
        .iter()
        .map(|&threads| Contestants::start(&config, threads, options))
        .collect::<Result<Vec<_>>>()?;
    let updates_per_round = (options.steps_per_round / 4).max(1);
    for _ in 0..options.rounds {
        let mut first_ms = None;
        for c in &mut contestants {
            let ms = c.ms_per_step(options.steps_per_round)?;
            c.step_ms.push(ms);
            c.versus_first.record(*first_ms.get_or_insert(ms), ms);
            let update_ms = c.ms_per_update(updates_per_round)?;
            c.update_ms.push(update_ms);
            for (peer, times) in &mut c.peers {
                let reply = peer.round::<PeerReply>()?;
                times.steps.record(reply.ms_per_step, ms);
                times.update_ms.push(reply.ms_per_update);
            }
        }
    }
    let figures = contestants.into_iter().map(Contestants::figures).collect();
    Ok(Report {
        task: TASK,
        rounds: options.rounds,
        steps_per_round: options.steps_per_round,
        start_at: options.start_at,
        gemm_two_thread_scaling,
        our_networks: OUR_NETWORKS,
        peer_networks: PEER_NETWORKS,
        figures,
    })
}

/// `dac train --algo sac --task HalfCheetah-v5` with warm-up and updates from LEARNING_STARTS.
fn sac_config() -> Result<RunConfig> {
    let mut config = config::resolve(
        None,
        &Overrides {
            task: Some(TASK.into()),
            sac: true,
            ..Overrides::default()
        },
    )?;
    config.train.warmup_steps = Some(LEARNING_STARTS);
    config.train.learning_starts = LEARNING_STARTS;
    Ok(config)
}

impl Contestants {
    /// Trains our side and starts the peers (each training to `start_at` before it answers).
    fn start(config: &RunConfig, threads: usize, options: &Options) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .context("cannot start the thread pool")?;
        let mut trainer = EnvironmentLoop::new(config.clone())?;
        pool.install(|| (0..options.start_at).try_for_each(|_| trainer.env_step()))?;
        let peers = if options.skip_peers {
            Vec::new()
        } else {
            PEERS
                .iter()
                .map(|library| {
                    PythonHelper::start(
                        "sac_peers.py",
                        &peer_args(config, library, threads, options),
                        "--skip-peers",
                    )
                })
                .collect::<Result<_>>()?
        };
        Ok(Self {
            threads,
            pool,
            trainer,
            step_ms: Vec::new(),
            update_ms: Vec::new(),
            versus_first: Side::default(),
            peers: peers
                .into_iter()
                .map(|p| (p, PeerTimes::default()))
                .collect(),
        })
    }

    fn ms_per_step(&mut self, steps: u64) -> Result<f64> {
        let trainer = &mut self.trainer;
        ms_per_call(&self.pool, steps, || trainer.env_step())
    }

    fn ms_per_update(&mut self, updates: u64) -> Result<f64> {
        let learner = &mut self.trainer.learner;
        ms_per_call(&self.pool, updates, || learner.update().map(|_| ()))
    }

    fn figures(mut self) -> Figures {
        let ours = Rates {
            steps_per_s: 1e3 / median(&mut self.step_ms).unwrap_or(f64::NAN),
            ms_per_update: median(&mut self.update_ms).unwrap_or(f64::NAN),
        };
        let mut peers = self.peers.into_iter().map(|(_, mut times)| {
            let (ms, speedup) = times.steps.figures();
            PeerFigures {
                rates: Rates {
                    steps_per_s: 1e3 / ms,
                    ms_per_update: median(&mut times.update_ms).unwrap_or(f64::NAN),
                },
                speedup,
            }
        });
        Figures {
            threads: self.threads,
            ours,
            speedup_vs_first_thread_count: self.versus_first.figures().1,
            sbx: peers.next(),
            sb3: peers.next(),
        }
    }
}

/// sac_peers.py's command line: our config's settings, so that every side trains alike.
fn peer_args(config: &RunConfig, library: &str, threads: usize, options: &Options) -> Vec<String> {
    let d = &config.dac;
    let mut args = vec![
        format!("--library={library}"),
        format!("--threads={threads}"),
        format!("--task={TASK}"),
        format!("--seed={}", config.train.seed),
        format!("--learning-starts={LEARNING_STARTS}"),
        format!("--start-at={}", options.start_at),
        format!("--steps={}", options.steps_per_round),
        format!("--reward-scale={}", d.reward_scale),
        format!("--batch-size={}", d.batch_size),
        format!("--learning-rate={}", d.learning_rate),
        format!("--gamma={}", d.gamma),
        format!("--tau={}", d.tau),
        "--hidden".into(),
    ];
    args.extend(d.hidden.iter().map(usize::to_string));
    args
}

/// The human-readable table.
pub fn table(report: &Report) -> String {
    let mut out = format!(
        "{} env steps/s, each side trained to {} steps first, {} rounds of {} steps\n",
        report.task, report.start_at, report.rounds, report.steps_per_round
    );
    if let Some(scaling) = report.gemm_two_thread_scaling {
        out += &format!("GEMM peak, 2 threads over 1: {scaling:.2}x\n");
    }
    out += &format!(
        "ours trains {}\nSB3 and SBX train {}\n",
        report.our_networks, report.peer_networks
    );
    out += &format!(
        "{:>7} {:>8} {:>9} {:>8} | {:>8} {:>9} {:>7} | {:>8} {:>9} {:>7}\n",
        "threads",
        "steps/s",
        "update ms",
        "vs 1st",
        "SBX",
        "update ms",
        "vs SBX",
        "SB3",
        "update ms",
        "vs SB3"
    );
    let peer = |p: &Option<PeerFigures>| match p {
        Some(p) => format!(
            "{:>8.1} {:>9.2} {:>6.2}x",
            p.rates.steps_per_s, p.rates.ms_per_update, p.speedup
        ),
        None => format!("{:>8} {:>9} {:>7}", "-", "-", "-"),
    };
    for f in &report.figures {
        out += &format!(
            "{:>7} {:>8.1} {:>9.2} {:>7.2}x | {} | {}\n",
            f.threads,
            f.ours.steps_per_s,
            f.ours.ms_per_update,
            f.speedup_vs_first_thread_count,
            peer(&f.sbx),
            peer(&f.sb3),
        );
    }
    out
}
