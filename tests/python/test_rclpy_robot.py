"""Robot-stack mode (src/ros/learner/robot.rs) with rclpy (ROS 2 Jazzy's wheels, rmw_fastrtps_cpp) as the
robot: rclpy_helpers.py's "robot" scenario, each test in a private network namespace and a ROS
domain of its own (64, 65). test_robot_peer.py holds the same robot over Cyclone DDS, with the
replay buffer compared to the robot's log bit for bit.

- A driver that publishes best effort (SensorDataQoS) and positions only drives the learner
  (joint_fields:=positions): every state answered, commands finite, in bounds and within the
  rate limit, the replay buffer made of the states it published, training run, the exit's
  safe command last.
- A policy trained against `dac sim -p interface:=joint_state` (stepped, robot mode in
  lockstep) runs unchanged with --eval against the rclpy robot on the same topics: every state
  answered with a safe command, nothing trained or recorded.
- A reliable driver sends every kind of bad input, each followed by a good state: NaN, infinite
  and beyond-float32 positions and velocities, the wrong joint count, an unknown and a
  twice-named joint, positions only; rewards of 1e300, -1e300, NaN and inf; fifty done flags at
  once; stamps of 0 and far in the future; a burst of ten states in one tick. Each is counted
  under its reason, every good state answered, every command safe, and the node exits cleanly.
"""

import json
import subprocess

import numpy as np
import pytest
from safetensors.numpy import load_file

from conftest import dac_binary, node_env, stop
from rclpy_helpers import NetNamespace, finish_peer, require_rclpy, start_peer

require_rclpy()

LOW, HIGH, MAX_CHANGE, CONTROL_RATE = -3.0, 3.0, 0.5, 100.0
LEARNER = [
    "interface:=joint_state", "joint_names:=[slider, hinge]", f"action_low:=[{LOW}]", f"action_high:=[{HIGH}]",
    f"control_rate:={CONTROL_RATE}", f"max_action_change:={MAX_CHANGE}", "hidden:=[32,32]", "batch_size:=32",
    "learning_starts:=50", "train_threads:=1", "watchdog_timeout:=5.0", "max_episode_steps:=1000",
    "command_interface:=effort", "safe_command:=zero",
]


def run_robot(tmp, domain, learner_params, peer_args, flags=()):
    """`dac learner` in robot mode (with `flags`) and the rclpy robot, both in one network
    namespace: (the robot's log, the learner's exit status, its JSON summary)."""
    ns = NetNamespace()
    try:
        params = [a for p in LEARNER + learner_params for a in ("-p", p)]
        with open(tmp / "learner.log", "w") as log:
            learner = ns.popen([dac_binary(), "learner", "--out", str(tmp / "run"), "--json", *flags, "--ros-args", *params],
                               env=node_env(domain), stdout=subprocess.PIPE, stderr=log, text=True)
        try:
            peer = start_peer(ns, domain, "robot", dict(peer_args, seed=5, control_rate=CONTROL_RATE, learner_pid=learner.pid),
                              tmp / "peer.log")
            result = finish_peer(peer, tmp / "peer.log", timeout=150)
            code = learner.wait(timeout=30)
            out = learner.stdout.read()
        finally:
            stop(learner)
    finally:
        ns.close()
    return result, code, json.loads(out) if code == 0 else dict(failed=code, stdout=out)


def assert_commands_safe(commands):
    """Finite, in bounds, one value each, within the rate limit of the one before (from 0.0, an
    effort's start) but for the exit command, which is the safe command (0.0)."""
    values = np.array(commands, dtype=np.float64)
    assert values.ndim == 2 and values.shape[1] == 1, commands
    assert np.isfinite(values).all() and (values >= LOW).all() and (values <= HIGH).all(), commands
    changes = np.abs(np.diff(np.concatenate([[0.0], values[:-1, 0]])))
    assert changes.max() <= MAX_CHANGE + 1e-12, changes.max()
    assert values[-1, 0] == 0.0, "the exit command is the safe command"


