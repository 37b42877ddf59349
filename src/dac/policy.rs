//! The tanh-squashed diagonal Gaussian policy's math, on batches.
//!
//! The network outputs (mu, log_sigma) with log_sigma clipped to [-20, 2]; u = mu + sigma * eps,
//! a = tanh(u), and log pi(a|s) = log N(u; mu, sigma) - sum log(1 - tanh(u)^2 + 1e-6).
//! A buffer action a_D is scored at u = atanh(a_D - sign(a_D) * 1e-3), as the authors do, so
//! that saturated actions stay finite.

use candle_core::{Result, Tensor, D};

pub const LOG_SIGMA_MIN: f64 = -20.0;
pub const LOG_SIGMA_MAX: f64 = 2.0;
/// Keeps log(1 - tanh(u)^2) finite where tanh saturates.
pub const SQUASH_EPS: f64 = 1e-6;
/// How far buffer actions are pulled in from +-1 before atanh.
pub const BUFFER_ACTION_SHRINK: f32 = 1e-3;
const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

/// Splits the policy network's output into mu and the clipped log_sigma.
pub fn split_head(output: &Tensor, action_size: usize) -> Result<(Tensor, Tensor)> {
    let mu = output.narrow(1, 0, action_size)?;
    let log_sigma = output.narrow(1, action_size, action_size)?.clamp(LOG_SIGMA_MIN, LOG_SIGMA_MAX)?;
    Ok((mu, log_sigma))
}

/// The reparameterised sample a = tanh(mu + sigma * eps) for standard-normal noise `eps`.
pub fn sample(mu: &Tensor, log_sigma: &Tensor, eps: &Tensor) -> Result<Tensor> {
    (mu + log_sigma.exp()?.mul(eps)?)?.tanh()
}

/// log N(u; mu, sigma) per component, given z = (u - mu) / sigma.
fn gaussian_log_density(z: &Tensor, log_sigma: &Tensor) -> Result<Tensor> {
    ((z.sqr()? * -0.5)? - log_sigma)?.affine(1.0, -HALF_LOG_2PI)
}

/// log pi(a|s) of the sample `a = tanh(mu + sigma * eps)`, shape (B, 1). The Gaussian term uses
/// (u - mu) / sigma = eps, which is what it equals along the reparameterised path.
pub fn sampled_log_prob(log_sigma: &Tensor, eps: &Tensor, a: &Tensor) -> Result<Tensor> {
    let gaussian = gaussian_log_density(eps, log_sigma)?;
    let squash = (a.sqr()?.neg()? + (1.0 + SQUASH_EPS))?.log()?;
    (gaussian - squash)?.sum_keepdim(D::Minus1)
}

/// log pi(a_D|s) of stored actions, given their pre-squash values `u_d` and the squash
/// correction `sum log(1 - tanh(u_d)^2 + 1e-6)` (both from [`pre_squash`]), shape (B, 1).
pub fn buffer_log_prob(mu: &Tensor, log_sigma: &Tensor, u_d: &Tensor, squash_d: &Tensor) -> Result<Tensor> {
    let z = ((u_d - mu)? / log_sigma.exp()?)?;
    gaussian_log_density(&z, log_sigma)?.sum_keepdim(D::Minus1)? - squash_d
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
            correction += (1.0 - u.tanh().powi(2) + SQUASH_EPS as f32).ln();
            u
        })
        .collect();
    (u, correction)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    /// The same density by a different route: the change of variables a = tanh(u) written
    /// with the Gaussian density in f64 and d tanh/du = 1 - tanh^2.
    fn independent_log_prob(a: &[f64], mu: &[f64], log_sigma: &[f64]) -> f64 {
        a.iter()
            .zip(mu)
            .zip(log_sigma)
            .map(|((&a, &m), &ls)| {
                let u = 0.5 * ((1.0 + a) / (1.0 - a)).ln();
                let sigma = ls.exp();
                let density = (-(u - m).powi(2) / (2.0 * sigma * sigma)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
                (density / (1.0 - a * a + SQUASH_EPS)).ln()
            })
            .sum()
    }

    #[test]
    fn sampled_log_prob_matches_the_change_of_variables() -> Result<()> {
        let device = Device::Cpu;
        let mu = [0.3f32, -1.2, 0.05];
        let log_sigma = [-0.5f32, 0.2, -1.5];
        let eps = [0.7f32, -1.1, 0.4];
        let t = |v: &[f32]| Tensor::from_slice(v, (1, v.len()), &device);
        let a = sample(&t(&mu)?, &t(&log_sigma)?, &t(&eps)?)?;
        let got = sampled_log_prob(&t(&log_sigma)?, &t(&eps)?, &a)?.to_vec2::<f32>()?[0][0];
        let a: Vec<f64> = a.to_vec2::<f32>()?[0].iter().map(|&v| f64::from(v)).collect();
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let want = independent_log_prob(&a, &f(&mu), &f(&log_sigma));
        assert!((f64::from(got) - want).abs() < 1e-4, "{got} vs {want}");
        Ok(())
    }

    #[test]
    fn buffer_log_prob_shrinks_saturated_actions_and_matches_otherwise() -> Result<()> {
        let device = Device::Cpu;
        let action = [0.6f32, -0.2, 1.0, 0.0];
        let (u, correction) = pre_squash(&action);
        assert!(u.iter().all(|v| v.is_finite()), "a saturated action stays finite: {u:?}");
        assert_eq!(u[3], 0.0);
        assert!((u[2].tanh() - (1.0 - BUFFER_ACTION_SHRINK)).abs() < 1e-6);
        let mu = [0.1f32, 0.4, 2.0, -0.3];
        let log_sigma = [-1.0f32, 0.5, 0.0, -0.2];
        let t = |v: &[f32]| Tensor::from_slice(v, (1, v.len()), &device);
        let got = buffer_log_prob(&t(&mu)?, &t(&log_sigma)?, &t(&u)?, &Tensor::new(&[[correction]], &device)?)?.to_vec2::<f32>()?[0][0];
        let shrunk: Vec<f64> = [0.6 - 1e-3, -0.2 + 1e-3, 1.0 - 1e-3, 0.0].to_vec();
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        let want = independent_log_prob(&shrunk, &f(&mu), &f(&log_sigma));
        assert!((f64::from(got) - want).abs() < 2e-3, "{got} vs {want}");
        Ok(())
    }

    #[test]
    fn log_sigma_is_clipped() -> Result<()> {
        let device = Device::Cpu;
        let head = Tensor::new(&[[0.0f32, 5.0], [0.0, -30.0]], &device)?;
        let (_, log_sigma) = split_head(&head, 1)?;
        assert_eq!(log_sigma.to_vec2::<f32>()?, vec![vec![2.0], vec![-20.0]]);
        Ok(())
    }
}
