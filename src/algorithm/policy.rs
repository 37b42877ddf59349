//! The tanh-squashed diagonal Gaussian policy's math, on batches.
//!
//! The network outputs (mu, log_sigma) with log_sigma clipped to [-20, 2]; u = mu + sigma * eps,
//! a = tanh(u), and log pi(a|s) = log N(u; mu, sigma) - sum log(1 - tanh(u)^2 + 1e-6).
//! A buffer action a_D is scored at u = atanh(a_D - sign(a_D) * 1e-3), as the authors do, so
//! that saturated actions stay finite.

use super::matrix::Matrix;

pub const LOG_SIGMA_MIN: f32 = -20.0;
pub const LOG_SIGMA_MAX: f32 = 2.0;
/// Keeps log(1 - tanh(u)^2) finite where tanh saturates.
pub const SQUASH_EPS: f32 = 1e-6;
/// How far buffer actions are pulled in from +-1 before atanh.
pub const BUFFER_ACTION_SHRINK: f32 = 1e-3;
pub const HALF_LOG_2PI: f32 = 0.918_938_5;

/// The policy at a batch of states: the network's head split into mu and clipped log_sigma.
pub struct Gaussian {
    pub mu: Matrix,
    pub log_sigma: Matrix,
    /// Where log_sigma was inside the clip range (the clip passes gradient there only).
    unclipped: Vec<bool>,
}

/// One reparameterised sample a = tanh(mu + sigma * eps) per row, with log pi(a|s).
pub struct ActionSample {
    pub action: Matrix,
    /// (B, 1)
    pub log_prob: Vec<f32>,
}

impl Gaussian {
    /// Splits the policy network's output (B, 2 |A|) into mu and the clipped log_sigma.
    pub fn from_head(head: &Matrix) -> Self {
        let a = head.cols() / 2;
        let (mut mu, mut log_sigma, mut unclipped) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..head.rows() {
            let row = head.row(r);
            mu.extend_from_slice(&row[..a]);
            for &raw in &row[a..] {
                log_sigma.push(raw.clamp(LOG_SIGMA_MIN, LOG_SIGMA_MAX));
                unclipped.push((LOG_SIGMA_MIN..=LOG_SIGMA_MAX).contains(&raw));
            }
        }
        Self {
            mu: Matrix::from_vec(head.rows(), a, mu),
            log_sigma: Matrix::from_vec(head.rows(), a, log_sigma),
            unclipped,
        }
    }

    /// tanh(mu): the deterministic action.
    pub fn mode(&self) -> Matrix {
        Matrix::from_vec(
            self.mu.rows(),
            self.mu.cols(),
            self.mu.data().iter().map(|m| m.tanh()).collect(),
        )
    }

    /// a = tanh(mu + sigma eps) for standard-normal `eps`, and log pi(a|s). The Gaussian term
    /// uses (u - mu) / sigma = eps, which is what it equals along the reparameterised path.
    pub fn sample(&self, eps: &Matrix) -> ActionSample {
        let cols = self.mu.cols();
        let action: Vec<f32> = self
            .mu
            .data()
            .iter()
            .zip(self.log_sigma.data())
            .zip(eps.data())
            .map(|((&m, &ls), &e)| (m + ls.exp() * e).tanh())
            .collect();
        let log_prob = (0..self.mu.rows())
            .map(|r| {
                let span = r * cols..(r + 1) * cols;
                let gaussian: f32 = eps.data()[span.clone()]
                    .iter()
                    .zip(&self.log_sigma.data()[span.clone()])
                    .map(|(&e, &ls)| gaussian_log_density(e, ls))
                    .sum();
                let squash: f32 = action[span]
                    .iter()
                    .map(|&a| (1.0 - a * a + SQUASH_EPS).ln())
                    .sum();
                gaussian - squash
            })
            .collect();
        ActionSample {
            action: Matrix::from_vec(self.mu.rows(), cols, action),
            log_prob,
        }
    }

