//! `dac bag info`: what a bag holds, read from its files themselves (so that the file a crash
//! left without a summary counts too): topics with their types and message counts, the files,
//! the time range, and which files could not be read to their end.

use super::bag::{self, FileRead};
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
    Ok(BagInfo {
        messages: topics.iter().map(|t| t.messages).sum(),
        truncated: files.iter().any(|f| f.truncation.is_some()),
        duration_ns: time_range.duration_ns(),
        topics,
        files,
        time_range,
    })
}
