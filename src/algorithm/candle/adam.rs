//! Adam on candle tensors, in both epsilon forms, with moments that convert to and from the
//! native optimiser's (and so to and from checkpoints). candle-nn's `AdamW` keeps its moments
//! private and knows only PyTorch's form.

use super::super::adam::{Adam, BETA1, BETA2, EPSILON};
use super::super::config::AdamEpsilon;
use super::nets::{to_matrix, to_tensor};
use candle_core::{Device, Result, Tensor, Var};

pub struct CandleAdam {
    learning_rate: f64,
    epsilon_form: AdamEpsilon,
    pub steps: u64,
    /// First and second moments, one pair per trained parameter, in the optimiser's order.
    moments: Vec<(Tensor, Tensor)>,
}

impl CandleAdam {
    pub fn from_native(adam: &Adam, device: &Device) -> Result<Self> {
        let moments = adam
            .moments
            .iter()
            .map(|(m, v)| Ok((to_tensor(m, device)?, to_tensor(v, device)?)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            learning_rate: adam.learning_rate,
            epsilon_form: adam.epsilon_form,
            steps: adam.steps,
            moments,
        })
    }

    pub fn to_native(&self) -> Result<Adam> {
        let moments = self
            .moments
            .iter()
            .map(|(m, v)| Ok((to_matrix(m)?, to_matrix(v)?)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Adam {
            learning_rate: self.learning_rate,
            epsilon_form: self.epsilon_form,
            steps: self.steps,
            moments,
        })
    }

    /// One step on every parameter with its gradient, the moments updated as PyTorch does
    /// (m by lerp towards g), all sharing the step counter.
    pub fn step(&mut self, params: &[&Var], grads: &[Tensor]) -> Result<()> {
        self.steps += 1;
        let t = self.steps as i32;
        let (bias1, bias2) = (
            1.0 - f64::from(BETA1).powi(t),
            1.0 - f64::from(BETA2).powi(t),
        );
        let (beta1, beta2, eps) = (f64::from(BETA1), f64::from(BETA2), f64::from(EPSILON));
        for ((param, g), (m, v)) in params.iter().zip(grads).zip(self.moments.iter_mut()) {
            *m = (&*m + ((g - &*m)? * (1.0 - beta1))?)?;
            *v = ((&*v * beta2)? + (g.sqr()? * (1.0 - beta2))?)?;
            let step = match self.epsilon_form {
                // TF1: lr_t m / (sqrt(v) + eps), lr_t = lr sqrt(1 - b2^t) / (1 - b1^t).
                AdamEpsilon::Tf1 => {
                    let lr_t = self.learning_rate * bias2.sqrt() / bias1;
                    ((&*m / (v.sqrt()? + eps)?)? * lr_t)?
                }
                // PyTorch: (lr / (1 - b1^t)) m / (sqrt(v) / sqrt(1 - b2^t) + eps).
                AdamEpsilon::Pytorch => {
                    let denominator = ((v.sqrt()? / bias2.sqrt())? + eps)?;
                    ((&*m / denominator)? * (self.learning_rate / bias1))?
                }
            };
            param.set(&(param.as_tensor() - step)?)?;
        }
        Ok(())
    }
}
