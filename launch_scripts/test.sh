#!/usr/bin/env bash
# Every test: the code's standards (rustfmt, clippy), the Rust unit and integration tests, then
# the checks against third-party implementations in tests/python. Does its own setup on a fresh
# machine. The steps overlap where two cores allow: ROS 2 and the Python tools install while the
# Rust tests build, and the long learning test (CPU only, no DDS) runs niced beside the others,
# which keep their timing. Logs of the background steps: target/test-logs/.
#   --with-torch  also installs PyTorch (~6.6 GB) and runs the checks of the PyTorch peers (the
#                 cross-check's PyTorch side, the JAX bench port against it, SB3 and SBX), which
#                 otherwise skip.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

torch_setup=()
case "${1:-}" in
  "") ;;
  --with-torch) torch_setup=(--with-torch) && export DAC_REQUIRE_TORCH=1 ;;
  *) echo "test: unknown argument '$1' (expected --with-torch)" >&2; exit 2 ;;
esac
logs="$root/target/test-logs"
mkdir -p "$logs"

# Each background step in a process group of its own, so that an early exit stops all of it.
set -m
background=()
trap 'for pid in "${background[@]}"; do kill -- -"$pid" 2>/dev/null || true; done' EXIT
# Waits for background step $1 (pid $2); on failure shows its log ($3) and fails.
finish() {
  if ! wait "$2"; then
    tail -50 "$3" >&2
    echo "test: $1 failed (whole log: $3)" >&2
    exit 1
  fi
}

# What the build needs (the MuJoCo library); the rest of the setup downloads and builds beside it.
bash launch_scripts/setup.sh
bash launch_scripts/setup.sh "${torch_setup[@]}" --with-ros --with-secure-cyclone > "$logs/setup.log" 2>&1 &
setup=$!
background+=("$setup")

cargo fmt --check
# clippy's lints as part of the test build: clippy-driver (as `cargo clippy` runs it) compiles
# this package, with the lints Cargo.toml's [lints] sets, then makes the same code rustc would,
# so the dependencies are built once instead of once more as clippy's check-only build (55 s
# more here). A warning of rustc's or clippy's fails the build below (checked_build.py), as
# `-D warnings` would. Exported: every later cargo run (and colcon's, in tests/python) reuses
# these artifacts.
command -v clippy-driver > /dev/null || { echo "test: needs clippy (rustup component add clippy)" >&2; exit 1; }
export RUSTC_WORKSPACE_WRAPPER=clippy-driver
# Built once from nothing here: incremental compilation's bookkeeping would only cost.
export CARGO_INCREMENTAL=0
# Every test executable; the learning test's path is kept, to run it straight from it (a second
# cargo would wait for the first's lock on target/ until all of the other tests had run).
learning_exe="$(cargo test --locked --no-run --message-format=json-diagnostic-rendered-ansi \
  | python3 launch_scripts/checked_build.py learning)"

finish setup "$setup" "$logs/setup.log"
cat "$logs/setup.log" >&2

learning_test=dac_learns_inverted_pendulum_within_20k_steps_and_not_without_updates
nice -n 19 "$learning_exe" --exact "$learning_test" > "$logs/learning.log" 2>&1 &
learning=$!
background+=("$learning")
cargo test --locked -- --skip "$learning_test" --exact
# The rclpy peer tests must run here, not skip for want of ROS 2 (setup installed it); they drive
# the dev build of `dac` that cargo test made.
DAC_REQUIRE_RCLPY=1 .venv/bin/python -m pytest -q -rs tests/python
finish "the learning test" "$learning" "$logs/learning.log"
cat "$logs/learning.log"
