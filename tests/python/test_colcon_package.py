"""The repository as ROS 2 packages, built the way a ROS user builds a workspace: colcon with
colcon-ros-cargo (the root's package.xml, build type ament_cargo, through cargo-ament-build)
and colcon-cmake/colcon-ros (msg/, dac_msgs).

A workspace holds the checkout (src/dac, a link to it). colcon does not look for packages inside
a package's folder, so msg/ is named beside the root: `colcon build --base-paths src/dac
src/dac/msg`. The build must install both: `dac` where ROS tooling finds it (the ament index,
lib/dac/dac as `ros2 run dac dac` runs it, share/dac with package.xml and the launch scripts)
and dac_msgs' interfaces. The workspace's build folder for dac is the project's own target/ (a
link), so that the binary `cargo test` built is reused, not built again from nothing.
"""

import os
import pathlib
import subprocess
import sys

import rclpy_helpers as ros

ros.require_rclpy()

ROOT = ros.ROOT
CARGO_BIN = ROOT / ".deps" / "cargo" / "bin"


def test_colcon_builds_and_installs_dac_and_dac_msgs(tmp_path):
    if not (CARGO_BIN / "cargo-ament-build").exists():
        msg = "cargo-ament-build is not installed: run launch_scripts/setup.sh --with-ros"
        if os.environ.get("DAC_REQUIRE_RCLPY") == "1":
            raise AssertionError(msg)
        import pytest

        pytest.skip(msg)
    ws = tmp_path / "ws"
    (ws / "src").mkdir(parents=True)
    (ws / "src" / "dac").symlink_to(ROOT)
    (ws / "build").mkdir()
    (ws / "build" / "dac").symlink_to(ROOT / "target")
    env = ros.rclpy_env(0)
    env["PATH"] = os.pathsep.join([str(CARGO_BIN), str(ros.VENV / "bin"), env["PATH"]])
    env["VIRTUAL_ENV"] = str(ros.VENV)
    env["AMENT_PREFIX_PATH"] = env["CMAKE_PREFIX_PATH"] = str(ros.VENV)
    # colcon runs cargo in src/dac, whose .cargo/config.toml would name MuJoCo's folder through
    # the link: the same folder under another name, which cargo takes for a change and rebuilds
    # everything for. Its real name, as `cargo test` sees it.
    env["MUJOCO_DYNAMIC_LINK_DIR"] = str(ROOT / ".deps" / "mujoco" / "lib")
    build = subprocess.run(
        [str(ros.VENV / "bin" / "colcon"), "--log-base", "log", "build", "--base-paths", "src/dac", "src/dac/msg",
         "--merge-install", "--event-handlers", "console_direct-",
         "--cmake-args", "-DBUILD_TESTING=OFF", f"-DPython3_EXECUTABLE={ros.VENV / 'bin' / 'python'}", "-Wno-dev"],
        cwd=ws, env=env, capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    assert "Finished <<< dac_msgs" in build.stdout and "Finished <<< dac " in build.stdout, build.stdout[-2000:]

    install = ws / "install"
    # The ament index lists both packages; `ros2 run dac dac` runs lib/dac/dac.
    index = install / "share" / "ament_index" / "resource_index" / "packages"
    assert (index / "dac").exists() and (index / "dac_msgs").exists(), sorted(p.name for p in index.iterdir())
    tasks = subprocess.run([str(install / "lib" / "dac" / "dac"), "env", "list"], capture_output=True, text=True, timeout=60)
    assert tasks.returncode == 0 and "InvertedPendulum-v5" in tasks.stdout.split(), tasks
    assert (install / "share" / "dac" / "package.xml").read_text() == (ROOT / "package.xml").read_text()
    assert (install / "share" / "dac" / "launch_scripts" / "dac.launch.py").exists()
    assert (install / "share" / "dac_msgs" / "msg" / "Observation.msg").exists()
    # ROS's own lookup (ament_index_python, as ros2 run and launch use it) finds them there.
    lookup = subprocess.run(
        [sys.executable, "-c", "from ament_index_python.packages import get_package_prefix as p; print(p('dac')); print(p('dac_msgs'))"],
        env=dict(ros.rclpy_env(0), AMENT_PREFIX_PATH=str(install)), capture_output=True, text=True, timeout=60)
    assert lookup.returncode == 0, lookup.stderr
    assert lookup.stdout.split() == [str(install), str(install)], lookup.stdout
