"""The launch scripts parse: the ROS 2 launch file compiles (ROS 2 itself is not installed here, so
it is not run) and every shell script passes `bash -n`."""

import py_compile
import subprocess

from conftest import ROOT


def test_the_ros2_launch_file_compiles():
    py_compile.compile(str(ROOT / "launch_scripts" / "dac.launch.py"), doraise=True)


def test_the_shell_scripts_parse():
    for script in sorted((ROOT / "launch_scripts").glob("*.sh")):
        subprocess.run(["bash", "-n", str(script)], check=True)
