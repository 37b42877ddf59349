//! Diversity Actor-Critic (DAC) for ROS 2: the tasks, the learner, and the tools around them.
//!
//! Layers, each importing only from those below it (ARCHITECTURE.md): [`transition`], [`env`]
//! (the tasks), [`progress`] and [`algorithm`] (the learner core, DAC itself, knowing no env, no ROS and no task id); then
//! [`protocol`] (the nodes' messages and their join), [`export`] (transitions out to Python's
//! offline-RL formats), [`replay`] and [`config`] (a run's
//! settings and every per-task default); [`learner`] and [`record`] (MCAP bags); then [`train`],
//! [`rollout`], [`play`] and [`ros`] (the nodes); then [`experiment`] (grids of `dac train`
//! runs). The benchmarks live in the binary.

/// The build's name (build.rs): the commit checked out, `-modified` where the sources differ
/// from it, `unknown` away from git.
pub const BUILD: &str = env!("DAC_BUILD");
/// The version with the build's name, as `dac --version` and a bag's header say it.
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (build ",
    env!("DAC_BUILD"),
    ")"
);

pub mod algorithm;
pub mod config;
pub mod env;
pub mod experiment;
pub mod export;
pub mod learner;
pub mod netns;
pub mod play;
pub mod progress;
pub mod protocol;
pub mod record;
pub mod replay;
pub mod rollout;
pub mod ros;
pub mod train;
pub mod transition;
