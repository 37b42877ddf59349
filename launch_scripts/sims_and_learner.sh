#!/usr/bin/env bash
# N sims (env ids 0..N-1, nodes dac_sim, dac_sim_1, ...; only env 0 publishes /clock) feeding
# one learner over loopback DDS, until Ctrl-C (or the learner's limits).
# Usage: sims_and_learner.sh N [TASK] [learner options...]
source "$(dirname "${BASH_SOURCE[0]}")/ros_common.sh"
count="${1:?usage: sims_and_learner.sh N [TASK] [learner options...]}"
task="${2:-InvertedPendulum-v5}"
shift 2 || shift $#
for ((id = 0; id < count; id++)); do
  start sim --task "$task" --env-id "$id" --seed "$id" --rate "${RATE:-0}"
done
"$dac" learner --task "$task" "$@"
