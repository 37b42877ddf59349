//! `dac experiment summarize`: an experiment's run folders into its results folder:
//! `curves.csv` (per task, variant and evaluation step: the seeds that reached it, mean and
//! standard deviation of the evaluation return, on the maze of the distinct cells visited, and
//! of alpha where it is adapted), `curves.png` (one panel per task with a reward, a mean line with
//! a one-sigma band per variant, as the paper's figures), `cells.png` on the maze (the same for
//! distinct cells), `alpha.png` where a variant adapts alpha, one
//! `maze_<variant>.png` heatmap of the visits of all its seeds, `rooms.csv` on the maze (the
//! env step at which each seed first reached each room), and `table.md` (markdown for
//! docs/experiments.md: first the preregistered comparisons with their tests, which `preregistered.json`
//! holds too, per seed and over seeds; then, labelled exploratory, the figures at the report
//! steps and on the maze when each seed reached the far room).
//!
//! An experiment file's references join their task's panel, the CSV and the table as curves
//! labelled "(reference)".
//!
//! A run that has not started is left out; one still running counts up to its last checkpoint.
//! Standard deviations are over seeds, with the population formula (NumPy's default).

use super::preregistered::{self, Metric, Outcome, SeedEvaluations};
use super::stats;
use super::{Experiment, Reference, Run};
use crate::env::CellVisits;
use crate::env::maze::ROOMS;
use crate::train::checkpoint::History;
use crate::train::plots;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// One variant's curve on one task.
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    pub task: String,
    pub variant: String,
    /// Runs with a checkpoint (started), of the grid's seeds.
    pub seeds: usize,
    pub points: Vec<Point>,
    /// On the maze, per started seed: the env step at which it first reached each room.
    pub room_entries: Vec<(u64, [Option<u64>; 4])>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Point {
    pub env_steps: u64,
    /// Seeds whose run reached this step.
    pub seeds: usize,
    pub eval_return: Spread,
    pub visited_cells: Option<Spread>,
    /// A variant whose alpha is adapted: its mean over each evaluation's last update's batch.
    pub adapted_alpha: Option<Spread>,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub std: f64,
}

impl Spread {
    /// The values' mean and standard deviation (NumPy's default, `ddof=0`); `None` for none.
    fn of(values: &[f64]) -> Option<Self> {
        let (mean, var) = stats::mean_and_variance(values, 0)?;
        Some(Self {
            mean,
            std: var.sqrt(),
        })
    }
}

/// What `summarize` found.
#[derive(Debug, Clone, Serialize)]
pub struct Results {
    pub curves: Vec<Curve>,
    /// The experiment's preregistered comparisons, on each task they apply to.
    pub preregistered: Vec<Outcome>,
}

/// Each started seed's evaluations, by (task, variant).
type SeedsOf = BTreeMap<(String, String), Vec<(u64, Vec<EvalRow>)>>;

/// One evaluation of one seed.
struct EvalRow {
    env_steps: u64,
    eval_return: f64,
    visited_cells: Option<usize>,
    adapted_alpha: Option<f64>,
}

/// A figure the plots and the table show.
struct Figure {
    /// Its columns' name in the table.
    name: &'static str,
    plot: &'static str,
    axis: &'static str,
    /// Decimals in the table: alpha lives in (0.5, 0.99), where one decimal says nothing.
    decimals: usize,
    value: fn(&Point) -> Option<Spread>,
}

/// The evaluation return, where the task has a reward (the maze has none: its points carry the
/// cells visited instead), the cells visited, and an adapted alpha.
const FIGURES: [Figure; 3] = [
    Figure {
        name: "return",
        plot: "curves.png",
        axis: "evaluation return",
        decimals: 1,
        value: |p| p.visited_cells.is_none().then_some(p.eval_return),
    },
    Figure {
        name: "cells",
        plot: "cells.png",
        axis: "distinct cells visited",
        decimals: 1,
        value: |p| p.visited_cells,
    },
    Figure {
        name: "adapted alpha",
        plot: "alpha.png",
        axis: "adapted alpha (batch mean)",
        decimals: 3,
        value: |p| p.adapted_alpha,
    },
];

/// The figures some point of `curves` has.
fn shown_figures(curves: &[Curve]) -> Vec<&'static Figure> {
    FIGURES
        .iter()
        .filter(|f| {
            curves
                .iter()
                .any(|c| c.points.iter().any(|p| (f.value)(p).is_some()))
        })
        .collect()
}

