//! `dac experiment`: a grid of task x variant (alpha) x seed from one TOML file, each cell a
//! `dac train` run in a folder of its own, so that an experiment can span several sittings:
//! finished runs are skipped, interrupted ones resume from their last checkpoint (exactly as if
//! uninterrupted), the rest start fresh.
//!
//! ```toml
//! name = "maze"                 # runs go to <runs>/maze/<task>/<variant>/seed_<seed>/
//! tasks = ["FourRoomMaze-v0"]   # task ids, or task files (*.toml) of MuJoCo models
//! seeds = [0, 1, 2, 3, 4]
//! steps = 100000
//! report_steps = [10000, 50000, 100000]   # the summary table's (default: steps)
//! threads = 1                   # each run's (default 1)
//!
//! [[variants]]
//! name = "dac"
//! alpha = 0.5                   # a number in [0, 1] or "adaptive"; 1 is SAC
//!
//! [[variants]]
//! name = "sac"
//! alpha = 1.0
//!
//! [[references]]                # curves from elsewhere, drawn beside the variants (optional):
//! name = "sb3_sac"              # CSV files with env_steps and eval_return columns, one per
//! task = "FourRoomMaze-v0"      # seed, paths relative to the working folder
//! files = ["results/maze/sb3_sac_seed_0.csv"]
//!
//! [[preregistered]]             # comparisons fixed before the runs (optional; see preregistered)
//! metric = "visited_cells"
//! from = 50000
//! to = 50000
//! variant = "dac"
//! against = "sac"
//!
//! [train]                       # [train] and [dac] keys for every run, as in `dac train`'s config
//! checkpoint_interval = 10000   # (default 10000 here, so that a stopped run loses little)
//! [dac]
//! hidden = [256, 256]
//! ```

mod plots;
pub mod preregistered;
pub mod runner;
pub mod stats;
pub mod summary;

use crate::algorithm::Alpha;
use crate::config::{self, Overrides, RunConfig};
use crate::learner::previous_checkpoint;
use crate::train::run::TrainSummary;
use anyhow::{Context, Result, bail};
use preregistered::Preregistered;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Checkpoints every this many env steps unless the file's [train] says otherwise.
pub const DEFAULT_CHECKPOINT_INTERVAL: u64 = 10_000;
/// The file a run leaves when it has finished: its final figures.
pub const SUMMARY_FILE: &str = "summary.json";

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    tasks: Vec<String>,
    seeds: Vec<u64>,
    steps: u64,
    /// The steps `summarize`'s table reports (default: `steps`).
    report_steps: Option<Vec<u64>>,
    #[serde(default = "one")]
    threads: usize,
    variants: Vec<Variant>,
    #[serde(default)]
    references: Vec<Reference>,
    #[serde(default)]
    preregistered: Vec<Preregistered>,
    #[serde(default)]
    train: toml::Table,
    #[serde(default)]
    dac: toml::Table,
}

fn one() -> usize {
    1
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Its folder name and its label in results.
    pub name: String,
    pub alpha: Alpha,
}

/// A curve from outside the experiment (another library's runs, say), one CSV file per seed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// Its label in results, marked "(reference)".
    pub name: String,
    /// The experiment's task whose panel it joins.
    pub task: String,
    pub files: Vec<PathBuf>,
}

/// An experiment: its grid of runs, each with its resolved config.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub name: String,
    /// Threads of each run.
    pub threads: usize,
    /// The evaluation steps the summary's table reports.
    pub report_steps: Vec<u64>,
    /// The folder of its runs' folders.
    pub dir: PathBuf,
    pub runs: Vec<Run>,
    pub references: Vec<Reference>,
    pub preregistered: Vec<Preregistered>,
}

/// One cell of the grid.
#[derive(Debug, Clone)]
pub struct Run {
    pub task: String,
    pub variant: String,
    pub seed: u64,
    pub config: RunConfig,
    /// Its `dac train` run folder.
    pub dir: PathBuf,
}

/// Where a run stands, from what its folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Finished,
    /// A checkpoint and no summary: stopped before its end.
    Interrupted,
    NotStarted,
}

impl Experiment {
    /// Reads an experiment file; its runs' folders lie under `runs_root`/<name>/.
    pub fn load(path: &Path, runs_root: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read experiment {}", path.display()))?;
        Self::parse(&text, runs_root).with_context(|| format!("experiment {}", path.display()))
    }

