//! Which passes of one update run side by side on rayon's pool. Each pass is one network's
//! forward or backward (every matrix product on the thread that runs it) and writes only its
//! own outputs or its own network's gradients, so the update does not depend on the thread
//! count, bit for bit.
//!
//! Each thread adds up the time it spends inside passes ([`take_busy_times`]), so a benchmark
//! can show how evenly the schedule loads the pool.

use super::super::matrix::Matrix;
use super::super::nets::{Mlp, Trace};
use super::super::policy::{ActionSample, Gaussian};
use super::super::{Batch, DacConfig};
use super::NativeNets;
use super::objectives::OutputGradients;
use std::cell::Cell;
use std::time::{Duration, Instant};

/// Every forward pass of one update.
pub(super) struct Passes {
    pub(super) actor: ActorPasses,
    pub(super) buffer: BufferPasses,
}

/// The forward passes that start from the policy's sample.
pub(super) struct ActorPasses {
    policy: Trace,
    pi: Gaussian,
    pub(super) sample: ActionSample,
    /// log pi(a_D|s), with pi held fixed.
    pub(super) log_pi_d: Vec<f32>,
    pub(super) q1: Trace,
    pub(super) q2: Trace,
    pub(super) ratio: Option<Trace>,
}

/// The forward passes on the batch alone: Q1, Q2 and R on (s, a_D), V(s), Vbar(s'), alpha(s).
pub(super) struct BufferPasses {
    pub(super) q1: Trace,
    pub(super) q2: Trace,
    pub(super) v: Trace,
    pub(super) v_next: Vec<f32>,
    pub(super) ratio: Option<Trace>,
    pub(super) alpha: Option<Trace>,
}

thread_local! {
    static BUSY: Cell<Duration> = const { Cell::new(Duration::ZERO) };
}

/// Runs one pass (or other work that calls no `rayon::join`), adding its time to this thread's.
pub(super) fn serial<T>(pass: impl FnOnce() -> T) -> T {
    let started = Instant::now();
    let out = pass();
    BUSY.with(|busy| busy.set(busy.get() + started.elapsed()));
    out
}

/// The time each thread of the current rayon pool spent in update passes since the last call
/// (by thread index), and resets it. Call it inside the pool (`ThreadPool::install`).
pub fn take_busy_times() -> Vec<Duration> {
    rayon::broadcast(|_| BUSY.take())
}

/// Every forward pass: the policy's, then those on its sample a_pi; beside them, those on the
/// batch alone.
pub(super) fn forward(nets: &NativeNets, batch: &Batch, eps: &Matrix) -> Passes {
    let (actor, buffer) = rayon::join(
        || actor_passes(nets, batch, eps),
        || buffer_passes(nets, batch),
    );
    Passes { actor, buffer }
}

/// pi at s, its sample, and Q1, Q2 and R on (s, a_pi).
fn actor_passes(nets: &NativeNets, batch: &Batch, eps: &Matrix) -> ActorPasses {
    let s = &batch.obs;
    let (policy, pi, sample, log_pi_d) = serial(|| {
        let policy = nets.policy.forward(&[s]);
        let pi = Gaussian::from_head(&policy.output);
        let sample = pi.sample(eps);
        let log_pi_d = pi.buffer_log_prob(&batch.action_u, &batch.action_squash);
        (policy, pi, sample, log_pi_d)
    });
    let a_pi = &sample.action;
    let (q1, (q2, ratio)) = rayon::join(
        || serial(|| nets.q1.forward(&[s, a_pi])),
        || {
            rayon::join(
                || serial(|| nets.q2.forward(&[s, a_pi])),
                || serial(|| nets.ratio.as_ref().map(|r| r.forward(&[s, a_pi]))),
            )
        },
    );
    ActorPasses {
        policy,
        pi,
        sample,
        log_pi_d,
        q1,
        q2,
        ratio,
    }
}

fn buffer_passes(nets: &NativeNets, batch: &Batch) -> BufferPasses {
    let (s, a_d) = (&batch.obs, &batch.action);
    let ((q1, q2), ((v, v_next), (ratio, alpha))) = rayon::join(
        || {
            rayon::join(
                || serial(|| nets.q1.forward(&[s, a_d])),
                || serial(|| nets.q2.forward(&[s, a_d])),
            )
        },
        || {
            rayon::join(
                || {
                    rayon::join(
                        || serial(|| nets.v.forward(&[s])),
                        || serial(|| nets.v_target.forward(&[&batch.next_obs]).output.into_data()),
                    )
                },
                || {
                    rayon::join(
                        || serial(|| nets.ratio.as_ref().map(|r| r.forward(&[s, a_d]))),
                        || serial(|| nets.alpha_net.as_ref().map(|n| n.forward(&[s]))),
                    )
                },
            )
        },
    );
    BufferPasses {
        q1,
        q2,
        v,
        v_next,
        ratio,
        alpha,
    }
}

