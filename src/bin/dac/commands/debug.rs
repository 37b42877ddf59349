//! `dac debug trace`: writes what an independent implementation needs to replay a few DAC
//! updates and compare (tests/python/test_dac_crosscheck.py does so with JAX in float64 and
//! with PyTorch): the config, every network's initial weights, and per update the batch, the
//! policy noise, the losses, every gradient and the parameters after the step. Adam takes PyTorch's epsilon form so that
//! torch.optim.Adam is the reference.

use crate::bench::learner::{ACTION_SIZE, OBS_SIZE, random_batch};
use crate::cli::{DebugCommand, TraceArgs};
use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use dac::algorithm::matrix::Matrix;
use dac::algorithm::{AdamEpsilon, Alpha, Backend, Dac, DacConfig, PolicyQ};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::collections::HashMap;
use std::path::Path;

pub fn run(command: DebugCommand) -> Result<()> {
    match command {
        DebugCommand::Trace(args) => trace(args),
        DebugCommand::Probe(args) => super::probe::probe(args),
    }
}

/// `dac debug trace`.
fn trace(args: TraceArgs) -> Result<()> {
    write(
        &args.out,
        &Options {
            alpha: args.alpha,
            policy_q: args.policy_q.into(),
            updates: args.updates,
            seed: args.seed,
            backend: args.backend,
        },
    )
}

struct Options {
    alpha: Alpha,
    policy_q: PolicyQ,
    updates: usize,
    seed: u64,
    backend: Backend,
}

fn write(dir: &Path, options: &Options) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let config = DacConfig {
        alpha: options.alpha,
        policy_q: options.policy_q,
        backend: options.backend,
        adam_epsilon: AdamEpsilon::Pytorch,
        reward_scale: 5.0,
        ..DacConfig::default()
    };
    let mut dac = Dac::new(config.clone(), OBS_SIZE, ACTION_SIZE, options.seed)?;
    let mut meta = serde_json::to_value(&config)?;
    meta["obs_size"] = OBS_SIZE.into();
    meta["action_size"] = ACTION_SIZE.into();
    meta["updates"] = options.updates.into();
    std::fs::write(
        dir.join("config.json"),
        serde_json::to_string_pretty(&meta)?,
    )?;
    save(
        dir.join("initial.safetensors"),
        dac.named_params()?.into_iter(),
    )?;

    let mut rng = ChaCha8Rng::seed_from_u64(options.seed ^ 0x0074_7261_6365);
    for k in 0..options.updates {
        let batch = random_batch(config.batch_size, options.seed + k as u64)?;
        let eps = Matrix::from_vec(
            config.batch_size,
            ACTION_SIZE,
            (0..config.batch_size * ACTION_SIZE)
                .map(|_| rng.sample(StandardNormal))
                .collect(),
        );
        let (stats, grads) = dac.named_gradients(&batch, &eps)?;
        dac.update_with_noise(&batch, &eps)?;
        let column = |v: &[f32]| Matrix::from_vec(v.len(), 1, v.to_vec());
        let mut tensors: Vec<(String, Matrix)> = vec![
            ("batch.obs".into(), batch.obs.clone()),
            ("batch.action".into(), batch.action.clone()),
            ("batch.reward".into(), column(&batch.reward)),
            ("batch.next_obs".into(), batch.next_obs.clone()),
            ("batch.terminated".into(), column(&batch.terminated)),
            ("eps".into(), eps),
        ];
        tensors.extend(grads.into_iter().map(|(n, g)| (format!("grad.{n}"), g)));
        tensors.extend(
            dac.named_params()?
                .into_iter()
                .map(|(n, m)| (format!("param.{n}"), m)),
        );
        save(
            dir.join(format!("update_{k}.safetensors")),
            tensors.into_iter(),
        )?;
        std::fs::write(
            dir.join(format!("update_{k}.json")),
            serde_json::to_string_pretty(&stats)?,
        )?;
    }
    Ok(())
}

fn save(path: impl AsRef<Path>, tensors: impl Iterator<Item = (String, Matrix)>) -> Result<()> {
    let tensors: HashMap<String, Tensor> = tensors
        .map(|(n, m)| {
            let shape = (m.rows(), m.cols());
            Ok((n, Tensor::from_vec(m.into_data(), shape, &Device::Cpu)?))
        })
        .collect::<Result<_>>()?;
    candle_core::safetensors::save(&tensors, path.as_ref())?;
    Ok(())
}
