//! Reads one .mcap file from start to end, whole chunks only, so that a file a crash cut off
//! yields exactly the messages of its complete chunks.
//!
//! The mcap crate's linear reader is driven with whole-chunk records (`emit_chunks`): a chunk
//! is handed over only once all of its bytes are there, and its records are read (decompressed,
//! CRC-checked: [`ChunkReader`]) in full before any of its messages is passed on. Reading stops
//! at the first record that is cut off, does not parse or holds a message of an undeclared
//! channel; what follows is reported as unreadable rather than guessed at. The file is streamed: memory holds
//! one chunk at a time.

use super::chunk::ChunkReader;
use anyhow::{Context, Result, bail};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Serialize;
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// A channel as a file declares it: its topic and what its messages are.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub topic: String,
    /// The schema's name ("dac_msgs/msg/Transition"); empty for a channel without a schema.
    pub schema_name: String,
    /// The schema's definition as text when it is in rosbag2's "ros2msg" encoding (the .msg
    /// text and those of the types it uses), else None.
    pub ros2msg: Option<String>,
    /// "cdr" for ROS 2.
    pub message_encoding: String,
    /// Its metadata (rosbag2's "offered_qos_profiles", our "dac.sequence").
    pub metadata: std::collections::BTreeMap<String, String>,
}

/// One message: its channel, its sequence, its log time (ns) and its serialised bytes.
pub struct Message<'a> {
    pub channel: &'a Channel,
    pub sequence: u32,
    pub log_time: u64,
    pub data: &'a [u8],
}

/// Where a file stops being readable, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Truncation {
    /// Bytes up to the end of the last complete record.
    pub readable_bytes: u64,
    pub unreadable_bytes: u64,
    /// What the reader met there (e.g. a record longer than what is left of the file).
    pub reason: String,
}

/// What a scan read.
#[derive(Debug, Clone, PartialEq)]
pub struct Scanned {
    pub messages: u64,
    pub truncation: Option<Truncation>,
    /// The channels the file declares (as far as it could be read), with or without messages.
    pub channels: Vec<Channel>,
}

/// Calls `on_message` for each message of the file at `path` in file order, up to its first
/// unreadable record. A file that is not MCAP at all is an error; one that is MCAP but cut off
/// (or damaged further on) is read as far as it goes, and one cut in its summary has every
/// message read and still counts as truncated.
pub fn scan(path: &Path, mut on_message: impl FnMut(Message) -> Result<()>) -> Result<Scanned> {
    let mut file =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let size = file
        .metadata()
        .with_context(|| format!("cannot stat {}", path.display()))?
        .len();
    if !has_magic(&mut file, path)? {
        let reason = "cut off within the MCAP magic".to_string();
        return Ok(Scanned {
            messages: 0,
            truncation: Some(Truncation {
                readable_bytes: 0,
                unreadable_bytes: size,
                reason,
            }),
            channels: Vec::new(),
        });
    }
    let limit = usize::try_from(size).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_skip_start_magic(true)
            .with_record_length_limit(limit),
    );
    let mut chunks = ChunkReader::new().context("cannot start a zstd decompressor")?;
    let mut schemas: HashMap<u16, (String, Option<String>)> = HashMap::new();
    let mut channels: HashMap<u16, Channel> = HashMap::new();
    // Bytes handed to the reader; it asks for exactly what the next record needs, so after a
    // record this is where that record ends.
    let mut fed = mcap::MAGIC.len() as u64;
    let mut readable = fed;
    let mut messages = 0;
    let mut past_data_end = false;
    let failure = loop {
        let event = match reader.next_event() {
            None => break None,
            Some(Err(e)) => break Some(e.to_string()),
            Some(Ok(event)) => event,
        };
        let (opcode, data) = match event {
            LinearReadEvent::ReadRequest(need) => {
                let buffer = reader.insert(need);
                let read = file
                    .read(buffer)
                    .with_context(|| format!("cannot read {}", path.display()))?;
                reader.notify_read(read);
                fed += read as u64;
                continue;
            }
            LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let record = match mcap::parse_record(opcode, data) {
            Ok(record) => record,
            Err(e) => break Some(e.to_string()),
        };
        let records = if let Record::Chunk { header, data } = &record {
            match chunks.records(header, data) {
                Ok(records) => records,
                Err(reason) => break Some(reason),
            }
        } else {
            vec![record]
        };
        if past_data_end {
            // The summary only repeats what the data section said; read on to check the end.
            readable = fed;
            continue;
        }
        for record in &records {
            match record {
                Record::Schema { header, data } => {
                    let ros2msg = (header.encoding == "ros2msg")
                        .then(|| String::from_utf8_lossy(data).into_owned());
                    schemas.insert(header.id, (header.name.clone(), ros2msg));
                }
                Record::Channel(c) => {
                    let (schema_name, ros2msg) =
                        schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    channels.insert(
                        c.id,
                        Channel {
                            topic: c.topic.clone(),
                            schema_name,
                            ros2msg,
                            message_encoding: c.message_encoding.clone(),
                            metadata: c.metadata.clone(),
                        },
                    );
                }
                _ => {}
            }
        }
        // Checked before any message is passed on: a chunk is taken whole or not at all.
        let undeclared = records.iter().find_map(|r| match r {
            Record::Message { header, .. } if !channels.contains_key(&header.channel_id) => {
                Some(header.channel_id)
            }
            _ => None,
        });
        if let Some(id) = undeclared {
            break Some(format!(
                "a message names channel {id}, which the file never declared"
            ));
        }
        readable = fed;
        for record in records {
            match record {
                Record::Message { header, data } => {
                    messages += 1;
                    on_message(Message {
                        channel: &channels[&header.channel_id],
                        sequence: header.sequence,
                        log_time: header.log_time,
                        data: &data,
                    })?;
                }
                Record::DataEnd(_) => past_data_end = true,
                _ => {}
            }
        }
    };
    let truncation = failure.map(|reason| Truncation {
        readable_bytes: readable,
        unreadable_bytes: size - readable,
        reason,
    });
    let mut channels: Vec<(u16, Channel)> = channels.into_iter().collect();
    channels.sort_by_key(|(id, _)| *id);
    Ok(Scanned {
        messages,
        truncation,
        channels: channels.into_iter().map(|(_, c)| c).collect(),
    })
}

/// Whether the file starts with the MCAP magic; an error if it does not. A file too short to
/// hold the magic but matching as far as it goes is one a crash cut right at its start (false).
fn has_magic(file: &mut std::fs::File, path: &Path) -> Result<bool> {
    let mut start = Vec::with_capacity(mcap::MAGIC.len());
    file.by_ref()
        .take(mcap::MAGIC.len() as u64)
        .read_to_end(&mut start)
        .with_context(|| format!("cannot read {}", path.display()))?;
    if !mcap::MAGIC.starts_with(&start) {
        bail!(
            "{} is not an MCAP file (it does not start with the MCAP magic)",
            path.display()
        );
    }
    Ok(start.len() == mcap::MAGIC.len())
}
