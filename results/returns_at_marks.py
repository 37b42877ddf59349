#!/usr/bin/env python3
"""Returns against steps of `dac train` runs and robot-mode runs, read the same way: at every
1000 env steps, the return of the last training episode finished by then (robot mode has no
evaluation episodes; for `dac train` its evaluation return at that mark is kept beside it).

    results/returns_at_marks.py OUT.csv --target 900 \\
        --run dac_train:0:runs/train_0 --run robot_realtime:0:runs/rt_0 ...

A run is MODE:SEED:FOLDER. A folder with metrics.csv is a `dac train` run (its train_return and
eval_return columns); otherwise it is a learner's --out folder, whose bags are read with
`dac bag rebuild --json --transitions` ($DAC_BIN, else target/release/dac). Writes every mark of
every run to OUT.csv and prints, per mode, the returns at 5k / 10k / 15k / 20k and the first
mark at `--target` (per seed, then their median).
"""

import argparse
import csv
import json
import os
import pathlib
import statistics
import subprocess
import sys

MARK = 1000
ROOT = pathlib.Path(__file__).resolve().parent.parent


def train_marks(folder):
    """(env_steps, last train return, eval return) at each mark of a `dac train` run."""
    with open(folder / "metrics.csv") as f:
        return [(int(r["env_steps"]), float(r["train_return"]) if r["train_return"] else None, float(r["eval_return"]))
                for r in csv.DictReader(f)]


def robot_marks(folder):
    """(env_steps, last train return, None) at each mark of a learner's run, from its bags."""
    dac = os.environ.get("DAC_BIN", str(ROOT / "target" / "release" / "dac"))
    bags = sorted(str(p) for p in (folder / "bags").iterdir() if p.is_dir())
    out = subprocess.run([dac, "bag", "rebuild", "--json", "--transitions", *bags], check=True, capture_output=True, text=True)
    transitions = json.loads(out.stdout)["transition_list"]
    marks, episode_return, last = [], 0.0, None
    for steps, t in enumerate(transitions, start=1):
        episode_return += t["reward"]
        # The run's last transition, truncated, is the stop's cut: that episode did not finish
        # (as `dac train` does not count the episode under way when it stops).
        stopped = steps == len(transitions) and t["truncated"] and not t["terminated"]
        if (t["terminated"] or t["truncated"]) and not stopped:
            last, episode_return = episode_return, 0.0
        if steps % MARK == 0:
            marks.append((steps, last, None))
    return marks


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=pathlib.Path)
    parser.add_argument("--run", action="append", required=True, help="MODE:SEED:FOLDER")
    parser.add_argument("--target", type=float, required=True, help="the return a run must reach (90%% of the best)")
    args = parser.parse_args(argv)
    rows, by_mode = [], {}
    for run in args.run:
        mode, seed, folder = run.split(":", 2)
        folder = pathlib.Path(folder)
        marks = train_marks(folder) if (folder / "metrics.csv").exists() else robot_marks(folder)
        rows += [(mode, int(seed), *m) for m in marks]
        by_mode.setdefault(mode, []).append((int(seed), marks))
    with open(args.out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["mode", "seed", "env_steps", "last_train_return", "eval_return"])
        writer.writerows(rows)
    for mode, runs in by_mode.items():
        at = lambda marks, k: next((f"{r:.0f}" for s, r, _ in marks if s == k and r is not None), "-")
        returns = ", ".join("/".join(at(marks, k) for k in (5000, 10000, 15000, 20000)) for _, marks in sorted(runs))
        reached = [next((s for s, r, _ in marks if r is not None and r >= args.target), None) for _, marks in sorted(runs)]
        found = [s for s in reached if s is not None]
        median = f"{statistics.median(found) / 1000:g}k" if len(found) == len(reached) else "-"
        firsts = ", ".join("-" if s is None else f"{s / 1000:g}k" for s in reached)
        print(f"| {mode} | {returns} | {firsts}; {median} |")


if __name__ == "__main__":
    main(sys.argv[1:])
