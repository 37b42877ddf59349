//! Fully connected ReLU networks as the authors built them: Glorot-uniform weights, zero biases,
//! and for two-input networks (obs, action) a first layer made of one weight matrix per input,
//! each initialised with its own fan-in, plus one bias.
//!
//! A bias is added as `ones(B, 1) x b` rather than by broadcasting: its gradient is then one
//! small matmul instead of candle's slow column sum.

use candle_core::{DType, Device, Result, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Whether a forward pass lets gradients reach the network's own parameters. Inputs keep
/// whatever tracking they have, so a loss can differentiate through a network into its input
/// (the policy loss through Q and R into the action) without updating that network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Params {
    Tracked,
    Frozen,
}

#[derive(Debug)]
pub struct Mlp {
    name: String,
    /// First layer: one weight matrix per input (obs; obs and action).
    input_weights: Vec<Var>,
    /// Hidden-to-hidden and output layers.
    weights: Vec<Var>,
    /// One bias per layer, first layer included.
    biases: Vec<Var>,
}

impl Mlp {
    /// `inputs` are the sizes of the inputs concatenated at the first layer.
    pub fn new(name: &str, inputs: &[usize], hidden: &[usize], output: usize, rng: &mut ChaCha8Rng, device: &Device) -> Result<Self> {
        let first = hidden[0];
        let input_weights = inputs.iter().map(|&n| glorot(n, first, rng, device)).collect::<Result<_>>()?;
        let widths: Vec<usize> = hidden.iter().copied().chain([output]).collect();
        let weights = widths.windows(2).map(|w| glorot(w[0], w[1], rng, device)).collect::<Result<_>>()?;
        let biases = widths.iter().map(|&n| Var::zeros((1, n), DType::F32, device)).collect::<Result<_>>()?;
        Ok(Self { name: name.to_string(), input_weights, weights, biases })
    }

    /// The network's output for a batch; `inputs` match the sizes given at construction.
    pub fn forward(&self, inputs: &[&Tensor], params: Params) -> Result<Tensor> {
        let take = |v: &Var| match params {
            Params::Tracked => v.as_tensor().clone(),
            Params::Frozen => v.as_tensor().detach(),
        };
        let batch = inputs[0].dim(0)?;
        let ones = Tensor::ones((batch, 1), DType::F32, inputs[0].device())?;
        let mut x = ones.matmul(&take(&self.biases[0]))?;
        for (input, w) in inputs.iter().zip(&self.input_weights) {
            x = (x + input.matmul(&take(w))?)?;
        }
        for (w, b) in self.weights.iter().zip(&self.biases[1..]) {
            x = (x.relu()?.matmul(&take(w))? + ones.matmul(&take(b))?)?;
        }
        Ok(x)
    }

    /// Every parameter with a stable name (`<net>.<layer>.weight[_<input>]`, `<net>.<layer>.bias`),
    /// in a fixed order.
    pub fn named_params(&self) -> Vec<(String, &Var)> {
        let input_names: &[&str] = if self.input_weights.len() == 2 { &["_obs", "_action"] } else { &[""] };
        let mut out: Vec<(String, &Var)> =
            self.input_weights.iter().zip(input_names).map(|(w, suffix)| (format!("{}.0.weight{suffix}", self.name), w)).collect();
        for (layer, w) in self.weights.iter().enumerate() {
            out.push((format!("{}.{}.weight", self.name, layer + 1), w));
        }
        for (layer, b) in self.biases.iter().enumerate() {
            out.push((format!("{}.{layer}.bias", self.name), b));
        }
        out
    }
}

/// Glorot (Xavier) uniform: U(-l, l) with l = sqrt(6 / (fan_in + fan_out)), from our own RNG.
fn glorot(fan_in: usize, fan_out: usize, rng: &mut ChaCha8Rng, device: &Device) -> Result<Var> {
    let limit = (6.0 / (fan_in + fan_out) as f64).sqrt() as f32;
    let values: Vec<f32> = (0..fan_in * fan_out).map(|_| rng.random_range(-limit..limit)).collect();
    Var::from_tensor(&Tensor::from_vec(values, (fan_in, fan_out), device)?)
}

