//! A Minari dataset (Farama's successor to D4RL) in its "arrow" storage, as Minari 0.5 writes
//! it and `minari.load_dataset` reads it:
//!
//! ```text
//! ROOT/<dataset id>/data/metadata.json        the dataset: ids, counts, spaces, format
//! ROOT/<dataset id>/data/<episode>/metadata.json   {"id", "total_steps"}
//! ROOT/<dataset id>/data/<episode>/part-0.arrow    Arrow IPC: one row a step, one more
//! ```
//!
//! An episode's file has T + 1 rows for its T steps: `observations` (the T + 1 observations,
//! fixed-size lists of float32), `actions` (float32 lists, in [-1, 1]), `rewards` (float64),
//! `terminations` and `truncations` (bool), the last four padded with a zero row, which Minari
//! drops. An episode is a run of transitions of one env that follow each other (the same
//! episode, the next step, its observation the one before's next); a bag that starts or ends
//! mid-episode gives that part of it, and a step lost in a rebuild splits an episode in two.

use super::shapes;
use crate::transition::Transition;
use anyhow::{Context, Result, bail, ensure};
use arrow_array::{
    ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, RecordBatch,
};
use arrow_ipc::writer::FileWriter;
use arrow_schema::{DataType, Field, Schema};
use serde_json::json;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The Minari version whose layout this writes (its datasets load in Minari 0.5.x).
pub const MINARI_VERSION: &str = "0.5.4";

/// Writes `transitions` as the Minari dataset `dataset_id` (`[namespace/]name-vN`) under the
/// datasets root `root` (what MINARI_DATASETS_PATH names); returns its data folder. The
/// dataset must not exist yet.
pub fn write_minari(transitions: &[Transition], root: &Path, dataset_id: &str) -> Result<PathBuf> {
    check_dataset_id(dataset_id)?;
    let (o, a) = shapes(transitions)?;
    let data = root.join(dataset_id).join("data");
    ensure!(
        !data.exists(),
        "{} exists: a dataset is not written over",
        data.display()
    );
    let episodes = episodes(transitions);
    for (id, episode) in episodes.iter().enumerate() {
        let dir = data.join(id.to_string());
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        write_episode(&dir.join("part-0.arrow"), episode, o, a)?;
        let metadata = json!({"id": id, "total_steps": episode.len()});
        std::fs::write(dir.join("metadata.json"), metadata.to_string())?;
    }
    // Minari keeps the spaces as JSON strings in JSON (Python's, so infinities are words).
    let space = |size: usize, low: &str, high: &str| {
        let values = |v: &str| vec![v; size].join(", ");
        format!(
            r#"{{"type": "Box", "dtype": "float32", "shape": [{size}], "low": [{}], "high": [{}]}}"#,
            values(low),
            values(high)
        )
    };
    let metadata = json!({
        "dataset_id": dataset_id,
        "total_episodes": episodes.len(),
        "total_steps": transitions.len(),
        "data_format": "arrow",
        "observation_space": space(o, "-Infinity", "Infinity"),
        "action_space": space(a, "-1.0", "1.0"),
        "minari_version": MINARI_VERSION,
        "algorithm_name": "exported by dac bag export",
    });
    std::fs::write(data.join("metadata.json"), metadata.to_string())?;
    Ok(data)
}

/// Minari's `(namespace/)name-vN`, each part of letters, digits, `-` and `_`.
fn check_dataset_id(id: &str) -> Result<()> {
    let word = |s: &str| {
        !s.is_empty()
            && s.chars()
                .all(|c| c.is_alphanumeric() || c == '-' || c == '_')
    };
    let valid = id.rsplit_once("-v").is_some_and(|(path, version)| {
        !version.is_empty()
            && version.chars().all(|c| c.is_ascii_digit())
            && path.split('/').all(word)
    });
    if !valid {
        bail!("the dataset id {id:?} is not Minari's (namespace/)name-vN, e.g. dac/pendulum-v0");
    }
    Ok(())
}