/// Every backward pass, into `grads` (zeroed, in [`NativeNets::trained_nets`] order): the
/// policy's after the gradients in a_pi it reads through Q and R; the others beside it.
pub(super) fn backward(
    nets: &NativeNets,
    cfg: &DacConfig,
    eps: &Matrix,
    passes: &Passes,
    output_grads: OutputGradients,
    grads: &mut [Vec<Matrix>],
) {
    let (actor, buffer) = (&passes.actor, &passes.buffer);
    let OutputGradients {
        q1,
        q2,
        v,
        policy_log_pi,
        policy_q1,
        policy_q2,
        policy_ratio,
        ratio,
        alpha,
    } = output_grads;
    let [policy_g, q1_g, q2_g, v_g, extra @ ..] = grads else {
        unreachable!("four networks at least")
    };
    let mut extra = extra.iter_mut();
    let (ratio_g, alpha_g) = (extra.next(), extra.next());
    // dL_pi / d a_pi through a network the policy loss reads (none where it reads nothing).
    let action_grad = |net: &Mlp, pass: &Trace, grad: Option<Matrix>| {
        serial(|| grad.and_then(|g| net.backward(pass, g, None, Some(1))))
    };
    rayon::join(
        || {
            let ((via_q1, via_q2), via_r) = rayon::join(
                || {
                    rayon::join(
                        || action_grad(&nets.q1, &actor.q1, policy_q1),
                        || action_grad(&nets.q2, &actor.q2, policy_q2),
                    )
                },
                || match (&nets.ratio, &actor.ratio) {
                    (Some(net), Some(pass)) => action_grad(net, pass, policy_ratio),
                    _ => None,
                },
            );
            serial(|| {
                let mut grad_action =
                    Matrix::zeros(actor.sample.action.rows(), actor.sample.action.cols());
                for g in [via_q1, via_q2, via_r].iter().flatten() {
                    add_into(&mut grad_action, g);
                }
                let head_grad =
                    actor
                        .pi
                        .head_gradient(eps, &actor.sample, &grad_action, &policy_log_pi);
                nets.policy
                    .backward(&actor.policy, head_grad, Some(policy_g), None);
            });
        },
        || {
            // One task a pass, so that a thread done with the policy's chain steals what is left.
            rayon::join(
                || {
                    rayon::join(
                        || serial(|| nets.q1.backward(&buffer.q1, q1, Some(q1_g), None)),
                        || serial(|| nets.q2.backward(&buffer.q2, q2, Some(q2_g), None)),
                    )
                },
                || {
                    rayon::join(
                        || serial(|| nets.v.backward(&buffer.v, v, Some(v_g), None)),
                        || {
                            rayon::join(
                                || train_ratio(nets, actor, buffer, ratio, ratio_g),
                                || {
                                    serial(|| {
                                        train_alpha(
                                            nets,
                                            cfg.alpha_l2 as f32,
                                            buffer,
                                            alpha,
                                            alpha_g,
                                        )
                                    })
                                },
                            )
                        },
                    )
                },
            );
        },
    );
}

/// Backpropagates the ratio loss into the ratio network's gradients: its pass on a_pi and its
/// pass on a_D side by side, each into gradients of its own, summed in that order.
fn train_ratio(
    nets: &NativeNets,
    actor: &ActorPasses,
    buffer: &BufferPasses,
    ratio_grads: Option<(Matrix, Matrix)>,
    ratio_g: Option<&mut Vec<Matrix>>,
) {
    if let (Some(net), Some((grad_pi, grad_d)), Some(g), Some(pi_pass), Some(d_pass)) = (
        &nets.ratio,
        ratio_grads,
        ratio_g,
        &actor.ratio,
        &buffer.ratio,
    ) {
        let mut on_d = net.zero_grads();
        rayon::join(
            || serial(|| net.backward(pi_pass, grad_pi, Some(g), None)),
            || serial(|| net.backward(d_pass, grad_d, Some(&mut on_d), None)),
        );
        serial(|| {
            for (g, d) in g.iter_mut().zip(&on_d) {
                add_into(g, d);
            }
        });
    }
}

/// Backpropagates the alpha loss into the alpha network's gradients, plus its L2 penalty's.
fn train_alpha(
    nets: &NativeNets,
    alpha_l2: f32,
    buffer: &BufferPasses,
    alpha_grad: Option<Matrix>,
    alpha_g: Option<&mut Vec<Matrix>>,
) {
    if let (Some(net), Some(grad), Some(g), Some(pass)) =
        (&nets.alpha_net, alpha_grad, alpha_g, &buffer.alpha)
    {
        net.backward(pass, grad, Some(g), None);
        for (g, p) in g.iter_mut().zip(net.params()) {
            for (g, &p) in g.data_mut().iter_mut().zip(p.data()) {
                *g += alpha_l2 * p;
            }
        }
    }
}

fn add_into(acc: &mut Matrix, x: &Matrix) {
    for (a, &x) in acc.data_mut().iter_mut().zip(x.data()) {
        *a += x;
    }
}
