//! Adam with moment estimates that can be saved and restored (candle-nn's are private), in
//! either of the two places frameworks put epsilon.

use super::config::AdamEpsilon;
use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

pub const BETA1: f64 = 0.9;
pub const BETA2: f64 = 0.999;
pub const EPSILON: f64 = 1e-8;

#[derive(Debug)]
pub struct Adam {
    learning_rate: f64,
    epsilon_form: AdamEpsilon,
    /// Updates taken so far (t in the bias corrections).
    pub steps: u64,
    /// First and second moments, one pair per parameter, in parameter order.
    pub moments: Vec<(Tensor, Tensor)>,
}

impl Adam {
    pub fn new(params: &[Var], learning_rate: f64, epsilon_form: AdamEpsilon) -> Result<Self> {
        let moments = params.iter().map(|p| Ok((p.zeros_like()?, p.zeros_like()?))).collect::<Result<_>>()?;
        Ok(Self { learning_rate, epsilon_form, steps: 0, moments })
    }

    /// One step on every parameter that has a gradient in `grads` (the others keep their
    /// moments and values; all share the step counter, as separate optimisers stepped together
    /// would).
    pub fn step(&mut self, params: &[Var], grads: &GradStore) -> Result<()> {
        self.steps += 1;
        let t = self.steps as i32;
        let (bias1, bias2) = (1.0 - BETA1.powi(t), 1.0 - BETA2.powi(t));
        for (param, (m, v)) in params.iter().zip(self.moments.iter_mut()) {
            let Some(g) = grads.get(param.as_tensor()) else { continue };
            // Gradients carry the backward graph; the moments must not keep it alive.
            let g = g.detach();
            *m = ((&*m * BETA1)? + (&g * (1.0 - BETA1))?)?;
            *v = ((&*v * BETA2)? + (g.sqr()? * (1.0 - BETA2))?)?;
            let update = match self.epsilon_form {
                AdamEpsilon::Tf1 => {
                    let lr_t = self.learning_rate * bias2.sqrt() / bias1;
                    ((&*m * lr_t)? / (v.sqrt()? + EPSILON)?)?
                }
                AdamEpsilon::Pytorch => {
                    let denom = ((v.sqrt()? / bias2.sqrt())? + EPSILON)?;
                    ((&*m * (self.learning_rate / bias1))? / denom)?
                }
            };
            param.set(&(param.as_tensor() - update)?)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    /// Two steps on f(p) = sum(c * p^2) against the formulas written out by hand in f64.
    fn check(form: AdamEpsilon) -> Result<()> {
        let device = Device::Cpu;
        let p = Var::new(&[1.0f32, -2.0, 0.5], &device)?;
        let c = Tensor::new(&[3.0f32, 0.5, 100.0], &device)?;
        let mut adam = Adam::new(std::slice::from_ref(&p), 0.1, form)?;
        let mut want = [1.0f64, -2.0, 0.5];
        let (mut m, mut v) = ([0.0f64; 3], [0.0f64; 3]);
        let cs = [3.0f64, 0.5, 100.0];
        for t in 1..=2 {
            let loss = (p.as_tensor().sqr()? * &c)?.sum_all()?;
            adam.step(std::slice::from_ref(&p), &loss.backward()?)?;
            for i in 0..3 {
                let g = 2.0 * cs[i] * want[i];
                m[i] = 0.9 * m[i] + 0.1 * g;
                v[i] = 0.999 * v[i] + 0.001 * g * g;
                let (b1, b2) = (1.0 - 0.9f64.powi(t), 1.0 - 0.999f64.powi(t));
                want[i] -= match form {
                    AdamEpsilon::Tf1 => 0.1 * b2.sqrt() / b1 * m[i] / (v[i].sqrt() + 1e-8),
                    AdamEpsilon::Pytorch => 0.1 * (m[i] / b1) / ((v[i] / b2).sqrt() + 1e-8),
                };
            }
        }
        let got = p.as_tensor().to_vec1::<f32>()?;
        for i in 0..3 {
            assert!((f64::from(got[i]) - want[i]).abs() < 1e-6, "{form:?} [{i}]: {} vs {}", got[i], want[i]);
        }
        // After the first step every component moved by ~lr (Adam's normalised step).
        assert!((f64::from(got[0]) - 1.0).abs() > 0.15);
        Ok(())
    }

    #[test]
    fn tf1_form_matches_the_hand_computation() -> Result<()> {
        check(AdamEpsilon::Tf1)
    }

    #[test]
    fn pytorch_form_matches_the_hand_computation() -> Result<()> {
        check(AdamEpsilon::Pytorch)
    }
}
