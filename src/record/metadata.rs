//! metadata.yaml, the file beside the .mcap files that makes a folder a rosbag2 bag: rosbag2
//! (`ros2 bag info/play`) and rosbags refuse a bag folder without it. Written in rosbag2's
//! format version 8 (the QoS profiles as a YAML string, which every rosbag2 release and rosbags
//! read), always whole into a temporary file that is then renamed, so that a crash leaves either
//! the old or the new one, never half of one.

use super::time::TimeRange;
use anyhow::{Context, Result, bail};
use std::path::Path;
use yaml_rust2::{Yaml, YamlEmitter, YamlLoader, yaml::Hash};

pub const FILE_NAME: &str = "metadata.yaml";

/// One .mcap file of a bag and what it holds (log times in ns since the epoch).
#[derive(Debug, Clone, PartialEq)]
pub struct FileEntry {
    /// Relative to the bag folder.
    pub path: String,
    pub message_count: u64,
    /// First and last log time.
    pub time_range: TimeRange,
}

/// One recorded topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicEntry {
    pub name: String,
    /// "pkg/msg/Type".
    pub type_name: String,
    /// rosbag2's YAML string of the offered QoS profiles.
    pub offered_qos_profiles: String,
    pub message_count: u64,
}

/// What metadata.yaml says: the topics and files it covers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BagMetadata {
    pub topics: Vec<TopicEntry>,
    pub files: Vec<FileEntry>,
}

fn int(value: u64) -> Result<Yaml> {
    Ok(Yaml::Integer(i64::try_from(value).with_context(|| {
        format!("{value} does not fit metadata.yaml's integers")
    })?))
}

fn map(entries: Vec<(&str, Yaml)>) -> Yaml {
    Yaml::Hash(
        entries
            .into_iter()
            .map(|(k, v)| (Yaml::String(k.into()), v))
            .collect::<Hash>(),
    )
}

fn string(s: &str) -> Yaml {
    Yaml::String(s.into())
}

/// rosbag2's starting_time and duration of a time range (0 and 0 when empty).
fn start_and_duration(range: TimeRange) -> Result<(Yaml, Yaml)> {
    let start = range.0.map_or(0, |(first, _)| first);
    Ok((
        map(vec![("nanoseconds_since_epoch", int(start)?)]),
        map(vec![("nanoseconds", int(range.duration_ns())?)]),
    ))
}

impl BagMetadata {
    /// The YAML text, keys in rosbag2's order.
    pub fn to_yaml(&self) -> Result<String> {
        let (starting_time, duration) = start_and_duration(
            self.files
                .iter()
                .fold(TimeRange::default(), |all, f| all.merge(f.time_range)),
        )?;
        let topics = self
            .topics
            .iter()
            .map(|t| {
                let metadata = map(vec![
                    ("name", string(&t.name)),
                    ("type", string(&t.type_name)),
                    ("serialization_format", string("cdr")),
                    ("offered_qos_profiles", string(&t.offered_qos_profiles)),
                    ("type_description_hash", string("")),
                ]);
                Ok(map(vec![
                    ("topic_metadata", metadata),
                    ("message_count", int(t.message_count)?),
                ]))
            })
            .collect::<Result<Vec<_>>>()?;
        let files = self
            .files
            .iter()
            .map(|f| {
                let (starting_time, duration) = start_and_duration(f.time_range)?;
                Ok(map(vec![
                    ("path", string(&f.path)),
                    ("starting_time", starting_time),
                    ("duration", duration),
                    ("message_count", int(f.message_count)?),
                ]))
            })
            .collect::<Result<Vec<_>>>()?;
        let info = map(vec![
            ("version", Yaml::Integer(8)),
            ("storage_identifier", string("mcap")),
            ("duration", duration),
            ("starting_time", starting_time),
            (
                "message_count",
                int(self.files.iter().map(|f| f.message_count).sum())?,
            ),
            ("topics_with_message_count", Yaml::Array(topics)),
            // MCAP compresses inside the file (chunk compression), which rosbag2 leaves out here.
            ("compression_format", string("")),
            ("compression_mode", string("")),
            (
                "relative_file_paths",
                Yaml::Array(self.files.iter().map(|f| string(&f.path)).collect()),
            ),
            ("files", Yaml::Array(files)),
            ("custom_data", Yaml::Null),
            ("ros_distro", string("")),
        ]);
        let mut text = String::new();
        YamlEmitter::new(&mut text)
            .dump(&map(vec![("rosbag2_bagfile_information", info)]))
            .context("YAML emitter")?;
        text.push('\n');
        Ok(text)
    }

