//! `dac experiment run`'s grid: every run trained once, finished runs skipped, an interrupted
//! run resumed from its checkpoint to exactly what the uninterrupted run gives, and a run whose
//! checkpoint no longer matches the experiment refused.

use crate::trainer::{probe_actions, timeless};
use dac::experiment::runner::{self, GridOptions};
use dac::experiment::{Experiment, State, summary};
use dac::train::EnvironmentLoop;
use std::path::Path;

const GRID: &str = r#"
name = "tiny"
tasks = ["InvertedPendulum-v5"]
seeds = [0, 1]
steps = 400

[[variants]]
name = "dac"
alpha = 0.5

[[variants]]
name = "adaptive"
alpha = "adaptive"

[train]
learning_starts = 100
warmup_steps = 50
eval_interval = 100
checkpoint_interval = 200

[dac]
hidden = [16, 16]
batch_size = 16
"#;

// Two workers, whose runs must come out as one worker's would. When each run happens is not
// asserted: on a loaded machine one worker can finish a run before the other starts one.
const OPTIONS: GridOptions = GridOptions {
    parallel: 2,
    quiet: true,
};

fn final_state(dir: &Path) -> EnvironmentLoop {
    EnvironmentLoop::resume(&dir.join("checkpoint"), None, None).unwrap()
}

#[test]
fn every_run_trains_once_and_an_interrupted_one_resumes_exactly() {
    let straight_root = tempfile::tempdir().unwrap();
    let straight = Experiment::parse(GRID, straight_root.path()).unwrap();
    assert_eq!(straight.runs.len(), 4);
    let order: Vec<(u64, &str)> = straight
        .runs
        .iter()
        .map(|r| (r.seed, r.variant.as_str()))
        .collect();
    assert_eq!(
        order,
        [(0, "dac"), (0, "adaptive"), (1, "dac"), (1, "adaptive")],
        "seed by seed, so that a grid stopped part-way is balanced"
    );
    let outcome = runner::run(&straight, &OPTIONS).unwrap();
    assert_eq!(
        (outcome.finished, outcome.skipped, outcome.resumed),
        (4, 0, 0)
    );
    assert!(outcome.failed.is_empty(), "{:?}", outcome.failed);
    assert!(straight.runs.iter().all(|r| r.state() == State::Finished));
    let again = runner::run(&straight, &OPTIONS).unwrap();
    assert_eq!((again.finished, again.skipped), (0, 4));
    summary_agrees_with_the_runs(&straight);

    // A run stopped after its checkpoint at step 200, as a kill leaves it.
    let resumed_root = tempfile::tempdir().unwrap();
    let resumed = Experiment::parse(GRID, resumed_root.path()).unwrap();
    let cut = &resumed.runs[3];
    let mut first_half = cut.config.clone();
    first_half.train.steps = 200;
    let mut trainer = EnvironmentLoop::new(first_half).unwrap();
    trainer.run(|_| Ok(())).unwrap();
    trainer.save(&cut.checkpoint()).unwrap();
    assert_eq!(cut.state(), State::Interrupted);
    let outcome = runner::run(&resumed, &OPTIONS).unwrap();
    assert_eq!((outcome.finished, outcome.resumed), (4, 1));

    for (a, b) in straight.runs.iter().zip(&resumed.runs) {
        let (mut a_end, mut b_end) = (final_state(&a.dir), final_state(&b.dir));
        assert_eq!(a_end.progress, b_end.progress, "{}", a.label());
        assert_eq!(a_end.progress.env_steps, 400);
        assert_eq!(
            timeless(&a_end.metrics),
            timeless(&b_end.metrics),
            "{}",
            a.label()
        );
        assert_eq!(
            probe_actions(&mut a_end, false),
            probe_actions(&mut b_end, false),
            "{}",
            a.label()
        );
    }
}

