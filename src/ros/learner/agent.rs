//! What both learner front ends (the dac_msgs step protocol and robot-stack mode) act and learn
//! with: an [`Agent`], as acme names it, that either learns (its [`Actor`] on the node's thread
//! acting with the newest policy of its learner, which trains on a [`LearnerThread`]) or
//! evaluates a checkpoint (a [`PolicyCopy`] acting deterministically, nothing stored), and the
//! LearnerStats message both publish once a second.

use super::bag_writer::Recording;
use super::learner_thread::{CheckpointPlan, Faults, LearnerThread};
use crate::algorithm::policy_copy::PolicyCopy;
use crate::algorithm::{Dac, UpdateStats};
use crate::config::RunConfig;
use crate::learner::{Actor, Health, Learner, learnable, load_checkpoint};
use crate::progress::{Display, Progress};
use crate::protocol::join::DropCounts;
use crate::protocol::msgs::{Header, LearnerStats};
use crate::record::{Source, rebuild_from};
use crate::ros::latency::Latencies;
use crate::ros::node::RosNode;
use crate::transition::Transition;
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

#[allow(
    clippy::large_enum_variant,
    reason = "one per node: the size of its larger variant costs nothing"
)]
pub enum Agent {
    /// Acting and learning. `steps_before`: the env steps of the run before this start (a
    /// resumed run's warm-up is over when the run's is).
    /// `reward_scale`: what the updates multiply rewards by (a transition must stay finite
    /// after it).
    Learning {
        learner: LearnerThread,
        actor: Actor,
        lockstep: bool,
        warmup: bool,
        steps_before: u64,
        reward_scale: f64,
    },
    /// Acting only, deterministically, with a checkpoint's policy.
    Evaluating { policy: PolicyCopy },
}

/// How a node learns: where checkpoints go, the training threads, whether warm-up actions are
/// uniform random (robots may refuse them), and what it starts from.
pub struct LearningPlan {
    /// The run folder: its builds.csv gets a row per start.
    pub run_folder: PathBuf,
    pub checkpoint: PathBuf,
    pub train_threads: usize,
    pub lockstep: bool,
    pub random_warmup: bool,
    pub start: Start,
}

/// What a learning node starts from.
pub enum Start {
    /// An empty buffer and fresh networks.
    Fresh,
    /// The checkpoint, then the transitions of the bags in this folder (the run's recordings)
    /// past it.
    Resume(PathBuf),
    /// Fresh networks, `updates` updates on the transitions `source` reads of `bags`.
    Pretrain {
        bags: Vec<PathBuf>,
        source: Source,
        updates: u64,
    },
}

/// What a start restored or read.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Started {
    pub resumed: Option<Resumed>,
    pub pretrained: Option<Pretrained>,
}

impl Started {
    /// What the node logs of it at the start.
    pub fn describe(&self) -> Option<String> {
        if let Some(r) = &self.resumed {
            return Some(format!(
                "resumed: {} transitions from the checkpoint, {} more from {} bags",
                r.from_checkpoint, r.from_bags, r.bags
            ));
        }
        let p = self.pretrained.as_ref()?;
        let mean = p.return_mean.map_or("-".into(), |r| format!("{r:.1}"));
        Some(format!(
            "pretrained: {} transitions of {} bags ({} episodes, mean return {mean}; {} skipped), then {} updates ({:.0}/s)",
            p.transitions, p.bags, p.episodes, p.skipped, p.updates, p.updates_per_s
        ))
    }
}

/// What a resumed run restored.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Resumed {
    pub from_checkpoint: u64,
    /// Transitions recorded after the checkpoint, rebuilt from the bags.
    pub from_bags: u64,
    pub bags: usize,
}

/// What a pretrained run read and trained on before acting.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Pretrained {
    /// The paths given.
    pub bags: usize,
    /// Transitions stored (those the learner cannot take, not finite after the reward scale,
    /// are `skipped`).
    pub transitions: u64,
    pub skipped: u64,
    pub episodes: u64,
    pub return_mean: Option<f64>,
    pub updates: u64,
    pub updates_per_s: f64,
}