    /// Replaces `<dir>/metadata.yaml` with this one.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(FILE_NAME);
        let temporary = dir.join(format!("{FILE_NAME}.tmp"));
        std::fs::write(&temporary, self.to_yaml()?)
            .with_context(|| format!("cannot write {}", temporary.display()))?;
        std::fs::rename(&temporary, &path).with_context(|| {
            format!(
                "cannot rename {} to {}",
                temporary.display(),
                path.display()
            )
        })
    }
}

/// A file metadata.yaml lists, with the message count it gives for it (if any).
#[derive(Debug, Clone, PartialEq)]
pub struct Listed {
    pub path: String,
    pub message_count: Option<u64>,
}

/// The files `<dir>/metadata.yaml` lists (relative_file_paths, in order), if the folder has one.
pub fn listed_files(dir: &Path) -> Result<Option<Vec<Listed>>> {
    let path = dir.join(FILE_NAME);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let docs = YamlLoader::load_from_str(&text)
        .with_context(|| format!("{} is not YAML", path.display()))?;
    let info = docs
        .first()
        .map(|d| &d["rosbag2_bagfile_information"])
        .unwrap_or(&Yaml::BadValue);
    let Some(paths) = info["relative_file_paths"].as_vec() else {
        bail!(
            "{} has no rosbag2_bagfile_information.relative_file_paths",
            path.display()
        );
    };
    let files = info["files"]
        .as_vec()
        .map(Vec::as_slice)
        .unwrap_or_default();
    paths
        .iter()
        .map(|p| {
            let relative = p.as_str().with_context(|| {
                format!("{}: relative_file_paths holds a non-string", path.display())
            })?;
            let entry = files.iter().find(|f| f["path"].as_str() == Some(relative));
            let message_count = entry
                .and_then(|f| f["message_count"].as_i64())
                .and_then(|n| u64::try_from(n).ok());
            Ok(Listed {
                path: relative.to_string(),
                message_count,
            })
        })
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> BagMetadata {
        BagMetadata {
            topics: vec![TopicEntry {
                name: "/dac/transitions".into(),
                type_name: "dac_msgs/msg/Transition".into(),
                offered_qos_profiles: crate::record::Qos::default().to_rosbag2_yaml(),
                message_count: 5,
            }],
            files: vec![
                FileEntry {
                    path: "b_0.mcap".into(),
                    message_count: 3,
                    time_range: TimeRange(Some((100, 150))),
                },
                FileEntry {
                    path: "b_1.mcap".into(),
                    message_count: 2,
                    time_range: TimeRange(Some((160, 400))),
                },
            ],
        }
    }

    #[test]
    fn the_yaml_has_rosbag2s_fields_and_totals() {
        let docs = YamlLoader::load_from_str(&sample().to_yaml().unwrap()).unwrap();
        let info = &docs[0]["rosbag2_bagfile_information"];
        assert_eq!(info["version"].as_i64(), Some(8));
        assert_eq!(info["storage_identifier"].as_str(), Some("mcap"));
        assert_eq!(
            info["starting_time"]["nanoseconds_since_epoch"].as_i64(),
            Some(100)
        );
        assert_eq!(info["duration"]["nanoseconds"].as_i64(), Some(300));
        assert_eq!(info["message_count"].as_i64(), Some(5));
        let topic = &info["topics_with_message_count"][0];
        assert_eq!(
            topic["topic_metadata"]["type"].as_str(),
            Some("dac_msgs/msg/Transition")
        );
        assert_eq!(
            topic["topic_metadata"]["serialization_format"].as_str(),
            Some("cdr")
        );
        let qos = YamlLoader::load_from_str(
            topic["topic_metadata"]["offered_qos_profiles"]
                .as_str()
                .unwrap(),
        )
        .unwrap();
        assert_eq!(
            qos[0][0]["depth"].as_i64(),
            Some(10),
            "the QoS is a YAML string, as rosbag2 writes it"
        );
        assert_eq!(
            info["files"][1]["duration"]["nanoseconds"].as_i64(),
            Some(240)
        );
        assert_eq!(info["files"][1]["message_count"].as_i64(), Some(2));
    }

    #[test]
    fn written_metadata_lists_its_files() {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        assert_eq!(listed_files(dir).unwrap(), None);
        sample().write(dir).unwrap();
        let listed = listed_files(dir).unwrap().unwrap();
        assert_eq!(
            listed,
            vec![
                Listed {
                    path: "b_0.mcap".into(),
                    message_count: Some(3)
                },
                Listed {
                    path: "b_1.mcap".into(),
                    message_count: Some(2)
                }
            ]
        );
        std::fs::write(
            dir.join(FILE_NAME),
            "rosbag2_bagfile_information: {version: 8}\n",
        )
        .unwrap();
        assert!(
            listed_files(dir)
                .unwrap_err()
                .to_string()
                .contains("relative_file_paths")
        );
    }
}
