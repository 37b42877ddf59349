//! [`Recorder`]: a rosbag2-style bag folder that `ros2 bag info/play`, rosbags, Foxglove and
//! `dac bag rebuild` open: `<dir>/metadata.yaml` and `<dir>/<name>_0.mcap`, `<name>_1.mcap`, ...
//! (`<name>` is the folder's name), split by size or by duration as `ros2 bag record
//! --max-bag-size / --max-bag-duration` split theirs.
//!
//! Crash safety. MCAP holds messages in chunks, and a chunk reaches the disk only when it is
//! closed. The recorder closes the open chunk once `flush_interval` has passed since the last
//! close: on the next write, or on [`Recorder::tick`], which an owner that may go quiet calls
//! from its loop. A crash (SIGKILL, power aside: files are synced only when they are finished)
//! thus loses at most the last `flush_interval` of messages and leaves:
//! - every finished file whole (summary and footer), and metadata.yaml describing exactly those
//!   files: it is rewritten, atomically, when the recorder starts, at each split and at
//!   [`Recorder::finish`];
//! - the file being written without its summary: `dac bag rebuild` and `dac bag info` read it up to its
//!   last complete chunk and say how many bytes they could not read; rosbags and `ros2 bag` read
//!   the files metadata.yaml lists (`ros2 bag reindex` would add the last one).
//!
//! Times: a message's MCAP log_time is when it was recorded (as rosbag2's is its receive time),
//! given by the caller in ns since the epoch (see [`super::now_ns`]); its publish_time is the stamp of
//! its header.

use super::cdr;
use super::metadata::{BagMetadata, FileEntry, TopicEntry};
use super::qos::Qos;
use super::schema;
use super::time::{TimeRange, stamp_ns};
use crate::protocol::msgs::{self, Header, RosMessage};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Chunk compression inside the .mcap files (all three are read by every MCAP reader).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    None,
    Zstd,
    Lz4,
}

#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// Start a new file once the current one has reached this many bytes (checked before each
    /// write, so a file ends at the first message past the bound).
    pub max_bag_size: Option<u64>,
    /// Start a new file before a message whose log time is this far past the file's first.
    pub max_bag_duration: Option<Duration>,
    /// The open chunk is closed (reaches the disk) at least this often while messages come.
    pub flush_interval: Duration,
    pub compression: Compression,
    /// A chunk is also closed once it holds this many bytes (before compression).
    pub chunk_size: u64,
}

impl Default for RecorderOptions {
    /// No split, a flush every second, zstd chunks of up to 768 KiB (rosbag2's MCAP defaults).
    fn default() -> Self {
        Self {
            max_bag_size: None,
            max_bag_duration: None,
            flush_interval: Duration::from_secs(1),
            compression: Compression::Zstd,
            chunk_size: 768 * 1024,
        }
    }
}

/// A message type the recorder can write: its header's stamp, where it has one, becomes the
/// MCAP publish time (else the log time does).
pub trait Stamped: RosMessage + Serialize {
    fn header(&self) -> Option<&Header>;
}

macro_rules! stamped {
    ($($t:ident),*) => {
        $(impl Stamped for msgs::$t {
            fn header(&self) -> Option<&Header> {
                Some(&self.header)
            }
        })*
    };
}
stamped!(
    Observation,
    Reward,
    Action,
    TransitionMsg,
    EnvInfo,
    LearnerStats,
    JointState
);

macro_rules! unstamped {
    ($($t:ident),*) => {
        $(impl Stamped for msgs::$t {
            fn header(&self) -> Option<&Header> {
                None
            }
        })*
    };
}
unstamped!(Float64MultiArray, Float64, Bool);

/// A topic added to a [`Recorder`], typed by its message so that a write cannot mix them up.
pub struct Topic<M> {
    index: usize,
    message: PhantomData<fn(M)>,
}

impl<M> Clone for Topic<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for Topic<M> {}

struct TopicState {
    name: String,
    type_name: &'static str,
    schema: String,
    qos_yaml: String,
    /// Messages in the finished files.
    finished_count: u64,
    sequence: u32,
    /// The caller gives each message's sequence: its index in the run ([`RUN_INDEX`]).
    indexed: bool,
}

/// The .mcap file being written.
struct OpenFile {
    writer: mcap::Writer<BufWriter<File>>,
    /// The same file, for its size.
    file: File,
    entry: FileEntry,
    /// The MCAP channel id and the message count of each topic in this file.
    channels: Vec<(u16, u64)>,
    last_flush: Instant,
}

/// The channel metadata key that says what a channel's message sequences are.
pub const SEQUENCE_KEY: &str = "dac.sequence";
/// Its value for a channel whose sequences are the messages' indices in the run (low 32 bits):
/// the transitions, so that a resume lines bags up with a checkpoint by index, not by count.
pub const RUN_INDEX: &str = "index_in_run";

