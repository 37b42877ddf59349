//! A Python reference kept running in a helper process between rounds, so that its rounds
//! interleave with the Rust rounds and machine noise hits both sides alike. The protocol: the
//! script prints one JSON line when ready, then answers every "round" line on stdin with one
//! JSON line of figures; any other line ends it.

use anyhow::{Context, Result, bail};
use serde::de::DeserializeOwned;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

pub struct PythonHelper {
    script: String,
    child: Child,
    input: ChildStdin,
    output: BufReader<ChildStdout>,
}

/// Whether the project's .venv can import `module`.
pub fn has_module(module: &str) -> bool {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    Command::new(python)
        .args(["-c", &format!("import {module}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|status| status.success())
}

impl PythonHelper {
    /// Starts `tests/python/<script>` with `args` under the project's .venv and waits until it
    /// is ready.
    pub fn start(script: &str, args: &[String], skip_flag: &str) -> Result<Self> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let python = root.join(".venv/bin/python");
        if !python.exists() {
            bail!(
                "{} is missing: run launch_scripts/setup.sh (or pass {skip_flag})",
                python.display()
            );
        }
        let mut child = Command::new(&python)
            .arg(root.join("tests/python").join(script))
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start {script}"))?;
        let input = child
            .stdin
            .take()
            .context("no stdin to the Python reference")?;
        let output = BufReader::new(
            child
                .stdout
                .take()
                .context("no stdout from the Python reference")?,
        );
        let mut helper = Self {
            script: script.to_string(),
            child,
            input,
            output,
        };
        helper.reply::<serde_json::Value>().with_context(|| {
            format!(
                "{script} did not start: launch_scripts/setup.sh installs what it needs \
                 (with --with-torch: PyTorch, SB3 and SBX, for the learner and train peers)"
            )
        })?; // {"ready": true}
        Ok(helper)
    }

    /// One timed round on the Python side.
    pub fn round<T: DeserializeOwned>(&mut self) -> Result<T> {
        writeln!(self.input, "round")?;
        self.input.flush()?;
        self.reply()
    }

    fn reply<T: DeserializeOwned>(&mut self) -> Result<T> {
        let mut line = String::new();
        if self.output.read_line(&mut line)? == 0 {
            bail!("{} exited early (see its error above)", self.script);
        }
        serde_json::from_str(&line)
            .with_context(|| format!("unexpected line from {}: {line}", self.script))
    }
}

impl Drop for PythonHelper {
    fn drop(&mut self) {
        // Any line but "round" ends its loop; wait so that no process outlives the benchmark.
        let _ = writeln!(self.input, "stop");
        let _ = self.input.flush();
        let _ = self.child.wait();
    }
}
