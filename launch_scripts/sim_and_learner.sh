#!/usr/bin/env bash
# One sim and the learner over loopback DDS, in lockstep, until Ctrl-C (or the learner's
# limits). Usage: sim_and_learner.sh [TASK] [learner options...]
#   e.g. sim_and_learner.sh Hopper-v5 --steps 50000 --out runs/hopper
# Real time instead: RATE=100 sim_and_learner.sh Hopper-v5 --pacing realtime
source "$(dirname "${BASH_SOURCE[0]}")/ros_common.sh"
task="${1:-InvertedPendulum-v5}"
shift || true
start sim --task "$task" --rate "${RATE:-0}"
"$dac" learner --task "$task" "$@"