    /// log pi(a_D|s) of stored actions, given their pre-squash values `u_d` and squash
    /// corrections `sum log(1 - tanh(u_d)^2 + 1e-6)` (both from [`pre_squash`]), shape (B, 1).
    /// No gradient flows through it: the authors score buffer actions with pi held fixed.
    pub fn buffer_log_prob(&self, u_d: &Matrix, squash_d: &[f32]) -> Vec<f32> {
        let cols = self.mu.cols();
        (0..self.mu.rows())
            .map(|r| {
                let (mu, ls, u) = (self.mu.row(r), self.log_sigma.row(r), u_d.row(r));
                let gaussian: f32 = (0..cols)
                    .map(|j| gaussian_log_density((u[j] - mu[j]) / ls[j].exp(), ls[j]))
                    .sum();
                gaussian - squash_d[r]
            })
            .collect()
    }

    /// dL/d head, for a loss that depends on the sample through its action (`grad_action`,
    /// (B, |A|)) and its log-probability (`grad_log_prob`, per row), along the reparameterised
    /// path a = tanh(mu + exp(log_sigma) eps).
    pub fn head_gradient(
        &self,
        eps: &Matrix,
        sample: &ActionSample,
        grad_action: &Matrix,
        grad_log_prob: &[f32],
    ) -> Matrix {
        let (rows, cols) = (self.mu.rows(), self.mu.cols());
        let mut grad = Matrix::zeros(rows, 2 * cols);
        for (r, &g_lp) in grad_log_prob.iter().enumerate().take(rows) {
            for j in 0..cols {
                let k = r * cols + j;
                let a = sample.action.data()[k];
                // d log pi / d a = 2a / (1 - a^2 + 1e-6) through the squash correction.
                let g_a = grad_action.data()[k] + g_lp * 2.0 * a / (1.0 - a * a + SQUASH_EPS);
                let g_u = g_a * (1.0 - a * a);
                let g_log_sigma = g_u * self.log_sigma.data()[k].exp() * eps.data()[k] - g_lp;
                grad.data_mut()[r * 2 * cols + j] = g_u;
                grad.data_mut()[r * 2 * cols + cols + j] =
                    if self.unclipped[k] { g_log_sigma } else { 0.0 };
            }
        }
        grad
    }
}

/// log N(u; mu, sigma) of one component, given z = (u - mu) / sigma.
fn gaussian_log_density(z: f32, log_sigma: f32) -> f32 {
    -0.5 * z * z - log_sigma - HALF_LOG_2PI
}

