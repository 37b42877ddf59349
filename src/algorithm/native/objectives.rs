//! Every loss of one update, from the forward passes' outputs, with its gradient in those
//! outputs in closed form: the paper's equations, as [`super::super::candle`] writes them with
//! candle ops. Per row, on one thread; which passes produced the outputs, and in what order, is
//! [`super::schedule`]'s business.

use super::super::config::{ADAPTIVE_ALPHA_MIN, ADAPTIVE_ALPHA_SPAN, Regime, Weighting};
use super::super::losses::{RATIO_EPS, half_mse, mean, ratio_loss, sigmoid};
use super::super::matrix::Matrix;
use super::super::nets::{Mlp, Trace};
use super::super::{Batch, DacConfig, PolicyQ, UpdateStats};
use super::NativeNets;
use super::schedule::Passes;

/// The losses' values, and their gradients for the backward passes.
pub(super) struct Objectives {
    pub(super) stats: UpdateStats,
    /// The batch rows whose per-row values were not finite.
    pub(super) bad_rows: Vec<usize>,
    pub(super) output_grads: OutputGradients,
    pub(super) terms: RowTerms,
}

/// Per row, what the V target (eq. 12) adds to min Q(s, a_pi):
/// alpha pi_term + (1 - alpha) buffer_term, and its parts, for a probe to report.
pub(in crate::algorithm) struct RowTerms {
    /// min(Q1, Q2)(s, a_pi).
    pub(in crate::algorithm) q_pi: Vec<f32>,
    pub(in crate::algorithm) alpha: Vec<f32>,
    /// log R(s, a_pi) - log alpha: 0 where pi and the buffer agree; 0 without a ratio network.
    pub(in crate::algorithm) log_ratio: Vec<f32>,
    /// log R(s, a_pi) - log alpha - log pi(a_pi|s) (SAC: -log pi; alpha 0: 0).
    pub(in crate::algorithm) pi_term: Vec<f32>,
    /// clip(log R(s, a_D) - log alpha - log pi(a_D|s), +-|A|); 0 without a ratio network.
    pub(in crate::algorithm) buffer_term: Vec<f32>,
}

/// Each loss's gradient in the outputs of the passes it reads, (B, 1) columns unless said.
pub(super) struct OutputGradients {
    /// The Q losses' in Q1(s, a_D) and Q2(s, a_D), and the V loss's in V(s).
    pub(super) q1: Matrix,
    pub(super) q2: Matrix,
    pub(super) v: Matrix,
    /// The policy loss's in log pi(a_pi|s), per row.
    pub(super) policy_log_pi: Vec<f32>,
    /// The policy loss's in Q1 and Q2 on a_pi (none for a Q it does not read), and in R's logit
    /// on a_pi (read, not trained).
    pub(super) policy_q1: Option<Matrix>,
    pub(super) policy_q2: Option<Matrix>,
    pub(super) policy_ratio: Option<Matrix>,
    /// The ratio loss's in R's logits on a_pi and on a_D.
    pub(super) ratio: Option<(Matrix, Matrix)>,
    /// The alpha loss's in the alpha network's output z (its L2 term's is added by the pass).
    pub(super) alpha: Option<Matrix>,
}