/// Writes the results of `experiment` into `out`.
pub fn summarize(experiment: &Experiment, out: &Path) -> Result<Results> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut groups: BTreeMap<(String, String), Vec<&Run>> = BTreeMap::new();
    for run in &experiment.runs {
        groups
            .entry((run.task.clone(), run.variant.clone()))
            .or_default()
            .push(run);
    }
    let mut curves = Vec::new();
    let mut seeds_of = SeedsOf::new();
    for ((task, variant), runs) in &groups {
        let started: Vec<&Run> = runs
            .iter()
            .copied()
            .filter(|r| r.state() != super::State::NotStarted)
            .collect();
        let histories: Vec<History> = started
            .iter()
            .map(|r| History::read(&r.checkpoint()).with_context(|| r.label()))
            .collect::<Result<_>>()?;
        if let Some(visits) = merged_visits(&histories) {
            let title = format!("{task}, {variant}, {} seeds", histories.len());
            plots::maze_heatmap(&out.join(format!("maze_{variant}.png")), &title, &visits)?;
        }
        let seeds: Vec<(u64, Vec<EvalRow>)> = started
            .iter()
            .zip(&histories)
            .map(|(r, h)| {
                let adapted = r.config.dac.alpha.is_learned();
                let samples = h.metrics.iter().map(|row| EvalRow {
                    env_steps: row.env_steps,
                    eval_return: row.eval_return,
                    visited_cells: row.visited_cells,
                    adapted_alpha: adapted.then_some(row.stats.alpha),
                });
                (r.seed, samples.collect())
            })
            .collect();
        curves.push(Curve {
            task: task.clone(),
            variant: variant.clone(),
            seeds: histories.len(),
            points: points(seeds.iter().map(|(_, samples)| samples.as_slice())),
            room_entries: started
                .iter()
                .zip(&histories)
                .filter_map(|(r, h)| Some((r.seed, h.visits.as_ref()?.first_entries())))
                .collect(),
        });
        seeds_of.insert((task.clone(), variant.clone()), seeds);
    }
    for reference in &experiment.references {
        curves.push(reference_curve(reference)?);
    }
    if curves.iter().all(|c| c.points.is_empty()) {
        bail!(
            "no run of {} has reached its first evaluation yet (runs under {})",
            experiment.name,
            experiment.dir.display()
        );
    }
    write_csv(&out.join("curves.csv"), &curves)?;
    let figures = shown_figures(&curves);
    for figure in &figures {
        super::plots::curves(&out.join(figure.plot), &curves, figure.axis, figure.value)?;
    }
    if curves.iter().any(|c| !c.room_entries.is_empty()) {
        write_rooms_csv(&out.join("rooms.csv"), &curves)?;
    }
    let outcomes = compare(experiment, &seeds_of);
    let mut tables = String::new();
    if !outcomes.is_empty() {
        tables += "## Preregistered\n\n";
        tables += &preregistered::table(&outcomes);
        let json = serde_json::to_string_pretty(&outcomes)?;
        std::fs::write(out.join("preregistered.json"), json + "\n")?;
        tables += "\n";
    }
    tables += "## Exploratory\n\nMean ± standard deviation over seeds (population formula) and, \
               in brackets, the seeds that reached each step.\n\n";
    tables += &table(&curves, &figures, &experiment.report_steps);
    if curves.iter().any(|c| !c.room_entries.is_empty()) {
        tables += &format!("\n{}", far_room_table(&curves));
    }
    std::fs::write(out.join("table.md"), tables)?;
    Ok(Results {
        curves,
        preregistered: outcomes,
    })
}

/// Each preregistered comparison on each task it applies to.
fn compare(experiment: &Experiment, seeds_of: &SeedsOf) -> Vec<Outcome> {
    let tasks: std::collections::BTreeSet<&str> =
        experiment.runs.iter().map(|r| r.task.as_str()).collect();
    let mut outcomes = Vec::new();
    for plan in &experiment.preregistered {
        for &task in tasks.iter().filter(|t| plan.applies_to(t)) {
            let evaluations = |variant: &str| -> Vec<SeedEvaluations> {
                let seeds = seeds_of.get(&(task.to_owned(), variant.to_owned()));
                seeds
                    .into_iter()
                    .flatten()
                    .map(|(seed, samples)| SeedEvaluations {
                        seed: *seed,
                        evaluations: samples
                            .iter()
                            .filter_map(|s| Some((s.env_steps, metric(s, plan.metric)?)))
                            .collect(),
                    })
                    .collect()
            };
            let (variant, against) = (evaluations(&plan.variant), evaluations(&plan.against));
            outcomes.push(plan.evaluate(task, &variant, &against));
        }
    }
    outcomes
}

fn metric(sample: &EvalRow, metric: Metric) -> Option<f64> {
    match metric {
        Metric::EvalReturn => Some(sample.eval_return),
        Metric::VisitedCells => sample.visited_cells.map(|c| c as f64),
    }
}

fn merged_visits(histories: &[History]) -> Option<CellVisits> {
    histories
        .iter()
        .filter_map(|h| h.visits.as_ref())
        .fold(None, |all: Option<CellVisits>, v| {
            let mut all = all.unwrap_or_default();
            all.add(v);
            Some(all)
        })
}

/// Mean and spread at every evaluation step some seed reached.
fn points<'a>(seeds: impl Iterator<Item = &'a [EvalRow]>) -> Vec<Point> {
    let mut at: BTreeMap<u64, [Vec<f64>; 3]> = BTreeMap::new();
    for seed in seeds {
        for sample in seed {
            let [returns, cells, alphas] = at.entry(sample.env_steps).or_default();
            returns.push(sample.eval_return);
            cells.extend(sample.visited_cells.map(|c| c as f64));
            alphas.extend(sample.adapted_alpha);
        }
    }
    at.into_iter()
        .filter_map(|(env_steps, [returns, cells, alphas])| {
            Some(Point {
                env_steps,
                seeds: returns.len(),
                eval_return: Spread::of(&returns)?,
                visited_cells: Spread::of(&cells),
                adapted_alpha: Spread::of(&alphas),
            })
        })
        .collect()
}

