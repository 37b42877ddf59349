//! Which .mcap files, in which order, the paths a user gives stand for: a bag folder (the files
//! its metadata.yaml lists, then any other .mcap in it, which is how the file a crash left
//! unfinished is still read), a bare .mcap file, or several of either, in the order given.

use super::metadata;
use super::scan::{self, Channel, Message, Truncation};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One file to read.
#[derive(Debug, Clone, PartialEq)]
pub struct BagFile {
    pub path: PathBuf,
    /// Its message count as metadata.yaml gives it, if it does.
    pub listed_count: Option<u64>,
}

/// The files of `paths`, in reading order.
pub fn files(paths: &[PathBuf]) -> Result<Vec<BagFile>> {
    if paths.is_empty() {
        bail!("no bag given");
    }
    let mut out = Vec::new();
    for path in paths {
        if path.is_dir() {
            out.extend(folder_files(path)?);
        } else if path.exists() {
            out.push(BagFile {
                path: path.clone(),
                listed_count: None,
            });
        } else {
            bail!("{} does not exist", path.display());
        }
    }
    Ok(out)
}

/// What was read of one file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FileRead {
    pub path: PathBuf,
    pub messages: u64,
    /// Where and why reading stopped early, for a file cut off by a crash or damaged.
    pub truncation: Option<Truncation>,
    /// Messages lost to the truncation, where metadata.yaml tells how many the file held.
    pub unreadable_messages: Option<u64>,
    /// The channels the file declares.
    #[serde(skip)]
    pub channels: Vec<Channel>,
}

/// Reads every message of the files `paths` stand for, file after file, in file order.
pub fn read(
    paths: &[PathBuf],
    mut on_message: impl FnMut(Message) -> Result<()>,
) -> Result<Vec<FileRead>> {
    files(paths)?
        .into_iter()
        .map(|file| {
            let scanned = scan::scan(&file.path, &mut on_message)?;
            let unreadable_messages = scanned
                .truncation
                .as_ref()
                .and(file.listed_count)
                .map(|n| n.saturating_sub(scanned.messages));
            Ok(FileRead {
                path: file.path,
                messages: scanned.messages,
                truncation: scanned.truncation,
                unreadable_messages,
                channels: scanned.channels,
            })
        })
        .collect()
}

fn folder_files(dir: &Path) -> Result<Vec<BagFile>> {
    let listed = metadata::listed_files(dir)?.unwrap_or_default();
    let mut out = Vec::new();
    for entry in &listed {
        // rosbag2 wrote paths with the folder in front before version 4: the name is what counts.
        let name = Path::new(&entry.path).file_name().unwrap_or_default();
        let path = dir.join(name);
        if !path.is_file() {
            bail!(
                "{} lists {}, which is missing",
                dir.join(metadata::FILE_NAME).display(),
                path.display()
            );
        }
        out.push(BagFile {
            path,
            listed_count: entry.message_count,
        });
    }
    let mut unlisted: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap") && !out.iter().any(|f| &f.path == p))
        .collect();
    unlisted.sort_by_key(|p| split_index(p));
    out.extend(unlisted.into_iter().map(|path| BagFile {
        path,
        listed_count: None,
    }));
    if out.is_empty() {
        bail!("{} holds no .mcap file", dir.display());
    }
    Ok(out)
}

/// "bag_10.mcap" sorts as ("bag", 10): after "bag_9.mcap", as the recorder numbered them.
fn split_index(path: &Path) -> (String, u64, String) {
    let stem = path
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    match stem
        .rsplit_once('_')
        .and_then(|(base, n)| Some((base.to_string(), n.parse().ok()?)))
    {
        Some((base, n)) => (base, n, stem),
        None => (stem.clone(), 0, stem),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_files_sort_by_their_number() {
        let mut names: Vec<PathBuf> = ["b_10.mcap", "b_2.mcap", "b_0.mcap", "b_1.mcap"]
            .iter()
            .map(PathBuf::from)
            .collect();
        names.sort_by_key(|p| split_index(p));
        assert_eq!(
            names,
            ["b_0.mcap", "b_1.mcap", "b_2.mcap", "b_10.mcap"].map(PathBuf::from)
        );
    }

    #[test]
    fn missing_paths_and_empty_folders_are_errors() {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path().to_path_buf();
        assert!(
            files(&[dir.join("nope")])
                .unwrap_err()
                .to_string()
                .contains("does not exist")
        );
        assert!(
            files(std::slice::from_ref(&dir))
                .unwrap_err()
                .to_string()
                .contains("holds no .mcap file")
        );
        std::fs::write(
            dir.join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  relative_file_paths: [x_0.mcap]\n",
        )
        .unwrap();
        assert!(
            files(std::slice::from_ref(&dir))
                .unwrap_err()
                .to_string()
                .contains("which is missing")
        );
    }
}
