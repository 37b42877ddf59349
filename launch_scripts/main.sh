#!/usr/bin/env bash
# The main job on its embedded default: a short, visible run of a task (episodes of
# Hopper-v5 under random actions). Does its own setup on a fresh machine. Extra arguments go to
# `dac env play` (e.g. --task Ant-v5 --episodes 10).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash launch_scripts/setup.sh
cargo build --locked --release --bin dac
exec ./target/release/dac env play "$@"
