//! Round-trip latencies in a fixed-size histogram (hdrhistogram: three significant digits from
//! 1 ns to an hour), so that a sim stepping at 1 kHz for days holds the same few hundred KB as
//! one running a minute; [`Latency`] is its summary.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Round-trip latency percentiles in microseconds.
#[derive(Debug, Default, Clone, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    pub count: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    /// The 99.9th percentile (absent from the summaries of earlier versions).
    #[serde(default)]
    pub p999_us: f64,
    pub max_us: f64,
}

/// Latencies recorded so far (in nanoseconds; one past an hour counts as an hour).
pub struct Latencies(Histogram<u64>);

impl Default for Latencies {
    fn default() -> Self {
        const HOUR_NS: u64 = 3_600_000_000_000;
        Self(Histogram::new_with_bounds(1, HOUR_NS, 3).expect("valid histogram bounds"))
    }
}

impl Latencies {
    pub fn record(&mut self, latency: Duration) {
        let nanos = u64::try_from(latency.as_nanos()).unwrap_or(u64::MAX);
        self.0.saturating_record(nanos);
    }

    /// The median, the 99th and 99.9th percentiles and the largest, each within 0.1%.
    pub fn summary(&self) -> Latency {
        if self.0.is_empty() {
            return Latency::default();
        }
        let us = |nanos: u64| nanos as f64 / 1e3;
        Latency {
            count: self.0.len() as usize,
            p50_us: us(self.0.value_at_quantile(0.5)),
            p99_us: us(self.0.value_at_quantile(0.99)),
            p999_us: us(self.0.value_at_quantile(0.999)),
            max_us: us(self.0.max()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_within_a_thousandth_and_memory_does_not_grow() {
        let mut latencies = Latencies::default();
        assert_eq!(latencies.summary().count, 0);
        // 1..=1000 µs, each once: the median 500 µs, the 99th percentile 990 µs.
        for us in 1..=1000u64 {
            latencies.record(Duration::from_micros(us));
        }
        let size = latencies.0.distinct_values();
        for _ in 0..100 {
            for us in 1..=1000u64 {
                latencies.record(Duration::from_micros(us));
            }
        }
        assert_eq!(
            latencies.0.distinct_values(),
            size,
            "no new buckets for the same values"
        );
        let summary = latencies.summary();
        assert_eq!(summary.count, 101_000);
        let close = |got: f64, want: f64| (got - want).abs() <= want * 1e-3;
        assert!(close(summary.p50_us, 500.0), "{summary:?}");
        assert!(close(summary.p99_us, 990.0), "{summary:?}");
        assert!(close(summary.p999_us, 999.0), "{summary:?}");
        assert!(close(summary.max_us, 1000.0), "{summary:?}");
        // Past the hour: counted, as an hour.
        latencies.record(Duration::from_secs(86_400));
        assert!(
            close(latencies.summary().max_us, 3.6e9),
            "{:?}",
            latencies.summary()
        );
    }
}