/// Every loss on `batch` from the forward `passes` of `nets`.
pub(super) fn evaluate(
    cfg: &DacConfig,
    nets: &NativeNets,
    batch: &Batch,
    passes: &Passes,
) -> Objectives {
    let (actor, buffer) = (&passes.actor, &passes.buffer);
    let rows = batch.len();
    let per_row = 1.0 / rows as f32;
    let action_dim = batch.action.cols() as f32;
    let (log_pi, log_pi_d) = (&actor.sample.log_prob, &actor.log_pi_d);
    let (q1_pi, q2_pi) = (actor.q1.output.data(), actor.q2.output.data());
    let q_pi_min: Vec<f32> = q1_pi.iter().zip(q2_pi).map(|(a, b)| a.min(*b)).collect();

    // Q target (eq. 11 with reward scale 1/beta): y = scale r + (1 - d) gamma Vbar(s').
    let (scale, gamma) = (cfg.reward_scale as f32, cfg.gamma as f32);
    let y: Vec<f32> = (0..rows)
        .map(|i| batch.reward[i] * scale + (1.0 - batch.terminated[i]) * buffer.v_next[i] * gamma)
        .collect();
    let (q1_loss, q1_grad) = half_mse(buffer.q1.output.data(), &y);
    let (q2_loss, q2_grad) = half_mse(buffer.q2.output.data(), &y);
    let mut stats = UpdateStats {
        q1_loss,
        q2_loss,
        policy_entropy: -mean(log_pi),
        ..UpdateStats::default()
    };

    let mut policy_log_pi = vec![0.0f32; rows];
    let (mut policy_ratio, mut ratio_grads, mut alpha_grad) = (None, None, None);
    let zeros = || vec![0.0f32; rows];
    // (alpha, log_ratio, pi_term, buffer_term) per row, and the policy loss's rows before -Q.
    let ((alpha, log_ratio, pi_term, buffer_term), policy_rows) = match cfg.alpha.regime() {
        // alpha = 1 (SAC with a V network): no ratio network, log R = 0.
        Regime::Sac => {
            policy_log_pi.fill(per_row);
            stats.alpha = 1.0;
            let minus_log_pi = log_pi.iter().map(|l| -l).collect();
            (
                (vec![1.0; rows], zeros(), minus_log_pi, zeros()),
                log_pi.clone(),
            )
        }
        // alpha = 0: no entropy terms.
        Regime::NoEntropy => ((zeros(), zeros(), zeros(), zeros()), zeros()),
        Regime::Diverse(weighting) => {
            let alpha = alpha_rows(weighting, buffer.alpha.as_ref(), rows);
            let sigmoid_of = |pass: &Option<Trace>| -> Vec<f32> {
                pass.as_ref()
                    .expect("a diverse regime has a ratio network")
                    .output
                    .data()
                    .iter()
                    .map(|&z| sigmoid(z))
                    .collect()
            };
            let (r_pi, r_d) = (sigmoid_of(&actor.ratio), sigmoid_of(&buffer.ratio));
            let log_r_pi: Vec<f32> = r_pi.iter().map(|&r| (r + RATIO_EPS).ln()).collect();
            let log_r_d: Vec<f32> = r_d.iter().map(|&r| (r + RATIO_EPS).ln()).collect();

            // The V target's terms (eq. 12): log R - log alpha - log pi on a_pi, and the same
            // on a_D clipped to +-|A|.
            let log_ratio: Vec<f32> = (0..rows).map(|i| log_r_pi[i] - alpha[i].ln()).collect();
            let pi_term: Vec<f32> = (0..rows).map(|i| log_ratio[i] - log_pi[i]).collect();
            let buffer_term: Vec<f32> = (0..rows)
                .map(|i| (log_r_d[i] - alpha[i].ln() - log_pi_d[i]).clamp(-action_dim, action_dim))
                .collect();

            // Policy (eq. 17, minimised): -Q + alpha (log pi - log R) on a_pi.
            let policy_rows = (0..rows)
                .map(|i| alpha[i] * (log_pi[i] - log_r_pi[i]))
                .collect();
            for i in 0..rows {
                policy_log_pi[i] = alpha[i] * per_row;
            }
            policy_ratio = Some(column(
                (0..rows)
                    .map(|i| {
                        -alpha[i] * per_row * (r_pi[i] * (1.0 - r_pi[i]) / (r_pi[i] + RATIO_EPS))
                    })
                    .collect(),
            ));

            // Ratio (eq. 18, minimised).
            let (loss, grad_pi, grad_d) = ratio_loss(&r_pi, &r_d, &alpha);
            ratio_grads = Some((column(grad_pi), column(grad_d)));
            (stats.ratio_loss, stats.js_divergence) = (loss, -loss);

            if let (Some(net), Some(pass)) = (&nets.alpha_net, &buffer.alpha) {
                let buffer_log_ratio: Vec<f32> =
                    (0..rows).map(|i| log_r_d[i] - log_pi_d[i]).collect();
                let (loss, grad) = alpha_loss(
                    cfg,
                    action_dim,
                    net,
                    pass.output.data(),
                    &alpha,
                    &pi_term,
                    &buffer_log_ratio,
                );
                stats.alpha_loss = loss;
                alpha_grad = Some(column(grad));
            }
            stats.alpha = mean(&alpha);
            ((alpha, log_ratio, pi_term, buffer_term), policy_rows)
        }
    };
    // V target (eq. 12): Q + alpha pi_term + (1 - alpha) buffer_term.
    let v_target: Vec<f32> = (0..rows)
        .map(|i| q_pi_min[i] + alpha[i] * pi_term[i] + (1.0 - alpha[i]) * buffer_term[i])
        .collect();

    // The policy loss reads Q on a_pi: the smaller of the two per row, or Q1 (`policy_q`).
    let (q_for_policy, reads_q1): (&[f32], Vec<bool>) = match cfg.policy_q {
        PolicyQ::Min => (&q_pi_min, (0..rows).map(|i| q1_pi[i] <= q2_pi[i]).collect()),
        PolicyQ::Q1 => (q1_pi, vec![true; rows]),
    };
    stats.policy_loss = mean(
        &(0..rows)
            .map(|i| policy_rows[i] - q_for_policy[i])
            .collect::<Vec<_>>(),
    );
    // dL_pi / dQ on a_pi is -1/B on the rows where that Q is the one read.
    let policy_q = |q1: bool| -> Option<Matrix> {
        reads_q1.contains(&q1).then(|| {
            column(
                reads_q1
                    .iter()
                    .map(|&r| if r == q1 { -per_row } else { 0.0 })
                    .collect(),
            )
        })
    };
    let (v_loss, v_grad) = half_mse(buffer.v.output.data(), &v_target);
    stats.v_loss = v_loss;
    let squared = |a: f32, b: f32| (a - b) * (a - b);
    let bad_rows = (0..rows)
        .filter(|&i| {
            let q = squared(buffer.q1.output.data()[i], y[i])
                + squared(buffer.q2.output.data()[i], y[i]);
            let v = squared(buffer.v.output.data()[i], v_target[i]);
            !(q + v + policy_rows[i] - q_for_policy[i] + log_pi[i] + log_pi_d[i]).is_finite()
        })
        .collect();
    Objectives {
        stats,
        bad_rows,
        output_grads: OutputGradients {
            q1: column(q1_grad),
            q2: column(q2_grad),
            v: column(v_grad),
            policy_log_pi,
            policy_q1: policy_q(true),
            policy_q2: policy_q(false),
            policy_ratio,
            ratio: ratio_grads,
            alpha: alpha_grad,
        },
        terms: RowTerms {
            q_pi: q_pi_min,
            alpha,
            log_ratio,
            pi_term,
            buffer_term,
        },
    }
}