/// The episodes of `transitions`, in the order they start: each a run of one env's
/// transitions that follow each other.
fn episodes(transitions: &[Transition]) -> Vec<Vec<&Transition>> {
    let mut episodes: Vec<Vec<&Transition>> = Vec::new();
    // Per env: the episode under way (its index in `episodes`).
    let mut open: HashMap<u32, usize> = HashMap::new();
    for t in transitions {
        let follows = open.get(&t.env_id).is_some_and(|&e| {
            let last = episodes[e].last().expect("episodes are never empty");
            last.episode == t.episode
                && last.step.checked_add(1) == Some(t.step)
                && bits(&last.next_observation) == bits(&t.observation)
        });
        if follows {
            episodes[open[&t.env_id]].push(t);
        } else {
            open.insert(t.env_id, episodes.len());
            episodes.push(vec![t]);
        }
        if t.terminated || t.truncated {
            open.remove(&t.env_id);
        }
    }
    episodes
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn write_episode(path: &Path, episode: &[&Transition], o: usize, a: usize) -> Result<()> {
    let first = episode.first().expect("episodes are never empty");
    let observations: Vec<f32> = first
        .observation
        .iter()
        .copied()
        .chain(
            episode
                .iter()
                .flat_map(|t| t.next_observation.iter().copied()),
        )
        .collect();
    // Every column but the observations has a zero row after the last step.
    let mut actions: Vec<f32> = episode.iter().flat_map(|t| t.action.clone()).collect();
    actions.extend(std::iter::repeat_n(0.0, a));
    let padded = |value: fn(&Transition) -> bool| -> BooleanArray {
        episode
            .iter()
            .map(|t| value(t))
            .chain([false])
            .map(Some)
            .collect()
    };
    let rewards: Float64Array = episode.iter().map(|t| t.reward).chain([0.0]).collect();
    let columns: Vec<(&str, ArrayRef)> = vec![
        ("observations", Arc::new(list(observations, o)?)),
        ("actions", Arc::new(list(actions, a)?)),
        ("rewards", Arc::new(rewards)),
        ("terminations", Arc::new(padded(|t| t.terminated))),
        ("truncations", Arc::new(padded(|t| t.truncated))),
    ];
    let schema = Arc::new(Schema::new(
        columns
            .iter()
            .map(|(name, array)| Field::new(*name, array.data_type().clone(), false))
            .collect::<Vec<_>>(),
    ));
    let batch = RecordBatch::try_new(
        schema.clone(),
        columns.into_iter().map(|(_, c)| c).collect(),
    )?;
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut writer = FileWriter::try_new(file, &schema)?;
    writer.write(&batch)?;
    writer.finish()?;
    Ok(())
}

/// Rows of `width` float32 values, as pyarrow's `list_(float32(), list_size=width)`.
fn list(values: Vec<f32>, width: usize) -> Result<FixedSizeListArray> {
    let item = Arc::new(Field::new("item", DataType::Float32, true));
    let width = i32::try_from(width).context("more values a row than Arrow lists hold")?;
    Ok(FixedSizeListArray::try_new(
        item,
        width,
        Arc::new(Float32Array::from(values)),
        None,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(env_id: u32, episode: u64, step: u32, end: bool) -> Transition {
        let obs = |s: u32| vec![env_id as f32, episode as f32, s as f32];
        Transition {
            env_id,
            episode,
            step,
            observation: obs(step),
            action: vec![0.5],
            reward: 1.0,
            next_observation: obs(step + 1),
            terminated: end,
            truncated: false,
        }
    }

    #[test]
    fn episodes_are_runs_of_one_envs_steps_that_follow_each_other() {
        let ts = [
            step(0, 0, 0, false),
            step(1, 0, 0, false),
            step(0, 0, 1, true),
            step(1, 0, 1, false),
            step(0, 1, 0, false),
            // Env 1 lost its step 2: what follows is another episode.
            step(1, 0, 3, false),
        ];
        let got: Vec<Vec<(u32, u32)>> = episodes(&ts)
            .iter()
            .map(|e| e.iter().map(|t| (t.env_id, t.step)).collect())
            .collect();
        assert_eq!(
            got,
            [
                vec![(0, 0), (0, 1)],
                vec![(1, 0), (1, 1)],
                vec![(0, 0)],
                vec![(1, 3)]
            ]
        );
    }

    #[test]
    fn a_dataset_id_must_be_minaris() {
        for good in ["dac/pendulum-v0", "pendulum-v12", "a/b/c_d-v1"] {
            assert!(check_dataset_id(good).is_ok(), "{good}");
        }
        for bad in [
            "pendulum",
            "pendulum-v",
            "/x-v0",
            "a b-v0",
            "x-v1.0",
            "../x-v0",
        ] {
            assert!(check_dataset_id(bad).is_err(), "{bad}");
        }
    }
}