#[test]
fn more_steps_resume_finished_runs_and_a_changed_config_is_refused() {
    let root = tempfile::tempdir().unwrap();
    let short =
        Experiment::parse(&GRID.replace("seeds = [0, 1]", "seeds = [0]"), root.path()).unwrap();
    runner::run(&short, &OPTIONS).unwrap();
    let longer = Experiment::parse(
        &GRID
            .replace("seeds = [0, 1]", "seeds = [0]")
            .replace("steps = 400", "steps = 500"),
        root.path(),
    )
    .unwrap();
    assert!(longer.runs.iter().all(|r| r.state() == State::Interrupted));
    let outcome = runner::run(&longer, &OPTIONS).unwrap();
    assert_eq!((outcome.finished, outcome.resumed), (2, 2));
    assert_eq!(final_state(&longer.runs[0].dir).progress.env_steps, 500);
    let builds = std::fs::read_to_string(longer.runs[0].dir.join(dac::learner::BUILDS_FILE));
    let this_build = format!("{},{}", env!("CARGO_PKG_VERSION"), dac::BUILD);
    assert_eq!(
        builds.unwrap(),
        format!("from_env_steps,version,build\n0,{this_build}\n400,{this_build}\n"),
        "a row per start and per resume"
    );

    let changed = Experiment::parse(
        &GRID
            .replace("seeds = [0, 1]", "seeds = [0]")
            .replace("steps = 400", "steps = 600")
            .replace("batch_size = 16", "batch_size = 8"),
        root.path(),
    )
    .unwrap();
    let outcome = runner::run(&changed, &OPTIONS).unwrap();
    assert_eq!((outcome.finished, outcome.failed.len()), (0, 2));
    assert!(
        outcome.failed[0]
            .1
            .contains("another config than the experiment's"),
        "{:?}",
        outcome.failed
    );
}

#[test]
fn a_maze_summary_has_cells_and_when_each_seed_reached_each_room() {
    let grid = GRID
        .replace("InvertedPendulum-v5", "FourRoomMaze-v0")
        .replace("steps = 400", "steps = 200");
    let root = tempfile::tempdir().unwrap();
    let experiment = Experiment::parse(&grid, root.path()).unwrap();
    runner::run(&experiment, &OPTIONS).unwrap();
    let out = tempfile::tempdir().unwrap();
    let curves = summary::summarize(&experiment, out.path()).unwrap().curves;
    let rooms = std::fs::read_to_string(out.path().join("rooms.csv")).unwrap();
    let table = std::fs::read_to_string(out.path().join("table.md")).unwrap();
    assert_eq!(rooms.lines().count(), 1 + 4 * 4, "a row per run and room");
    for run in &experiment.runs {
        let visits = final_state(&run.dir).visits.unwrap();
        let entries = visits.first_entries();
        assert_eq!(entries[0], Some(0), "it starts in the first room");
        for (room, step) in dac::env::maze::ROOMS.iter().zip(entries) {
            let step = step.map(|s| s.to_string()).unwrap_or_default();
            let line = format!("FourRoomMaze-v0,{},{},{room},{step}", run.variant, run.seed);
            assert!(rooms.lines().any(|l| l == line), "{line} not in\n{rooms}");
        }
        let curve = curves.iter().find(|c| c.variant == run.variant).unwrap();
        let cells = curve.points.last().unwrap().visited_cells.unwrap();
        assert!(cells.mean > 0.0);
    }
    assert!(
        table.contains("| FourRoomMaze-v0 | dac | 0 of 2 | 0: -, 1: - |"),
        "200 steps from (0.5, 0.5) do not reach the top-right room:\n{table}"
    );
    let png = std::fs::read(out.path().join("cells.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(
        !out.path().join("curves.png").exists() && !table.contains("return at"),
        "the maze has no reward to show:\n{table}"
    );
}

#[test]
fn references_join_the_summary_and_bad_ones_are_clear_errors() {
    let files = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let path = files.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.display().to_string()
    };
    let a = write(
        "a.csv",
        "env_steps,eval_return,ent_coef\n100,10,1\n200,30,0.5\n",
    );
    let b = write("b.csv", "eval_return,env_steps\n20,100\n50,200\n\n");
    let grid = GRID.replace("seeds = [0, 1]", "seeds = [0]");
    let grid_with = |files: &[&str]| {
        grid.replace(
            "\n[train]",
            &format!(
                "\n[[references]]\nname = \"peer\"\ntask = \"InvertedPendulum-v5\"\nfiles = {files:?}\n\n[train]"
            ),
        )
    };
    let root = tempfile::tempdir().unwrap();
    let error = |text: &str| format!("{:#}", Experiment::parse(text, root.path()).unwrap_err());
    assert!(error(&grid_with(&[])).contains("at least one file"));
    assert!(
        error(&grid_with(&[&a]).replace(
            "task = \"InvertedPendulum-v5\"\nfiles",
            "task = \"Hopper-v5\"\nfiles"
        ))
        .contains("one of the experiment's tasks")
    );

    let experiment = Experiment::parse(&grid_with(&[&a, &b]), root.path()).unwrap();
    runner::run(&experiment, &OPTIONS).unwrap();
    let out = tempfile::tempdir().unwrap();
    let curves = summary::summarize(&experiment, out.path()).unwrap().curves;
    let peer = curves
        .iter()
        .find(|c| c.variant == "peer (reference)")
        .unwrap();
    assert_eq!(peer.seeds, 2);
    let at: Vec<(u64, usize, f64, f64)> = peer
        .points
        .iter()
        .map(|p| (p.env_steps, p.seeds, p.eval_return.mean, p.eval_return.std))
        .collect();
    assert_eq!(at, [(100, 2, 15.0, 5.0), (200, 2, 40.0, 10.0)]);
    let table = std::fs::read_to_string(out.path().join("table.md")).unwrap();
    assert!(
        table.contains("| InvertedPendulum-v5 | peer (reference) | 2 | - |"),
        "no evaluation at the report step 400:\n{table}"
    );
    let csv = std::fs::read_to_string(out.path().join("curves.csv")).unwrap();
    assert!(csv.contains("InvertedPendulum-v5,peer (reference),200,2,40,10,,"));

    let summary_error = |files: &[&str]| {
        let experiment = Experiment::parse(&grid_with(files), root.path()).unwrap();
        format!(
            "{:#}",
            summary::summarize(&experiment, out.path()).unwrap_err()
        )
    };
    let missing = files.path().join("none.csv").display().to_string();
    assert!(summary_error(&[&missing]).contains("cannot read it"));
    let no_column = write("c.csv", "steps,eval_return\n100,1\n");
    assert!(summary_error(&[&no_column]).contains("no env_steps column"));
    let nan = write("d.csv", "env_steps,eval_return\n100,1\n200,NaN\n");
    let message = summary_error(&[&nan]);
    assert!(
        message.contains("line 3") && message.contains("d.csv"),
        "{message}"
    );
}