/// alpha per row: the constant, or alpha(s) from the alpha network's pass.
fn alpha_rows(weighting: Weighting, alpha_pass: Option<&Trace>, rows: usize) -> Vec<f32> {
    match weighting {
        Weighting::Constant(a) => vec![a; rows],
        Weighting::Learned => alpha_pass
            .expect("a learned alpha always runs its network")
            .output
            .data()
            .iter()
            .map(|&z| ADAPTIVE_ALPHA_SPAN * sigmoid(z) + ADAPTIVE_ALPHA_MIN)
            .collect(),
    }
}

/// Alpha adaptation (paper section 5): minimise E[alpha (log R_pi - log alpha - log pi) +
/// (1 - alpha) clip(log R_D - log alpha - log pi_D, +-|A|) - alpha c] + L2/2 |theta|^2,
/// with c = -alpha_control |A|; only alpha carries gradient, log alpha included. Returns the
/// loss and its gradient in the alpha network's output z; the L2 term's gradient is added by
/// its backward pass. `buffer_log_ratio` is log R_D - log pi_D.
fn alpha_loss(
    cfg: &DacConfig,
    action_dim: f32,
    net: &Mlp,
    logits: &[f32],
    alpha: &[f32],
    pi_term: &[f32],
    buffer_log_ratio: &[f32],
) -> (f64, Vec<f32>) {
    let target = (-cfg.alpha_control * f64::from(action_dim)) as f32;
    let per_row = 1.0 / alpha.len() as f32;
    let (mut rows, mut grad) = (
        Vec::with_capacity(alpha.len()),
        Vec::with_capacity(alpha.len()),
    );
    for i in 0..alpha.len() {
        let a = alpha[i];
        // pi_term was computed at this alpha: log R_pi - log alpha - log pi.
        let buffer = buffer_log_ratio[i] - a.ln();
        let clipped = buffer.clamp(-action_dim, action_dim);
        rows.push(a * pi_term[i] + (1.0 - a) * clipped - a * target);
        let d_clipped = if (-action_dim..=action_dim).contains(&buffer) {
            -1.0 / a
        } else {
            0.0
        };
        let d_alpha = pi_term[i] - 1.0 - clipped + (1.0 - a) * d_clipped - target;
        let sig = sigmoid(logits[i]);
        grad.push(d_alpha * ADAPTIVE_ALPHA_SPAN * sig * (1.0 - sig) * per_row);
    }
    let l2: f64 = net
        .params()
        .iter()
        .flat_map(|p| p.data())
        .map(|&p| f64::from(p * p))
        .sum();
    (mean(&rows) + cfg.alpha_l2 * l2 / 2.0, grad)
}

/// A (B, 1) matrix of per-row values.
fn column(values: Vec<f32>) -> Matrix {
    Matrix::from_vec(values.len(), 1, values)
}
