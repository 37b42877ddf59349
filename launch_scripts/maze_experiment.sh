#!/usr/bin/env bash
# The paper's pure-exploration experiment (Figure 1): DAC (alpha 0.5) and SAC (alpha 1) on
# FourRoomMaze-v0, 3 seeds, 30k env steps each; prints the visited-cell counts at 5k, 15k and
# 30k steps as mean +- standard deviation. Runs two trainings at a time (one thread each).
# Each run folder (runs/maze/<algo>-<seed>/) holds metrics.csv, learning_curve.png and the visit
# heatmap maze_visits.png. Usage: launch_scripts/maze_experiment.sh [STEPS]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
steps="${1:-30000}"
bash launch_scripts/setup.sh
cargo build --locked --release --bin dac
export RAYON_NUM_THREADS=1
run() {
  local algo="$1" seed="$2"
  ./target/release/dac train --task FourRoomMaze-v0 --steps "$steps" --algo "$algo" --seed "$seed" \
    --out "runs/maze/$algo-$seed" --json > "runs/maze/$algo-$seed.json"
}
mkdir -p runs/maze
for seed in 0 1 2; do
  run dac "$seed" & run sac "$seed" & wait
done
.venv/bin/python - "$steps" <<'PY'
import csv, statistics, sys
steps = int(sys.argv[1])
marks = [m for m in (5000, 15000, 30000) if m <= steps] or [steps]
print("| algo | " + " | ".join(f"cells at {m // 1000}k" for m in marks) + " |")
print("|---|" + "---|" * len(marks))
for algo in ("dac", "sac"):
    cells = {m: [] for m in marks}
    for seed in (0, 1, 2):
        rows = {int(r["env_steps"]): r for r in csv.DictReader(open(f"runs/maze/{algo}-{seed}/metrics.csv"))}
        for m in marks:
            cells[m].append(int(rows[m]["visited_cells"]))
    stats = [f"{statistics.mean(v):.0f} +- {statistics.stdev(v):.0f} ({', '.join(map(str, v))})" for v in cells.values()]
    print(f"| {algo} | " + " | ".join(stats) + " |")
PY
