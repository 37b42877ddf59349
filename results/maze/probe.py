#!/usr/bin/env python3
"""Where the maze runs' values and intrinsic reward point, from their checkpoints: `dac debug
probe` over each run's replay buffer and over the centre of every cell of the maze, summarised
per run, beside uniform random play from the same start.

    results/maze/probe.py OUT.csv RUN_FOLDER...        ($DAC_BIN, else target/release/dac)

e.g. results/maze/probe.py results/maze/probe.csv runs/maze/FourRoomMaze-v0/*/seed_*

Per run (a `dac train` folder with checkpoint/ and config.toml):
- intrinsic_near / _mid / _far: the mean of what the V target adds to Q (the intrinsic reward,
  in nats) over the buffer's transitions less than 10, 10-25 and at least 25 units from the
  start; far minus near is how much more it pays to be away from the start.
- log_ratio: the buffer's mean of E[log R(s, a_pi)] - log alpha, 0 where the ratio network
  finds the policy and the buffer alike (SAC has no ratio network: 0).
- late_distance: the mean distance from the start over the newest half of the buffer.
- v_start_room, v_top_right: V's mean over the cells of the start room and of the room
  farthest from it; drift_outward: over the start room's cells, the policy's mean action
  along the direction away from the start (units per step; negative: towards the start).
The reference row is 50 episodes of uniform random actions (`dac env play`), its
late_distance over the newest half of its transitions.
"""

import csv
import json
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
DAC = os.environ.get("DAC_BIN", str(ROOT / "target" / "release" / "dac"))
START = np.array([0.5, 0.5])
COLUMNS = ["run", "method", "seed", "transitions", "intrinsic_near", "intrinsic_mid", "intrinsic_far", "log_ratio", "late_distance", "v_start_room", "v_top_right", "drift_outward"]


def rooms(xy):
    """0 for the start room (bottom left), 3 for the top right, -1 in a wall."""
    x, y = xy[:, 0], xy[:, 1]
    right = np.where(x >= 53, 1, np.where(x < 48, 0, -9))
    top = np.where(y >= 53, 2, np.where(y < 48, 0, -9))
    room = right + top
    return np.where(room < 0, -1, room)


def probe(run, out, states=None):
    # 4 samples a state: every figure here averages hundreds of states or more.
    args = [DAC, "debug", "probe", str(run), "--out", str(out), "--samples", "4"]
    if states is not None:
        args += ["--states", str(states)]
    subprocess.run(args, check=True, capture_output=True)
    data = np.genfromtxt(out, delimiter=",", names=True)
    return data


def late_distance(xy):
    newest = xy[len(xy) // 2 :]
    return float(np.linalg.norm(newest - START, axis=1).mean())


def summarise(run, scratch):
    buffer = probe(run, scratch / "buffer.csv")
    xy = np.stack([buffer["obs_0"], buffer["obs_1"]], axis=1)
    distance = np.linalg.norm(xy - START, axis=1)
    intrinsic = buffer["intrinsic"]
    band = lambda lo, hi: float(intrinsic[(distance >= lo) & (distance < hi)].mean()) if ((distance >= lo) & (distance < hi)).any() else float("nan")

    cells = np.array([[x + 0.5, y + 0.5] for x in range(100) for y in range(100)])
    states = scratch / "cells.csv"
    np.savetxt(states, cells, delimiter=",", fmt="%.1f")
    grid = probe(run, scratch / "grid.csv", states)
    room = rooms(cells)
    start_room = room == 0
    away = cells - START
    norm = np.linalg.norm(away, axis=1, keepdims=True)
    # The start's own cell has no direction away from the start.
    outward = np.divide(away, norm, out=np.zeros_like(away), where=norm > 0)
    start_room &= norm[:, 0] > 0
    drift = (np.stack([grid["mean_action_0"], grid["mean_action_1"]], axis=1) * outward).sum(axis=1)
    seed_dir = pathlib.Path(run)
    return {
        "run": str(run),
        "method": seed_dir.parent.name,
        "seed": seed_dir.name.removeprefix("seed_"),
        "transitions": len(buffer),
        "intrinsic_near": band(0, 10),
        "intrinsic_mid": band(10, 25),
        "intrinsic_far": band(25, 1e9),
        "log_ratio": float(buffer["log_ratio"].mean()),
        "late_distance": late_distance(xy),
        "v_start_room": float(grid["v"][start_room].mean()),
        "v_top_right": float(grid["v"][room == 3].mean()),
        "drift_outward": float(drift[start_room].mean()),
    }


def uniform_reference(scratch):
    bag = scratch / "play"
    subprocess.run([DAC, "env", "play", "--task", "FourRoomMaze-v0", "--episodes", "50", "--seed", "0", "--record", str(bag)], check=True, capture_output=True)
    out = subprocess.run([DAC, "bag", "rebuild", "--json", "--transitions", str(bag)], check=True, capture_output=True, text=True)
    xy = np.array([t["observation"] for t in json.loads(out.stdout)["transition_list"]])
    return {"run": "dac env play --episodes 50 --seed 0", "method": "uniform", "seed": "0", "transitions": len(xy), "late_distance": late_distance(xy)}


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, runs = pathlib.Path(sys.argv[1]), sys.argv[2:]
    rows = []
    for run in runs:
        with tempfile.TemporaryDirectory() as scratch:
            rows.append(summarise(run, pathlib.Path(scratch)))
        print(", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in rows[-1].items()), flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        rows.append(uniform_reference(pathlib.Path(scratch)))
    with open(out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    print(f"\n| method | runs | {' | '.join(COLUMNS[4:])} |")
    print("|---|---|" + "---|" * len(COLUMNS[4:]))
    for method in dict.fromkeys(r["method"] for r in rows):
        mine = [r for r in rows if r["method"] == method]
        cells = []
        for column in COLUMNS[4:]:
            values = [r[column] for r in mine if column in r]
            cells.append(f"{np.mean(values):.3f} ± {np.std(values, ddof=1) if len(values) > 1 else 0:.3f}" if values else "")
        print(f"| {method} | {len(mine)} | {' | '.join(cells)} |")


if __name__ == "__main__":
    main()