impl Agent {
    /// Learns from scratch (or resumes, as `plan` says), or evaluates the checkpoint `eval` when
    /// given; what a resume restored.
    pub fn start(
        config: &RunConfig,
        observation_size: usize,
        action_size: usize,
        eval: Option<&Path>,
        plan: &LearningPlan,
    ) -> Result<(Self, Started)> {
        if let Some(dir) = eval {
            let dac = Dac::load(dir)?;
            if (dac.obs_size(), dac.action_size()) != (observation_size, action_size) {
                bail!(
                    "the checkpoint {} acts on {} observation and {} action values, the task has {observation_size} and {action_size}",
                    dir.display(),
                    dac.obs_size(),
                    dac.action_size()
                );
            }
            return Ok((
                Agent::Evaluating {
                    policy: PolicyCopy::new(&dac, config.train.seed),
                },
                Started::default(),
            ));
        }
        let (learner, started) = match &plan.start {
            Start::Fresh => (
                Learner::new(config, observation_size, action_size)?,
                Started::default(),
            ),
            Start::Resume(bags) => {
                let (learner, resumed) = resume(config, &plan.checkpoint, bags)?;
                let resumed = Some(resumed);
                (
                    learner,
                    Started {
                        resumed,
                        ..Started::default()
                    },
                )
            }
            Start::Pretrain {
                bags,
                source,
                updates,
            } => {
                let mut learner = Learner::new(config, observation_size, action_size)?;
                let pretrained = pretrain(
                    &mut learner,
                    config.dac.reward_scale,
                    (bags, source),
                    *updates,
                    plan.train_threads,
                )?;
                let pretrained = Some(pretrained);
                (
                    learner,
                    Started {
                        pretrained,
                        ..Started::default()
                    },
                )
            }
        };
        if (learner.dac.obs_size(), learner.dac.action_size()) != (observation_size, action_size) {
            bail!(
                "the run resumed acts on {} observation and {} action values, the task has {observation_size} and {action_size}",
                learner.dac.obs_size(),
                learner.dac.action_size()
            );
        }
        crate::learner::record_build(&plan.run_folder, learner.stored_total)?;
        let actor = Actor::new(&learner.dac, config);
        let steps_before = learner.stored_total;
        let checkpoints = CheckpointPlan {
            dir: plan.checkpoint.clone(),
            interval: config.train.checkpoint_interval,
        };
        let learner =
            LearnerThread::start(learner, plan.lockstep, checkpoints, plan.train_threads)?;
        let reward_scale = config.dac.reward_scale;
        Ok((
            Agent::Learning {
                learner,
                actor,
                lockstep: plan.lockstep,
                warmup: plan.random_warmup,
                steps_before,
                reward_scale,
            },
            started,
        ))
    }

    /// The action in [-1, 1] for the `answered`-th observation answered; None if the policy
    /// gave one that is not finite (its parameters are, but its activations can overflow),
    /// which must not be sent.
    pub fn act(&mut self, obs: &[f32], answered: u64) -> Result<Option<Vec<f32>>> {
        let action = match self {
            Agent::Learning {
                learner,
                actor,
                warmup,
                steps_before,
                ..
            } => {
                learner.sync(&mut actor.policy);
                if *warmup {
                    actor.act(obs, *steps_before + answered)?
                } else {
                    actor.policy.act(obs, false)?
                }
            }
            Agent::Evaluating { policy } => policy.act(obs, true)?,
        };
        Ok(action.iter().all(|a| a.is_finite()).then_some(action))
    }

    /// Whether `transition` can be learned from ([`learnable`]); one that cannot must be
    /// dropped as not finite, neither stored nor recorded.
    pub fn accepts(&self, transition: &Transition) -> bool {
        match self {
            Agent::Learning { reward_scale, .. } => learnable(transition, *reward_scale),
            Agent::Evaluating { .. } => true,
        }
    }

    /// The index in the run of the transition stored after `stored` in this start: a resumed
    /// run counts on from what it restored.
    pub fn run_index(&self, stored: u64) -> u64 {
        match self {
            Agent::Learning { steps_before, .. } => steps_before + stored,
            Agent::Evaluating { .. } => stored,
        }
    }

    /// Hands a transition that [`Agent::accepts`] to training (evaluation stores nothing).
    pub fn store(&mut self, transition: Transition) -> Result<()> {
        match self {
            Agent::Learning { learner, .. } => learner.send(transition),
            Agent::Evaluating { .. } => Ok(()),
        }
    }

    /// In lockstep, waits until every transition stored is trained on as scheduled.
    pub fn catch_up(&mut self) -> Result<()> {
        match self {
            Agent::Learning {
                learner,
                lockstep: true,
                ..
            } => learner.wait_caught_up(),
            _ => Ok(()),
        }
    }

    pub fn set_paused(&self, paused: bool) {
        if let Agent::Learning { learner, .. } = self {
            learner.set_paused(paused);
        }
    }

    pub fn updates(&self) -> u64 {
        match self {
            Agent::Learning { learner, .. } => learner.updates(),
            Agent::Evaluating { .. } => 0,
        }
    }

    pub fn last_stats(&self) -> UpdateStats {
        match self {
            Agent::Learning { learner, .. } => learner.last_stats(),
            Agent::Evaluating { .. } => UpdateStats::default(),
        }
    }

    pub fn health(&self) -> Health {
        match self {
            Agent::Learning { learner, .. } => learner.health(),
            Agent::Evaluating { .. } => Health::default(),
        }
    }

