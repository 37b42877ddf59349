//! `dac bag`: what bags hold, the transitions they rebuild into, their learning curve, training
//! from them and exporting them; and the summaries these print.

use super::{fmt_return, print_summary};
use crate::cli::{BagCommand, BagTraining, Bags, ExportArgs, ExportFormat, RebuildOutput};
use anyhow::{Context as _, Result};
use dac::ros::args::RosArgs;
use std::path::{Path, PathBuf};

pub fn run(command: BagCommand, ros_args: &RosArgs) -> Result<()> {
    match command {
        BagCommand::Info { path, json } => info(&path, json),
        BagCommand::Rebuild { bags, output } => rebuild(&bags, &output, ros_args),
        BagCommand::Plot { bags, out } => plot(&bags, &out, ros_args),
        BagCommand::Train { bags, training } => train(bags, training, ros_args),
        BagCommand::Export(args) => export(args, ros_args),
    }
}

/// `dac bag info`.
fn info(path: &[PathBuf], json: bool) -> Result<()> {
    let info = dac::record::info(path)?;
    for type_name in &info.stale_schemas {
        eprintln!(
            "warning: the bag's schema of {type_name} is not this build's (msg/): written by another version, its messages of that type may not decode as this build reads them"
        );
    }
    print_summary(json, &info, |info| {
        print!("{}", bag_info_text(info));
    })
}

/// What of the bags to read; with `--robot`, robot mode's settings for reading a robot
/// stack's log, from the node's parameters and remaps (`--ros-args`), as `dac learner` would
/// take them.
fn source(bags: &Bags, ros_args: &RosArgs) -> Result<dac::record::Source> {
    use dac::record::Source;
    if !bags.robot {
        return Ok(if bags.from_topics {
            Source::RawTopics
        } else {
            Source::Transitions
        });
    }
    let (node, namespace) =
        ros_args.node_identity("dac_learner", dac::ros::node::DEFAULT_NAMESPACE);
    let params = ros_args.parameters(&node, &namespace)?;
    let options = dac::ros::learner::LearnerOptions::from_parameters(toml::Table::new(), &params)?;
    options
        .robot_log(|topic| ros_args.remap_topic(&node, &namespace, topic))
        .map(|log| Source::Robot(Box::new(log)))
}

/// The transitions of the bags, as `bags` says to read them.
fn rebuilt(bags: &Bags, ros_args: &RosArgs) -> Result<dac::record::Rebuilt> {
    dac::record::rebuild_from(&bags.bags, &source(bags, ros_args)?)
}

/// `dac bag rebuild`.
fn rebuild(bags: &Bags, output: &RebuildOutput, ros_args: &RosArgs) -> Result<()> {
    let rebuilt = rebuilt(bags, ros_args)?;
    if output.json {
        let mut object = serde_json::to_value(&rebuilt.summary)?;
        if output.transitions {
            object["transition_list"] = serde_json::to_value(&rebuilt.transitions)?;
        }
        println!("{object}");
    } else {
        print!("{}", rebuild_text(&rebuilt.summary));
    }
    Ok(())
}

/// `dac bag plot`.
fn plot(bags: &Bags, out: &Path, ros_args: &RosArgs) -> Result<()> {
    let rebuilt = rebuilt(bags, ros_args)?;
    let points: Vec<(f64, f64)> = dac::record::ended_episodes(&rebuilt.transitions)
        .iter()
        .map(|e| (e.ended_at as f64, e.episode_return))
        .collect();
    let names: Vec<String> = bags.bags.iter().map(|b| b.display().to_string()).collect();
    let title = format!("{}: training episodes", names.join(", "));
    dac::train::plots::episode_returns(out, &title, &points, 20)
}