/// Writes a bag folder; see the module documentation. Dropping it finishes the bag as
/// [`Recorder::finish`] does, errors aside.
pub struct Recorder {
    dir: PathBuf,
    name: String,
    options: RecorderOptions,
    topics: Vec<TopicState>,
    finished: Vec<FileEntry>,
    /// None once finished.
    open: Option<OpenFile>,
}

impl Recorder {
    /// Starts a bag in `dir`, which must not exist yet or be empty (as `ros2 bag record -o`).
    pub fn create(dir: &Path, options: RecorderOptions) -> Result<Self> {
        if dir
            .read_dir()
            .is_ok_and(|mut entries| entries.next().is_some())
        {
            bail!(
                "bag folder {} already exists and is not empty",
                dir.display()
            );
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create bag folder {}", dir.display()))?;
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .with_context(|| format!("bag folder {} has no usable name", dir.display()))?
            .to_string();
        let mut recorder = Self {
            dir: dir.to_path_buf(),
            name,
            options,
            topics: Vec::new(),
            finished: Vec::new(),
            open: None,
        };
        recorder.write_metadata()?;
        recorder.open = Some(recorder.open_file()?);
        Ok(recorder)
    }

    /// The bag folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds a topic ("/dac/stats") of message type `M` with the QoS it is offered with; each
    /// message's MCAP sequence counts the topic's messages in the bag.
    pub fn add_topic<M: Stamped>(&mut self, name: &str, qos: Qos) -> Result<Topic<M>> {
        self.add(name, qos, false)
    }

    /// Adds a topic ("/dac/transitions") whose messages are written with
    /// [`Recorder::write_indexed`]: each one's MCAP sequence is its index in the run (the low
    /// 32 bits), which its channel's metadata says ([`SEQUENCE_KEY`]: [`RUN_INDEX`]).
    pub fn add_indexed_topic<M: Stamped>(&mut self, name: &str, qos: Qos) -> Result<Topic<M>> {
        self.add(name, qos, true)
    }

    fn add<M: Stamped>(&mut self, name: &str, qos: Qos, indexed: bool) -> Result<Topic<M>> {
        if self.topics.iter().any(|t| t.name == name) {
            bail!("topic {name} is already recorded");
        }
        let topic = TopicState {
            name: name.into(),
            type_name: M::NAME,
            schema: schema::ros2msg(M::NAME)?,
            qos_yaml: qos.to_rosbag2_yaml(),
            finished_count: 0,
            sequence: 0,
            indexed,
        };
        let open = self.open.as_mut().context("the recorder is finished")?;
        open.channels
            .push((add_channel(&mut open.writer, &topic)?, 0));
        self.topics.push(topic);
        Ok(Topic {
            index: self.topics.len() - 1,
            message: PhantomData,
        })
    }

    /// Records `message` on `topic` with `log_time` (ns since the epoch: when it was received
    /// or made). Splits the file first if it has reached a bound, and closes the chunk after
    /// if `flush_interval` has passed.
    pub fn write<M: Stamped>(&mut self, topic: Topic<M>, message: &M, log_time: u64) -> Result<()> {
        self.write_message(topic, message, log_time, None)
    }

    /// Records `message` as [`Recorder::write`] does, on a topic of [`Recorder::add_indexed_topic`],
    /// with `index` (its index in the run) as its sequence.
    pub fn write_indexed<M: Stamped>(
        &mut self,
        topic: Topic<M>,
        message: &M,
        log_time: u64,
        index: u64,
    ) -> Result<()> {
        // The low 32 bits: MCAP's sequence is a u32 (the reader unwraps it, as it only grows).
        self.write_message(topic, message, log_time, Some(index as u32))
    }

    fn write_message<M: Stamped>(
        &mut self,
        topic: Topic<M>,
        message: &M,
        log_time: u64,
        index: Option<u32>,
    ) -> Result<()> {
        if self.split_due(log_time)? {
            self.split()?;
        }
        let state = self
            .topics
            .get_mut(topic.index)
            .context("a topic of another recorder")?;
        if state.indexed != index.is_some() {
            bail!(
                "{} is {}an indexed topic: write it with write{}",
                state.name,
                if state.indexed { "" } else { "not " },
                if state.indexed { "_indexed" } else { "" }
            );
        }
        let data =
            cdr::encode(message).with_context(|| format!("{} on {}", M::NAME, state.name))?;
        let open = self.open.as_mut().context("the recorder is finished")?;
        let (channel_id, count) = open
            .channels
            .get_mut(topic.index)
            .context("a topic of another recorder")?;
        let header = mcap::records::MessageHeader {
            channel_id: *channel_id,
            sequence: index.unwrap_or(state.sequence),
            log_time,
            publish_time: message.header().map_or(log_time, stamp_ns),
        };
        open.writer
            .write_to_known_channel(&header, &data)
            .with_context(|| format!("cannot write to {}", open.entry.path))?;
        state.sequence = state.sequence.wrapping_add(1);
        *count += 1;
        open.entry.message_count += 1;
        open.entry.time_range.add(log_time);
        self.tick()
    }

    /// Closes the open chunk if `flush_interval` has passed since the last close, so that what
    /// was written is on disk. Cheap: call it from the owner's loop.
    pub fn tick(&mut self) -> Result<()> {
        let Some(open) = self.open.as_mut() else {
            return Ok(());
        };
        if open.last_flush.elapsed() >= self.options.flush_interval {
            open.writer
                .flush()
                .with_context(|| format!("cannot flush {}", open.entry.path))?;
            open.last_flush = Instant::now();
        }
        Ok(())
    }

    /// Finishes the open file (summary, footer) and writes the final metadata.yaml; returns it.
    pub fn finish(mut self) -> Result<BagMetadata> {
        self.close_file()?;
        self.write_metadata()?;
        Ok(self.metadata())
    }

    fn split_due(&self, log_time: u64) -> Result<bool> {
        let open = self.open.as_ref().context("the recorder is finished")?;
        let Some((first, _)) = open.entry.time_range.0 else {
            return Ok(false);
        };
        let too_long = self
            .options
            .max_bag_duration
            .is_some_and(|d| log_time.saturating_sub(first) >= d.as_nanos() as u64);
        let too_big = match self.options.max_bag_size {
            Some(bound) => {
                open.file
                    .metadata()
                    .with_context(|| format!("cannot stat {}", open.entry.path))?
                    .len()
                    >= bound
            }
            None => false,
        };
        Ok(too_long || too_big)
    }

    fn split(&mut self) -> Result<()> {
        self.close_file()?;
        self.write_metadata()?;
        self.open = Some(self.open_file()?);
        Ok(())
    }

    fn open_file(&self) -> Result<OpenFile> {
        let relative = format!("{}_{}.mcap", self.name, self.finished.len());
        let path = self.dir.join(&relative);
        let file =
            File::create_new(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let compression = match self.options.compression {
            Compression::None => None,
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("dac {}", crate::VERSION))
            .compression(compression)
            .chunk_size(Some(self.options.chunk_size))
            // Compress on the writing thread: no worker threads beside the learner's.
            .compression_threads(0)
            .create(BufWriter::new(
                file.try_clone()
                    .with_context(|| format!("cannot reopen {}", path.display()))?,
            ))
            .with_context(|| format!("cannot start {}", path.display()))?;
        let channels = self
            .topics
            .iter()
            .map(|t| Ok((add_channel(&mut writer, t)?, 0)))
            .collect::<Result<Vec<_>>>()?;
        Ok(OpenFile {
            writer,
            file,
            entry: FileEntry {
                path: relative,
                message_count: 0,
                time_range: TimeRange::default(),
            },
            channels,
            last_flush: Instant::now(),
        })
    }

    /// Finishes the open file and counts it as finished.
    fn close_file(&mut self) -> Result<()> {
        let Some(mut open) = self.open.take() else {
            return Ok(());
        };
        let path = self.dir.join(&open.entry.path);
        open.writer
            .finish()
            .with_context(|| format!("cannot finish {}", path.display()))?;
        let mut stream = open.writer.into_inner();
        stream
            .flush()
            .with_context(|| format!("cannot write {}", path.display()))?;
        stream
            .get_ref()
            .sync_all()
            .with_context(|| format!("cannot sync {}", path.display()))?;
        for (topic, (_, count)) in self.topics.iter_mut().zip(&open.channels) {
            topic.finished_count += count;
        }
        self.finished.push(open.entry);
        Ok(())
    }

    /// The finished files and what they hold.
    fn metadata(&self) -> BagMetadata {
        let topics = self
            .topics
            .iter()
            .map(|t| TopicEntry {
                name: t.name.clone(),
                type_name: t.type_name.into(),
                offered_qos_profiles: t.qos_yaml.clone(),
                message_count: t.finished_count,
            })
            .collect();
        BagMetadata {
            topics,
            files: self.finished.clone(),
        }
    }

    fn write_metadata(&self) -> Result<()> {
        self.metadata().write(&self.dir)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.open.is_some() && self.close_file().is_ok() {
            let _ = self.write_metadata();
        }
    }
}

/// Registers a topic's schema and channel in an MCAP file (the writer shares equal schemas).
fn add_channel(writer: &mut mcap::Writer<BufWriter<File>>, topic: &TopicState) -> Result<u16> {
    let schema = writer
        .add_schema(topic.type_name, "ros2msg", topic.schema.as_bytes())
        .with_context(|| format!("schema of {}", topic.name))?;
    let mut metadata =
        BTreeMap::from([("offered_qos_profiles".to_string(), topic.qos_yaml.clone())]);
    if topic.indexed {
        metadata.insert(SEQUENCE_KEY.to_string(), RUN_INDEX.to_string());
    }
    writer
        .add_channel(schema, &topic.name, "cdr", &metadata)
        .with_context(|| format!("channel {}", topic.name))
}
