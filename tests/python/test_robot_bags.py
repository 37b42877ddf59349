"""A robot stack's own bag, written by rosbags, into transitions by the written pairing rule.

A robot publishing sensor_msgs/JointState, a task node publishing std_msgs/Float64 rewards and
std_msgs/Bool done flags and a controller publishing std_msgs/Float64MultiArray commands are
logged by rosbags' own writer (storage mcap, its own standard types) with seeded, irregular
timing: states the controller skips, ticks with no new state, a state published twice, states
missing a joint, non-finite rewards and commands, commands beyond the bounds or of another
length, a silence past the watchdog, done flags and the step limit. The transitions are computed
here from the rule as docs/recording.md writes it ("Rebuilding a robot stack's log"), independently of
the Rust code, and `dac bag rebuild --robot` must give exactly them, drops counted by reason.
The same holds for a live robot stack's log: an rclpy controller (the noisy PD balancer of
results/inverted_pendulum/) driving the robot-stack sim, logging what it saw with rosbags.
"""

import json
import math
import subprocess
import sys

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from conftest import ROOT, dac_binary, node_env, stop
from rclpy_helpers import NetNamespace, rclpy_env, require_rclpy

JOINTS = ["slider", "hinge"]
LOW, HIGH = [-3.0], [3.0]
WATCHDOG_NS = 500_000_000
MAX_EPISODE_STEPS = 6
# What the rule needs of robot mode's settings.
SETTINGS = dict(joints=JOINTS, low=LOW, high=HIGH, watchdog_ns=WATCHDOG_NS, max_steps=MAX_EPISODE_STEPS)
TOPICS = {
    "state": ("/arm/joint_states", "sensor_msgs/msg/JointState"),
    "reward": ("/task/reward", "std_msgs/msg/Float64"),
    "done": ("/task/done", "std_msgs/msg/Bool"),
    "command": ("/arm/forward_effort_controller/commands", "std_msgs/msg/Float64MultiArray"),
}
# Robot mode's settings for that stack, as `dac learner` would take them.
ROBOT_ARGS = [
    "--ros-args",
    "-r", f"joint_states:={TOPICS['state'][0]}",
    "-r", f"robot_reward:={TOPICS['reward'][0]}",
    "-r", f"robot_done:={TOPICS['done'][0]}",
    "-r", f"robot_command:={TOPICS['command'][0]}",
    "-p", "interface:=joint_state",
    "-p", f"joint_names:=[{', '.join(JOINTS)}]",
    "-p", "joint_fields:=positions_velocities",
    "-p", "command_interface:=effort",
    "-p", f"action_low:={LOW}",
    "-p", f"action_high:={HIGH}",
    "-p", f"max_episode_steps:={MAX_EPISODE_STEPS}",
    "-p", f"watchdog_timeout:={WATCHDOG_NS / 1e9}",
    "-p", "pacing:=realtime",
]


def stack_log(rng):
    """(log time ns, kind, payload) of a robot stack at 50 Hz over 400 periods, file order."""
    log = []
    t = 1_700_000_000 * 10**9
    stamp = 0
    last_state = None
    for period in range(400):
        t += 20_000_000
        if period == 200:
            t += 700_000_000  # the robot goes silent past the watchdog
        stamp += 20_000_000
        q = [math.sin(period * 0.1), math.cos(period * 0.07)]
        v = [0.3 * period % 1.0, -q[0]]
        r = rng.random()
        if r < 0.05 and last_state is not None:
            state = last_state  # the same state (same stamp) published again
        elif r < 0.08:
            state = (stamp, ["slider", "wheel"], q, v)  # the hinge is missing
        elif r < 0.10:
            state = (stamp, ["hinge", "slider"], [float("nan"), q[0]], [v[1], v[0]])
        else:
            # Listed in another order than robot mode's, with a joint it does not read.
            state = (stamp, ["wheel", "hinge", "slider"], [9.0, q[1], q[0]], [9.0, v[1], v[0]])
        last_state = state
        log.append((t, "state", state))
        reward = 1.0 - q[0] ** 2
        if rng.random() < 0.03:
            reward = float("inf")
        log.append((t + int(rng.integers(1, 4_000_000)), "reward", reward))
        if rng.random() < 0.04:
            log.append((t + 4_000_000, "done", True))
        elif rng.random() < 0.05:
            log.append((t + 4_000_000, "done", False))
        # The controller's tick: usually on this state, sometimes late enough that the next
        # state is in, sometimes twice.
        u = rng.random()
        if u < 0.12:
            continue
        command = [float(np.clip(-4.0 * q[0] - v[0], -5.0, 5.0))]  # beyond the bounds at times
        if u < 0.14:
            command = [0.0, 1.0]
        elif u < 0.16:
            command = [float("nan")]
        tick = t + int(rng.integers(5_000_000, 15_000_000))
        log.append((tick, "command", command))
        if rng.random() < 0.05:
            log.append((tick + 1_000_000, "command", command))
    # The recorder's files need not be in log-time order.
    order = rng.permutation(len(log))
    return [log[i] for i in order]


