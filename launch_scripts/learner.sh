#!/usr/bin/env bash
# The learner node alone (loopback DDS unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise).
# Arguments go to `dac learner`, e.g. learner.sh --task Hopper-v5 --ros-args -p seed:=3
# or, robot-stack mode: learner.sh --ros-args -p interface:=joint_state -p "joint_names:=[j1, j2]" \
#   -p command_interface:=position -p safe_command:=hold_measured \
#   -p "action_low:=[-1.0, -1.0]" -p "action_high:=[1.0, 1.0]" -r robot_command:=/forward_position_controller/commands
source "$(dirname "${BASH_SOURCE[0]}")/ros_common.sh"
start learner "$@"
wait "${pids[0]}"