/// A reference's curve from its CSV files (their env_steps and eval_return columns).
fn reference_curve(reference: &Reference) -> Result<Curve> {
    let seeds = reference
        .files
        .iter()
        .map(|path| {
            read_evaluations(path)
                .with_context(|| format!("reference '{}': {}", reference.name, path.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Curve {
        task: reference.task.clone(),
        variant: format!("{} (reference)", reference.name),
        seeds: seeds.len(),
        points: points(seeds.iter().map(Vec::as_slice)),
        room_entries: Vec::new(),
    })
}

fn read_evaluations(path: &Path) -> Result<Vec<EvalRow>> {
    let text = std::fs::read_to_string(path).context("cannot read it")?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h.trim() == name)
            .with_context(|| format!("no {name} column in its header {header:?}"))
    };
    let (steps, returns) = (column("env_steps")?, column("eval_return")?);
    let mut samples = Vec::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let field = |k: usize| fields.get(k).copied().unwrap_or_default();
        let parsed = field(steps)
            .parse()
            .ok()
            .zip(field(returns).parse::<f64>().ok().filter(|r| r.is_finite()));
        let Some((env_steps, eval_return)) = parsed else {
            bail!(
                "line {}: env_steps or eval_return is not a finite number",
                i + 2
            );
        };
        samples.push(EvalRow {
            env_steps,
            eval_return,
            visited_cells: None,
            adapted_alpha: None,
        });
    }
    Ok(samples)
}

fn write_csv(path: &Path, curves: &[Curve]) -> Result<()> {
    let mut text = String::from(
        "task,variant,env_steps,seeds,eval_return_mean,eval_return_std,visited_cells_mean,visited_cells_std,adapted_alpha_mean,adapted_alpha_std\n",
    );
    let columns = |spread: Option<Spread>| {
        spread.map_or(",".to_string(), |s| format!("{},{}", s.mean, s.std))
    };
    for c in curves {
        for p in &c.points {
            writeln!(
                text,
                "{},{},{},{},{},{},{},{}",
                c.task,
                c.variant,
                p.env_steps,
                p.seeds,
                p.eval_return.mean,
                p.eval_return.std,
                columns(p.visited_cells),
                columns(p.adapted_alpha)
            )?;
        }
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

fn write_rooms_csv(path: &Path, curves: &[Curve]) -> Result<()> {
    let mut text = String::from("task,variant,seed,room,first_reached_at_step\n");
    for c in curves {
        for (seed, entries) in &c.room_entries {
            for (room, step) in ROOMS.iter().zip(entries) {
                let step = step.map(|s| s.to_string()).unwrap_or_default();
                writeln!(text, "{},{},{seed},{room},{step}", c.task, c.variant)?;
            }
        }
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Per maze variant, the env step at which each seed first reached the top-right room (the one
/// farthest from the start), "-" for a seed that has not.
fn far_room_table(curves: &[Curve]) -> String {
    let far = ROOMS.len() - 1;
    let mut text = format!(
        "| task | variant | seeds in the {} room | first reached at step, per seed |\n|---|---|---|---|\n",
        ROOMS[far]
    );
    for c in curves.iter().filter(|c| !c.room_entries.is_empty()) {
        let steps: Vec<String> = c
            .room_entries
            .iter()
            .map(|(seed, entries)| {
                let step = entries[far].map_or("-".into(), |s| s.to_string());
                format!("{seed}: {step}")
            })
            .collect();
        let reached = c
            .room_entries
            .iter()
            .filter(|(_, e)| e[far].is_some())
            .count();
        text += &format!(
            "| {} | {} | {reached} of {} | {} |\n",
            c.task,
            c.variant,
            c.room_entries.len(),
            steps.join(", ")
        );
    }
    text
}

/// Per task and variant, mean ± std (seeds) of each figure at each report step.
fn table(curves: &[Curve], figures: &[&Figure], report_steps: &[u64]) -> String {
    let mut header = String::from("| task | variant | seeds |");
    let mut rule = String::from("|---|---|---|");
    for figure in figures {
        for step in report_steps {
            header += &format!(" {} at {step} |", figure.name);
            rule += "---|";
        }
    }
    let mut text = format!("{header}\n{rule}\n");
    for c in curves {
        text += &format!("| {} | {} | {} |", c.task, c.variant, c.seeds);
        for figure in figures {
            for &step in report_steps {
                let point = c.points.iter().find(|p| p.env_steps == step);
                text += &match point.and_then(|p| (figure.value)(p).map(|s| (s, p.seeds))) {
                    Some((s, seeds)) => {
                        let d = figure.decimals;
                        format!(" {:.d$} ± {:.d$} ({seeds}) |", s.mean, s.std)
                    }
                    None => " - |".into(),
                };
            }
        }
        text += "\n";
    }
    text
}