def f32(values):
    return [float(np.float32(v)) for v in values]


def by_rule(log, settings=SETTINGS):
    """The transitions and drops docs/recording.md's pairing rule makes of the log: (log time, kind,
    payload), a state's payload (stamp ns, names, positions, velocities), a command's its values."""
    joints, low, high = settings["joints"], settings["low"], settings["high"]
    drops = dict(lost=0, late=0, duplicate=0, stale=0, wrong_size=0, not_finite=0, malformed=0)
    transitions = []
    pending = []
    previous = None  # (observation, action) the next step starts from
    held = None  # the newest step, kept once the episode is seen to go on
    reward, done = 0.0, False
    answered_stamp = answered_at = None
    episode, step = 0, 0

    def end_episode():
        nonlocal episode, step
        episode, step = episode + 1, 0

    def cut():
        nonlocal previous, held
        previous = None
        if held is not None:
            transitions.append({**held, "truncated": True})
            held = None
            end_episode()

    # Ordered by log time; equal times keep file order.
    for time, kind, payload in sorted(log, key=lambda m: m[0]):
        if kind == "state":
            pending.append(payload)
        elif kind == "reward":
            if math.isfinite(np.float32(payload)):
                reward += payload
            else:
                drops["not_finite"] += 1
        elif kind == "done":
            done = done or payload
        else:
            if not pending:
                continue  # an idle tick
            drops["stale"] += len(pending) - 1
            stamp, names, q, v = pending[-1]
            pending = []
            if any(names.count(j) != 1 for j in joints):
                drops["wrong_size"] += 1
                continue
            index = [names.index(j) for j in joints]
            obs = f32([q[i] for i in index] + [v[i] for i in index])
            if not all(math.isfinite(x) for x in obs):
                drops["not_finite"] += 1
                continue
            if stamp == answered_stamp:
                drops["duplicate"] += 1
                continue
            if answered_at is not None and time - answered_at >= settings["watchdog_ns"]:
                cut()
            answered_at = time
            ends = False
            if previous is not None:
                truncated = not done and step + 1 >= settings["max_steps"]
                new = dict(episode=episode, step=step, observation=previous[0], action=previous[1], reward=reward,
                           next_observation=obs, terminated=done, truncated=truncated)
                step += 1
                if held is not None:
                    transitions.append(held)
                held = new
                ends = done or truncated
                if ends:
                    end_episode()
                    transitions.append(held)
                    held = None
            previous = None
            reward, done = 0.0, False
            answered_stamp = stamp
            if ends:
                continue
            if len(payload) != len(low):
                drops["wrong_size"] += 1
                continue
            action = [2.0 * (c - lo) / (hi - lo) - 1.0 for c, lo, hi in zip(payload, low, high)]
            if not all(math.isfinite(a) for a in action):
                drops["not_finite"] += 1
                continue
            previous = (obs, f32([min(max(a, -1.0), 1.0) for a in action]))
    cut()
    return transitions, drops


