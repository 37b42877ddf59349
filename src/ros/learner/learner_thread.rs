//! The learner node's training thread. The acting side hands it every joined transition; it
//! stores them, runs the scheduled updates (`updates_per_step` per transition once the buffer
//! holds `learning_starts`), publishes each new policy as a [`PolicySnapshot`], and writes
//! checkpoints every `checkpoint_interval` transitions and when it stops.
//!
//! Lockstep: the acting side waits until every transition it sent is stored with its updates
//! done ([`LearnerThread::wait_caught_up`]), so the schedule is exactly `dac train`'s. Real time: the
//! acting side never waits; the thread runs the updates owed as fast as it can, so the ratio is
//! a ceiling (the figures say how close it stays).
//!
//! An update whose results are not finite is refused by the learner ([`Health`]); the acting
//! side keeps the last policy published, which is always finite. A checkpoint that cannot be
//! written (a full disk) is counted and training goes on: the previous checkpoint stays the
//! run's, loadable; only the final one failing is an error. The acting side never waits on the
//! thread in real time: past [`QUEUE`] transitions waiting, one is dropped and counted. Dropping
//! a [`LearnerThread`] without [`LearnerThread::finish`] (an error or a panic on the acting side) still
//! stops the thread after its final checkpoint.

use super::worker::Worker;
use crate::algorithm::UpdateStats;
use crate::algorithm::policy_copy::{PolicyCopy, PolicySnapshot};
use crate::learner::{Health, Learner, save_checkpoint};
use crate::transition::Transition;
use anyhow::Result;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, TrySendError};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// The most transitions waiting for the training thread: seconds of 8 sims at 1 kHz, so that
/// only a thread stalled that long (a checkpoint on a slow disk) loses any.
pub const QUEUE: usize = 1 << 16;

pub struct LearnerThread {
    worker: Worker<Transition, Learner>,
    shared: Arc<Shared>,
    lockstep: bool,
    sent: u64,
    /// Transitions the queue had no room for (real time).
    dropped: u64,
}

/// What training could not keep, and went on without.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Faults {
    /// Transitions dropped for want of room in the queue (real time).
    pub dropped: u64,
    /// Checkpoints that could not be written, and why the last one could not.
    pub checkpoints_failed: u64,
    pub checkpoint_error: Option<String>,
}

/// Where checkpoints go, and how often (in stored transitions; 0: only when stopping).
pub struct CheckpointPlan {
    pub dir: PathBuf,
    pub interval: u64,
}

/// What both sides see.
struct Shared {
    snapshot: Mutex<PolicySnapshot>,
    /// The update count of the snapshot, read without the lock.
    snapshot_updates: AtomicU64,
    /// Transitions stored (with their updates done, in lockstep), and its condition variable.
    processed: Mutex<u64>,
    processed_changed: Condvar,
    last_stats: Mutex<UpdateStats>,
    health: Mutex<Health>,
    /// Checkpoints that could not be written, and the last one's error.
    checkpoint_failures: Mutex<(u64, Option<String>)>,
    paused: AtomicBool,
    /// Set when the thread ends, by error or not.
    finished: AtomicBool,
}

