//! The command line parses as documented.

use super::*;
use clap::CommandFactory;

/// The `dac` argument lists that a launch script's arguments become (how each script
/// starts `dac`; the other nodes it starts take no arguments of the caller's).
fn through_script(script: &str, args: &[String]) -> Option<Vec<String>> {
    let own = |fixed: &[&str], rest: &[String]| -> Vec<String> {
        fixed
            .iter()
            .map(|s| s.to_string())
            .chain(rest.iter().cloned())
            .collect()
    };
    // TASK, then the learner's options (sims_and_learner.sh: N first).
    let with_task = |rest: &[String]| match rest.first() {
        Some(task) if !task.starts_with('-') => own(&["learner", "--task", task], &rest[1..]),
        _ => own(&["learner"], rest),
    };
    Some(match script {
        "main.sh" => own(&["learner", "--steps", "15000", "--out", "runs/main"], args),
        "learner.sh" => own(&["learner"], args),
        "sim.sh" => own(&["sim"], args),
        "sim_and_learner.sh" => with_task(args),
        "sims_and_learner.sh" => with_task(args.get(1..).unwrap_or_default()),
        _ => return None,
    })
}

/// Every command line of `text` (code and comments alike, `\` continuations joined) that
/// runs `dac` or a launch script: as (where, its `dac` arguments). Synopses (`[--flag]`,
/// `PATH...`, `a|b`) are not command lines.
fn command_lines(name: &str, text: &str) -> Vec<(String, Vec<String>)> {
    let mut joined: Vec<(usize, String)> = Vec::new();
    let mut continued = false;
    for (number, line) in text.lines().enumerate() {
        let line = line.trim_start().trim_start_matches('#').trim();
        if continued {
            let (_, last) = joined.last_mut().expect("a line to continue");
            last.push(' ');
            last.push_str(line.trim_end_matches('\\'));
        } else {
            joined.push((number + 1, line.trim_end_matches('\\').to_string()));
        }
        continued = line.ends_with('\\');
    }
    let mut found = Vec::new();
    for (number, line) in joined {
        // The command, from where `dac` or a script starts (after `e.g.`, `VAR=x`, ...).
        let words = line.split_whitespace().collect::<Vec<_>>();
        // (Not `cargo build --bin dac`, nor a shell function's argument `run dac`.)
        let Some(start) = words.iter().enumerate().position(|(i, w)| {
            let after = |previous: &str| i > 0 && words[i - 1] == previous;
            !after("--bin")
                && !after("run")
                && (matches!(
                    *w,
                    "dac" | "\"$dac\"" | "./target/release/dac" | "target/release/dac"
                ) || w.ends_with(".sh") && !w.contains('/') && through_script(w, &[]).is_some()
                    || w.starts_with("launch_scripts/") && w.ends_with(".sh"))
        }) else {
            continue;
        };
        // `ros2 run dac dac ...`: the package, then the executable.
        let start = start + usize::from(words.get(start..start + 2) == Some(&["dac", "dac"]));
        let command = words[start..].join(" ");
        let command = command.split(" # ").next().unwrap_or_default();
        // Up to the end of the command: a redirect, `&`, `;` or a closing backtick.
        let command = command
            .split([';', '`', '>', '&'])
            .next()
            .unwrap_or_default();
        if command.contains(" [") || command.contains("...") || command.contains(" | ") {
            continue;
        }
        let Some(mut argv) = shlex::split(command) else {
            panic!("{name}:{number}: unbalanced quotes in `{command}`");
        };
        let program = argv.remove(0);
        if argv == ["$@"] {
            continue; // a launcher's own forwarding (ros_common.sh's `start`)
        }
        let script = program.rsplit('/').next().unwrap_or_default();
        let args = if script.ends_with(".sh") {
            match through_script(script, &argv) {
                Some(args) => args,
                None => continue,
            }
        } else {
            argv
        };
        // Shell variables: the values the scripts give them (the others are parts of paths).
        let values = [
            ("$steps", "100"),
            ("$task", "Hopper-v5"),
            ("$algo", "sac"),
            ("$seed", "1"),
        ];
        let args = args
            .into_iter()
            .filter(|a| a != "$@")
            .map(|a| {
                let a = values
                    .iter()
                    .fold(a, |a, (var, value)| a.replace(var, value));
                a.replace('$', "")
            })
            .collect();
        found.push((format!("{name}:{number}"), args));
    }
    found
}

/// The lines of a Markdown text's shell code blocks (```sh; others blanked, so that line
/// numbers stay the file's).
fn code_blocks(markdown: &str) -> String {
    let mut inside = false;
    let mut out = String::new();
    for line in markdown.lines() {
        let fence = line.trim_start().starts_with("```");
        if fence {
            inside = !inside && line.trim_start() == "```sh";
        }
        if inside && !fence {
            out.push_str(line);
        }
        out.push('\n');
    }
    out
}

#[test]
fn every_command_line_in_the_readme_the_docs_and_the_scripts_parses() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("README.md"), root.join("bags/make_samples.sh")];
    for (folder, extension) in [("launch_scripts", "sh"), ("docs", "md")] {
        for entry in std::fs::read_dir(root.join(folder)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == extension) {
                files.push(path);
            }
        }
    }
    let mut checked = 0;
    for file in files {
        let mut text = std::fs::read_to_string(&file).unwrap();
        if file.extension().is_some_and(|e| e == "md") {
            text = code_blocks(&text);
        }
        let name = file.strip_prefix(root).unwrap().display().to_string();
        for (at, args) in command_lines(&name, &text) {
            let argv: Vec<String> = std::iter::once("dac".to_string()).chain(args).collect();
            let (own, ros) = dac::ros::args::split(&argv);
            if let Err(e) = Cli::try_parse_from(&own) {
                panic!("{at}: `{}` does not parse:\n{e}", argv.join(" "));
            }
            if let Err(e) = dac::ros::args::RosArgs::parse(&ros) {
                panic!("{at}: the --ros-args of `{}`: {e:#}", argv.join(" "));
            }
            checked += 1;
            println!("{at}: {}", argv.join(" "));
        }
    }
    // 30 when this was written: fewer means the extraction broke.
    assert!(checked >= 30, "only {checked} command lines found");
}

#[test]
fn every_command_is_shown_and_none_is_an_alias() {
    for old in [
        &["dac", "replay", "--bag", "b", "--plot", "p.png"][..],
        &["dac", "train-offline", "--bag", "b", "--updates", "3"],
        &["dac", "bench", "trace", "--out", "t"],
    ] {
        assert!(Cli::try_parse_from(old).is_err(), "{old:?}");
    }
    let command = Cli::command();
    let shown: Vec<&str> = command
        .get_subcommands()
        .filter(|c| !c.is_hide_set())
        .map(|c| c.get_name())
        .collect();
    assert_eq!(
        shown,
        [
            "env",
            "train",
            "sim",
            "learner",
            "bag",
            "experiment",
            #[cfg(feature = "security")]
            "security",
            "bench",
            "debug"
        ]
    );
}
