//! Message times as MCAP and rosbag2 hold them: ns since the epoch.

use crate::protocol::msgs::{Header, Time};
use serde::Serialize;
use std::time::{SystemTime, UNIX_EPOCH};

/// Now: a message's log time as rosbag2 sets it (its receive time).
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// A header's stamp (0 before the epoch): a message's publish time.
pub fn stamp_ns(header: &Header) -> u64 {
    u64::try_from(header.stamp.sec).map_or(0, |sec| {
        sec * 1_000_000_000 + u64::from(header.stamp.nanosec)
    })
}

/// A header stamped `ns` since the epoch (the inverse of [`stamp_ns`]), with no frame.
pub fn header_at(ns: u64) -> Header {
    Header {
        stamp: Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        },
        frame_id: String::new(),
    }
}

/// The first and last of some times; None before the first.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TimeRange(pub Option<(u64, u64)>);

impl TimeRange {
    pub fn add(&mut self, t: u64) {
        self.0 = Some(
            self.0
                .map_or((t, t), |(first, last)| (first.min(t), last.max(t))),
        );
    }

    pub fn merge(self, other: TimeRange) -> TimeRange {
        match (self.0, other.0) {
            (Some((a, b)), Some((c, d))) => TimeRange(Some((a.min(c), b.max(d)))),
            (one, other) => TimeRange(one.or(other)),
        }
    }

    /// Last minus first (0 when empty).
    pub fn duration_ns(&self) -> u64 {
        self.0.map_or(0, |(first, last)| last - first)
    }
}