/// `dac bag train`.
fn train(bags: Bags, training: BagTraining, ros_args: &RosArgs) -> Result<()> {
    let overrides = training.learner.overrides(training.task, None, false);
    let source = source(&bags, ros_args)?;
    let options = dac::train::offline::BagTrainOptions {
        bags: bags.bags,
        source,
        updates: training.updates,
        config_file: training.learner.config,
        overrides,
        out: training.out,
        eval_episodes: training.eval_episodes,
    };
    let summary = dac::train::offline::train_offline(&options)?;
    print_summary(training.json, &summary, |summary| {
        println!(
            "{}: {} transitions, {} updates ({:.0}/s); evaluation return {} before, {} after; checkpoint {}",
            summary.task,
            summary.transitions,
            summary.updates,
            summary.updates_per_s,
            fmt_return(summary.eval_return_before),
            fmt_return(summary.eval_return_after),
            summary.checkpoint.display()
        );
    })
}

/// `dac bag export`.
fn export(args: ExportArgs, ros_args: &RosArgs) -> Result<()> {
    let ExportArgs {
        bags,
        format,
        out,
        dataset_id,
    } = args;
    let rebuilt = rebuilt(&bags, ros_args)?;
    let written = match format {
        ExportFormat::Minari => {
            let id = dataset_id.context("--format minari needs --dataset-id")?;
            dac::export::minari::write_minari(&rebuilt.transitions, &out, &id)?
        }
        ExportFormat::Npz => {
            dac::export::npz::write_npz(&rebuilt.transitions, &out)?;
            out
        }
    };
    println!(
        "{} transitions ({} episodes, {} dropped) into {}",
        rebuilt.summary.transitions,
        rebuilt.summary.episodes,
        rebuilt.summary.drops.total(),
        written.display()
    );
    Ok(())
}

/// `dac bag rebuild`'s summary.
fn rebuild_text(s: &dac::record::RebuildSummary) -> String {
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |r| format!("{r:.3}"));
    let d = &s.drops;
    let mut text = format!(
        "{} transitions, {} episodes; return mean {}, last {}\ndropped {}: lost {}, late {}, duplicate {}, stale {}, wrong size {}, not finite {}, malformed {}\n{}",
        s.transitions,
        s.episodes,
        fmt(s.return_mean),
        fmt(s.return_last),
        d.total(),
        d.lost,
        d.late,
        d.duplicate,
        d.stale,
        d.wrong_size,
        d.not_finite,
        d.malformed,
        time_text(&s.time_range)
    );
    text.push_str(&files_text(&s.files));
    text
}

/// `dac bag info`'s summary.
fn bag_info_text(info: &dac::record::BagInfo) -> String {
    let mut text = format!(
        "{} messages; {}",
        info.messages,
        time_text(&info.time_range)
    );
    text.push_str("topics:\n");
    for t in &info.topics {
        text.push_str(&format!(
            "  {}  {}  {} messages{}\n",
            t.name,
            if t.type_name.is_empty() {
                "(no schema)"
            } else {
                &t.type_name
            },
            t.messages,
            if info.stale_schemas.contains(&t.type_name) {
                "  (schema not this build's)"
            } else {
                ""
            }
        ));
    }
    text.push_str(&files_text(&info.files));
    text
}

fn time_text(range: &dac::record::TimeRange) -> String {
    let seconds = |ns: u64| format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
    match range.0 {
        Some((first, last)) => format!(
            "log time {} to {} s since the epoch ({:.3} s)\n",
            seconds(first),
            seconds(last),
            range.duration_ns() as f64 / 1e9
        ),
        None => "no messages\n".to_string(),
    }
}

fn files_text(files: &[dac::record::FileRead]) -> String {
    let mut text = format!("files ({}):\n", files.len());
    for f in files {
        text.push_str(&format!("  {}  {} messages", f.path.display(), f.messages));
        if let Some(t) = &f.truncation {
            let lost = f
                .unreadable_messages
                .map_or(String::new(), |n| format!(", {n} messages"));
            text.push_str(&format!(
                "; TRUNCATED after {} bytes: {} bytes unreadable{lost} ({})",
                t.readable_bytes, t.unreadable_bytes, t.reason
            ));
        }
        text.push('\n');
    }
    text
}