def write_bag(path, log):
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    Time, Header = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    layout = types["std_msgs/msg/MultiArrayLayout"]([], 0)

    def message(kind, payload):
        if kind == "state":
            stamp, names, q, v = payload
            return types["sensor_msgs/msg/JointState"](Header(Time(stamp // 10**9, stamp % 10**9), ""), names,
                                                        np.array(q), np.array(v), np.array([], dtype=np.float64))
        if kind == "reward":
            return types["std_msgs/msg/Float64"](payload)
        if kind == "done":
            return types["std_msgs/msg/Bool"](payload)
        return types["std_msgs/msg/Float64MultiArray"](layout, np.array(payload))

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {kind: writer.add_connection(topic, msgtype, typestore=store) for kind, (topic, msgtype) in TOPICS.items()}
        for time, kind, payload in log:
            m = message(kind, payload)
            writer.write(connections[kind], time, store.serialize_cdr(m, m.__msgtype__))


def rebuild(*args):
    out = subprocess.run([dac_binary(), "bag", "rebuild", *args], capture_output=True, text=True, timeout=300)
    return out.returncode, out.stdout, out.stderr


def assert_rebuilds_into(bag, robot_args, expected, drops):
    """`dac bag rebuild --robot` of `bag` with `robot_args` gives `expected` and `drops`."""
    code, stdout, stderr = rebuild(str(bag), "--robot", "--json", "--transitions", *robot_args)
    assert code == 0, stderr
    out = json.loads(stdout)
    vectors = ("observation", "action", "next_observation")
    got = [{k: f32(t[k]) if k in vectors else t[k] for k in expected[0]} for t in out["transition_list"]]
    assert got == expected
    assert out["drops"] == drops


def test_a_robot_stacks_rosbags_bag_rebuilds_into_the_transitions_of_the_written_rule(tmp_path):
    log = stack_log(np.random.default_rng(5))
    bag = tmp_path / "stack"
    write_bag(bag, log)
    expected, drops = by_rule(log)
    assert_rebuilds_into(bag, ROBOT_ARGS, expected, drops)
    # The log exercises every part of the rule.
    assert all(drops[k] > 0 for k in ("duplicate", "stale", "wrong_size", "not_finite")), drops
    assert any(t["terminated"] for t in expected) and sum(t["truncated"] for t in expected) >= 3
    assert any(abs(t["action"][0]) == 1.0 for t in expected)
    assert len(expected) > 250


def test_a_bag_without_the_robots_topics_is_a_clear_error(tmp_path):
    bag = tmp_path / "stack"
    write_bag(bag, [(10**9, "state", (1, JOINTS, [0.0, 0.0], [0.0, 0.0])), (2 * 10**9, "reward", 1.0)])
    code, _, stderr = rebuild(str(bag), "--robot", *ROBOT_ARGS)
    assert code != 0 and TOPICS["command"][0] in stderr, stderr
    code, _, stderr = rebuild(str(bag), "--robot", "--ros-args", "-p", "interface:=joint_state", "-p", "joint_names:=[slider, hinge]",
                              "-p", "action_low:=[-3.0]", "-p", "action_high:=[3.0]")
    assert code != 0 and "joint_states" in stderr, stderr
    # Robot mode's settings are needed: without an interface there is no telling what to read.
    code, _, stderr = rebuild(str(bag), "--robot")
    assert code != 0 and "interface:=joint_state" in stderr, stderr


def read_log(bag):
    """The log of a bag as `by_rule` takes it, decoded by rosbags."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    log = []
    with Reader(bag) as reader:
        for connection, time, raw in reader.messages():
            m = store.deserialize_cdr(raw, connection.msgtype)
            kind = {"sensor_msgs/msg/JointState": "state", "std_msgs/msg/Float64": "reward", "std_msgs/msg/Bool": "done"}.get(
                connection.msgtype, "command")
            payload = {
                "state": lambda: (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, list(m.name), list(m.position), list(m.velocity)),
                "reward": lambda: m.data,
                "done": lambda: m.data,
                "command": lambda: list(m.data),
            }[kind]()
            log.append((time, kind, payload))
    return log


def test_an_rclpy_controllers_log_of_the_robot_sim_rebuilds_by_the_rule(tmp_path):
    require_rclpy()
    bag, domain = tmp_path / "pd", 67
    ns = NetNamespace()
    try:
        with open(tmp_path / "sim.log", "w") as log:
            sim = ns.popen([dac_binary(), "sim", "--task", "InvertedPendulum-v5", "--seed", "3", "--ros-args", "-p", "interface:=joint_state"],
                           env=node_env(domain), stdout=log, stderr=log)
        try:
            pd = ns.popen([sys.executable, str(ROOT / "results" / "inverted_pendulum" / "pd_balancer.py"), "--out", str(bag), "--steps", "1500",
                           "--seed", "1"], env=rclpy_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            output, _ = pd.communicate(timeout=240)
            assert pd.returncode == 0, output + (tmp_path / "sim.log").read_text()
        finally:
            stop(sim)
    finally:
        ns.close()
    settings = dict(joints=JOINTS, low=LOW, high=HIGH, watchdog_ns=WATCHDOG_NS, max_steps=1000)
    expected, drops = by_rule(read_log(bag), settings)
    assert_rebuilds_into(bag, ["--ros-args", "-p", "interface:=joint_state", "-p", "joint_names:=[slider, hinge]", "-p", "action_low:=[-3.0]",
                               "-p", "action_high:=[3.0]", "-r", "robot_command:=forward_effort_controller/commands"], expected, drops)
    # Stepped: every state answered once, each step's reward and done flag before its state.
    assert drops == dict(lost=0, late=0, duplicate=0, stale=0, wrong_size=0, not_finite=0, malformed=0), drops
    # Each state answered ends a step but the first and those that start an episode anew.
    ended = sum(t["terminated"] or t["truncated"] for t in expected[:-1])
    assert len(expected) == 1500 - 1 - ended, (len(expected), ended)
    assert expected[-1]["truncated"], "the end of the log cuts the last episode"
