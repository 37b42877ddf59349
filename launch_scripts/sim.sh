#!/usr/bin/env bash
# The sim node alone (loopback DDS unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise).
# Arguments go to `dac sim`, e.g. sim.sh --task Hopper-v5 --rate 125 --ros-args -r __ns:=/robot1
source "$(dirname "${BASH_SOURCE[0]}")/ros_common.sh"
start sim "$@"
wait "${pids[0]}"