    /// What training could not keep so far (transitions, checkpoints).
    pub fn faults(&self) -> Faults {
        match self {
            Agent::Learning { learner, .. } => learner.faults(),
            Agent::Evaluating { .. } => Faults::default(),
        }
    }

    /// Stops training after its final checkpoint: the updates made and the last statistics.
    pub fn finish(self) -> Result<(u64, UpdateStats)> {
        match self {
            Agent::Learning { learner, .. } => {
                let learner = learner.finish()?;
                Ok((learner.dac.updates(), learner.last_stats))
            }
            Agent::Evaluating { .. } => Ok((0, UpdateStats::default())),
        }
    }
}

/// The learner of `checkpoint`, with the transitions the run recorded after it (in the bags
/// under `bags`, in their order) stored again. What differs from a run that never stopped: the
/// updates those transitions would have scheduled are not run, what the crash lost (at most the
/// last flush interval of the recording, and the observation in flight) is gone, and the acting
/// noise starts afresh.
fn resume(config: &RunConfig, checkpoint: &Path, bags: &Path) -> Result<(Learner, Resumed)> {
    let mut learner = load_checkpoint(checkpoint, |dir| Learner::load(dir, config))?;
    let mut folders: Vec<PathBuf> = match std::fs::read_dir(bags) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect(),
        Err(_) => Vec::new(),
    };
    folders.sort();
    let from_checkpoint = learner.stored_total;
    let after = if folders.is_empty() {
        Vec::new()
    } else {
        crate::record::rebuild(&folders, false)?.after(from_checkpoint)
    };
    for transition in &after {
        learner.store(transition)?;
    }
    Ok((
        learner,
        Resumed {
            from_checkpoint,
            from_bags: after.len() as u64,
            bags: folders.len(),
        },
    ))
}

/// Stores the transitions `source` reads of `bags` in the fresh `learner` and runs `updates`
/// updates on them (on `threads` threads, 0: one per core). The transitions count as the run's:
/// the warm-up is over once they reach it, and the run's indices go on from them.
fn pretrain(
    learner: &mut Learner,
    reward_scale: f64,
    (bags, source): (&[PathBuf], &Source),
    updates: u64,
    threads: usize,
) -> Result<Pretrained> {
    let rebuilt = rebuild_from(bags, source)?;
    let sizes = (learner.dac.obs_size(), learner.dac.action_size());
    let mut skipped = 0;
    for transition in &rebuilt.transitions {
        let found = (transition.observation.len(), transition.action.len());
        if found != sizes {
            bail!(
                "the pretrain bags hold transitions of {} observation and {} action values, the task has {} and {}",
                found.0,
                found.1,
                sizes.0,
                sizes.1
            );
        }
        if learnable(transition, reward_scale) {
            learner.store(transition)?;
        } else {
            skipped += 1;
        }
    }
    if learner.replay.is_empty() {
        bail!("the pretrain bags hold no transitions the learner can take");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let started = std::time::Instant::now();
    pool.install(|| (0..updates).try_for_each(|_| learner.update().map(drop)))?;
    Ok(Pretrained {
        bags: bags.len(),
        transitions: learner.stored_total,
        skipped,
        episodes: rebuilt.summary.episodes,
        return_mean: rebuilt.summary.return_mean,
        updates: learner.dac.updates(),
        updates_per_s: updates as f64 / started.elapsed().as_secs_f64().max(1e-9),
    })
}

/// The counters LearnerStats carries beside the learning figures.
pub struct Counters<'a> {
    pub env_steps: u64,
    pub episodes: u64,
    pub last_episode_return: Option<f64>,
    pub drops: &'a DropCounts,
    /// Robot-stack mode's observation-to-command latencies.
    pub command_latency: Option<&'a Latencies>,
}

/// LearnerStats, with the updates made over the last second.
fn stats_message(
    header: Header,
    counters: Counters,
    agent: &Agent,
    (recording, faults): (Option<&Recording>, &Faults),
    updates_per_s: f64,
) -> LearnerStats {
    let s = agent.last_stats();
    let health = agent.health();
    let d = counters.drops;
    let latency = counters
        .command_latency
        .map(Latencies::summary)
        .unwrap_or_default();
    LearnerStats {
        header,
        env_steps: counters.env_steps,
        updates: agent.updates(),
        episodes: counters.episodes,
        last_episode_return: counters.last_episode_return.unwrap_or(f64::NAN),
        q1_loss: s.q1_loss,
        q2_loss: s.q2_loss,
        v_loss: s.v_loss,
        policy_loss: s.policy_loss,
        ratio_loss: s.ratio_loss,
        alpha_loss: s.alpha_loss,
        alpha: s.alpha,
        js_divergence: s.js_divergence,
        policy_entropy: s.policy_entropy,
        updates_per_s,
        dropped_lost: d.lost,
        dropped_late: d.late,
        dropped_duplicate: d.duplicate,
        dropped_stale: d.stale,
        dropped_wrong_size: d.wrong_size,
        dropped_not_finite: d.not_finite,
        updates_discarded: health.discarded_updates,
        transitions_removed: health.removed_transitions,
        learning_halted: health.halted(),
        command_latency_p50_us: latency.p50_us,
        command_latency_p99_us: latency.p99_us,
        recording_dropped: recording.map_or(0, Recording::dropped),
        recording_stopped: recording.is_some_and(|r| r.failure().is_some()),
        training_dropped: faults.dropped,
        checkpoints_failed: faults.checkpoints_failed,
        dropped_malformed: d.malformed,
    }
}

