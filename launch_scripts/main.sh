#!/usr/bin/env bash
# The main job on its embedded default: a sim node and the DAC learner node over loopback DDS,
# in lockstep, learning InvertedPendulum-v5 (the paper's networks, alpha 0.5) for 15000 steps
# with every transition recorded. It shows the learner's progress and leaves runs/main/ with
# bags/ (MCAP, rosbag2 layout), checkpoint/ and learning_curve.png (drawn from the bag). Ctrl-C
# stops both nodes cleanly: the checkpoint is written, the bag finished, the curve drawn.
# A previous runs/main/ is moved to runs/main.previous/. Does its own setup.
# Extra arguments go to the learner (e.g. --steps 30000, or --ros-args -p alpha:=adaptive).
source "$(dirname "${BASH_SOURCE[0]}")/ros_common.sh"
out=runs/main
if [ -e "$out" ]; then rm -rf "$out.previous" && mv "$out" "$out.previous"; fi
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
curve() {
  stop_all
  if compgen -G "$out/bags/*" >/dev/null; then
    "$dac" bag rebuild "$out"/bags/*
    "$dac" bag plot "$out"/bags/* --out "$out/learning_curve.png"
    echo "main: $out/ holds bags/, checkpoint/ and learning_curve.png" >&2
  fi
}
trap curve INT TERM EXIT
start sim --task InvertedPendulum-v5
# 15000 steps: `dac train` reaches the maximum return (1000) at 12k-14k steps (docs/benchmarks.md, "Learning").
"$dac" learner --task InvertedPendulum-v5 --steps 15000 --out "$out" "$@"