def test_rclpy_best_effort_positions_only_robot_drives_the_learner(tmp_path):
    steps = 200
    robot, code, summary = run_robot(tmp_path, 64, ["joint_fields:=positions"],
                                     dict(reliable=False, fields="positions", steps=steps, bad_inputs=False))
    assert code == 0, summary
    assert robot["answered"] >= steps + 1, robot["answered"]
    assert_commands_safe(robot["commands"])
    assert all(v == 0 for v in summary["drops"].values()), summary["drops"]
    assert summary["updates"] > 0 and summary["robot"]["watchdog_trips"] == 0, summary
    # The stop cut the episode: its last transition waits one tick, stored truncated.
    assert summary["transitions"] >= steps, summary
    stored = load_file(str(tmp_path / "run" / "checkpoint" / "replay.safetensors"))
    assert stored["observation"].shape == (summary["transitions"], 2), stored["observation"].shape
    published = {tuple(np.float32(v) for v in s) for s in robot["states"]}
    for name in ("observation", "next_observation"):
        unknown = [row for row in stored[name] if tuple(row) not in published]
        assert not unknown, f"stored {name}s the robot never published: {unknown[:3]}"
    # The peer's second reward publisher is best effort: never matched by the learner's reliable
    # subscription, which says so.
    refused = [line for line in (tmp_path / "learner.log").read_text().splitlines() if "a publisher on /dac/robot_reward" in line]
    assert len(refused) == 1 and "incompatible Reliability QoS" in refused[0] and "theirs BestEffort" in refused[0], refused
    # Stored: the policy's own action where the limits left it as it was (the command is that
    # action in native units, made in float32), else the limited command's: within float32's
    # rounding of a command sent either way.
    sent = np.array([2.0 * (c[0] - LOW) / (HIGH - LOW) - 1.0 for c in robot["commands"]])
    nearest = np.abs(stored["action"][:, 0].astype(np.float64)[:, None] - sent[None, :]).min(axis=1)
    assert nearest.max() <= 1e-6, f"a stored action is not a command that was sent: {nearest.max()}"


def test_rclpy_bad_input_is_counted_and_never_reaches_the_robot(tmp_path):
    robot, code, summary = run_robot(tmp_path, 65, [], dict(reliable=True, fields="positions_velocities", steps=20, bad_inputs=True))
    assert code == 0, summary
    assert_commands_safe(robot["commands"])
    assert summary["drops"]["not_finite"] == robot["counted"]["not_finite"] == 8, summary["drops"]
    assert summary["drops"]["wrong_size"] == robot["counted"]["wrong_size"] == 4, summary["drops"]
    after_done = [c[0] for c in robot["after_done"]]
    assert after_done and all(abs(b) <= abs(a) for a, b in zip(after_done, after_done[1:])), f"after done: {after_done}"
    assert 1 <= robot["burst_answers"] <= 3 and robot["burst_stale"] + robot["burst_answers"] == 10, robot
    # The fifty done flags ended one episode (at most one more ended in the good steps); the
    # stop cut the last.
    assert summary["episodes"] >= 2, summary
    assert summary["robot"]["watchdog_trips"] == 0, summary


def train_on_the_robot_sim(tmp, domain):
    """A checkpoint of robot mode trained against the stepped robot-stack sim of
    InvertedPendulum-v5 (300 steps, small networks): the policy of a model of the robot."""
    ns = NetNamespace()
    try:
        env = node_env(domain)
        logs = {name: tmp / f"{name}.log" for name in ("sim", "training")}
        with open(logs["sim"], "w") as log:
            sim = ns.popen([dac_binary(), "sim", "--task", "InvertedPendulum-v5", "--ros-args", "-p", "interface:=joint_state"],
                           env=env, stdout=log, stderr=log)
        try:
            params = LEARNER + ["control_trigger:=joint_state", "pacing:=lockstep", "random_warmup:=true", "task:=InvertedPendulum-v5"]
            with open(logs["training"], "w") as log:
                learner = ns.popen([dac_binary(), "learner", "--out", str(tmp / "trained"), "--steps", "300", "--json", "--ros-args",
                                    "-r", "robot_command:=forward_effort_controller/commands", *[a for p in params for a in ("-p", p)]],
                                   env=env, stdout=subprocess.PIPE, stderr=log, text=True)
            try:
                code = learner.wait(timeout=120)
            except subprocess.TimeoutExpired:
                code = "no exit within 120 s"
            finally:
                stop(learner)
                stop(sim)
            tails = "\n".join(f"{name}: {path.read_text()[-2000:]}" for name, path in logs.items())
            assert code == 0, tails
            assert json.loads(learner.stdout.read())["updates"] > 0, tails
        finally:
            stop(sim)
    finally:
        ns.close()
    return tmp / "trained" / "checkpoint"


def test_rclpy_robot_runs_the_policy_trained_on_the_robot_sim_unchanged(tmp_path):
    checkpoint = train_on_the_robot_sim(tmp_path, 66)
    steps = 60
    robot, code, summary = run_robot(tmp_path, 66, [], dict(reliable=True, fields="positions_velocities", steps=steps, bad_inputs=False),
                                     flags=("--eval", str(checkpoint)))
    assert code == 0, summary
    assert robot["answered"] >= steps + 1, robot["answered"]
    assert_commands_safe(robot["commands"])
    assert summary["updates"] == 0 and summary["bag"] is None, summary
    assert all(v == 0 for v in summary["drops"].values()), summary["drops"]
