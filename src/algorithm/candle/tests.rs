//! The candle backend against the native one: the same learner on both, fed the same batches
//! and noise, must agree on every loss, gradient and parameter over consecutive updates, to the
//! tolerance the PyTorch cross-check holds the native update to (tests/python/
//! test_dac_crosscheck.py): a relative error of at most 1e-4, per loss relative to
//! max(|native|, 1), per gradient and per parameter tensor in the Euclidean norm, the latter's
//! norm at least that of one Adam step (lr on every element).

use super::super::{AdamEpsilon, Alpha, Backend, Batch, Dac, DacConfig, PolicyQ, UpdateStats};
use crate::algorithm::matrix::Matrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const TOLERANCE: f64 = 1e-4;
const UPDATES: usize = 4;
/// HalfCheetah's sizes (those of the PyTorch cross-check), with smaller networks and batch.
const OBS: usize = 17;
const ACT: usize = 6;

fn config(alpha: Alpha, policy_q: PolicyQ, adam_epsilon: AdamEpsilon) -> DacConfig {
    DacConfig {
        alpha,
        policy_q,
        adam_epsilon,
        hidden: vec![64, 64],
        batch_size: 64,
        ..DacConfig::default()
    }
}

fn on(backend: Backend, config: &DacConfig) -> Dac {
    let config = DacConfig {
        backend,
        ..config.clone()
    };
    Dac::new(config, OBS, ACT, 11).unwrap()
}

/// Standard-normal states and rewards, uniform actions with two saturated at +-1 (as stored
/// actions can be), one row in ten terminal; and the policy noise.
fn batch_and_noise(rows: usize, seed: u64) -> (Batch, Matrix) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal =
        |n: usize| -> Vec<f32> { (0..n).map(|_| rng.sample(StandardNormal)).collect() };
    let (obs, next_obs, rewards) = (normal(rows * OBS), normal(rows * OBS), normal(rows));
    let eps = Matrix::from_vec(rows, ACT, normal(rows * ACT));
    let mut actions: Vec<f32> = (0..rows * ACT)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    actions[..2].copy_from_slice(&[1.0, -1.0]);
    let terminated = (0..rows).map(|_| f32::from(rng.random_bool(0.1))).collect();
    let batch = Batch::from_rows(obs, actions, rewards, next_obs, terminated).unwrap();
    (batch, eps)
}

/// |a - b| / max(|b|, floor) in the Euclidean norm.
fn relative_error(a: &Matrix, b: &Matrix, floor: f64) -> f64 {
    let diff = norm(
        a.data()
            .iter()
            .zip(b.data())
            .map(|(&x, &y)| f64::from(x - y)),
    );
    diff / norm(b.data().iter().map(|&y| f64::from(y))).max(floor)
}

fn norm(values: impl Iterator<Item = f64>) -> f64 {
    values.map(|x| x * x).sum::<f64>().sqrt()
}