/// For one stored action: u = atanh(a - sign(a) * 1e-3) per component and the row's squash
/// correction sum log(1 - tanh(u)^2 + 1e-6).
pub fn pre_squash(action: &[f32]) -> (Vec<f32>, f32) {
    let mut correction = 0.0f32;
    let u = action
        .iter()
        .map(|&a| {
            let shrunk = a - a.signum() * BUFFER_ACTION_SHRINK * f32::from(a != 0.0);
            let u = shrunk.atanh();
            correction += (1.0 - u.tanh().powi(2) + SQUASH_EPS).ln();
            u
        })
        .collect();
    (u, correction)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same density by a different route: the change of variables a = tanh(u) written
    /// with the Gaussian density in f64 and d tanh/du = 1 - tanh^2.
    fn independent_log_prob(a: &[f64], mu: &[f64], log_sigma: &[f64]) -> f64 {
        a.iter()
            .zip(mu)
            .zip(log_sigma)
            .map(|((&a, &m), &ls)| {
                let u = 0.5 * ((1.0 + a) / (1.0 - a)).ln();
                let sigma = ls.exp();
                let density = (-(u - m).powi(2) / (2.0 * sigma * sigma)).exp()
                    / (sigma * (2.0 * std::f64::consts::PI).sqrt());
                (density / (1.0 - a * a + f64::from(SQUASH_EPS))).ln()
            })
            .sum()
    }

    fn row(v: &[f32]) -> Matrix {
        Matrix::from_vec(1, v.len(), v.to_vec())
    }

    fn head(mu: &[f32], log_sigma: &[f32]) -> Matrix {
        row(&[mu, log_sigma].concat())
    }

    #[test]
    fn sampled_log_prob_matches_the_change_of_variables() {
        let mu = [0.3f32, -1.2, 0.05];
        let log_sigma = [-0.5f32, 0.2, -1.5];
        let eps = row(&[0.7f32, -1.1, 0.4]);
        let sample = Gaussian::from_head(&head(&mu, &log_sigma)).sample(&eps);
        let a: Vec<f64> = sample.action.data().iter().map(|&v| f64::from(v)).collect();
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let want = independent_log_prob(&a, &f(&mu), &f(&log_sigma));
        let got = sample.log_prob[0];
        assert!((f64::from(got) - want).abs() < 1e-4, "{got} vs {want}");
    }

    #[test]
    fn buffer_log_prob_shrinks_saturated_actions_and_matches_otherwise() {
        let action = [0.6f32, -0.2, 1.0, 0.0];
        let (u, correction) = pre_squash(&action);
        assert!(
            u.iter().all(|v| v.is_finite()),
            "a saturated action stays finite: {u:?}"
        );
        assert_eq!(u[3], 0.0);
        assert!((u[2].tanh() - (1.0 - BUFFER_ACTION_SHRINK)).abs() < 1e-6);
        let mu = [0.1f32, 0.4, 2.0, -0.3];
        let log_sigma = [-1.0f32, 0.5, 0.0, -0.2];
        let got =
            Gaussian::from_head(&head(&mu, &log_sigma)).buffer_log_prob(&row(&u), &[correction])[0];
        let shrunk: Vec<f64> = [0.6 - 1e-3, -0.2 + 1e-3, 1.0 - 1e-3, 0.0].to_vec();
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let want = independent_log_prob(&shrunk, &f(&mu), &f(&log_sigma));
        assert!((f64::from(got) - want).abs() < 2e-3, "{got} vs {want}");
    }

    #[test]
    fn log_sigma_is_clipped_and_passes_no_gradient_outside_the_clip() {
        let head = Matrix::from_vec(2, 2, vec![0.0, 5.0, 0.0, -30.0]);
        let policy = Gaussian::from_head(&head);
        assert_eq!(policy.log_sigma.data(), vec![2.0, -20.0]);
        let eps = Matrix::from_vec(2, 1, vec![0.5, 0.5]);
        let sample = policy.sample(&eps);
        let grad = policy.head_gradient(
            &eps,
            &sample,
            &Matrix::from_vec(2, 1, vec![1.0, 1.0]),
            &[1.0, 1.0],
        );
        assert_eq!((grad.data()[1], grad.data()[3]), (0.0, 0.0));
    }

    /// The loss L = sum(w * a) + sum(c * log pi) against central differences in the head.
    #[test]
    fn head_gradient_matches_finite_differences() {
        let eps = Matrix::from_vec(2, 2, vec![0.7, -1.1, 0.4, 1.3]);
        let w = Matrix::from_vec(2, 2, vec![0.5, -2.0, 1.5, 0.25]);
        let c = [0.8f32, -0.3];
        let loss = |head: &Matrix| -> f64 {
            let sample = Gaussian::from_head(head).sample(&eps);
            let linear: f64 = sample
                .action
                .data()
                .iter()
                .zip(w.data())
                .map(|(&a, &w)| f64::from(a * w))
                .sum();
            linear
                + sample
                    .log_prob
                    .iter()
                    .zip(&c)
                    .map(|(&l, &c)| f64::from(l * c))
                    .sum::<f64>()
        };
        let head = Matrix::from_vec(2, 4, vec![0.3, -0.6, -0.5, 0.2, 1.1, 0.05, -1.5, 0.4]);
        let policy = Gaussian::from_head(&head);
        let sample = policy.sample(&eps);
        let analytic = policy.head_gradient(&eps, &sample, &w, &c);
        for k in 0..head.data().len() {
            let h = 1e-3f32;
            let mut up = head.clone();
            up.data_mut()[k] += h;
            let mut down = head.clone();
            down.data_mut()[k] -= h;
            let numeric = (loss(&up) - loss(&down)) / (2.0 * f64::from(h));
            let got = f64::from(analytic.data()[k]);
            assert!(
                (numeric - got).abs() < 2e-3 + 1e-2 * numeric.abs(),
                "head[{k}]: numeric {numeric} vs analytic {got}"
            );
        }
    }
}
