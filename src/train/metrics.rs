//! One metrics row per evaluation, written as CSV (metrics.csv in the run folder).

use super::Progress;
use crate::algorithm::UpdateStats;
use crate::env::CellVisits;
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    pub env_steps: u64,
    pub episodes: u64,
    pub eval_return: f64,
    /// Return of the last finished training episode (none before the first).
    pub train_return: Option<f64>,
    pub updates_per_s: f64,
    /// The last update's losses and figures.
    pub stats: UpdateStats,
    /// Distinct maze cells visited by the training samples so far (maze only).
    pub visited_cells: Option<usize>,
}

impl MetricsRow {
    pub fn new(
        progress: &Progress,
        eval_return: f64,
        stats: &UpdateStats,
        updates_per_s: f64,
        visits: Option<&CellVisits>,
    ) -> Self {
        Self {
            env_steps: progress.env_steps,
            episodes: progress.episodes,
            eval_return,
            train_return: progress.last_episode_return,
            updates_per_s,
            stats: stats.clone(),
            visited_cells: visits.map(CellVisits::distinct_cells),
        }
    }
}

const HEADER: &str = "env_steps,episodes,eval_return,train_return,updates_per_s,q1_loss,q2_loss,v_loss,policy_loss,ratio_loss,alpha_loss,alpha,js_divergence,policy_entropy,visited_cells";

pub fn write_csv(path: &Path, rows: &[MetricsRow]) -> Result<()> {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "{HEADER}")?;
    for r in rows {
        let cells = r.visited_cells.map(|c| c.to_string()).unwrap_or_default();
        let train_return = r.train_return.map(|c| c.to_string()).unwrap_or_default();
        let s = &r.stats;
        writeln!(
            out,
            "{},{},{},{train_return},{},{},{},{},{},{},{},{},{},{},{cells}",
            r.env_steps,
            r.episodes,
            r.eval_return,
            r.updates_per_s,
            s.q1_loss,
            s.q2_loss,
            s.v_loss,
            s.policy_loss,
            s.ratio_loss,
            s.alpha_loss,
            s.alpha,
            s.js_divergence,
            s.policy_entropy
        )?;
    }
    out.flush()?;
    Ok(())
}
