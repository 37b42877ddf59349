//! Learner checkpoints: every network (the target V included) and the Adam moments in one
//! safetensors file, and the counters, noise generator and config in a JSON file beside it. Both
//! backends write the same file: a checkpoint of either resumes on either.

use super::matrix::Matrix;
use super::native::NativeNets;
use super::{Dac, DacConfig};
use anyhow::{Context, Result, bail};
use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

pub const WEIGHTS_FILE: &str = "learner.safetensors";
pub const STATE_FILE: &str = "learner.json";

#[derive(Serialize, Deserialize)]
struct LearnerState {
    config: DacConfig,
    obs_size: usize,
    action_size: usize,
    adam_steps: u64,
    noise_rng: ChaCha8Rng,
}

impl Dac {
    /// Writes the learner into `dir` (created if needed).
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let nets = self.nets.to_native()?;
        let mut tensors: HashMap<String, Tensor> = HashMap::new();
        for net in nets.all_nets() {
            for (name, param) in net.param_names().into_iter().zip(net.params()) {
                tensors.insert(name, to_tensor(param)?);
            }
        }
        for (name, (m, v)) in nets.trained_param_names().iter().zip(&nets.adam.moments) {
            tensors.insert(format!("adam.m.{name}"), to_tensor(m)?);
            tensors.insert(format!("adam.v.{name}"), to_tensor(v)?);
        }
        candle_core::safetensors::save(&tensors, dir.join(WEIGHTS_FILE))?;
        let state = LearnerState {
            config: self.config.clone(),
            obs_size: self.obs_size,
            action_size: self.action_size,
            adam_steps: nets.adam.steps,
            noise_rng: self.noise_rng.clone(),
        };
        std::fs::write(dir.join(STATE_FILE), serde_json::to_string_pretty(&state)?)?;
        Ok(())
    }

    /// Reads a learner written by [`Dac::save`] onto the backend it was saved from; it continues
    /// exactly where the saved one was.
    pub fn load(dir: &Path) -> Result<Self> {
        let state_path = dir.join(STATE_FILE);
        let text = std::fs::read_to_string(&state_path)
            .with_context(|| format!("cannot read {}", state_path.display()))?;
        let state: LearnerState = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a learner state", state_path.display()))?;
        state.config.validate().map_err(anyhow::Error::msg)?;
        let mut nets = NativeNets::new(
            &state.config,
            state.obs_size,
            state.action_size,
            &mut ChaCha8Rng::seed_from_u64(0),
        );
        let weights_path = dir.join(WEIGHTS_FILE);
        let tensors = candle_core::safetensors::load(&weights_path, &Device::Cpu)
            .with_context(|| format!("cannot read {}", weights_path.display()))?;
        let read_into = |name: &str, into: &mut Matrix| -> Result<()> {
            let t = tensors
                .get(name)
                .with_context(|| format!("{} lacks {name}", weights_path.display()))?;
            if t.dims() != [into.rows(), into.cols()] {
                bail!(
                    "{}: {name} has shape {:?}, expected [{}, {}]",
                    weights_path.display(),
                    t.dims(),
                    into.rows(),
                    into.cols()
                );
            }
            let values = t
                .flatten_all()?
                .to_vec1::<f32>()
                .with_context(|| format!("{}: {name} is not float32", weights_path.display()))?;
            *into = Matrix::from_vec(into.rows(), into.cols(), values);
            Ok(())
        };
        for net in nets.all_nets_mut() {
            let names = net.param_names();
            for (name, param) in names.iter().zip(net.params_mut()) {
                read_into(name, param)?;
            }
        }
        let names = nets.trained_param_names();
        for (name, (m, v)) in names.iter().zip(nets.adam.moments.iter_mut()) {
            read_into(&format!("adam.m.{name}"), m)?;
            read_into(&format!("adam.v.{name}"), v)?;
        }
        nets.adam.steps = state.adam_steps;
        Dac::from_parts(
            state.config,
            state.obs_size,
            state.action_size,
            nets,
            state.noise_rng,
        )
    }
}

fn to_tensor(m: &Matrix) -> candle_core::Result<Tensor> {
    Tensor::from_slice(m.data(), (m.rows(), m.cols()), &Device::Cpu)
}
