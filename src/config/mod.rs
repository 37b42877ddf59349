//! The TOML config of a run (`dac train`, `dac learner`): a `[train]` table for the run and a
//! `[dac]` table for the learner, every key defaulted to the paper's setting, the task's own
//! defaults from [`tasks`]. Unknown keys and bad values are errors that name the key.

pub mod tasks;

use crate::algorithm::{Alpha, Backend, DacConfig};
use crate::env::{ModelTask, TASK_IDS, Task};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tasks::task_defaults;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// A task id; with `task_file`, the task file's name (set when the config is resolved).
    pub task: String,
    /// A MuJoCo model's task file (TOML) instead of a task id.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task_file: Option<PathBuf>,
    /// The model the task file is for (default: the task file's own `model`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// Env steps to train for.
    pub steps: u64,
    pub seed: u64,
    /// Uniform random actions in [-1, 1] for this many first env steps (None: the authors'
    /// 1000, or 10000 for HalfCheetah and Ant).
    pub warmup_steps: Option<u64>,
    /// Updates start once the buffer holds this many transitions.
    pub learning_starts: u64,
    /// Gradient updates per env step (0 switches learning off).
    pub updates_per_step: u32,
    /// Evaluate (one deterministic episode on a separate env) every this many env steps.
    pub eval_interval: u64,
    pub replay_capacity: usize,
    /// Write a checkpoint every this many env steps (0: only at the end).
    pub checkpoint_interval: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            task: "InvertedPendulum-v5".into(),
            task_file: None,
            model: None,
            steps: 20_000,
            seed: 0,
            warmup_steps: None,
            learning_starts: 1000,
            updates_per_step: 1,
            eval_interval: 1000,
            replay_capacity: 1_000_000,
            checkpoint_interval: 0,
        }
    }
}

impl TrainConfig {
    /// `warmup_steps`, else the task's default (1000 for a task of no id; a task file's own
    /// default is written into `warmup_steps` when the config is resolved).
    pub fn warmup(&self) -> u64 {
        self.warmup_steps
            .unwrap_or_else(|| task_defaults(&self.task).map_or(1000, |d| d.warmup_steps))
    }

    /// The task to make envs of: the task file's (read and checked against its model again),
    /// else the task id's.
    pub fn env_task(&self) -> Result<Task> {
        Task::resolve(&self.task, self.task_file.as_deref(), self.model.as_deref())
            .context("train.task")
    }
}

/// The whole config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    #[serde(default)]
    pub train: TrainConfig,
    /// `[dac]` as written (checked against [`DacConfig`] once the task has supplied the
    /// default reward_scale).
    #[serde(default)]
    pub dac: toml::Table,
}

/// Command-line overrides on top of the file.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub task: Option<String>,
    /// `--task-file` and `--model`: a MuJoCo model as the task.
    pub task_file: Option<PathBuf>,
    pub model: Option<PathBuf>,
    pub steps: Option<u64>,
    pub seed: Option<u64>,
    pub alpha: Option<Alpha>,
    /// `--algo sac`: alpha = 1.
    pub sac: bool,
    pub backend: Option<Backend>,
}

/// A run's whole configuration, resolved: flags over the file over the task's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub train: TrainConfig,
    pub dac: DacConfig,
}

pub fn resolve(file: Option<&Path>, overrides: &Overrides) -> Result<RunConfig> {
    let table = read(file)?;
    let origin = file
        .map(|p| format!("config {}", p.display()))
        .unwrap_or_else(|| "config".into());
    resolve_table(table, &origin, overrides)
}

/// A config file's TOML tree (an empty one without a file), before its keys are checked.
pub fn read(file: Option<&Path>) -> Result<toml::Table> {
    let Some(path) = file else {
        return Ok(toml::Table::new());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("config {}", path.display()))
}

/// The config file's TOML tree with each named key set (a ROS parameter: `task`, `seed`,
/// `alpha`, ... — the config's keys without their section).
pub fn set_keys(mut table: toml::Table, keys: Vec<(String, toml::Value)>) -> Result<toml::Table> {
    let train_keys = toml::Table::try_from(TrainConfig::default()).expect("the defaults serialise");
    for (key, value) in keys {
        let optional_train_keys = ["warmup_steps", "task_file", "model"];
        let section =
            if train_keys.contains_key(&key) || optional_train_keys.contains(&key.as_str()) {
                "train"
            } else if DAC_KEYS.contains(&key.as_str()) {
                "dac"
            } else {
                bail!(
                    "unknown parameter '{key}'; the parameters are the config keys: {}, {}",
                    train_keys.keys().cloned().collect::<Vec<_>>().join(", "),
                    DAC_KEYS.join(", ")
                );
            };
        let entry = table
            .entry(section)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(section_table) = entry else {
            bail!("[{section}] in the config is not a table")
        };
        section_table.insert(key, value);
    }
    Ok(table)
}