impl LearnerThread {
    /// Starts the thread; its updates run on `threads` threads (0: one per core).
    pub fn start(
        learner: Learner,
        lockstep: bool,
        checkpoints: CheckpointPlan,
        threads: usize,
    ) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("dac-update-{i}"))
            .build()?;
        let shared = Arc::new(Shared {
            snapshot: Mutex::new(PolicySnapshot::of(&learner.dac)),
            snapshot_updates: AtomicU64::new(learner.dac.updates()),
            processed: Mutex::new(0),
            processed_changed: Condvar::new(),
            last_stats: Mutex::new(learner.last_stats.clone()),
            health: Mutex::new(learner.health.clone()),
            checkpoint_failures: Mutex::new((0, None)),
            paused: AtomicBool::new(false),
            finished: AtomicBool::new(false),
        });
        let thread_shared = Arc::clone(&shared);
        let worker = Worker::start("training", QUEUE, move |receiver| {
            let result =
                pool.install(|| train(learner, receiver, &thread_shared, lockstep, &checkpoints));
            thread_shared.finished.store(true, Ordering::SeqCst);
            thread_shared.processed_changed.notify_all();
            result
        })?;
        Ok(Self {
            worker,
            shared,
            lockstep,
            sent: 0,
            dropped: 0,
        })
    }

    /// Hands `transition` to the thread: in lockstep waiting for room (the acting side waits
    /// for the thread anyway), in real time dropping it if there is none.
    pub fn send(&mut self, transition: Transition) -> Result<()> {
        let sender = self.worker.sender();
        let thread_gone = if self.lockstep {
            sender.send(transition).is_err()
        } else {
            match sender.try_send(transition) {
                Ok(()) => false,
                Err(TrySendError::Full(_)) => {
                    self.dropped += 1;
                    return Ok(());
                }
                Err(TrySendError::Disconnected(_)) => true,
            }
        };
        if thread_gone {
            return Err(self.failure());
        }
        self.sent += 1;
        Ok(())
    }

    pub fn faults(&self) -> Faults {
        let (checkpoints_failed, checkpoint_error) = self
            .shared
            .checkpoint_failures
            .lock()
            .expect("checkpoint lock")
            .clone();
        Faults {
            dropped: self.dropped,
            checkpoints_failed,
            checkpoint_error,
        }
    }

    /// Waits until every transition sent is stored and its scheduled updates are done.
    pub fn wait_caught_up(&mut self) -> Result<()> {
        let mut processed = self.shared.processed.lock().expect("training lock");
        while *processed < self.sent {
            if self.shared.finished.load(Ordering::SeqCst) {
                drop(processed);
                return Err(self.failure());
            }
            processed = self
                .shared
                .processed_changed
                .wait_timeout(processed, Duration::from_millis(100))
                .expect("training lock")
                .0;
        }
        Ok(())
    }

    /// Gives `actor` the newest policy, if it does not act with it already.
    pub fn sync(&self, actor: &mut PolicyCopy) {
        if self.shared.snapshot_updates.load(Ordering::Acquire) != actor.updates() {
            actor.sync_snapshot(&self.shared.snapshot.lock().expect("snapshot lock"));
        }
    }

    /// Updates taken so far.
    pub fn updates(&self) -> u64 {
        self.shared.snapshot_updates.load(Ordering::Acquire)
    }

    pub fn last_stats(&self) -> UpdateStats {
        self.shared.last_stats.lock().expect("stats lock").clone()
    }

    pub fn health(&self) -> Health {
        self.shared.health.lock().expect("health lock").clone()
    }

    /// While paused, transitions are stored but schedule no updates.
    pub fn set_paused(&self, paused: bool) {
        self.shared.paused.store(paused, Ordering::SeqCst);
    }

    /// Stops the thread once it has stored everything sent (and, in lockstep, done its updates),
    /// after its final checkpoint; the learner it trained.
    pub fn finish(mut self) -> Result<Learner> {
        self.worker.finish()?
    }

    /// The error the thread ended with.
    fn failure(&mut self) -> anyhow::Error {
        self.worker.failure()
    }
}

fn train(
    mut learner: Learner,
    receiver: Receiver<Transition>,
    shared: &Shared,
    lockstep: bool,
    checkpoints: &CheckpointPlan,
) -> Result<Learner> {
    let (mut owed, mut stored) = (0u64, 0u64);
    let mut snapshot = PolicySnapshot::of(&learner.dac);
    loop {
        // In real time, updates owed go first but new transitions are taken between them.
        let next = if owed > 0 && !lockstep {
            match receiver.try_recv() {
                Ok(t) => Some(t),
                Err(mpsc::TryRecvError::Empty) => None,
                Err(mpsc::TryRecvError::Disconnected) => break,
            }
        } else {
            match receiver.recv_timeout(Duration::from_millis(50)) {
                Ok(t) => Some(t),
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => break,
            }
        };
        match next {
            Some(transition) => {
                let scheduled = learner.store(&transition)?;
                if !shared.paused.load(Ordering::SeqCst) {
                    owed += u64::from(scheduled);
                }
                stored += 1;
                if lockstep {
                    for _ in 0..std::mem::take(&mut owed) {
                        learner.update()?;
                    }
                    hand_over(&learner, &mut snapshot, shared);
                }
                if checkpoints.interval > 0
                    && stored.is_multiple_of(checkpoints.interval)
                    && let Err(e) = save_checkpoint(&checkpoints.dir, |dir| learner.save(dir))
                {
                    let mut failures = shared.checkpoint_failures.lock().expect("checkpoint lock");
                    *failures = (failures.0 + 1, Some(format!("{e:#}")));
                }
                *shared.processed.lock().expect("training lock") = stored;
                shared.processed_changed.notify_all();
            }
            None => {
                learner.update()?;
                owed -= 1;
                hand_over(&learner, &mut snapshot, shared);
            }
        }
    }
    save_checkpoint(&checkpoints.dir, |dir| learner.save(dir)).map_err(|e| {
        e.context(format!(
            "the final checkpoint could not be written (the last one written stays in {})",
            checkpoints.dir.display()
        ))
    })?;
    Ok(learner)
}

/// Hands the new policy and statistics to the acting side.
fn hand_over(learner: &Learner, snapshot: &mut PolicySnapshot, shared: &Shared) {
    *shared.health.lock().expect("health lock") = learner.health.clone();
    if learner.dac.updates() == snapshot.updates {
        return;
    }
    snapshot.update_from(&learner.dac);
    std::mem::swap(
        &mut *shared.snapshot.lock().expect("snapshot lock"),
        snapshot,
    );
    shared
        .snapshot_updates
        .store(learner.dac.updates(), Ordering::Release);
    *shared.last_stats.lock().expect("stats lock") = learner.last_stats.clone();
}
