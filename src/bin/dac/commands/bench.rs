//! `dac bench`: each speed figure beside its reference run, printed as a table or one JSON
//! object.

use crate::bench;
use crate::cli::{
    BenchCommand, BenchEnvArgs, BenchLearnerArgs, BenchRecordArgs, BenchRobotArgs, BenchTrainArgs,
    LoopArgs, ScalingArgs, SoakArgs, TaskArgs,
};
use anyhow::{Context as _, Result};
use dac::env::TASK_IDS;

pub fn run(command: BenchCommand) -> Result<()> {
    match command {
        BenchCommand::Env(args) => env(args),
        BenchCommand::Learner(args) => learner(args),
        BenchCommand::Robot(args) => robot(args),
        BenchCommand::Train(args) => train(args),
        BenchCommand::Scaling(args) => scaling(args),
        BenchCommand::Loop(args) => ros_loop(args),
        BenchCommand::Soak(args) => soak(args),
        BenchCommand::Record(args) => record(args),
    }
}

/// A bench's report: its table, or with `json` one object naming the bench.
fn print_report<R: serde::Serialize>(
    json: bool,
    bench: &str,
    report: &R,
    table: fn(&R) -> String,
) -> Result<()> {
    if json {
        let mut value = serde_json::to_value(report)?;
        value["bench"] = bench.into();
        println!("{value}");
    } else {
        print!("{}", table(report));
    }
    Ok(())
}

/// `dac bench env`.
fn env(args: BenchEnvArgs) -> Result<()> {
    let tasks = match args.task {
        Some(task) => vec![task],
        None => TASK_IDS.iter().map(|t| t.to_string()).collect(),
    };
    let options = bench::env::Options {
        tasks,
        steps: args.steps,
        rounds: args.rounds.max(1),
        seed: args.seed,
        skip_gymnasium: args.skip_gymnasium,
    };
    let figures = bench::env::run(&options)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "bench": "env", "steps": args.steps, "rounds": options.rounds, "tasks": figures })
        );
    } else {
        print!("{}", bench::env::table(&figures));
    }
    Ok(())
}

/// `dac bench learner`.
fn learner(args: BenchLearnerArgs) -> Result<()> {
    let options = bench::learner::Options {
        rounds: args.rounds.max(1),
        updates_per_round: args.updates.max(1),
        threads: args.threads,
        skip_peers: args.skip_peers,
    };
    let report = bench::learner::run(&options)?;
    print_report(args.json, "learner", &report, bench::learner::table)
}

/// `dac bench robot`.
fn robot(args: BenchRobotArgs) -> Result<()> {
    let options = bench::robot::Options {
        robot: robot_parameters(&args.task)?,
        task: args.task.flags(),
        steps: args.steps,
        rounds: args.rounds.max(1),
        first_domain: args.domain,
    };
    print_report(
        args.json,
        "robot",
        &bench::robot::run(&options)?,
        bench::robot::table,
    )
}

/// Robot mode's parameters for the task's robot (its joints, bounds and command interface), as
/// its own env reports them: the joint state interface observes every hinge and slide joint's
/// position and velocity, which is the task's observation only where the task observes exactly
/// that (InvertedPendulum-v5, the cartpole example).
fn robot_parameters(task: &TaskArgs) -> Result<Vec<String>> {
    let task = dac::env::Task::resolve(
        task.task.as_deref().unwrap_or("InvertedPendulum-v5"),
        task.task_file.as_deref(),
        task.model.as_deref(),
    )?;
    let env = task.make(0)?;
    let joints = env.joints().context("the task has no joints")?.names;
    let interface = env
        .actuators()
        .first()
        .and_then(|a| a.interface)
        .context("the task's first actuator is not a position, velocity or effort one")?;
    let spec = env.spec();
    let list = |values: &[f32]| {
        let values: Vec<String> = values
            .iter()
            .map(|v| format!("{:?}", f64::from(*v)))
            .collect();
        format!("[{}]", values.join(", "))
    };
    Ok(vec![
        format!("joint_names:=[{}]", joints.join(", ")),
        format!("command_interface:={}", interface.name()),
        "safe_command:=zero".into(),
        format!("action_low:={}", list(&spec.action_low)),
        format!("action_high:={}", list(&spec.action_high)),
    ])
}

/// `dac bench train`.
fn train(args: BenchTrainArgs) -> Result<()> {
    let options = bench::train::Options {
        rounds: args.rounds.max(1),
        steps_per_round: args.steps.max(1),
        start_at: args.start_at,
        threads: args.threads,
        skip_peers: args.skip_peers,
    };
    let report = bench::train::run(&options)?;
    print_report(args.json, "train", &report, bench::train::table)
}

/// `dac bench scaling`.
fn scaling(args: ScalingArgs) -> Result<()> {
    let options = bench::scaling::Options {
        rounds: args.rounds.max(1),
        updates_per_round: args.updates.max(1),
        threads: args.threads.max(1),
    };
    let report = bench::scaling::run(&options)?;
    if let Some(path) = &args.plot {
        bench::scaling::plot(&report, path)?;
    }
    print_report(args.json, "scaling", &report, bench::scaling::table)
}

/// `dac bench loop`.
fn ros_loop(args: LoopArgs) -> Result<()> {
    let options = bench::ros_loop::Options {
        task: args.task,
        rate: args.rate,
        realtime_steps: args.realtime_steps,
        lockstep_steps: args.lockstep_steps,
        training_steps: args.training_steps,
        sims: args.sims.max(1),
        steps_per_sim: args.sim_steps,
        ddsperf_seconds: args.ddsperf_seconds,
        first_domain: args.domain,
        across_hosts: args.across_hosts,
        loss: args.loss,
        secured: args.secured,
        intruder: args.intruder,
    };
    print_report(
        args.json,
        "loop",
        &bench::ros_loop::run(&options)?,
        bench::ros_loop::table,
    )
}

/// `dac bench soak`.
fn soak(args: SoakArgs) -> Result<()> {
    let options = bench::soak::Options {
        task: args.task,
        sims: args.sims,
        rate: args.rate,
        minutes: args.minutes,
        domain: args.domain,
        out: args.out,
        training: !args.no_updates,
    };
    eprint!("{}", bench::soak::header());
    let report = bench::soak::run(&options, |minute| {
        eprint!("{}", bench::soak::minute_row(minute))
    })?;
    print_report(args.json, "soak", &report, bench::soak::table)
}

/// `dac bench record`.
fn record(args: BenchRecordArgs) -> Result<()> {
    let domain = args.domain;
    let last_domain = usize::from(domain) + 2 * args.pairs;
    anyhow::ensure!(
        last_domain <= 233,
        "domains {domain}-{}: Cyclone refuses 233 and up",
        last_domain - 1
    );
    let act_path = (args.pairs > 0).then_some(bench::record::ActPathOptions {
        task: args.task,
        rate: args.rate,
        steps: args.act_steps,
        pairs: args.pairs,
        first_domain: domain,
    });
    let report = bench::record::run(&bench::record::Options {
        transitions: args.transitions,
        rounds: args.rounds.max(1),
        seed: args.seed,
        skip_python: args.skip_python,
        act_path,
    })?;
    print_report(args.json, "record", &report, bench::record::table)
}