#[test]
fn malformed_experiments_are_clear_errors() {
    let root = Path::new("unused");
    let error = |text: &str| format!("{:#}", Experiment::parse(text, root).unwrap_err());
    assert!(error(&GRID.replace("name = \"adaptive\"", "name = \"dac\"")).contains("share a name"));
    assert!(error(&GRID.replace("seeds = [0, 1]", "seeds = []")).contains("at least one"));
    assert!(
        error(&GRID.replace("name = \"tiny\"", "name = \"a/b\"")).contains("not a folder name")
    );
    assert!(error(&GRID.replace("steps = 400", "steps = 400\nstep = 1")).contains("unknown field"));
    assert!(error(&GRID.replace("InvertedPendulum-v5", "Nope-v0")).contains("unknown task id"));
    assert!(error(&GRID.replace("alpha = 0.5", "alpha = 2")).contains("alpha"));
    assert!(error(&GRID.replace("hidden = [16, 16]", "hiden = [16, 16]")).contains("hiden"));

    let preregistered = |plan: &str| format!("{GRID}\n[[preregistered]]\n{plan}");
    let plan =
        "metric = \"eval_return\"\nfrom = 200\nto = 400\nvariant = \"dac\"\nagainst = \"adaptive\"";
    let cell = Experiment::parse(&preregistered(plan), root).unwrap();
    assert_eq!(cell.preregistered.len(), 1);
    for (bad, says) in [
        (
            plan.replace("\"adaptive\"", "\"sac\""),
            "two of the variants",
        ),
        (
            plan.replace("\"adaptive\"", "\"dac\""),
            "two of the variants",
        ),
        (
            plan.replace("to = 400", "to = 500"),
            "within the runs' steps",
        ),
        (
            plan.replace("from = 200", "from = 401"),
            "within the runs' steps",
        ),
        (
            format!("{plan}\ntask = \"Hopper-v5\""),
            "not one of the experiment's",
        ),
        (
            format!("{plan}\nalternative = \"bigger\""),
            "unknown variant",
        ),
    ] {
        let error = error(&preregistered(&bad));
        assert!(error.contains(says), "{bad}: {error}");
    }
}

