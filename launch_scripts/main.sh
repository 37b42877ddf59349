#!/usr/bin/env bash
# The main job on its embedded default: DAC (alpha 0.5, the paper's networks) learning
# InvertedPendulum-v5 in one process for 5000 env steps, with a progress bar; it leaves
# runs/main/ (config.toml, metrics.csv, checkpoint/). Does its own setup on a fresh machine.
# Extra arguments go to `dac train` (e.g. --task Hopper-v5 --steps 100000 --alpha adaptive).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash launch_scripts/setup.sh
cargo build --locked --release --bin dac
# One rayon thread: on 2 cores candle's 256-wide matmuls gain nothing from a second one.
export RAYON_NUM_THREADS="${RAYON_NUM_THREADS:-1}"
exec ./target/release/dac train --steps 5000 --out runs/main "$@"
