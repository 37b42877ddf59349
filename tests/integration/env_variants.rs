//! DAC's task variants checked against their definitions, using the dense task as the oracle:
//! Delayed pays the sum of the dense rewards every 20 steps and at episode end, zero otherwise;
//! Sparse pays 1 exactly while x - qpos0[0] exceeds the threshold (5 for HalfCheetah, else 1).

use dac::env::{make, physics_reference};

/// A step's reward, terminated and truncated.
type Outcome = (f64, bool, bool);

/// Plays the same actions on the dense task and on its delayed variant (same seed).
fn dense_and_delayed(
    task: &str,
    action: impl Fn(u32) -> Vec<f32>,
    steps: u32,
) -> (Vec<Outcome>, Vec<Outcome>) {
    let mut dense = make(task, 11).unwrap();
    let mut delayed = make(&format!("Delayed{task}"), 11).unwrap();
    assert_eq!(dense.reset(None), delayed.reset(None));
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for t in 0..steps {
        let act = action(t);
        let (x, y) = (dense.step(&act).unwrap(), delayed.step(&act).unwrap());
        assert_eq!(
            x.observation, y.observation,
            "the delay must not change the dynamics"
        );
        a.push((x.reward, x.terminated, x.truncated));
        b.push((y.reward, y.terminated, y.truncated));
        if x.terminated || x.truncated {
            break;
        }
    }
    (a, b)
}

/// The delayed rewards the definition gives for a sequence of dense steps.
fn expected_delayed(dense: &[(f64, bool, bool)]) -> Vec<f64> {
    let mut pending = 0.0;
    dense
        .iter()
        .enumerate()
        .map(|(i, &(r, terminated, truncated))| {
            pending += r;
            let step = i + 1;
            if step % 20 == 0 || terminated || truncated {
                std::mem::take(&mut pending)
            } else {
                0.0
            }
        })
        .collect()
}

#[test]
fn delayed_pays_every_20_steps_and_at_the_time_limit() {
    let (dense, delayed) = dense_and_delayed(
        "HalfCheetah-v5",
        |t| vec![((t % 7) as f32 - 3.0) / 3.0; 6],
        1000,
    );
    assert_eq!(dense.len(), 1000, "HalfCheetah runs to the time limit");
    let rewards: Vec<f64> = delayed.iter().map(|d| d.0).collect();
    assert_eq!(rewards, expected_delayed(&dense));
    let paid: Vec<usize> = (0..rewards.len())
        .filter(|&i| rewards[i] != 0.0)
        .map(|i| i + 1)
        .collect();
    assert_eq!(
        paid,
        (1..=50).map(|k| 20 * k).collect::<Vec<_>>(),
        "payouts at steps 20, 40, ..., 1000"
    );
    let total: f64 = dense.iter().map(|d| d.0).sum();
    let total_paid: f64 = rewards.iter().sum();
    assert!(
        (total - total_paid).abs() < 1e-9 * total.abs().max(1.0),
        "nothing is lost: {total} vs {total_paid}"
    );
    assert!(delayed.last().unwrap().2, "the last step is truncated");
}

#[test]
fn delayed_pays_the_remainder_on_early_termination() {
    // Find a constant push that makes the hopper fall at a step that is not a multiple of 20.
    let found = (0..40).find_map(|k| {
        let push = -1.0 + k as f32 * 0.05;
        let (dense, delayed) =
            dense_and_delayed("Hopper-v5", move |_| vec![push, -push, push], 1000);
        let last = dense.len();
        (dense.last().unwrap().1 && last % 20 != 0 && last > 20).then_some((dense, delayed))
    });
    let (dense, delayed) =
        found.expect("some constant action makes the hopper fall off the payout grid");
    let rewards: Vec<f64> = delayed.iter().map(|d| d.0).collect();
    assert_eq!(rewards, expected_delayed(&dense));
    let last = dense.len();
    let since_payout = &dense[last - last % 20..];
    let remainder = since_payout.iter().fold(0.0, |acc, d| acc + d.0);
    assert_eq!(
        *rewards.last().unwrap(),
        remainder,
        "the final payout is the sum since the last payout"
    );
    assert!(delayed.last().unwrap().1, "termination passes through");
}

#[test]
fn delayed_humanoid_standup_exists_and_delays() {
    let (dense, delayed) = dense_and_delayed("HumanoidStandup-v5", |_| vec![0.1; 17], 45);
    assert_eq!(
        delayed.iter().map(|d| d.0).collect::<Vec<_>>(),
        expected_delayed(&dense)
    );
}

/// One step of `task` from qpos0 shifted to `x`, at rest, with a zero action.
fn sparse_reward_at(task: &str, x: f64) -> f64 {
    let reference = physics_reference(task, 0).unwrap().unwrap();
    let mut qpos = reference.qpos0().to_vec();
    qpos[0] = x;
    let qvel = vec![0.0; reference.qvel().len()];
    let mut env = make(task, 0).unwrap();
    env.reset(None);
    env.set_state(&qpos, &qvel).unwrap();
    let action = vec![0.0; env.spec().action_size];
    env.step(&action).unwrap().reward
}

#[test]
fn sparse_rewards_one_past_the_threshold_only() {
    for (task, threshold) in [
        ("SparseHalfCheetah-v5", 5.0),
        ("SparseHopper-v5", 1.0),
        ("SparseWalker2d-v5", 1.0),
        ("SparseAnt-v5", 1.0),
    ] {
        // At rest a single 8-50 ms step moves the body by far less than 0.2.
        assert_eq!(
            sparse_reward_at(task, threshold - 0.2),
            0.0,
            "{task} just behind the threshold"
        );
        assert_eq!(
            sparse_reward_at(task, threshold + 0.2),
            1.0,
            "{task} just past the threshold"
        );
        assert_eq!(sparse_reward_at(task, 0.0), 0.0, "{task} at the start");
        assert_eq!(
            sparse_reward_at(task, -threshold - 1.0),
            0.0,
            "{task} behind the start"
        );
    }
    // HalfCheetah's threshold is 5, not 1.
    assert_eq!(sparse_reward_at("SparseHalfCheetah-v5", 3.0), 0.0);
}

#[test]
fn sparse_keeps_the_dense_dynamics_and_termination() {
    let mut dense = make("Hopper-v5", 5).unwrap();
    let mut sparse = make("SparseHopper-v5", 5).unwrap();
    assert_eq!(dense.reset(None), sparse.reset(None));
    for t in 0..1000 {
        let action = vec![if t % 2 == 0 { 1.0 } else { -1.0 }, 0.5, -0.5];
        let (d, s) = (dense.step(&action).unwrap(), sparse.step(&action).unwrap());
        assert_eq!(
            (&d.observation, d.terminated, d.truncated),
            (&s.observation, s.terminated, s.truncated)
        );
        assert!(s.reward == 0.0 || s.reward == 1.0);
        if d.terminated {
            return;
        }
    }
}
