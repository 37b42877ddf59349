#!/usr/bin/env bash
# Every test: the Rust unit and integration tests, then the checks against third-party
# implementations in tests/python. Does its own setup on a fresh machine.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash launch_scripts/setup.sh --with-torch --with-ros
# The code's own standards first: rustfmt-formatted, and clippy-clean with warnings as errors.
cargo fmt --check
cargo clippy --locked --all-targets -- -D warnings
cargo test --locked
# tests/python drives the dev build of `dac` that cargo test just made.
cargo build --locked --bin dac
# The rclpy peer tests must run here, not skip for want of ROS 2 (setup installed it).
DAC_REQUIRE_RCLPY=1 .venv/bin/python -m pytest -q tests/python