fn losses(s: &UpdateStats) -> [(&'static str, f64); 6] {
    [
        ("q1", s.q1_loss),
        ("q2", s.q2_loss),
        ("v", s.v_loss),
        ("policy", s.policy_loss),
        ("ratio", s.ratio_loss),
        ("alpha", s.alpha_loss),
    ]
}

/// The worst relative errors of `candle` against `native` over [`UPDATES`] updates: losses,
/// gradients, parameters after each step.
fn worst_errors(native: &mut Dac, candle: &mut Dac) -> [f64; 3] {
    let mut worst = [0.0f64; 3];
    let step_floor = native.config.learning_rate;
    for k in 0..UPDATES {
        let (batch, eps) = batch_and_noise(native.config.batch_size, 100 + k as u64);
        let (native_stats, native_grads) = native.named_gradients(&batch, &eps).unwrap();
        let (candle_stats, candle_grads) = candle.named_gradients(&batch, &eps).unwrap();
        for ((name, ours), (_, theirs)) in losses(&candle_stats).iter().zip(losses(&native_stats)) {
            let error = (ours - theirs).abs() / theirs.abs().max(1.0);
            assert!(
                error.is_finite(),
                "update {k}: {name} loss {ours} vs {theirs}"
            );
            worst[0] = worst[0].max(error);
        }
        assert_eq!(candle_grads.len(), native_grads.len());
        for ((name, ours), (native_name, theirs)) in candle_grads.iter().zip(&native_grads) {
            assert_eq!(name, native_name, "the same parameters in the same order");
            worst[1] = worst[1].max(relative_error(ours, theirs, 1e-12));
        }
        assert_eq!(
            native.update_with_noise(&batch, &eps).unwrap(),
            native_stats
        );
        assert_eq!(
            candle.update_with_noise(&batch, &eps).unwrap(),
            candle_stats
        );
        let native_params = native.named_params().unwrap();
        for ((name, ours), (_, theirs)) in candle.named_params().unwrap().iter().zip(&native_params)
        {
            let floor = step_floor * (theirs.data().len() as f64).sqrt();
            let error = relative_error(ours, theirs, floor);
            assert!(error.is_finite(), "after update {k}: {name}");
            worst[2] = worst[2].max(error);
        }
    }
    worst
}

#[test]
fn the_candle_update_matches_the_native_one_in_every_mode() {
    let modes = [
        (Alpha::Fixed(0.5), PolicyQ::Min, AdamEpsilon::Tf1),
        (Alpha::Adaptive, PolicyQ::Min, AdamEpsilon::Tf1),
        (Alpha::Fixed(1.0), PolicyQ::Min, AdamEpsilon::Pytorch),
        (Alpha::Fixed(0.0), PolicyQ::Min, AdamEpsilon::Tf1),
        (Alpha::Fixed(0.5), PolicyQ::Q1, AdamEpsilon::Pytorch),
        (Alpha::Adaptive, PolicyQ::Q1, AdamEpsilon::Pytorch),
    ];
    for (alpha, policy_q, adam_epsilon) in modes {
        let config = config(alpha, policy_q, adam_epsilon);
        let (mut native, mut candle) = (on(Backend::Native, &config), on(Backend::Candle, &config));
        assert_eq!(
            native.named_params().unwrap(),
            candle.named_params().unwrap(),
            "the same seed gives the same initial weights on both backends"
        );
        let worst = worst_errors(&mut native, &mut candle);
        let mode = format!("{alpha:?} {policy_q:?} {adam_epsilon:?}");
        let shown = worst.map(|e| format!("{e:.1e}")).join(", ");
        println!("{mode}: worst relative errors (losses, gradients, parameters) {shown}");
        assert!(
            worst.iter().all(|&e| e <= TOLERANCE),
            "{mode}: worst relative errors (losses, gradients, parameters) {worst:?}"
        );
        assert_eq!(candle.updates(), UPDATES as u64, "{mode}");
    }
}

/// The comparison has teeth: a candle learner with another discount disagrees with the native
/// one by far more than the tolerance.
#[test]
fn the_comparison_notices_a_different_update() {
    let config = config(Alpha::Fixed(0.5), PolicyQ::Min, AdamEpsilon::Tf1);
    let mut native = on(Backend::Native, &config);
    let mut candle = on(
        Backend::Candle,
        &DacConfig {
            gamma: 0.9,
            ..config
        },
    );
    let [_, gradients, _] = worst_errors(&mut native, &mut candle);
    assert!(gradients > 10.0 * TOLERANCE, "{gradients}");
}

/// A run saved on one backend resumes on the other: the checkpoint holds the same tensors
/// whichever wrote it, and training continues as if it had not switched.
#[test]
fn a_checkpoint_resumes_on_the_other_backend() {
    let config = config(Alpha::Adaptive, PolicyQ::Min, AdamEpsilon::Tf1);
    let dir = tempfile::tempdir().unwrap();
    let mut candle = on(Backend::Candle, &config);
    let mut native = on(Backend::Native, &config);
    worst_errors(&mut native, &mut candle);
    candle.save(dir.path()).unwrap();
    let mut resumed = Dac::load(dir.path()).unwrap();
    assert_eq!(resumed.config.backend, Backend::Candle);
    assert_eq!(
        resumed.named_params().unwrap(),
        candle.named_params().unwrap()
    );
    resumed.set_backend(Backend::Native).unwrap();
    assert_eq!(resumed.config.backend, Backend::Native);
    assert_eq!(
        resumed.named_params().unwrap(),
        candle.named_params().unwrap()
    );
    assert_eq!(resumed.updates(), candle.updates());

    // Onward, the switched learner and the one that stayed on candle make the same updates
    // (Adam's moments and step count came along: without them the steps would differ).
    let worst = worst_errors(&mut resumed, &mut candle);
    assert!(worst.iter().all(|&e| e <= TOLERANCE), "{worst:?}");
    assert_eq!(resumed.updates(), 2 * UPDATES as u64);
}