    pub fn parse(text: &str, runs_root: &Path) -> Result<Self> {
        let file: File = toml::from_str(text)?;
        if file.tasks.is_empty() || file.seeds.is_empty() || file.variants.is_empty() {
            bail!("tasks, seeds and variants must each name at least one");
        }
        if file.threads == 0 {
            bail!("threads must be at least 1");
        }
        let mut names: Vec<&str> = file.variants.iter().map(|v| v.name.as_str()).collect();
        names.sort_unstable();
        if names.windows(2).any(|w| w[0] == w[1]) {
            bail!("two variants share a name: {names:?}");
        }
        for reference in &file.references {
            if !file.tasks.contains(&reference.task) || reference.files.is_empty() {
                bail!(
                    "reference '{}' must name one of the experiment's tasks and at least one file",
                    reference.name
                );
            }
        }
        let variant_names: Vec<&String> = file.variants.iter().map(|v| &v.name).collect();
        for plan in &file.preregistered {
            if !variant_names.contains(&&plan.variant)
                || !variant_names.contains(&&plan.against)
                || plan.variant == plan.against
            {
                bail!(
                    "a preregistered comparison must name two of the variants {variant_names:?} \
                     (it names '{}' and '{}')",
                    plan.variant,
                    plan.against
                );
            }
            if plan.from > plan.to || plan.to > file.steps {
                bail!(
                    "a preregistered window must lie within the runs' steps (from {} to {}, steps {})",
                    plan.from,
                    plan.to,
                    file.steps
                );
            }
        }
        for name in [&file.name]
            .into_iter()
            .chain(file.variants.iter().map(|v| &v.name))
            .chain(file.references.iter().map(|r| &r.name))
        {
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            {
                bail!("'{name}' is not a folder name (letters, digits, '-', '_', '.')");
            }
        }
        let mut train = file.train.clone();
        train
            .entry("checkpoint_interval")
            .or_insert(toml::Value::Integer(DEFAULT_CHECKPOINT_INTERVAL as i64));
        let mut table = toml::Table::new();
        table.insert("train".into(), toml::Value::Table(train));
        table.insert("dac".into(), toml::Value::Table(file.dac.clone()));
        let root = runs_root.join(&file.name);
        let mut runs = Vec::new();
        // Seed by seed, so that a grid stopped part-way has as many seeds of every cell.
        for &seed in &file.seeds {
            for task in &file.tasks {
                for variant in &file.variants {
                    let is_task_file = task.ends_with(".toml");
                    let overrides = Overrides {
                        task: (!is_task_file).then(|| task.clone()),
                        task_file: is_task_file.then(|| PathBuf::from(task)),
                        steps: Some(file.steps),
                        seed: Some(seed),
                        alpha: Some(variant.alpha),
                        ..Overrides::default()
                    };
                    let config =
                        config::resolve_table(table.clone(), "[train] / [dac]", &overrides)?;
                    // A task file's runs are filed under its task's name.
                    let task = config.train.task.clone();
                    runs.push(Run {
                        dir: root.join(cell(&task, &variant.name, seed)),
                        task,
                        variant: variant.name.clone(),
                        seed,
                        config,
                    });
                }
            }
        }
        for plan in &file.preregistered {
            if let Some(task) = &plan.task
                && !runs.iter().any(|r| &r.task == task)
            {
                bail!(
                    "the preregistered comparison's task '{task}' is not one of the experiment's"
                );
            }
        }
        Ok(Self {
            name: file.name,
            threads: file.threads,
            report_steps: file.report_steps.unwrap_or(vec![file.steps]),
            dir: root,
            runs,
            references: file.references,
            preregistered: file.preregistered,
        })
    }

    /// Keeps only the run whose cell (`Run::cell`) is `cell`.
    pub fn keep_only(&mut self, cell: &str) -> Result<()> {
        if !self.runs.iter().any(|r| r.cell() == cell) {
            bail!(
                "the experiment {} has no cell '{cell}' (task/variant/seed_N)",
                self.name
            );
        }
        self.runs.retain(|r| r.cell() == cell);
        Ok(())
    }

    /// Looks for each run that has not started in its folder under the other `roots` (folders
    /// of runs gathered from other machines, laid out as `run` lays them out) and takes the
    /// first started copy found.
    pub fn find_runs_in(&mut self, roots: &[PathBuf]) {
        for run in self
            .runs
            .iter_mut()
            .filter(|r| r.state() == State::NotStarted)
        {
            let elsewhere = roots
                .iter()
                .map(|root| root.join(&self.name).join(run.cell()))
                .find(|dir| state_of(dir, run.config.train.steps) != State::NotStarted);
            if let Some(dir) = elsewhere {
                run.dir = dir;
            }
        }
    }
}

impl Run {
    /// Finished once its summary counts the run's steps: a run whose `steps` grew since it
    /// finished is interrupted, and resumes to the new count.
    pub fn state(&self) -> State {
        state_of(&self.dir, self.config.train.steps)
    }

    pub fn checkpoint(&self) -> PathBuf {
        checkpoint_in(&self.dir)
    }

    /// "task/variant/seed_N": its folder under the experiment's, and its name on the command line.
    pub fn cell(&self) -> String {
        cell(&self.task, &self.variant, self.seed)
    }

    /// "task / variant / seed N", for progress and errors.
    pub fn label(&self) -> String {
        format!("{} / {} / seed {}", self.task, self.variant, self.seed)
    }
}

/// A run's cell: "task/variant/seed_N".
fn cell(task: &str, variant: &str, seed: u64) -> String {
    format!("{task}/{variant}/seed_{seed}")
}

/// Where the run of `steps` steps in folder `dir` stands.
fn state_of(dir: &Path, steps: u64) -> State {
    let summary = std::fs::read_to_string(dir.join(SUMMARY_FILE))
        .ok()
        .and_then(|text| serde_json::from_str::<TrainSummary>(&text).ok());
    let checkpoint = checkpoint_in(dir);
    if summary.is_some_and(|s| s.env_steps >= steps) {
        State::Finished
    } else if checkpoint.exists() || previous_checkpoint(&checkpoint).exists() {
        State::Interrupted
    } else {
        State::NotStarted
    }
}

fn checkpoint_in(dir: &Path) -> PathBuf {
    dir.join("checkpoint")
}
