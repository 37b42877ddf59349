//! `dac experiment ...`'s arguments.

use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum ExperimentCommand {
    /// Trains every run of the grid that has not finished: skips finished ones, resumes
    /// interrupted ones from their checkpoints, starts the rest.
    Run(ExperimentRunArgs),
    /// The runs' results: curves.csv, curves.png (mean and one-sigma band per variant, one
    /// panel per task), on the maze cells.png and a visits heatmap per variant, table.md.
    Summarize(SummarizeArgs),
}

/// `dac experiment run`.
#[derive(clap::Args)]
pub struct ExperimentRunArgs {
    /// The experiment's TOML file.
    pub file: PathBuf,
    /// Where the runs' folders go: RUNS/<name>/<task>/<variant>/seed_<seed>/.
    #[arg(long, default_value = "runs/experiments")]
    pub runs: PathBuf,
    /// Runs at once (default: one per core).
    #[arg(long)]
    pub parallel: Option<usize>,
    /// Only this cell of the grid: TASK/VARIANT/seed_N, as its folder is named.
    #[arg(long, value_name = "CELL")]
    pub cell: Option<String>,
    /// Train nothing: print, one per line, the command that runs each cell that has not
    /// finished (for a Slurm job array, GNU parallel or ssh; `dac` on PATH).
    #[arg(long, conflicts_with_all = ["json", "cell"])]
    pub commands: bool,
    /// Print one JSON object of what was done instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Show no progress: neither the bar (on a terminal) nor, elsewhere, its line every
    /// few seconds.
    #[arg(long)]
    pub quiet: bool,
}

/// `dac experiment summarize`.
#[derive(clap::Args)]
pub struct SummarizeArgs {
    /// The experiment's TOML file.
    pub file: PathBuf,
    /// Where the runs' folders are (as for `run`); given again, each run is also looked for
    /// under the other folders (runs gathered from other machines), the first started copy
    /// counting.
    #[arg(long, default_value = "runs/experiments")]
    pub runs: Vec<PathBuf>,
    /// The results folder (default: results/<name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}