/// The keys of [dac] (DacConfig's fields).
const DAC_KEYS: [&str; 12] = [
    "alpha",
    "reward_scale",
    "gamma",
    "tau",
    "hidden",
    "batch_size",
    "learning_rate",
    "adam_epsilon",
    "policy_q",
    "alpha_control",
    "alpha_l2",
    "backend",
];

/// Resolves a config tree (from a file, ROS parameters, or both); `origin` names it in errors.
pub fn resolve_table(table: toml::Table, origin: &str, overrides: &Overrides) -> Result<RunConfig> {
    let config: Config = table.try_into().with_context(|| origin.to_string())?;
    let mut train = config.train;
    if let Some(task) = &overrides.task {
        train.task = task.clone();
    }
    if overrides.task_file.is_some() {
        train.task_file.clone_from(&overrides.task_file);
    }
    if overrides.model.is_some() {
        train.model.clone_from(&overrides.model);
    }
    train.steps = overrides.steps.unwrap_or(train.steps);
    train.seed = overrides.seed.unwrap_or(train.seed);
    // A task file's own learner defaults stand where a task id's registry entry would.
    let mut file_reward_scale = None;
    if let Some(task_file) = &train.task_file {
        let task = ModelTask::load(task_file, train.model.as_deref()).context("train.task_file")?;
        train.task.clone_from(&task.file.name);
        train.warmup_steps = train.warmup_steps.or(task.file.learner.warmup_steps);
        file_reward_scale = task.file.learner.reward_scale;
    } else if train.model.is_some() {
        bail!("train.model: a model needs its task file (--task-file or train.task_file)");
    } else if !TASK_IDS.contains(&train.task.as_str()) {
        bail!(
            "train.task: unknown task id '{}'; valid ids: {} (or a model with --task-file)",
            train.task,
            TASK_IDS.join(", ")
        );
    }
    if train.eval_interval == 0 || train.replay_capacity == 0 {
        bail!("train.eval_interval and train.replay_capacity must be at least 1");
    }

    let mut keys = config.dac;
    let file_alpha = keys.contains_key("alpha");
    keys.entry("reward_scale").or_insert(toml::Value::Float(
        file_reward_scale
            .or(task_defaults(&train.task).map(|d| d.reward_scale))
            .unwrap_or(DacConfig::default().reward_scale),
    ));
    let mut dac: DacConfig = keys.try_into().context("[dac]")?;
    if overrides.sac {
        let from_file = (file_alpha && dac.alpha != Alpha::SAC).then_some(dac.alpha);
        if let Some(alpha) = overrides.alpha.filter(|a| *a != Alpha::SAC).or(from_file) {
            bail!(
                "--algo sac means alpha = 1; it conflicts with alpha {alpha} (from --alpha or dac.alpha)"
            );
        }
        dac.alpha = Alpha::SAC;
    } else if let Some(alpha) = overrides.alpha {
        dac.alpha = alpha;
    }
    dac.backend = overrides.backend.unwrap_or(dac.backend);
    dac.validate().map_err(anyhow::Error::msg)?;
    Ok(RunConfig { train, dac })
}

/// Where the reward scale of `resolved` (resolved from `table`) came from, for the log: it
/// changes what is learned, and robots seldom have a task id.
pub fn reward_scale_origin(table: &toml::Table, resolved: &RunConfig) -> String {
    let set = table
        .get("dac")
        .and_then(|dac| dac.get("reward_scale"))
        .is_some();
    let task_file = resolved.train.task_file.as_ref().filter(|file| {
        crate::env::task_file::TaskFile::read(file).is_ok_and(|f| f.learner.reward_scale.is_some())
    });
    if set {
        "set by dac.reward_scale".into()
    } else if let Some(file) = task_file {
        format!("the task file {}'s [learner]", file.display())
    } else if task_defaults(&resolved.train.task).is_some() {
        format!("{}'s default", resolved.train.task)
    } else {
        "the default for a task of no id; set dac.reward_scale to the scale of your rewards".into()
    }
}

impl RunConfig {
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("the config serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_text(text: &str, overrides: &Overrides) -> Result<RunConfig> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("config.toml");
        std::fs::write(&path, text)?;
        resolve(Some(&path), overrides)
    }