/// Publishes LearnerStats once a second, logs new drops, and shows the figures as progress (a
/// bar on a terminal, a log line every few seconds elsewhere).
pub struct StatsTicker {
    next: std::time::Instant,
    updates_at_last: u64,
    drops_logged: u64,
    discarded_logged: u64,
    /// What of the recording and of training's faults was logged already.
    recording_logged: bool,
    faults_logged: Faults,
    progress: Progress,
}

impl StatsTicker {
    /// `steps`: the transitions the node stops at, if it does.
    pub fn new(steps: Option<u64>, display: Display) -> Self {
        Self {
            next: std::time::Instant::now() + std::time::Duration::from_secs(1),
            updates_at_last: 0,
            drops_logged: 0,
            discarded_logged: 0,
            recording_logged: false,
            faults_logged: Faults::default(),
            progress: Progress::new(steps, "transitions", display),
        }
    }

    /// Publishes (and records) LearnerStats if a second has passed.
    pub fn tick(
        &mut self,
        node: &RosNode,
        stats: &ros2_client::Publisher<LearnerStats>,
        counters: Counters,
        agent: &Agent,
        recording: Option<&Recording>,
    ) -> Result<()> {
        if std::time::Instant::now() < self.next {
            return Ok(());
        }
        let updates = agent.updates();
        let drops = counters.drops.total();
        if drops > self.drops_logged {
            node.warn(&format!(
                "dropped {drops} messages so far: {:?}",
                counters.drops
            ));
            self.drops_logged = drops;
        }
        let faults = agent.faults();
        self.log_faults(node, &faults, recording);
        let message = stats_message(
            node.header(),
            counters,
            agent,
            (recording, &faults),
            (updates - self.updates_at_last) as f64,
        );
        if message.updates_discarded > self.discarded_logged {
            let what = format!(
                "{} updates refused as not finite so far, {} transitions removed for them",
                message.updates_discarded, message.transitions_removed
            );
            if message.learning_halted {
                node.error(&format!(
                    "learning has stopped: {what}; acting goes on with the last finite policy"
                ));
            } else {
                node.warn(&what);
            }
            self.discarded_logged = message.updates_discarded;
        }
        self.progress.set_position(message.env_steps);
        let last = if message.last_episode_return.is_nan() {
            "-".to_string()
        } else {
            format!("{:.1}", message.last_episode_return)
        };
        self.progress.set_message(format!(
            "{} episodes, last return {last}, {} updates ({:.0}/s), {drops} dropped",
            message.episodes, message.updates, message.updates_per_s
        ));
        if let Some(line) = self.progress.due_line() {
            node.info(&line);
        }
        if let Some(recording) = recording {
            recording.stats(&message);
        }
        crate::ros::node::publish(stats, message)?;
        (self.next, self.updates_at_last) =
            (self.next + std::time::Duration::from_secs(1), updates);
        Ok(())
    }
}

impl StatsTicker {
    /// Logs, once each, a recording that stopped and what training could not keep.
    fn log_faults(&mut self, node: &RosNode, faults: &Faults, recording: Option<&Recording>) {
        if let Some(why) = recording.and_then(Recording::failure)
            && !self.recording_logged
        {
            node.error(&format!(
                "recording stopped: {why}; acting and learning go on, nothing more is recorded (what was, stays readable)"
            ));
            self.recording_logged = true;
        }
        if faults.checkpoints_failed > self.faults_logged.checkpoints_failed {
            node.error(&format!(
                "a checkpoint could not be written ({} so far): {}; the previous one stays loadable, learning goes on",
                faults.checkpoints_failed,
                faults.checkpoint_error.as_deref().unwrap_or("-")
            ));
        }
        if faults.dropped > self.faults_logged.dropped {
            node.warn(&format!(
                "training could not keep up: {} transitions dropped so far (they are in the bag)",
                faults.dropped
            ));
        }
        self.faults_logged = faults.clone();
    }
}

impl Drop for StatsTicker {
    fn drop(&mut self) {
        self.progress.finish();
    }
}
