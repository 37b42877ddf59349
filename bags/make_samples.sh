#!/usr/bin/env bash
# Remakes the sample bags with this build (target/release/dac), so that their schemas are the
# msg/ definitions of today (a test checks that they are):
# - bags/pendulum_random/: 5 episodes of InvertedPendulum-v5 under uniform random actions
#   (`dac env play`, seed 0), as a sim and a learner would exchange them;
# - bags/learner_pendulum/: what the learner node records, raw topics included — `dac sim` and
#   `dac learner` in lockstep over loopback DDS (domain 43), 300 steps of InvertedPendulum-v5
#   (seed 0, small networks, training from step 100).
# Log times and stamps differ from run to run; the transitions are the same.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
dac=target/release/dac
rm -rf bags/pendulum_random
"$dac" env play --task InvertedPendulum-v5 --episodes 5 --seed 0 --record bags/pendulum_random > /dev/null
run="$(mktemp -d)"
export ROS_DOMAIN_ID=43
"$dac" learner --task InvertedPendulum-v5 --steps 300 --out "$run" --ros-args \
  -p record_raw:=true -p "hidden:=[32, 32]" -p batch_size:=32 -p learning_starts:=100 -p warmup_steps:=100 &
learner=$!
"$dac" sim --task InvertedPendulum-v5 --seed 0 --steps 300 >/dev/null
wait "$learner"
rm -rf bags/learner_pendulum
cp -r "$run/bags/bag_000" bags/learner_pendulum
rm -rf "$run"
