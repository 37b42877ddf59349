//! DAC's objectives as functions of network outputs (one value per batch row), each with its
//! gradient in closed form, so that tests can check them against known answers and finite
//! differences. alpha enters per row.

/// Keeps log R and log(1 - R) finite at R = 0 or 1.
pub const RATIO_EPS: f32 = 1e-20;

pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

pub fn mean(values: &[f32]) -> f64 {
    values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len().max(1) as f64
}

/// 0.5 * mean((prediction - target)^2), the Q and V losses (eq. 19, 20), and its gradient in
/// the prediction.
pub fn half_mse(prediction: &[f32], target: &[f32]) -> (f64, Vec<f32>) {
    let scale = 1.0 / prediction.len() as f32;
    let diff: Vec<f32> = prediction.iter().zip(target).map(|(p, t)| p - t).collect();
    let loss = 0.5 * mean(&diff.iter().map(|d| d * d).collect::<Vec<_>>());
    (loss, diff.iter().map(|d| d * scale).collect())
}

/// The ratio objective (eq. 16/18), which is also the alpha-skew JS divergence estimate:
/// E[alpha (log R(s, a_pi) - log alpha) + (1 - alpha) (log(1 - R(s, a_D)) - log(1 - alpha))].
/// The ratio loss is its negative. Maximal, and equal to D_JS^alpha(pi || q), at
/// R = alpha pi / (alpha pi + (1 - alpha) q).
pub fn ratio_objective(log_r_pi: &[f32], log_1m_r_d: &[f32], alpha: &[f32]) -> f64 {
    let rows: Vec<f32> = (0..alpha.len())
        .map(|i| {
            let a = alpha[i];
            a * (log_r_pi[i] - a.ln()) + (1.0 - a) * (log_1m_r_d[i] - (1.0 - a).ln())
        })
        .collect();
    mean(&rows)
}

