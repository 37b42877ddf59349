//! Every per-task learning default, in one place: the reward scale (the paper's 1/beta) and the
//! uniform-random warm-up of each task id the envs know. The learner core takes these as plain
//! numbers; only the config resolves them from a task id.

/// A task's learning defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskDefaults {
    /// What rewards are multiplied by in the learner's targets (1/beta).
    pub reward_scale: f64,
    /// Uniform random actions in [-1, 1] for this many first env steps.
    pub warmup_steps: u64,
}

/// The authors' settings (reward scales: dense and delayed 5, except HumanoidStandup 1; sparse
/// 25 / 50 / 50 / 100; the maze 1. Warm-up: 10000 steps for HalfCheetah and Ant, else 1000).
const TASKS: &[(&str, TaskDefaults)] = &[
    ("HalfCheetah-v5", defaults(5.0, 10_000)),
    ("Hopper-v5", defaults(5.0, 1000)),
    ("Walker2d-v5", defaults(5.0, 1000)),
    ("Ant-v5", defaults(5.0, 10_000)),
    ("Humanoid-v5", defaults(5.0, 1000)),
    ("HumanoidStandup-v5", defaults(1.0, 1000)),
    // Not among the authors' tasks. Its reward (1 per step alive, returns up to 1000) at scale
    // 5 stalls near an evaluation return of 100 through 20k steps; at 1 it is solved by ~12k
    // (docs/benchmarks.md, "Learning").
    ("InvertedPendulum-v5", defaults(1.0, 1000)),
    ("InvertedDoublePendulum-v5", defaults(5.0, 1000)),
    ("SparseHalfCheetah-v5", defaults(50.0, 10_000)),
    ("SparseHopper-v5", defaults(25.0, 1000)),
    ("SparseWalker2d-v5", defaults(50.0, 1000)),
    ("SparseAnt-v5", defaults(100.0, 10_000)),
    ("DelayedHalfCheetah-v5", defaults(5.0, 10_000)),
    ("DelayedHopper-v5", defaults(5.0, 1000)),
    ("DelayedWalker2d-v5", defaults(5.0, 1000)),
    ("DelayedAnt-v5", defaults(5.0, 10_000)),
    ("DelayedHumanoidStandup-v5", defaults(1.0, 1000)),
    ("FourRoomMaze-v0", defaults(1.0, 1000)),
];

const fn defaults(reward_scale: f64, warmup_steps: u64) -> TaskDefaults {
    TaskDefaults {
        reward_scale,
        warmup_steps,
    }
}

/// The defaults of `task`, if it is one of the envs' task ids.
pub fn task_defaults(task: &str) -> Option<TaskDefaults> {
    TASKS.iter().find(|(id, _)| *id == task).map(|(_, d)| *d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::TASK_IDS;

    #[test]
    fn every_task_id_has_its_defaults_and_nothing_else_does() {
        let ids: Vec<&str> = TASKS.iter().map(|(id, _)| *id).collect();
        assert_eq!(ids, TASK_IDS, "the same ids, in the envs' order");
        assert_eq!(task_defaults("Hopper-v6"), None);
        assert_eq!(task_defaults("SparseAnt-v5"), Some(defaults(100.0, 10_000)));
    }
}
