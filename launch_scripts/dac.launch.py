"""ROS 2 launch file for users with a ROS 2 install: `ros2 launch launch_scripts/dac.launch.py
task:=Hopper-v5 sims:=2 rate:=0`. Starts `sims` sim nodes (env ids 0.., only env 0 publishes
/clock) and one learner in namespace /dac, with the `dac` binary from this checkout's release
build (`cargo build --release`) or $DAC_BIN. Not run here (no ROS 2 on the development machine);
the tests only compile it.
"""

import os
import pathlib

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration

DAC = os.environ.get("DAC_BIN", str(pathlib.Path(__file__).resolve().parents[1] / "target" / "release" / "dac"))


def nodes(context):
    task = LaunchConfiguration("task").perform(context)
    sims = int(LaunchConfiguration("sims").perform(context))
    rate = LaunchConfiguration("rate").perform(context)
    pacing = "lockstep" if float(rate) == 0 else "realtime"
    actions = [
        ExecuteProcess(cmd=[DAC, "sim", "--task", task, "--env-id", str(i), "--seed", str(i), "--rate", rate], output="screen")
        for i in range(sims)
    ]
    actions.append(ExecuteProcess(cmd=[DAC, "learner", "--task", task, "--pacing", pacing], output="screen", sigterm_timeout="30"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("task", default_value="InvertedPendulum-v5"),
        DeclareLaunchArgument("sims", default_value="1"),
        DeclareLaunchArgument("rate", default_value="0", description="sim steps per second; 0 = lockstep"),
        OpaqueFunction(function=nodes),
    ])
