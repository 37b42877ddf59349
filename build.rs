//! Lets the binaries and test executables find the MuJoCo library that launch_scripts/setup.sh
//! unpacked into .deps (no LD_LIBRARY_PATH needed), rebuilds when the task models change, and
//! names the build (`DAC_BUILD`: `dac --version`, a run folder's builds.csv, a bag's header).
use std::path::Path;
use std::process::Command;

/// What the build is named from: the files that make the binary.
const SOURCES: [&str; 5] = ["src", "vendor", "build.rs", "Cargo.toml", "Cargo.lock"];

fn main() {
    let root = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let lib_dir = format!("{root}/.deps/mujoco/lib");
    println!("cargo::rustc-link-arg=-Wl,-rpath,{lib_dir}");
    println!("cargo::rerun-if-changed=.deps/.stamp");
    println!("cargo::rustc-env=DAC_BUILD={}", build_name());
    for source in SOURCES {
        println!("cargo::rerun-if-changed={source}");
    }
    // A commit or a checkout moves HEAD or the ref it names. Only paths that exist: cargo reruns
    // a build script on every build while one it watches is missing.
    for git_file in git(&["rev-parse", "--git-path", "HEAD"])
        .into_iter()
        .chain(git_ref_file())
        .chain(git(&["rev-parse", "--git-path", "packed-refs"]))
        .filter(|path| Path::new(path).exists())
    {
        println!("cargo::rerun-if-changed={git_file}");
    }
}

/// The commit checked out (12 hex digits), with "-modified" where the sources differ from it, or
/// "unknown" away from git (a source archive).
fn build_name() -> String {
    let Some(commit) = git(&["rev-parse", "--short=12", "HEAD"]) else {
        return "unknown".into();
    };
    let mut status = vec!["--no-optional-locks", "status", "--porcelain", "--"];
    status.extend(SOURCES);
    match git(&status) {
        Some(changes) if changes.is_empty() => commit,
        _ => format!("{commit}-modified"),
    }
}

/// The file of the branch HEAD names, where it has one of its own (not only in packed-refs).
fn git_ref_file() -> Option<String> {
    let name = git(&["symbolic-ref", "-q", "HEAD"])?;
    git(&["rev-parse", "--git-path", &name])
}

/// `git ARGS`'s output, trimmed; None where git is missing or fails.
fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}