    #[test]
    fn defaults_are_the_papers() {
        let r = resolve(
            None,
            &Overrides {
                task: Some("SparseHopper-v5".into()),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.dac.alpha, Alpha::Fixed(0.5));
        assert_eq!(r.dac.reward_scale, 25.0);
        assert_eq!(
            (r.dac.gamma, r.dac.tau, r.dac.batch_size),
            (0.99, 0.005, 256)
        );
        assert_eq!(r.dac.hidden, vec![256, 256]);
        assert_eq!(r.train.warmup(), 1000);
        let cheetah = resolve(
            None,
            &Overrides {
                task: Some("HalfCheetah-v5".into()),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(cheetah.train.warmup(), 10_000);
    }

    #[test]
    fn a_task_file_names_the_task_and_gives_its_learner_defaults() {
        let task_file = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/cartpole/task.toml");
        let overrides = Overrides {
            task_file: Some(task_file.clone()),
            ..Default::default()
        };
        let r = resolve(None, &overrides).unwrap();
        assert_eq!(r.train.task, "CartPoleBalance-v0");
        assert_eq!(r.dac.reward_scale, 1.0, "the task file's [learner]");
        assert_eq!(r.train.env_task().unwrap().name(), "CartPoleBalance-v0");
        let explicit = from_text("[dac]\nreward_scale = 3.0\n", &overrides).unwrap();
        assert_eq!(explicit.dac.reward_scale, 3.0, "[dac] over the task file");
        let back: RunConfig = toml::from_str(&r.to_toml()).unwrap();
        assert_eq!(back, r, "the task file travels with the config");
        let model_alone = Overrides {
            model: Some(task_file.with_file_name("cartpole.xml")),
            ..Default::default()
        };
        let err = format!("{:#}", resolve(None, &model_alone).unwrap_err());
        assert!(err.contains("needs its task file"), "{err}");
        let missing = Overrides {
            task_file: Some(task_file.with_file_name("missing.toml")),
            ..Default::default()
        };
        let err = format!("{:#}", resolve(None, &missing).unwrap_err());
        assert!(err.contains("cannot read task file"), "{err}");
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_key() {
        let err = format!(
            "{:#}",
            from_text("[dac]\nalpah = 0.3\n", &Overrides::default()).unwrap_err()
        );
        assert!(err.contains("alpah"), "{err}");
        let err = format!(
            "{:#}",
            from_text("[train]\nstpes = 3\n", &Overrides::default()).unwrap_err()
        );
        assert!(err.contains("stpes"), "{err}");
        let err = format!(
            "{:#}",
            from_text("[dac]\nalpha = 1.5\n", &Overrides::default()).unwrap_err()
        );
        assert!(err.contains("dac.alpha"), "{err}");
        let err = format!(
            "{:#}",
            from_text("[dac]\ngamma = \"high\"\n", &Overrides::default()).unwrap_err()
        );
        assert!(err.contains("gamma"), "{err}");
    }

    #[test]
    fn sac_is_alpha_one_and_conflicts_are_errors() {
        let sac = resolve(
            None,
            &Overrides {
                sac: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(sac.dac.alpha, Alpha::Fixed(1.0));
        assert!(
            resolve(
                None,
                &Overrides {
                    sac: true,
                    alpha: Some(Alpha::Fixed(0.5)),
                    ..Default::default()
                }
            )
            .is_err()
        );
        assert!(
            from_text(
                "[dac]\nalpha = \"adaptive\"\n",
                &Overrides {
                    sac: true,
                    ..Default::default()
                }
            )
            .is_err()
        );
        let adaptive = from_text("[dac]\nalpha = \"adaptive\"\n", &Overrides::default()).unwrap();
        assert_eq!(adaptive.dac.alpha, Alpha::Adaptive);
    }

    #[test]
    fn the_resolved_config_round_trips_through_toml() {
        let r = resolve(
            None,
            &Overrides {
                alpha: Some(Alpha::Adaptive),
                ..Default::default()
            },
        )
        .unwrap();
        let back: RunConfig = toml::from_str(&r.to_toml()).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn every_config_key_can_be_set_by_name() {
        let mut dac_keys: Vec<String> = toml::Table::try_from(DacConfig::default())
            .unwrap()
            .keys()
            .cloned()
            .collect();
        let mut listed: Vec<String> = DAC_KEYS.map(String::from).to_vec();
        dac_keys.sort();
        listed.sort();
        assert_eq!(dac_keys, listed, "DAC_KEYS lists DacConfig's fields");
        let keys = vec![
            ("seed".into(), toml::Value::Integer(3)),
            ("alpha".into(), toml::Value::String("adaptive".into())),
            ("warmup_steps".into(), toml::Value::Integer(5)),
        ];
        let resolved = resolve_table(
            set_keys(toml::Table::new(), keys).unwrap(),
            "parameters",
            &Overrides::default(),
        )
        .unwrap();
        assert_eq!(
            (
                resolved.train.seed,
                resolved.dac.alpha,
                resolved.train.warmup_steps
            ),
            (3, Alpha::Adaptive, Some(5))
        );
        let err = set_keys(
            toml::Table::new(),
            vec![("bogus".into(), toml::Value::Integer(1))],
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("unknown parameter 'bogus'")
                && err.contains("task")
                && err.contains("alpha"),
            "{err}"
        );
        let bad = set_keys(
            toml::Table::new(),
            vec![("seed".into(), toml::Value::String("x".into()))],
        )
        .unwrap();
        assert!(
            format!(
                "{:#}",
                resolve_table(bad, "parameters", &Overrides::default()).unwrap_err()
            )
            .contains("seed")
        );
    }
}
