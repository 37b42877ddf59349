//! Adam with moment estimates that can be saved and restored, in either of the two places
//! frameworks put epsilon, fused into one pass per parameter.

use super::config::AdamEpsilon;
use super::matrix::Matrix;
use rayon::prelude::*;

pub const BETA1: f32 = 0.9;
pub const BETA2: f32 = 0.999;
pub const EPSILON: f32 = 1e-8;

#[derive(Debug, Clone)]
pub struct Adam {
    pub learning_rate: f64,
    pub epsilon_form: AdamEpsilon,
    /// Updates taken so far (t in the bias corrections).
    pub steps: u64,
    /// First and second moments, one pair per parameter, in parameter order.
    pub moments: Vec<(Matrix, Matrix)>,
}

impl Adam {
    pub fn new<'a>(
        params: impl IntoIterator<Item = &'a Matrix>,
        learning_rate: f64,
        epsilon_form: AdamEpsilon,
    ) -> Self {
        let moments = params
            .into_iter()
            .map(|p| {
                (
                    Matrix::zeros(p.rows(), p.cols()),
                    Matrix::zeros(p.rows(), p.cols()),
                )
            })
            .collect();
        Self {
            learning_rate,
            epsilon_form,
            steps: 0,
            moments,
        }
    }

    /// One step on every parameter, each with its gradient, in the order the moments follow.
    /// All parameters share the step counter, as separate optimisers stepped together would.
    /// The parameters are stepped in parallel on rayon's pool, each on one thread, so the
    /// result does not depend on the thread count.
    pub fn step<'a>(
        &mut self,
        params: impl Iterator<Item = &'a mut Matrix>,
        grads: impl Iterator<Item = &'a Matrix>,
    ) {
        self.steps += 1;
        let t = self.steps as i32;
        let (bias1, bias2) = (
            1.0 - f64::from(BETA1).powi(t),
            1.0 - f64::from(BETA2).powi(t),
        );
        let (learning_rate, form) = (self.learning_rate, self.epsilon_form);
        let mut each: Vec<_> = params.zip(grads).zip(self.moments.iter_mut()).collect();
        each.par_iter_mut().for_each(|((param, grad), (m, v))| {
            let elements = param
                .data_mut()
                .iter_mut()
                .zip(grad.data())
                .zip(m.data_mut().iter_mut().zip(v.data_mut().iter_mut()));
            match form {
                // TF1: p -= lr_t m / (sqrt(v) + eps) with lr_t = lr sqrt(1 - b2^t) / (1 - b1^t).
                AdamEpsilon::Tf1 => {
                    let lr_t = (learning_rate * bias2.sqrt() / bias1) as f32;
                    for ((p, &g), (m, v)) in elements {
                        (*m, *v) = moments(*m, *v, g);
                        *p -= lr_t * *m / (v.sqrt() + EPSILON);
                    }
                }
                // PyTorch: p -= (lr / (1 - b1^t)) m / (sqrt(v) / sqrt(1 - b2^t) + eps).
                AdamEpsilon::Pytorch => {
                    let (step_size, bias2_sqrt) =
                        ((learning_rate / bias1) as f32, bias2.sqrt() as f32);
                    for ((p, &g), (m, v)) in elements {
                        (*m, *v) = moments(*m, *v, g);
                        *p -= step_size * (*m / (v.sqrt() / bias2_sqrt + EPSILON));
                    }
                }
            }
        });
    }
}

/// The moment updates, written as PyTorch computes them (m by lerp towards g).
fn moments(m: f32, v: f32, g: f32) -> (f32, f32) {
    (
        m + (1.0 - BETA1) * (g - m),
        v * BETA2 + (1.0 - BETA2) * g * g,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two steps on f(p) = sum(c * p^2) against the formulas written out by hand in f64.
    fn check(form: AdamEpsilon) {
        let mut p = Matrix::from_vec(1, 3, vec![1.0, -2.0, 0.5]);
        let cs = [3.0f64, 0.5, 100.0];
        let mut adam = Adam::new([&p], 0.1, form);
        let mut want = [1.0f64, -2.0, 0.5];
        let (mut m, mut v) = ([0.0f64; 3], [0.0f64; 3]);
        for t in 1..=2 {
            let grad = Matrix::from_vec(
                1,
                3,
                (0..3)
                    .map(|i| (2.0 * cs[i] * f64::from(p.data()[i])) as f32)
                    .collect(),
            );
            adam.step([&mut p].into_iter(), [&grad].into_iter());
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
        for (i, (&got, want)) in p.data().iter().zip(want).enumerate() {
            assert!(
                (f64::from(got) - want).abs() < 1e-6,
                "{form:?} [{i}]: {got} vs {want}"
            );
        }
        // After the first step every component moved by ~lr (Adam's normalised step).
        assert!((f64::from(p.data()[0]) - 1.0).abs() > 0.15);
    }

    #[test]
    fn tf1_form_matches_the_hand_computation() {
        check(AdamEpsilon::Tf1)
    }

    #[test]
    fn pytorch_form_matches_the_hand_computation() {
        check(AdamEpsilon::Pytorch)
    }
}
