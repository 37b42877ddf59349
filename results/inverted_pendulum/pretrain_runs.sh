#!/usr/bin/env bash
# Offline, then online, on InvertedPendulum-v5 through robot mode (the figures in
# docs/recording.md): for each seed, a bag of the noisy PD balancer (pd_balancer.py, rclpy; 30%
# of its commands uniform random) driving the stepped robot-stack sim; `dac bag train --robot` on it (deterministic evaluation
# before and after); and robot mode against the stepped sim, `--pretrain`ed from it, for STEPS
# steps. Without pretraining robot mode stepped is `dac train` bit for bit (tested), so the
# runs to compare with are `dac train --task InvertedPendulum-v5 --steps 20000 --seed N`.
#   Usage: pretrain_runs.sh OUT [SEEDS...]      (default seeds 0 1 2; STEPS=20000, UPDATES=5000)
# Each seed's files go to OUT/: pd_N (the bag), bag_train_N.json, pretrained_N/ (the run).
# Every node runs in a private network namespace of its own (root: unshare -n).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
out="$(realpath -m "$1")"
shift
seeds=("${@:-0 1 2}")
steps="${STEPS:-20000}"
updates="${UPDATES:-5000}"
dac="${DAC_BIN:-$root/target/release/dac}"
python="$root/.venv/bin/python"
mkdir -p "$out"
# Robot mode's settings for this robot, for the rebuild and the learner alike.
robot=(-p interface:=joint_state -p "joint_names:=[slider, hinge]" -p command_interface:=effort
  -p safe_command:=zero -p "action_low:=[-3.0]" -p "action_high:=[3.0]"
  -p control_trigger:=joint_state -p pacing:=lockstep
  -r robot_command:=forward_effort_controller/commands)
# `$1` with the stepped robot-stack sim of seed $2 beside it, in a network namespace.
with_sim() {
  local command="$1" seed="$2"
  unshare -n bash -c "ip link set lo up
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$((60 + seed))
    '$dac' sim --task InvertedPendulum-v5 --seed $seed --ros-args -p interface:=joint_state \
      > '$out/sim_$seed.log' 2>&1 &
    sim=\$!
    $command
    code=\$?
    kill -TERM \$sim; wait \$sim
    exit \$code"
}
for seed in ${seeds[@]}; do
  if [ ! -d "$out/pd_$seed" ]; then
    with_sim "'$python' '$root/tests/python/rclpy_helpers.py' run -- '$python' \
      '$root/results/inverted_pendulum/pd_balancer.py' --out '$out/pd_$seed' --steps 5000 --seed $seed \
      --random 0.3" "$seed"
  fi
  if [ ! -s "$out/bag_train_$seed.json" ]; then
    "$dac" bag train "$out/pd_$seed" --robot --task InvertedPendulum-v5 --seed "$seed" \
      --updates "$updates" --eval-episodes 10 --out "$out/bag_train_$seed" --json \
      --ros-args "${robot[@]}" > "$out/bag_train_$seed.json"
  fi
  if [ ! -s "$out/pretrained_$seed.json" ]; then
    args=$(printf "'%s' " "${robot[@]}")
    with_sim "'$dac' learner --out '$out/pretrained_$seed' --steps $steps --json \
      --pretrain '$out/pd_$seed' --pretrain-from robot --pretrain-updates $updates \
      --ros-args -p task:=InvertedPendulum-v5 -p seed:=$seed $args \
      > '$out/pretrained_$seed.json' 2> '$out/pretrained_$seed.log'" "$seed"
  fi
done
