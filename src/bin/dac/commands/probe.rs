//! `dac debug probe`: what a checkpoint's networks say at each state of its replay buffer (or
//! of a file), written as CSV (`dac::algorithm::probe` computes it): where a run's values and
//! its intrinsic reward point, e.g. across the maze (docs/experiments.md).

use crate::cli::ProbeArgs;
use anyhow::{Context, Result, bail, ensure};
use dac::algorithm::Dac;
use dac::algorithm::probe::StateProbe;
use dac::learner::REPLAY_FILE;
use dac::replay::ReplayBuffer;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The states probed, and for buffer rows where each came from.
struct States {
    obs: Vec<f32>,
    actions: Vec<f32>,
    /// (env_id, episode, step) per row, for the buffer's rows.
    origins: Option<Vec<(u32, u64, u32)>>,
}

pub fn probe(args: ProbeArgs) -> Result<()> {
    let dir = checkpoint_dir(&args.run);
    let dac = Dac::load(&dir)?;
    let states = match &args.states {
        Some(path) => file_states(path, &dac)?,
        None => buffer_states(&dir)?,
    };
    let probes = dac.probe(&states.obs, &states.actions, args.samples, args.seed)?;
    write(&args.out, &dac, &states, &probes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!(
        "probed {} states of {} ({} samples of the policy each): {}",
        probes.len(),
        dir.display(),
        args.samples,
        args.out.display()
    );
    Ok(())
}

/// A run folder's checkpoint/, or the folder itself.
fn checkpoint_dir(run: &Path) -> PathBuf {
    let inner = run.join("checkpoint");
    if inner.join(dac::algorithm::checkpoint::STATE_FILE).exists() {
        inner
    } else {
        run.to_path_buf()
    }
}

fn buffer_states(dir: &Path) -> Result<States> {
    let replay = ReplayBuffer::load_whole(&dir.join(REPLAY_FILE))?;
    ensure!(
        !replay.is_empty(),
        "{}: the replay buffer is empty",
        dir.display()
    );
    let (mut obs, mut actions, mut origins) = (Vec::new(), Vec::new(), Vec::new());
    for t in (0..replay.len()).filter_map(|i| replay.get(i)) {
        obs.extend(t.observation);
        actions.extend(t.action);
        origins.push((t.env_id, t.episode, t.step));
    }
    Ok(States {
        obs,
        actions,
        origins: Some(origins),
    })
}

fn file_states(path: &Path, dac: &Dac) -> Result<States> {
    let rows = dac::rollout::read_rows(path, dac.obs_size(), "states")?;
    if let Some(line) = rows.iter().position(|r| r.iter().any(|v| !v.is_finite())) {
        bail!("{}: state {} is not finite", path.display(), line + 1);
    }
    ensure!(!rows.is_empty(), "{}: no states", path.display());
    Ok(States {
        actions: vec![0.0; rows.len() * dac.action_size()],
        obs: rows.concat(),
        origins: None,
    })
}

fn write(path: &Path, dac: &Dac, states: &States, probes: &[StateProbe]) -> Result<()> {
    let (obs_size, action_size) = (dac.obs_size(), dac.action_size());
    let names = |prefix: &'static str, n: usize| (0..n).map(move |i| format!("{prefix}_{i}"));
    let header: Vec<String> = names("obs", obs_size)
        .chain(["env_id", "episode", "step"].map(String::from))
        .chain(names("action", action_size))
        .chain(
            [
                "v",
                "q_pi",
                "entropy",
                "log_ratio",
                "pi_term",
                "buffer_term",
                "intrinsic",
                "alpha",
            ]
            .map(String::from),
        )
        .chain(names("mean_action", action_size))
        .collect();
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "{}", header.join(","))?;
    let join = |values: &[f32]| {
        values
            .iter()
            .map(f32::to_string)
            .collect::<Vec<_>>()
            .join(",")
    };
    for (i, p) in probes.iter().enumerate() {
        let obs = join(&states.obs[i * obs_size..(i + 1) * obs_size]);
        // A file's states have no buffer action: its columns, and what they enter, stay empty.
        let (origin, action, buffer_term, intrinsic) = match &states.origins {
            Some(origins) => {
                let (env_id, episode, step) = origins[i];
                (
                    format!("{env_id},{episode},{step}"),
                    join(&states.actions[i * action_size..(i + 1) * action_size]),
                    p.buffer_term.to_string(),
                    p.intrinsic.to_string(),
                )
            }
            None => (
                ",,".into(),
                ",".repeat(action_size - 1),
                String::new(),
                String::new(),
            ),
        };
        writeln!(
            out,
            "{obs},{origin},{action},{},{},{},{},{},{buffer_term},{intrinsic},{},{}",
            p.v,
            p.q_pi,
            p.entropy,
            p.log_ratio,
            p.pi_term,
            p.alpha,
            join(&p.mean_action)
        )?;
    }
    out.flush()?;
    Ok(())
}
