//! `dac bag info`: what a bag holds, read from its files themselves (so that the file a crash
//! left without a summary counts too): topics with their types and message counts, the files,
//! the time range, which files could not be read to their end, and which dac_msgs schemas
//! differ from this build's (a bag written by another version: its messages of those types may
//! not decode as this build's).

use super::bag::{self, FileRead};
use super::scan::Channel;
use super::schema;
use super::time::TimeRange;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicInfo {
    pub name: String,
    /// The schema name ("dac_msgs/msg/Transition"); empty for a channel without one.
    pub type_name: String,
    pub messages: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BagInfo {
    /// Topics with at least one message, in the order they first appear.
    pub topics: Vec<TopicInfo>,
    pub files: Vec<FileRead>,
    pub messages: u64,
    /// First and last log time, ns since the epoch.
    pub time_range: TimeRange,
    pub duration_ns: u64,
    pub truncated: bool,
    /// The dac_msgs types whose schema in the bag (on any channel, with messages or not) is
    /// not this build's definition (msg/), each once.
    pub stale_schemas: Vec<String>,
}

/// Reads the bags at `paths` (folders or .mcap files) and tells what they hold.
pub fn info(paths: &[PathBuf]) -> anyhow::Result<BagInfo> {
    let mut topics: Vec<TopicInfo> = Vec::new();
    let mut time_range = TimeRange::default();
    let files = bag::read(paths, |message| {
        time_range.add(message.log_time);
        let channel = message.channel;
        match topics
            .iter_mut()
            .find(|t| t.name == channel.topic && t.type_name == channel.schema_name)
        {
            Some(topic) => topic.messages += 1,
            None => topics.push(TopicInfo {
                name: channel.topic.clone(),
                type_name: channel.schema_name.clone(),
                messages: 1,
            }),
        }
        Ok(())
    })?;
    let mut stale_schemas: Vec<String> = files
        .iter()
        .flat_map(|f| &f.channels)
        .filter(|c| schema_is_current(c) == Some(false))
        .map(|c| c.schema_name.clone())
        .collect();
    stale_schemas.sort_unstable();
    stale_schemas.dedup();
    Ok(BagInfo {
        stale_schemas,
        messages: topics.iter().map(|t| t.messages).sum(),
        truncated: files.iter().any(|f| f.truncation.is_some()),
        duration_ns: time_range.duration_ns(),
        topics,
        files,
        time_range,
    })
}

/// Whether `channel`'s schema is this build's definition of its dac_msgs type.
fn schema_is_current(channel: &Channel) -> Option<bool> {
    if !channel.schema_name.starts_with("dac_msgs/") {
        return None;
    }
    let current = schema::ros2msg(&channel.schema_name).ok()?;
    Some(channel.ros2msg.as_deref() == Some(current.as_str()))
}
