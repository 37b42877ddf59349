//! The ROS 2 nodes: `dac sim` and `dac learner`. Each takes its settings as parameters
//! (`--ros-args`), its flags over the parameters of the same names.

use super::print_summary;
use crate::cli::{LearnerNodeArgs, SimArgs};
use anyhow::Result;
use dac::ros::args::{Param, RosArgs};
use std::path::PathBuf;

/// A node's settings given as flags: each one given, as the parameter of its name.
type Flags = Vec<(&'static str, Option<Param>)>;

/// The node's name and namespace (`default_name` unless `--ros-args` remaps it), with its
/// logging installed.
fn identify(ros_args: &RosArgs, default_name: &str) -> (String, String) {
    let (node_name, namespace) =
        ros_args.node_identity(default_name, dac::ros::node::DEFAULT_NAMESPACE);
    dac::ros::logging::install(
        ros_args,
        &dac::ros::logging::logger_name(&node_name, &namespace),
    );
    (node_name, namespace)
}

/// The node's parameters from `--ros-args`, then the flags given, which override them.
fn parameters(
    ros_args: &RosArgs,
    (node_name, namespace): &(String, String),
    flags: Flags,
) -> Result<Vec<(String, Param)>> {
    let mut params = ros_args.parameters(node_name, namespace)?;
    params.extend(
        flags
            .into_iter()
            .filter_map(|(k, v)| Some((k.to_string(), v?))),
    );
    Ok(params)
}

/// `dac sim`.
pub fn sim(args: SimArgs, ros_args: RosArgs) -> Result<()> {
    let SimArgs {
        task,
        seed,
        env_id,
        rate,
        episodes,
        steps,
        report_every,
        json,
    } = args;
    let mut flags: Flags = task.parameters().into();
    flags.extend([
        ("seed", seed.map(|v| Param::Integer(v as i64))),
        ("env_id", env_id.map(|v| Param::Integer(v.into()))),
        ("rate", rate.map(Param::Double)),
        ("report_period", report_every.map(Param::Double)),
    ]);
    let node = identify(&ros_args, &dac::ros::sim::node_name(env_id.unwrap_or(0)));
    let params = parameters(&ros_args, &node, flags)?;
    let options = dac::ros::sim::SimOptions {
        settings: dac::ros::sim::Settings::from_parameters(&params)?,
        episodes,
        steps,
        json,
    };
    let summary = dac::ros::sim::run(&options, ros_args)?;
    print_summary(json, &summary, |summary| {
        let l = &summary.latency;
        println!(
            "{}: {} episodes, {} steps, {} re-published, {} timeouts; answered in p50 {:.0} us, p99 {:.0} us, max {:.0} us",
            summary.task,
            summary.episodes,
            summary.steps,
            summary.republished,
            summary.timeouts,
            l.p50_us,
            l.p99_us,
            l.max_us
        );
    })
}

/// A value of a flag's value enum as the parameter of its name (`realtime`, `topics`, ...).
fn named<T: clap::ValueEnum>(value: &T) -> Param {
    Param::String(value.to_possible_value().expect("named").get_name().into())
}

/// `dac learner`'s flags as the node's parameters of the same names (`--out` or else
/// `--resume` is `out`; `--resume` is also `resume:=true`).
fn learner_flags(args: LearnerNodeArgs) -> Flags {
    let path_param = |p: Option<PathBuf>| p.map(|p| Param::String(p.display().to_string()));
    let resuming = args.resume.is_some().then_some(Param::Bool(true));
    let pretrain = (!args.pretrain.is_empty()).then(|| {
        Param::StringArray(
            args.pretrain
                .iter()
                .map(|p| p.display().to_string())
                .collect(),
        )
    });
    let mut flags: Flags = args.task.parameters().into();
    flags.extend([
        ("pacing", args.pacing.as_ref().map(named)),
        ("eval", path_param(args.eval)),
        ("out", path_param(args.out.or(args.resume))),
        ("resume", resuming),
        ("pretrain", pretrain),
        ("pretrain_from", args.pretrain_from.as_ref().map(named)),
        (
            "pretrain_updates",
            args.pretrain_updates.map(|n| Param::Integer(n as i64)),
        ),
    ]);
    flags
}

/// `dac learner`.
pub fn learner(mut args: LearnerNodeArgs, ros_args: RosArgs) -> Result<()> {
    let config = args.config.take();
    let (steps, episodes, json, quiet) = (args.steps, args.episodes, args.json, args.quiet);
    let node = identify(&ros_args, "dac_learner");
    // The file is read as `dac::config::resolve` reads it, but not resolved by it: its
    // overrides are a few flags, while every config key is a parameter of the node (flags over
    // --ros-args over the file), set into the file's tree by name. `Options::from_parameters`
    // resolves that tree with `dac::config::resolve_table` (as `resolve` does) and keeps it, to
    // resolve it again for the first sim's task and to say where reward_scale came from.
    let file = dac::config::read(config.as_deref())?;
    let params = parameters(&ros_args, &node, learner_flags(args))?;
    let mut options = dac::ros::learner::LearnerOptions::from_parameters(file, &params)?
        .with_limits(steps, episodes);
    options.progress = dac::progress::Display::for_stderr(json || quiet)?;
    let summary = dac::ros::learner::run(&options, ros_args)?;
    print_summary(json, &summary, |summary| {
        println!(
            "{} transitions, {} updates, {} episodes, {} dropped",
            summary.transitions,
            summary.updates,
            summary.episodes,
            summary.drops.total()
        );
        if let Some(bag) = &summary.bag {
            println!(
                "recorded {} messages into {}",
                summary.recorded,
                bag.display()
            );
        }
    })
}