/// The ratio loss (minus the objective, R = sigmoid(logit) on both action sets) and its
/// gradients in the logits on a_pi and on a_D.
pub fn ratio_loss(r_pi: &[f32], r_d: &[f32], alpha: &[f32]) -> (f64, Vec<f32>, Vec<f32>) {
    let log_r_pi: Vec<f32> = r_pi.iter().map(|&r| (r + RATIO_EPS).ln()).collect();
    let log_1m_r_d: Vec<f32> = r_d.iter().map(|&r| (1.0 - r + RATIO_EPS).ln()).collect();
    let loss = -ratio_objective(&log_r_pi, &log_1m_r_d, alpha);
    let scale = 1.0 / alpha.len() as f32;
    // d log(R + e) / d logit = R (1 - R) / (R + e), and d log(1 - R + e) / d logit its mirror.
    let grad_pi = r_pi
        .iter()
        .zip(alpha)
        .map(|(&r, &a)| -a * scale * (r * (1.0 - r) / (r + RATIO_EPS)))
        .collect();
    let grad_d = r_d
        .iter()
        .zip(alpha)
        .map(|(&r, &a)| (1.0 - a) * scale * (r * (1.0 - r) / (1.0 - r + RATIO_EPS)))
        .collect();
    (loss, grad_pi, grad_d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algorithm::adam::Adam;
    use crate::algorithm::matrix::Matrix;
    use crate::algorithm::nets::Mlp;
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
        (-(a - mean).powi(2) / (2.0 * std * std)).exp()
            / (std * (2.0 * std::f64::consts::PI).sqrt())
    }

    #[test]
    fn the_ratio_network_converges_to_the_optimal_ratio() {
        let alpha = 0.5f64;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut net = Mlp::new("ratio", &[1, 1], &[64, 64], 1, &mut rng);
        let mut adam = Adam::new(net.params(), 1e-3, crate::algorithm::AdamEpsilon::Pytorch);
        let batch = 512;
        let alpha_rows = vec![alpha as f32; batch];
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
            let column = |v: Vec<f32>| Matrix::from_vec(batch, 1, v);
            let (s, a_pi, a_d) = (column(s), column(a_pi), column(a_d));
            let (pi_pass, d_pass) = (net.forward(&[&s, &a_pi]), net.forward(&[&s, &a_d]));
            let r = |m: &Matrix| m.data().iter().map(|&z| sigmoid(z)).collect::<Vec<f32>>();
            let (_, grad_pi, grad_d) =
                ratio_loss(&r(&pi_pass.output), &r(&d_pass.output), &alpha_rows);
            let mut grads = net.zero_grads();
            net.backward(&pi_pass, column(grad_pi), Some(&mut grads), None);
            net.backward(&d_pass, column(grad_d), Some(&mut grads), None);
            adam.step(net.params_mut().iter_mut(), grads.iter());
        }
        // 64 test points where both densities have mass.
        let mut errors = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                let state = -0.9 + 1.8 * i as f64 / 7.0;
                let a = -1.0 + 1.6 * j as f64 / 7.0;
                let (p, q) = (density(pi_params(state), a), density(q_params(state), a));
                let optimum = alpha * p / (alpha * p + (1.0 - alpha) * q);
                let x = |v: f64| Matrix::from_vec(1, 1, vec![v as f32]);
                let r = sigmoid(net.forward(&[&x(state), &x(a)]).output.data()[0]);
                errors.push((f64::from(r) - optimum).abs());
            }
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let max = errors.iter().copied().fold(0.0, f64::max);
        // Sampling noise of 3000 x 512 draws bounds how close the fit gets; a network that had
        // not learned the ratio would be off by ~0.2 on average (the optimum spans 0.1-0.8 here).
        assert!(
            mean < 0.03 && max < 0.08,
            "mean |R - R*| {mean:.4}, max {max:.4}"
        );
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
    fn the_entropy_decomposition_of_equation_6_holds_with_its_constant() {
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
            let j_raw = integrate(|a| {
                alpha * p(a) * r_star(a).ln() + (1.0 - alpha) * qd(a) * (1.0 - r_star(a)).ln()
            });
            let c = -alpha * alpha.ln() - (1.0 - alpha) * (1.0 - alpha).ln();
            assert!(
                (h_mix - (j_raw + c + alpha * h_pi + (1.0 - alpha) * h_q)).abs() < 1e-6,
                "alpha {alpha}: eq. 6"
            );
            assert!(
                (js - (j_raw + c)).abs() < 1e-9,
                "alpha {alpha}: D_JS = J(R*) + c"
            );
            assert!(c > 0.0 && js > 0.0);

            // Our ratio objective at the optimal R is that JS divergence. On a quadrature grid,
            // rows weighted by rows * density * h make the batch means expectations (the
            // constant log alpha terms integrate to themselves since each density sums to 1).
            let (n, h) = (4000usize, 20.0 / 4000.0);
            let grid: Vec<f64> = (0..n).map(|i| -10.0 + (i as f64 + 0.5) * h).collect();
            let r_star = |a: f64| alpha * p(a) / mix(a);
            let column =
                |f: &dyn Fn(f64) -> f64| grid.iter().map(|&a| f(a) as f32).collect::<Vec<_>>();
            let log_r_pi = column(&|a| n as f64 * p(a) * h * r_star(a).ln());
            let log_1m_r_d = column(&|a| n as f64 * qd(a) * h * (1.0 - r_star(a)).ln());
            let objective = ratio_objective(&log_r_pi, &log_1m_r_d, &vec![alpha as f32; n]);
            assert!(
                (objective - js).abs() < 1e-3,
                "alpha {alpha}: objective {objective} vs JS {js}"
            );
        }
    }

    /// Each closed-form gradient against central differences of its loss.
    #[test]
    fn loss_gradients_match_finite_differences() {
        let check = |loss: &dyn Fn(&[f32]) -> f64, at: &[f32], analytic: &[f32]| {
            for k in 0..at.len() {
                let h = 1e-3f32;
                let (mut up, mut down) = (at.to_vec(), at.to_vec());
                up[k] += h;
                down[k] -= h;
                let numeric = (loss(&up) - loss(&down)) / (2.0 * f64::from(h));
                let got = f64::from(analytic[k]);
                assert!(
                    (numeric - got).abs() < 1e-4 + 1e-2 * numeric.abs(),
                    "[{k}]: numeric {numeric} vs analytic {got}"
                );
            }
        };
        let target = [0.5f32, -1.0, 2.0];
        let prediction = [0.1f32, 0.7, 2.5];
        check(
            &|p| half_mse(p, &target).0,
            &prediction,
            &half_mse(&prediction, &target).1,
        );

        let alpha = [0.5f32, 0.3, 0.8];
        let (logit_pi, logit_d) = ([0.4f32, -1.2, 2.0], [-0.3f32, 1.5, 0.1]);
        let sig = |z: &[f32]| z.iter().map(|&z| sigmoid(z)).collect::<Vec<f32>>();
        let (_, grad_pi, grad_d) = ratio_loss(&sig(&logit_pi), &sig(&logit_d), &alpha);
        check(
            &|z| ratio_loss(&sig(z), &sig(&logit_d), &alpha).0,
            &logit_pi,
            &grad_pi,
        );
        check(
            &|z| ratio_loss(&sig(&logit_pi), &sig(z), &alpha).0,
            &logit_d,
            &grad_d,
        );
    }
}
