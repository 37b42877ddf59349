//! DAC's objectives as pure functions of network outputs (shape (B, 1) each), so that tests
//! can check them against known answers. alpha enters as a per-row tensor.

use candle_core::{Result, Tensor};

/// The ratio objective (eq. 16/18), which is also the alpha-skew JS divergence estimate:
/// E[alpha (log R(s, a_pi) - log alpha) + (1 - alpha) (log(1 - R(s, a_D)) - log(1 - alpha))].
/// The ratio loss is its negative. Maximal, and equal to D_JS^alpha(pi || q), at
/// R = alpha pi / (alpha pi + (1 - alpha) q).
pub fn ratio_objective(log_r_pi: &Tensor, log_1m_r_d: &Tensor, alpha: &Tensor) -> Result<Tensor> {
    let one_m_alpha = alpha.affine(-1.0, 1.0)?;
    let pi_term = (alpha * (log_r_pi - alpha.log()?)?)?;
    let buffer_term = (&one_m_alpha * (log_1m_r_d - one_m_alpha.log()?)?)?;
    (pi_term + buffer_term)?.mean_all()
}

/// 0.5 * mean((prediction - target)^2), the Q and V losses (eq. 19, 20).
pub fn half_mse(prediction: &Tensor, target: &Tensor) -> Result<Tensor> {
    (prediction - target)?.sqr()?.mean_all()? * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dac::nets::{Mlp, Params};
    use candle_core::{Device, Var};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// pi(a|s) and q(a|s): overlapping, state-dependent 1-D Gaussians on the action.
    fn pi_params(s: f64) -> (f64, f64) {
        (0.4 * s, 0.5)
    }
    fn q_params(s: f64) -> (f64, f64) {
        (-0.3 + 0.2 * s, 0.8)
    }
    fn density((mean, std): (f64, f64), a: f64) -> f64 {
        (-(a - mean).powi(2) / (2.0 * std * std)).exp() / (std * (2.0 * std::f64::consts::PI).sqrt())
    }

    #[test]
    fn the_ratio_network_converges_to_the_optimal_ratio() -> Result<()> {
        let device = Device::Cpu;
        let alpha = 0.5f64;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let net = Mlp::new("ratio", &[1, 1], &[64, 64], 1, &mut rng, &device)?;
        let params: Vec<Var> = net.named_params().into_iter().map(|(_, v)| v.clone()).collect();
        let mut adam = crate::dac::adam::Adam::new(&params, 1e-3, crate::dac::AdamEpsilon::Pytorch)?;
        let batch = 512;
        let alpha_t = Tensor::full(alpha as f32, (batch, 1), &device)?;
        for _ in 0..3000 {
            let (mut s, mut a_pi, mut a_d) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..batch {
                let state = rand::Rng::random_range(&mut rng, -1.0..1.0);
                let (pm, ps) = pi_params(state);
                let (qm, qs) = q_params(state);
                s.push(state as f32);
                a_pi.push(Normal::new(pm, ps).unwrap().sample(&mut rng) as f32);
                a_d.push(Normal::new(qm, qs).unwrap().sample(&mut rng) as f32);
            }
            let t = |v: Vec<f32>| Tensor::from_vec(v, (batch, 1), &device);
            let s = t(s)?;
            let r_pi = candle_nn::ops::sigmoid(&net.forward(&[&s, &t(a_pi)?], Params::Tracked)?)?;
            let r_d = candle_nn::ops::sigmoid(&net.forward(&[&s, &t(a_d)?], Params::Tracked)?)?;
            let objective = ratio_objective(&r_pi.affine(1.0, 1e-20)?.log()?, &r_d.affine(-1.0, 1.0 + 1e-20)?.log()?, &alpha_t)?;
            adam.step(&params, &objective.neg()?.backward()?)?;
        }
        // 64 test points where both densities have mass.
        let mut errors = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                let state = -0.9 + 1.8 * i as f64 / 7.0;
                let a = -1.0 + 1.6 * j as f64 / 7.0;
                let (p, q) = (density(pi_params(state), a), density(q_params(state), a));
                let optimum = alpha * p / (alpha * p + (1.0 - alpha) * q);
                let x = |v: f64| Tensor::new(&[[v as f32]], &device);
                let r = candle_nn::ops::sigmoid(&net.forward(&[&x(state)?, &x(a)?], Params::Frozen)?)?;
                errors.push((f64::from(r.flatten_all()?.to_vec1::<f32>()?[0]) - optimum).abs());
            }
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let max = errors.iter().copied().fold(0.0, f64::max);
        // Sampling noise of 3000 x 512 draws bounds how close the fit gets; a network that had
        // not learned the ratio would be off by ~0.2 on average (the optimum spans 0.1-0.8 here).
        assert!(mean < 0.03 && max < 0.08, "mean |R - R*| {mean:.4}, max {max:.4}");
        Ok(())
    }

    /// Riemann sum over a fine grid (the integrands are smooth and decay fast).
    fn integrate(f: impl Fn(f64) -> f64) -> f64 {
        let (lo, hi, n) = (-10.0, 10.0, 200_000);
        let h = (hi - lo) / n as f64;
        (0..n).map(|i| f(lo + (i as f64 + 0.5) * h)).sum::<f64>() * h
    }

    /// Equation (6) in terms of what the ratio network estimates,
    /// J(R*) = alpha E_pi[log R*] + (1 - alpha) E_q[log(1 - R*)]: the mixture entropy is
    /// J(R*) + c + alpha H(pi) + (1 - alpha) H(q) with the constant
    /// c = -alpha log alpha - (1 - alpha) log(1 - alpha). The paper's D_JS^alpha equals J(R*) + c,
    /// and so does our ratio objective, which carries the log alpha terms.
    #[test]
    fn the_entropy_decomposition_of_equation_6_holds_with_its_constant() -> Result<()> {
        let device = Device::Cpu;
        for alpha in [0.2, 0.5, 0.8] {
            let (pi, q) = ((0.3, 0.6), (-0.5, 1.1));
            let p = |a: f64| density(pi, a);
            let qd = |a: f64| density(q, a);
            let mix = |a: f64| alpha * p(a) + (1.0 - alpha) * qd(a);
            let r_star = |a: f64| alpha * p(a) / mix(a);
            let xlogx = |f: f64| if f > 0.0 { f * f.ln() } else { 0.0 };
            let h_mix = -integrate(|a| xlogx(mix(a)));
            let h_pi = -integrate(|a| xlogx(p(a)));
            let h_q = -integrate(|a| xlogx(qd(a)));
            let js = integrate(|a| {
                let m = mix(a);
                let term = |w: f64, f: f64| if f > 0.0 { w * f * (f / m).ln() } else { 0.0 };
                term(alpha, p(a)) + term(1.0 - alpha, qd(a))
            });
            let j_raw = integrate(|a| alpha * p(a) * r_star(a).ln() + (1.0 - alpha) * qd(a) * (1.0 - r_star(a)).ln());
            let c = -alpha * alpha.ln() - (1.0 - alpha) * (1.0 - alpha).ln();
            assert!((h_mix - (j_raw + c + alpha * h_pi + (1.0 - alpha) * h_q)).abs() < 1e-6, "alpha {alpha}: eq. 6");
            assert!((js - (j_raw + c)).abs() < 1e-9, "alpha {alpha}: D_JS = J(R*) + c");
            assert!(c > 0.0 && js > 0.0);

            // Our ratio objective at the optimal R is that JS divergence. On a quadrature grid,
            // rows weighted by rows * density * h make the batch means expectations (the
            // constant log alpha terms integrate to themselves since each density sums to 1).
            let (n, h) = (4000usize, 20.0 / 4000.0);
            let grid: Vec<f64> = (0..n).map(|i| -10.0 + (i as f64 + 0.5) * h).collect();
            let r_star = |a: f64| alpha * p(a) / mix(a);
            let column = |f: &dyn Fn(f64) -> f64| Tensor::from_vec(grid.iter().map(|&a| f(a) as f32).collect::<Vec<_>>(), (n, 1), &device);
            let log_r_pi = column(&|a| n as f64 * p(a) * h * r_star(a).ln())?;
            let log_1m_r_d = column(&|a| n as f64 * qd(a) * h * (1.0 - r_star(a)).ln())?;
            let objective = ratio_objective(&log_r_pi, &log_1m_r_d, &Tensor::full(alpha as f32, (n, 1), &device)?)?;
            let objective = f64::from(objective.to_scalar::<f32>()?);
            assert!((objective - js).abs() < 1e-3, "alpha {alpha}: objective {objective} vs JS {js}");
        }
        Ok(())
    }
}