#[test]
fn a_cell_runs_alone_and_gathered_folders_are_found() {
    let (here, elsewhere) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut one = Experiment::parse(GRID, elsewhere.path()).unwrap();
    assert!(
        one.keep_only("InvertedPendulum-v5/adaptive/seed_7")
            .is_err()
    );
    one.keep_only("InvertedPendulum-v5/adaptive/seed_1")
        .unwrap();
    assert_eq!(one.runs.len(), 1);
    runner::run(&one, &OPTIONS).unwrap();

    let mut all = Experiment::parse(GRID, here.path()).unwrap();
    let commands = runner::commands(&all, Path::new("my grid.toml"), here.path()).unwrap();
    assert_eq!(commands.len(), 4);
    assert!(
        commands[3].starts_with("dac experiment run 'my grid.toml' --runs ")
            && commands[3].ends_with(" --cell InvertedPendulum-v5/adaptive/seed_1 --parallel 1"),
        "{commands:?}"
    );
    all.find_runs_in(&[elsewhere.path().to_path_buf()]);
    let states: Vec<State> = all.runs.iter().map(|r| r.state()).collect();
    assert_eq!(states[..3], [State::NotStarted; 3]);
    assert_eq!(states[3], State::Finished);
    assert!(all.runs[3].dir.starts_with(elsewhere.path()));
}

/// The summary's mean and spread at every evaluation are those of the seeds' own metrics, in the
/// CSV and the table, and its plots are written.
fn summary_agrees_with_the_runs(experiment: &Experiment) {
    let out = tempfile::tempdir().unwrap();
    let curves = summary::summarize(experiment, out.path()).unwrap().curves;
    assert_eq!(curves.len(), 2);
    let csv = std::fs::read_to_string(out.path().join("curves.csv")).unwrap();
    let table = std::fs::read_to_string(out.path().join("table.md")).unwrap();
    for curve in &curves {
        let seeds: Vec<EnvironmentLoop> = experiment
            .runs
            .iter()
            .filter(|r| r.variant == curve.variant)
            .map(|r| final_state(&r.dir))
            .collect();
        assert_eq!(
            (curve.seeds, curve.points.len()),
            (2, 4),
            "{}",
            curve.variant
        );
        for (k, point) in curve.points.iter().enumerate() {
            let (a, b) = (
                seeds[0].metrics[k].eval_return,
                seeds[1].metrics[k].eval_return,
            );
            assert_eq!(point.env_steps, seeds[0].metrics[k].env_steps);
            assert_eq!(point.eval_return.mean, (a + b) / 2.0);
            let alphas = (
                seeds[0].metrics[k].stats.alpha,
                seeds[1].metrics[k].stats.alpha,
            );
            match curve.variant.as_str() {
                "adaptive" => {
                    let alpha = point.adapted_alpha.unwrap();
                    assert!((alpha.mean - (alphas.0 + alphas.1) / 2.0).abs() < 1e-12);
                    assert!(alpha.mean > 0.5 && alpha.mean < 0.99, "{alpha:?}");
                }
                _ => assert!(point.adapted_alpha.is_none(), "a fixed alpha is not shown"),
            }
            assert!((point.eval_return.std - (a - b).abs() / 2.0).abs() < 1e-9);
            let line = format!(
                "InvertedPendulum-v5,{},{},2,{},{},,",
                curve.variant, point.env_steps, point.eval_return.mean, point.eval_return.std
            );
            assert!(csv.contains(&line), "{line} not in\n{csv}");
        }
        let last = curve.points.last().unwrap().eval_return;
        let row = format!(
            "| InvertedPendulum-v5 | {} | 2 | {:.1} ± {:.1} (2) |",
            curve.variant, last.mean, last.std
        );
        assert!(table.contains(&row), "{row} not in\n{table}");
        if let Some(alpha) = curve.points.last().unwrap().adapted_alpha {
            let cell = format!(" {:.3} ± {:.3} (2) |\n", alpha.mean, alpha.std);
            assert!(table.contains(&cell), "{cell} not in\n{table}");
        }
    }
    for plot in ["curves.png", "alpha.png"] {
        let png = std::fs::read(out.path().join(plot)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    assert!(table.contains("adapted alpha at 400"), "{table}");
    assert!(
        !out.path().join("cells.png").exists(),
        "no maze, no cells plot"
    );
}
