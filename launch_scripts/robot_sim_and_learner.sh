#!/usr/bin/env bash
# The example robot, robots/cartpole (CartPoleBalance-v0), served by the robot-stack sim as a
# ros2_control robot would be (JointState on /dac/joint_states, effort commands on
# /dac/forward_effort_controller/commands, reward and done as a task node) and learned through
# robot mode, as one would learn a model of one's own robot before running the policy on its
# real stack. Until Ctrl-C (or the learner's limits).
#   Usage: robot_sim_and_learner.sh [learner options...]
#   e.g.   robot_sim_and_learner.sh --steps 20000 --out runs/cartpole
# Stepped (the default): the robot advances one control period per command, the learner acts on
# each state and trains in lockstep: the same run as `dac train --task-file robots/cartpole/task.toml`.
# Real time instead, as on hardware: RATE=50 robot_sim_and_learner.sh ... (the robot steps at
# 50 Hz on its own clock; the learner ticks at the same rate and trains beside acting).
source "$(dirname "${BASH_SOURCE[0]}")/ros_common.sh"
task_file=robots/cartpole/task.toml
rate="${RATE:-0}"
start sim --task-file "$task_file" --rate "$rate" --ros-args -p interface:=joint_state
# Stepped: a tick on each state, each waiting for its updates. Real time: a tick on the timer.
trigger=joint_state pacing=lockstep control_rate=50
if [ "$rate" != 0 ]; then
  trigger=timer pacing=realtime control_rate="$rate"
fi
# What robot mode needs to know of this robot: its joints, its command interface and bounds
# (the cart motor's ctrlrange), and what to send when the policy must not act.
"$dac" learner --task-file "$task_file" "$@" --ros-args -p interface:=joint_state \
  -p "joint_names:=[cart_slider, pole_hinge]" -p command_interface:=effort -p safe_command:=zero \
  -p "action_low:=[-1.0]" -p "action_high:=[1.0]" -p random_warmup:=true \
  -p control_trigger:="$trigger" -p pacing:="$pacing" -p control_rate:="$control_rate" \
  -r robot_command:=forward_effort_controller/commands
