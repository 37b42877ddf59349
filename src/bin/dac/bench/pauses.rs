//! The machine's own stalls, beside a long benchmark's figures: a thread that sleeps 1 ms at a
//! time and counts the wake-ups that came [`PAUSE`] or more late, and the steal time the kernel
//! counts (/proc/stat: time the hypervisor gave this machine's CPUs to others). On the 2-core
//! VM this project is measured on, every process stops for about 100 ms a few times a minute,
//! idle or not; nodes stop with it, and a latency tail or a drop in such a minute is the
//! machine's, not the software's.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A wake-up this late is a pause of the machine: far beyond the scheduler's latency on an
/// idle core (tens of microseconds), and beyond what a busy 2-core machine adds to a 1 ms sleep.
pub const PAUSE: Duration = Duration::from_millis(50);

/// The pauses since the last [`PauseProbe::take`].
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Pauses {
    pub count: u64,
    pub longest_ms: f64,
    pub steal_ms: u64,
}

pub struct PauseProbe {
    stop: Arc<AtomicBool>,
    count: Arc<AtomicU64>,
    longest_us: Arc<AtomicU64>,
    steal_ticks: Option<u64>,
    thread: Option<JoinHandle<()>>,
}

impl PauseProbe {
    pub fn start() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let count = Arc::new(AtomicU64::new(0));
        let longest_us = Arc::new(AtomicU64::new(0));
        // From the start, not from the thread's first turn: a probe whose thread is scheduled
        // late has seen that much of a pause too.
        let mut last = Instant::now();
        let thread = {
            let (stop, count, longest_us) = (stop.clone(), count.clone(), longest_us.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(1));
                    let now = Instant::now();
                    if now - last >= PAUSE {
                        count.fetch_add(1, Ordering::Relaxed);
                        longest_us.fetch_max((now - last).as_micros() as u64, Ordering::Relaxed);
                    }
                    last = now;
                }
            })
        };
        Self {
            stop,
            count,
            longest_us,
            steal_ticks: steal_ticks(),
            thread: Some(thread),
        }
    }

    /// The pauses and the steal time since the last call (or the start).
    pub fn take(&mut self) -> Pauses {
        let ticks = steal_ticks();
        let steal = match (self.steal_ticks, ticks) {
            (Some(before), Some(now)) => now.saturating_sub(before),
            _ => 0,
        };
        self.steal_ticks = ticks;
        Pauses {
            count: self.count.swap(0, Ordering::Relaxed),
            longest_ms: self.longest_us.swap(0, Ordering::Relaxed) as f64 / 1000.0,
            steal_ms: steal * 1000 / USER_HZ,
        }
    }
}

impl Drop for PauseProbe {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// /proc/stat's unit (Linux's USER_HZ, 100 on every architecture it runs on).
const USER_HZ: u64 = 100;

/// Steal time of all CPUs together, in ticks: the 8th figure of /proc/stat's `cpu` line.
fn steal_ticks() -> Option<u64> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    stat.lines().next()?.split_whitespace().nth(8)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stopped_process_is_counted_as_paused() {
        let mut probe = PauseProbe::start();
        probe.take();
        // The probe's thread cannot tell a stopped machine from a stopped process: stop it.
        let pid = std::process::id().to_string();
        let stopped = std::process::Command::new("sh")
            .args([
                "-c",
                &format!("kill -STOP {pid}; sleep 0.2; kill -CONT {pid}"),
            ])
            .status()
            .unwrap();
        assert!(stopped.success());
        // The probe's thread sees the gap once it runs again: on a busy machine, not at once.
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut pauses = probe.take();
        while pauses.count == 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
            pauses = probe.take();
        }
        assert!(pauses.count >= 1, "{pauses:?}");
        assert!(pauses.longest_ms >= 150.0, "{pauses:?}");
    }
}
