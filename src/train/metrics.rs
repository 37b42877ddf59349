//! One metrics row per evaluation, written as CSV (metrics.csv in the run folder).

use super::Progress;
use crate::dac::UpdateStats;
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
    pub q1_loss: f64,
    pub q2_loss: f64,
    pub v_loss: f64,
    pub policy_loss: f64,
    pub ratio_loss: f64,
    pub alpha_loss: f64,
    pub alpha: f64,
    pub js_divergence: f64,
    pub policy_entropy: f64,
    /// Distinct maze cells visited by the training samples so far (maze only).
    pub visited_cells: Option<usize>,
}

impl MetricsRow {
    pub fn new(progress: &Progress, eval_return: f64, stats: &UpdateStats, updates_per_s: f64, visits: Option<&CellVisits>) -> Self {
        Self {
            env_steps: progress.env_steps,
            episodes: progress.episodes,
            eval_return,
            train_return: progress.last_episode_return,
            updates_per_s,
            q1_loss: stats.q1_loss,
            q2_loss: stats.q2_loss,
            v_loss: stats.v_loss,
            policy_loss: stats.policy_loss,
            ratio_loss: stats.ratio_loss,
            alpha_loss: stats.alpha_loss,
            alpha: stats.alpha,
            js_divergence: stats.js_divergence,
            policy_entropy: stats.policy_entropy,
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
        writeln!(
            out,
            "{},{},{},{train_return},{},{},{},{},{},{},{},{},{},{},{cells}",
            r.env_steps, r.episodes, r.eval_return, r.updates_per_s, r.q1_loss, r.q2_loss, r.v_loss,
            r.policy_loss, r.ratio_loss, r.alpha_loss, r.alpha, r.js_divergence, r.policy_entropy
        )?;
    }
    out.flush()?;
    Ok(())
}
