//! A sim's figures over each report period (the `report_period` parameter), so that a run of
//! hours shows how latency, overruns and timeouts move, not only their totals at the end: an
//! INFO line each period, or with `--json` one JSON line on stdout (`{"window": ...}`; the final
//! summary stays the last line).

use super::SimSummary;
use crate::ros::latency::{Latencies, Latency};
use crate::ros::node::RosNode;
use serde::Serialize;
use std::time::{Duration, Instant};

pub(super) struct Reports {
    period: Option<Duration>,
    json: bool,
    started: Instant,
    window_start: Instant,
    due: Instant,
    /// The answers of this window only.
    latencies: Latencies,
    /// The totals when this window began.
    before: SimSummary,
}

/// One report period's figures.
#[derive(Debug, Serialize)]
struct Window {
    /// Seconds from the sim's start to the window's end.
    at_s: f64,
    seconds: f64,
    steps: u64,
    episodes: u64,
    overruns: u64,
    held_actions: u64,
    timeouts: u64,
    republished: u64,
    ignored_actions: u64,
    latency: Latency,
}

impl Reports {
    /// Reports every `period_s` seconds (none for 0), as JSON lines with `json`.
    pub(super) fn new(period_s: f64, json: bool) -> Self {
        let period = (period_s > 0.0).then(|| Duration::from_secs_f64(period_s));
        let now = Instant::now();
        Self {
            period,
            json,
            started: now,
            window_start: now,
            due: now + period.unwrap_or_default(),
            latencies: Latencies::default(),
            before: SimSummary::default(),
        }
    }

    pub(super) fn record(&mut self, latency: Duration) {
        if self.period.is_some() {
            self.latencies.record(latency);
        }
    }

    /// Reports the window that ends now if its period is over.
    pub(super) fn report_if_due(&mut self, node: &RosNode, totals: &SimSummary) {
        let Some(period) = self.period else { return };
        let now = Instant::now();
        if now < self.due {
            return;
        }
        let b = &self.before;
        let window = Window {
            at_s: (now - self.started).as_secs_f64(),
            seconds: (now - self.window_start).as_secs_f64(),
            steps: totals.steps - b.steps,
            episodes: totals.episodes - b.episodes,
            overruns: totals.overruns - b.overruns,
            held_actions: totals.held_actions - b.held_actions,
            timeouts: totals.timeouts - b.timeouts,
            republished: totals.republished - b.republished,
            ignored_actions: totals.ignored_actions - b.ignored_actions,
            latency: self.latencies.summary(),
        };
        if self.json {
            match serde_json::to_string(&serde_json::json!({ "window": window })) {
                Ok(line) => println!("{line}"),
                Err(e) => node.warn(&format!("cannot write the report: {e}")),
            }
        } else {
            let l = &window.latency;
            node.info(&format!(
                "last {:.0} s: {} steps, {} episodes, {} overruns, {} timeouts; answered in p50 {:.0} us, p99 {:.0} us, max {:.0} us",
                window.seconds,
                window.steps,
                window.episodes,
                window.overruns,
                window.timeouts,
                l.p50_us,
                l.p99_us,
                l.max_us
            ));
        }
        self.before = totals.clone();
        self.latencies = Latencies::default();
        self.window_start = now;
        // A sim held up past the next due time too reports once, then keeps time from now.
        self.due += period;
        if self.due <= now {
            self.due = now + period;
        }
    }
}