/// Copies `source` into `target` element-wise: target <- (1 - tau) target + tau source.
pub fn ema_update(target: &Mlp, source: &Mlp, tau: f64) -> Result<()> {
    for ((_, t), (_, s)) in target.named_params().into_iter().zip(source.named_params()) {
        t.set(&((t.as_tensor() * (1.0 - tau))? + (s.as_tensor() * tau)?)?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn forward_matches_a_hand_computation() -> Result<()> {
        let device = Device::Cpu;
        let net = Mlp::new("n", &[2, 1], &[3], 1, &mut ChaCha8Rng::seed_from_u64(0), &device)?;
        let obs = Tensor::new(&[[0.5f32, -1.0], [2.0, 0.25]], &device)?;
        let act = Tensor::new(&[[0.3f32], [-0.7]], &device)?;
        let got = net.forward(&[&obs, &act], Params::Tracked)?.to_vec2::<f32>()?;
        let p = net.named_params();
        let m = |i: usize| p[i].1.as_tensor().to_vec2::<f32>().unwrap();
        let (w_obs, w_act, w_out) = (m(0), m(1), m(2));
        for (row, out) in got.iter().enumerate() {
            let o = [[0.5f32, -1.0], [2.0, 0.25]][row];
            let a = [0.3f32, -0.7][row];
            let hidden: Vec<f32> = (0..3).map(|j| (o[0] * w_obs[0][j] + o[1] * w_obs[1][j] + a * w_act[0][j]).max(0.0)).collect();
            let want: f32 = (0..3).map(|j| hidden[j] * w_out[j][0]).sum();
            assert!((out[0] - want).abs() < 1e-6, "{} vs {want}", out[0]);
        }
        Ok(())
    }

    #[test]
    fn glorot_limits_follow_each_fan_in() -> Result<()> {
        let net = Mlp::new("q", &[17, 6], &[256, 256], 1, &mut ChaCha8Rng::seed_from_u64(1), &Device::Cpu)?;
        let max_abs = |v: &Var| v.as_tensor().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
        let p = net.named_params();
        assert!(max_abs(p[0].1) <= (6.0f32 / 273.0).sqrt() && max_abs(p[0].1) > 0.9 * (6.0f32 / 273.0).sqrt());
        assert!(max_abs(p[1].1) <= (6.0f32 / 262.0).sqrt() && max_abs(p[1].1) > 0.9 * (6.0f32 / 262.0).sqrt());
        let bias = p.iter().find(|(n, _)| n == "q.0.bias").unwrap().1;
        assert_eq!(max_abs(bias), 0.0);
        Ok(())
    }

    #[test]
    fn ema_moves_tau_of_the_way() -> Result<()> {
        let device = Device::Cpu;
        let source = Mlp::new("v", &[2], &[2], 1, &mut ChaCha8Rng::seed_from_u64(2), &device)?;
        let target = Mlp::new("v", &[2], &[2], 1, &mut ChaCha8Rng::seed_from_u64(3), &device)?;
        let before: Vec<Vec<Vec<f32>>> = target.named_params().iter().map(|(_, v)| v.as_tensor().to_vec2().unwrap()).collect();
        ema_update(&target, &source, 0.25)?;
        for (((_, t), (_, s)), b) in target.named_params().iter().zip(source.named_params()).zip(before) {
            let (t, s) = (t.as_tensor().to_vec2::<f32>()?, s.as_tensor().to_vec2::<f32>()?);
            for i in 0..t.len() {
                for j in 0..t[i].len() {
                    let want = 0.75 * b[i][j] + 0.25 * s[i][j];
                    assert!((t[i][j] - want).abs() < 1e-7);
                }
            }
        }
        Ok(())
    }
}
