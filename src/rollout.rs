//! `dac env rollout`: replays a fixed action sequence on a task and prints each step as JSON Lines,
//! so any task can be compared step by step with another implementation (tests/python does this
//! against Gymnasium).

use crate::env::{self, Env};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// The state right after reset, replacing the random reset noise.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitState {
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

/// One line of the rollout output. Step 0 carries the observation alone.
#[derive(Debug, Serialize)]
struct Line<'a> {
    step: u32,
    obs: &'a [f64],
    #[serde(skip_serializing_if = "Option::is_none")]
    reward: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    terminated: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    truncated: Option<bool>,
}

/// Reads one vector per row (an action for `dac env rollout`, a state for `dac debug probe`):
/// comma-separated numbers, parsed as f64 and rounded to f32 (the dtype of Gymnasium's spaces),
/// never clipped. Blank lines are skipped. `what` names the file in errors.
pub fn read_rows(path: &Path, width: usize, what: &str) -> Result<Vec<Vec<f32>>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {what} file {}", path.display()))?;
    parse_rows(&text, width).with_context(|| format!("in {what} file {}", path.display()))
}

pub fn parse_rows(text: &str, width: usize) -> Result<Vec<Vec<f32>>> {
    let mut rows = Vec::new();
    for (index, row) in text.lines().enumerate() {
        let line = index + 1;
        if row.trim().is_empty() {
            continue;
        }
        let values = row
            .split(',')
            .map(|field| {
                let field = field.trim();
                field
                    .parse::<f64>()
                    .map(|v| v as f32)
                    .map_err(|_| anyhow::anyhow!("line {line}: '{field}' is not a number"))
            })
            .collect::<Result<Vec<f32>>>()?;
        if values.len() != width {
            bail!(
                "line {line}: {} values, where {width} are expected",
                values.len()
            );
        }
        rows.push(values);
    }
    Ok(rows)
}

pub fn read_init_state(path: &Path) -> Result<InitState> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read init-state file {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| {
        format!(
            "init-state file {} is not {{\"qpos\":[...],\"qvel\":[...]}}",
            path.display()
        )
    })
}

/// Plays `actions` from a reset (seeded) or from `init`, writing one JSON line per step; stops
/// after the first terminated or truncated step.
pub fn run(
    env: &mut dyn Env,
    seed: u64,
    init: Option<&InitState>,
    actions: &[Vec<f32>],
    out: &mut impl Write,
) -> Result<()> {
    let mut observation = env.reset(Some(seed));
    if let Some(init) = init {
        observation = env
            .set_state(&init.qpos, &init.qvel)
            .context("init-state does not fit the task")?;
    }
    write_line(
        out,
        &Line {
            step: 0,
            obs: &observation,
            reward: None,
            terminated: None,
            truncated: None,
        },
    )?;
    for (t, action) in (1..).zip(actions) {
        let step = env.step(action)?;
        write_line(
            out,
            &Line {
                step: t,
                obs: &step.observation,
                reward: Some(step.reward),
                terminated: Some(step.terminated),
                truncated: Some(step.truncated),
            },
        )?;
        if step.terminated || step.truncated {
            break;
        }
    }
    out.flush()?;
    Ok(())
}

fn write_line(out: &mut impl Write, line: &Line) -> Result<()> {
    if let Some(bad) = line.obs.iter().chain(&line.reward).find(|v| !v.is_finite()) {
        bail!(
            "step {}: the task produced a non-finite value ({bad}); JSON cannot carry it",
            line.step
        );
    }
    serde_json::to_writer(&mut *out, line)?;
    out.write_all(b"\n")?;
    Ok(())
}

/// `dac env rollout` on a task id and files.
pub fn rollout_command(
    task: &str,
    actions: &Path,
    init_state: Option<&Path>,
    seed: u64,
    out: &mut impl Write,
) -> Result<()> {
    let mut env = env::make(task, seed)?;
    let actions = read_rows(actions, env.spec().action_size, "actions")?;
    let init = init_state.map(read_init_state).transpose()?;
    run(env.as_mut(), seed, init.as_ref(), &actions, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_round_to_f32_without_clipping() {
        let actions = parse_rows("0.1,-1.5\n\n3e0, 0.30000001192092896\n", 2).unwrap();
        assert_eq!(actions, vec![vec![0.1_f32, -1.5], vec![3.0, 0.3]]);
    }

    #[test]
    fn bad_rows_name_their_line() {
        let err = parse_rows("0,0\n0,zero\n", 2).unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("'zero'"), "{err}");
        let err = parse_rows("0,0\n\n0,0,0\n", 2).unwrap_err().to_string();
        assert!(err.contains("line 3") && err.contains("3 values"), "{err}");
    }
}
