"""`dac learner`'s robot-stack mode (src/ros/learner/robot.rs) against an independent DDS peer playing a
robot: the cyclonedds Python binding with ROS's standard message types (ros_std_idl.py) over
loopback, simulating InvertedPendulum-v5 with gymnasium (its joints are "slider" and "hinge";
the observation is [qpos, qvel]).

The robot speaks as a ros2_control-style stack would: sensor_msgs/JointState on joint_states
(its joints in a different order in every message, names permuted together with positions,
velocities and efforts, plus a joint the learner was not told about), the step's reward on
robot_reward as std_msgs/Float64 (two messages, from two sources, that the learner must sum:
the task's reward and an effort cost), std_msgs/Bool true on robot_done when the task
terminates, and it applies the learner's std_msgs/Float64MultiArray on robot_command in native
units.

So that a real-time learner can be compared with the robot transition by transition, the robot
is a slow one that waits for a command between steps, and answers each command at once, early in
the learner's control tick (see `Robot.step`): every state then lands in a tick of its own,
together with the rewards (and done flag) of the step that led to it. It takes a while to reset
after an episode ends, so that the terminal state and the next episode's first state land in
different ticks too.

Rewards and done flags count towards the next state the learner takes, however the ticks fall
between them (the last test sends them three ticks ahead of their state).

- Learning: after N stored transitions the learner exits, and the replay buffer it saved
  (CHECKPOINT/replay.safetensors) must be the robot's own log of the run, bit for bit and in
  order: observations in joint_names order as float32, the command it applied mapped to [-1, 1]
  (within float32 rounding, 1e-6: where the limits left the policy's action as it was, robot.rs
  stores that action itself, of which the command is the float32 image), the summed reward, the next observation, terminated, truncated, episode and
  step. Training must have run, nothing may be dropped, every state must have been its own
  tick, no command may come for a terminal (or truncated) state, and every command within the
  bounds. Once with the brief's max_episode_steps of 1000, once with 8 so that the learner cuts
  episodes as truncated too (the robot's gymnasium time limit is the same).
- The watchdog: with safe_command:=zero and a 0.2 s timeout the robot answers some states and
  then goes silent: after the timeout the learner must command 0.0 every tick until stopped, and
  count the trip; with max_action_change:=0.5 no two successive commands may differ by more than
  0.5 (the first ramps from 0.0, the safe command sent while the robot resets ramps towards 0.0),
  and what is stored must still be what was commanded.

An episode the learner cuts (its watchdog trips, or it stops mid-episode) ends with its last
transition stored as truncated: the robot's log is compared with that flag set.
"""

import json
import os
import signal
import subprocess
import time

import gymnasium as gym
import numpy as np
import pytest
from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from safetensors.numpy import load_file

import dac_msgs_idl
import ros_std_idl as std
from conftest import LOOPBACK, dac_binary

TASK, SEED = "InvertedPendulum-v5", 11
JOINTS = ["slider", "hinge"]
# A joint the robot reports that the learner was not configured with: it must be ignored.
OTHER_JOINT = "camera_tilt"
LOW, HIGH = -3.0, 3.0
CONTROL_RATE = 100.0
LEARNER_PARAMS = [
    "interface:=joint_state", "joint_names:=[slider, hinge]", f"action_low:=[{LOW}]", f"action_high:=[{HIGH}]",
    f"control_rate:={CONTROL_RATE}", "hidden:=[32,32]", "batch_size:=32", "learning_starts:=50",
    # One training thread: the learner leaves a core to the robot (and to its own ticks).
    "train_threads:=1",
    # The slider is driven by a motor (an effort); this robot resets itself after an episode,
    # so the learner sends nothing from the tick that ends one (the watchdog test overrides it).
    "command_interface:=effort", "safe_command:=none",
]
# The effort cost of a command c, published as a second reward: -EFFORT_COST * c^2.
EFFORT_COST = 0.01
# How long the robot takes to reset after an episode ends (a homing move, an operator). The
# learner takes the terminal state at its next tick and sends no command for it; the first
# state of the next episode must come in a later tick, or the learner would see only the newest.
RESET_S = 0.1
# A domain per test. The Rust tests take 100-199 by process id, test_dds_peer.py 150-189,
# ros_malformed.rs 200-229, test_ros_graph.py 230-232 (Cyclone refuses ids past 232), the rclpy
# tests 60-69; "disabled" 70-71.
DOMAINS = {"learning-1000": 190 + os.getpid() % 2, "learning-8": 192 + os.getpid() % 2, "watchdog": 194 + os.getpid() % 2,
           "lead": 196 + os.getpid() % 2, "bad-input": 198 + os.getpid() % 2, "disabled": 70 + os.getpid() % 2}
DEADLINE_S = 30


def to_normalised(command):
    """The action in [-1, 1] a native command stands for, as robot.rs's to_normalised computes it
    (in float64, then rounded to float32)."""
    return [np.float32(2.0 * (c - LOW) / (HIGH - LOW) - 1.0) for c in command]


class Learner:
    """`dac learner` in robot-stack mode as a child process; its log goes to a file."""

    def __init__(self, domain, checkpoint, params, steps=None):
        args = [dac_binary(), "learner", "--out", str(checkpoint.parent), "--json"]
        if steps is not None:
            args += ["--steps", str(steps)]
        args += ["--ros-args"] + [a for p in LEARNER_PARAMS + params for a in ("-p", p)]
        self.log_path = checkpoint.parent / "learner.log"
        self.log = open(self.log_path, "w")
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), CYCLONEDDS_URI=LOOPBACK)
        self.proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=self.log, text=True)

    def alive(self, what):
        if self.proc.poll() is not None:
            pytest.fail(f"dac learner exited ({self.proc.returncode}) before {what}:\n{self.tail()}")

    def tail(self):
        self.log.flush()
        return self.log_path.read_text()[-3000:]

    def summary(self, stop=False):
        """Its JSON summary once it has exited (after SIGTERM when `stop`)."""
        if stop:
            self.proc.send_signal(signal.SIGTERM)
        try:
            out, _ = self.proc.communicate(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"dac learner did not exit within {DEADLINE_S} s:\n{self.tail()}")
        assert self.proc.returncode == 0, f"dac learner failed ({self.proc.returncode}):\n{self.tail()}"
        return json.loads(out)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


class Robot:
    """The robot's DDS side, and its gymnasium simulation stepped by the learner's commands.

    `log` holds the robot's own view of every step, as the learner should store it; `commands`
    every command received, with its arrival time."""

    def __init__(self, domain, max_episode_steps, reward_lead_s=0.0, safe_command=None):
        self.reward_lead_s = reward_lead_s
        os.environ["CYCLONEDDS_URI"] = LOOPBACK
        self.participant = p = DomainParticipant(domain)
        qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
        deep = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(1000))
        self.joint_states = DataWriter(p, Topic(p, "rt/dac/joint_states", std.JointState), qos=qos)
        self.rewards = DataWriter(p, Topic(p, "rt/dac/robot_reward", std.Float64), qos=qos)
        self.dones = DataWriter(p, Topic(p, "rt/dac/robot_done", std.Bool), qos=qos)
        self.command_reader = DataReader(p, Topic(p, "rt/dac/robot_command", std.Float64MultiArray), qos=deep)
        self.stats_type = dac_msgs_idl.types()["LearnerStats"]
        self.stats_reader = DataReader(p, Topic(p, "rt/dac/stats", self.stats_type), qos=deep)
        self.waitset = WaitSet(p)
        self.waitset.attach(ReadCondition(self.command_reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        self.env = gym.make(TASK, max_episode_steps=max_episode_steps, disable_env_checker=True)
        self.env.reset(seed=SEED)
        self.rng = np.random.default_rng(SEED)
        self.log, self.commands, self.stats = [], [], []
        # With a safe command, what came while the robot reset after each episode.
        self.safe_command, self.reset_commands = safe_command, []
        self.states_published = 0
        self.episode, self.step_in_episode = 0, 0
        self.state = None
        # The index in `commands` of the answer to the first state.
        self.first_answer = None

    def close(self):
        self.env.close()

    # The wire.

    def take_commands(self):
        got = [(time.time(), list(c.data)) for c in self.command_reader.take(N=1000) if isinstance(c, std.Float64MultiArray)]
        self.commands += got
        self.stats += [s for s in self.stats_reader.take(N=100) if isinstance(s, self.stats_type)]
        return [c for _, c in got]

    def wait_for(self, what, learner, poll, timeout=DEADLINE_S):
        deadline = time.time() + timeout
        while True:
            learner.alive(what)
            got = poll()
            if got:
                return got
            if time.time() > deadline:
                pytest.fail(f"no {what} within {timeout} s:\n{learner.tail()}")
            time.sleep(0.01)

    def next_command(self, learner, what, timeout=5.0):
        """The one command the learner sends for the state just published. With a safe
        command, safe commands from the ticks before the state was taken may come first: the
        answer is the last command before the learner falls quiet for three ticks (it sends
        nothing on the ticks of an episode in progress that bring no new state)."""
        deadline = time.time() + timeout
        while True:
            commands = self.take_commands()
            if commands and self.safe_command is not None:
                quiet_until = time.time() + 3 / CONTROL_RATE
                while time.time() < quiet_until:
                    more = self.take_commands()
                    if more:
                        commands += more
                        quiet_until = time.time() + 3 / CONTROL_RATE
                    time.sleep(0.002)
                self.reset_commands.append(commands[:-1])
                return commands[-1]
            if commands:
                assert len(commands) == 1, f"{len(commands)} commands for {what}: {commands}"
                return commands[0]
            learner.alive(f"a command for {what}")
            if time.time() > deadline:
                pytest.fail(f"no command for {what} within {timeout} s:\n{learner.tail()}")
            self.waitset.wait(duration(milliseconds=20))

    def state_message(self):
        """The joints as JointState, in a new order each time with an unknown joint among them;
        the observation the learner should make of it ([qpos, qvel] in JOINTS order, float32)."""
        data = self.env.unwrapped.data
        qpos, qvel = [float(v) for v in data.qpos], [float(v) for v in data.qvel]
        names = JOINTS + [OTHER_JOINT]
        position, velocity = qpos + [float(self.rng.normal())], qvel + [float(self.rng.normal())]
        effort = [float(v) for v in self.rng.normal(size=len(names))]
        order = self.rng.permutation(len(names))
        now = time.time_ns()
        message = std.JointState(
            header=std.Header(stamp=std.Time(sec=now // 10**9, nanosec=now % 10**9), frame_id="base"),
            name=[names[i] for i in order], position=[position[i] for i in order],
            velocity=[velocity[i] for i in order], effort=[effort[i] for i in order])
        return message, np.array(qpos + qvel, dtype=np.float32)

    def publish_state(self, message=None):
        if message is None:
            message, self.state = self.state_message()
        self.joint_states.write(message)
        self.states_published += 1

    def connect(self, learner, proof_of_commands):
        """Waits until the learner and the robot hear each other: the endpoints matched on both
        sides, so that no state, reward or command is lost to discovery (samples on a volatile
        topic written before the other side knows the writer are not replayed). Harmless
        samples first go out on robot_reward (0.0, before any state: never part of a transition)
        and robot_done (false), and wait for the learner's acknowledgement; `proof_of_commands`
        then waits for something the learner sends (its stats, or its watchdog's commands)."""
        endpoints = [self.joint_states, self.rewards, self.dones]
        self.wait_for("match with the learner's endpoints", learner, lambda: all(w.get_publication_matched_status().current_count for w in endpoints)
                      and all(r.get_subscription_matched_status().current_count for r in (self.command_reader, self.stats_reader)))
        self.rewards.write(std.Float64(data=0.0))
        self.dones.write(std.Bool(data=False))
        for writer in (self.rewards, self.dones):
            self.wait_for("acknowledgement of the first reward and done flag", learner, lambda: writer.wait_for_acks(duration(milliseconds=100)))
        self.wait_for("message from the learner", learner, proof_of_commands)

    def step(self, command, learner):
        """Applies a command (native units) and publishes what came of it: the rewards and, on
        termination, done; then the state. Whether the episode ended (terminated, or cut by the
        time limit, which the learner keeps too).

        The step goes out at once, right after the command came in (early in the learner's 10 ms
        control tick): rewards and done first, then the state, back to back. The learner pairs a
        state with the rewards (and done flags) it has received since the state before, so they
        must arrive before the state: one participant's messages go out over one socket and
        arrive in the order written, so back to back is enough."""
        assert len(command) == 1 and LOW <= command[0] <= HIGH, command
        _, task_reward, terminated, truncated, _ = self.env.step(np.array(command, dtype=np.float64))
        rewards = [float(task_reward), -EFFORT_COST * command[0] ** 2]
        obs = self.state
        state, next_obs = self.state_message()
        reward_messages = [std.Float64(data=r) for r in rewards]
        for message in reward_messages:
            self.rewards.write(message)
        if terminated:
            self.dones.write(std.Bool(data=True))
        if self.reward_lead_s:
            time.sleep(self.reward_lead_s)
        self.publish_state(state)
        self.state = next_obs
        # The learner sums the rewards of a tick from 0.0, in arrival order.
        reward = 0.0
        for r in rewards:
            reward += r
        # Termination takes precedence: a terminal step at the time limit is not truncated.
        truncated = truncated and not terminated
        self.log.append(dict(observation=obs, action=to_normalised(command), reward=reward, next_observation=next_obs,
                             terminated=terminated, truncated=truncated, episode=self.episode, step=self.step_in_episode))
        self.step_in_episode += 1
        return terminated or truncated

    def reset(self, learner):
        time.sleep(RESET_S)
        if self.safe_command is None:
            assert self.take_commands() == [], "a command came for a terminal or truncated state"
        else:
            # The safe command, every tick since the episode ended.
            self.reset_commands.append(self.take_commands())
        self.env.reset()
        self.episode, self.step_in_episode = self.episode + 1, 0
        self.publish_state()

    def run(self, learner, until, first_command):
        """Steps the robot from the state answered by `first_command` until `until(log)`."""
        command = first_command
        while True:
            ended = self.step(command, learner)
            if until(self.log):
                return
            if ended:
                self.reset(learner)
            command = self.next_command(learner, f"the state after step {len(self.log)}")

    def first_command(self, learner):
        """Publishes the first state and waits for its command; publishes the state once
        more if no command came after a while (the state can only have been lost to discovery:
        connect() saw the learner's stats reach the robot)."""
        for attempt in range(3):
            self.take_commands()
            self.states_published = 0
            self.publish_state()
            deadline = time.time() + 2.0
            while time.time() < deadline:
                learner.alive("a command for the first state")
                commands = self.take_commands()
                if commands:
                    assert len(commands) == 1, f"{len(commands)} commands for the first state: {commands}"
                    self.first_answer = len(self.commands) - 1
                    return commands[0]
                self.waitset.wait(duration(milliseconds=20))
        pytest.fail(f"no command for the first state:\n{learner.tail()}")


def bits(values, dtype):
    """Values as raw bits, so that equality is bit for bit (-0.0 differs from 0.0, NaN equals itself)."""
    a = np.ascontiguousarray(np.asarray(values, dtype=dtype))
    return a.view({4: np.uint32, 8: np.uint64}[a.dtype.itemsize])


def cut_at_the_end(log):
    """The robot's log as a learner that cut the last episode stores it: its last transition
    marked truncated, unless it ended the episode anyway."""
    if log and not (log[-1]["terminated"] or log[-1]["truncated"]):
        log = log[:-1] + [dict(log[-1], truncated=True)]
    return log


def assert_replay_is_the_robots_log(checkpoint, log):
    stored = load_file(str(checkpoint / "replay.safetensors"))
    n = len(log)
    expected = {
        "observation": (np.float32, [t["observation"] for t in log]),
        "action": (np.float32, [t["action"] for t in log]),
        "reward": (np.float64, [t["reward"] for t in log]),
        "next_observation": (np.float32, [t["next_observation"] for t in log]),
        "terminated": (np.uint8, [t["terminated"] for t in log]),
        "truncated": (np.uint8, [t["truncated"] for t in log]),
        "episode": (np.int64, [t["episode"] for t in log]),
        "step": (np.uint32, [t["step"] for t in log]),
        "env_id": (np.uint32, [0] * n),
    }
    for name, (dtype, values) in expected.items():
        ours = np.asarray(values, dtype=dtype)
        theirs = stored[name]
        assert theirs.dtype == dtype and theirs.shape == ours.shape, f"{name}: {theirs.dtype} {theirs.shape}, expected {np.dtype(dtype)} {ours.shape}"
        if name == "action":
            same = np.abs(theirs.astype(np.float64) - ours.astype(np.float64)) <= 1e-6
        elif dtype in (np.float32, np.float64):
            same = bits(theirs, dtype) == bits(ours, dtype)
        else:
            same = theirs == ours
        rows = same.reshape(n, -1).all(axis=1)
        if not rows.all():
            i = int(np.argmin(rows))
            pytest.fail(f"transition {i} of {n}: stored {name} {theirs[i]!r}, the robot's {ours[i]!r} "
                        f"(robot's transition: {log[i]}; stored flags {stored['terminated'][i]}, {stored['truncated'][i]})")


def assert_nothing_dropped(summary):
    assert all(v == 0 for v in summary["drops"].values()), summary["drops"]


@pytest.mark.parametrize("max_episode_steps", [1000, 8], ids=["learning-1000", "learning-8"])
def test_the_learner_stores_what_the_robot_did_and_trains(tmp_path, max_episode_steps):
    steps = 300
    # The watchdog runs from the node's start, before any observation could come, and the
    # robot's connect() takes a second or so (it waits for the learner's first stats message):
    # a timeout above that, so that a trip means a gap in the run.
    params = [f"max_episode_steps:={max_episode_steps}", "watchdog_timeout:=5.0"]
    robot = Robot(DOMAINS[f"learning-{max_episode_steps}"], max_episode_steps)
    learner = Learner(DOMAINS[f"learning-{max_episode_steps}"], tmp_path / "checkpoint", params, steps=steps)
    started = time.time()
    try:
        robot.connect(learner, lambda: robot.take_commands() or robot.stats)
        assert robot.commands == [], "commands before any state (the watchdog holds: there is none to hold)"
        robot.run(learner, lambda log: len(log) == steps, robot.first_command(learner))
        summary = learner.summary()
        robot.take_commands()
    finally:
        learner.kill()
        robot.close()
    duration_s = time.time() - started

    assert summary["transitions"] == steps, summary
    # The learner stopped in the middle of an episode: it cut it.
    assert_replay_is_the_robots_log(tmp_path / "checkpoint", cut_at_the_end(robot.log))
    assert summary["updates"] > 0, summary
    assert_nothing_dropped(summary)
    ends = [t for t in robot.log if t["terminated"] or t["truncated"]]
    assert summary["episodes"] == sum(t["terminated"] or t["truncated"] for t in cut_at_the_end(robot.log)), summary
    if max_episode_steps == 8:
        assert any(t["truncated"] for t in robot.log) and any(t["terminated"] for t in robot.log), "both kinds of episode end"
    assert summary["robot"]["watchdog_trips"] == 0, summary
    # Every state was taken in a tick of its own (none hidden behind a newer one), and each was
    # answered unless it ended its episode.
    assert summary["robot"]["ticks"] - summary["robot"]["idle_ticks"] == robot.states_published, (summary, robot.states_published)
    assert summary["actions"] == len(robot.commands) == robot.states_published - len(ends), (summary, len(robot.commands), robot.states_published)
    assert all(LOW <= c[0] <= HIGH for _, c in robot.commands)
    assert robot.stats and all(s.env_steps <= steps for s in robot.stats) and robot.stats[-1].env_steps > 0
    print(f"{steps} transitions, {summary['episodes']} episodes, {summary['updates']} updates, {summary['robot']} in {duration_s:.1f} s")


def test_the_watchdog_zeroes_the_command_when_the_robot_goes_silent(tmp_path):
    steps, timeout, max_change, silence_s = 40, 0.2, 0.5, 1.0
    params = ["max_episode_steps:=1000", "safe_command:=zero", f"watchdog_timeout:={timeout}", f"max_action_change:={max_change}"]
    robot = Robot(DOMAINS["watchdog"], 1000, safe_command=[0.0])
    learner = Learner(DOMAINS["watchdog"], tmp_path / "checkpoint", params)
    try:
        # The watchdog is armed by the first state: before it, nothing is commanded.
        robot.connect(learner, lambda: robot.take_commands() or robot.stats)
        robot.run(learner, lambda log: len(log) == steps, robot.first_command(learner))
        silent_at = time.time()
        # The robot goes silent: the learner still answers the last state, then (after the
        # timeout) commands zeros, every tick.
        while time.time() < silent_at + silence_s:
            learner.alive("the end of the silence")
            robot.take_commands()
            time.sleep(0.01)
        summary = learner.summary(stop=True)
        robot.take_commands()
    finally:
        learner.kill()
        robot.close()

    assert all(LOW <= c[0] <= HIGH for _, c in robot.commands)
    assert robot.first_answer == 0, "no command before the first state"
    # Every command within max_action_change of the one before, the first of 0.0 (where an
    # effort command starts), the exit command aside (sent at once).
    stream = [0.0] + [c[0] for _, c in robot.commands]
    changes = np.abs(np.diff(stream[:-1]))
    assert changes.max() <= max_change + 1e-12, changes.max()
    assert robot.commands[-1][1] == [0.0], "the exit command is the safe command"
    # While the robot reset, the safe command: towards 0.0.
    for ramp in robot.reset_commands:
        assert all(abs(b[0]) <= abs(a[0]) for a, b in zip(ramp, ramp[1:])), ramp
    last_ended = robot.log[-1]["terminated"] or robot.log[-1]["truncated"]
    after = [(t, c) for t, c in robot.commands if t >= silent_at]
    # After the last state, its answer (unless it ended the episode); then, once the timeout
    # passed, every tick until the learner stopped: towards 0.0 no faster than
    # max_action_change a tick, then 0.0.
    if not last_ended:
        after.pop(0)
        assert all(t >= silent_at + timeout - 0.01 for t, _ in after), "a command in the middle of an episode without a new state"
    watchdog = [(t, c) for t, c in after if t >= silent_at + timeout - 0.01]
    assert watchdog and all(abs(b[1][0]) <= abs(a[1][0]) for a, b in zip(watchdog, watchdog[1:])), watchdog
    assert watchdog[-1][1] == [0.0], watchdog[-5:]
    assert len(watchdog) >= 0.5 * (silence_s - timeout) * CONTROL_RATE, len(watchdog)
    assert watchdog[-1][0] > silent_at + silence_s - 0.1, "the watchdog's commands stopped before the learner did"

    assert summary["transitions"] == steps, summary
    # The silence cut the episode in progress: its last transition is truncated.
    assert_replay_is_the_robots_log(tmp_path / "checkpoint", cut_at_the_end(robot.log))
    assert_nothing_dropped(summary)
    assert summary["robot"]["watchdog_trips"] == 1, summary
    ended = sum(t["terminated"] or t["truncated"] for t in robot.log)
    assert summary["episodes"] == ended + (not last_ended), summary


def test_rewards_and_done_a_few_ticks_ahead_of_their_state_still_count(tmp_path):
    """A robot whose reward and done come three ticks before the state they lead to (a reward
    node running ahead of the joint_state_broadcaster, say). Each belongs to the transition into
    that state: the stored rewards and flags must still be the robot's, up to its first
    termination."""
    robot = Robot(DOMAINS["lead"], 1000, reward_lead_s=3 / CONTROL_RATE)
    learner = Learner(DOMAINS["lead"], tmp_path / "checkpoint", ["watchdog_timeout:=5.0"])
    try:
        robot.connect(learner, lambda: robot.take_commands() or robot.stats)
        robot.run(learner, lambda log: log[-1]["terminated"] or len(log) == 300, robot.first_command(learner))
        time.sleep(RESET_S)
        after_the_end = robot.take_commands()
        summary = learner.summary(stop=True)
    finally:
        learner.kill()
        robot.close()
    assert robot.log[-1]["terminated"], "the robot's first episode did not end"
    assert_replay_is_the_robots_log(tmp_path / "checkpoint", robot.log)
    assert after_the_end == [], "a command came for the terminal state"
    assert summary["transitions"] == len(robot.log) and summary["episodes"] == 1, summary


def test_bad_input_is_counted_and_never_reaches_the_robot(tmp_path):
    """What a broken driver or reward node can send, one message at a time, each followed by a
    wait until LearnerStats shows it counted under its reason (so that no two share a tick):
    NaN, infinite and beyond-float32 positions and velocities, the wrong joint count, a missing
    and a twice-named joint, positions only; rewards of 1e300, -1e300, NaN and inf; fifty done
    flags at once; stamps of 0 and far in the future; a burst of ten states in one tick; a state
    published twice, stamp and all (counted a duplicate, answered once). Every
    command stays finite, in bounds and within max_action_change of the one before, the node
    answers every good state, and exits cleanly."""
    max_change = 0.5
    params = ["max_episode_steps:=1000", "safe_command:=zero", "watchdog_timeout:=5.0", f"max_action_change:={max_change}"]
    robot = Robot(DOMAINS["bad-input"], 1000, safe_command=[0.0])
    learner = Learner(DOMAINS["bad-input"], tmp_path / "checkpoint", params)
    counted = {}

    def drops():
        latest = robot.stats[-1] if robot.stats else None
        return {k: getattr(latest, f"dropped_{k}", 0) for k in ("not_finite", "wrong_size", "stale", "duplicate")}

    def expect(reason, n=1):
        want = counted[reason] = counted.get(reason, 0) + n
        robot.wait_for(f"{want} dropped as {reason}", learner, lambda: robot.take_commands() is not None and drops()[reason] >= want, timeout=10)

    def answered(message, what):
        robot.publish_state(message)
        return robot.next_command(learner, what)

    def state(**change):
        message, _ = robot.state_message()
        for name, values in change.items():
            setattr(message, name, values)
        return message

    def spoiled(field, value):
        message = state()
        values = list(getattr(message, field))
        values[message.name.index("hinge")] = value
        setattr(message, field, values)
        return message

    try:
        robot.connect(learner, lambda: robot.take_commands() or robot.stats)
        robot.first_command(learner)
        for field, value in [("position", float("nan")), ("velocity", float("inf")), ("position", 1e300), ("velocity", -4e38)]:
            robot.publish_state(spoiled(field, value))
            expect("not_finite")
            answered(None, f"the good state after a {field} of {value}")
        message = state()
        for wrong in [dict(name=message.name[:1], position=message.position[:1], velocity=message.velocity[:1], effort=message.effort[:1]),
                      dict(name=["slider", "elbow", "camera_tilt"]),
                      dict(name=["slider", "slider", "hinge"]),
                      dict(velocity=[])]:
            robot.publish_state(state(**wrong))
            expect("wrong_size")
            answered(None, f"the good state after {wrong}")
        for reward in [1e300, -1e300, float("nan"), float("inf")]:
            robot.rewards.write(std.Float64(data=reward))
            expect("not_finite")
        answered(None, "the state after the bad rewards")
        for _ in range(50):
            robot.dones.write(std.Bool(data=True))
        robot.publish_state()
        time.sleep(5 / CONTROL_RATE)
        safe = robot.take_commands()
        assert safe and all(abs(b[0]) <= abs(a[0]) for a, b in zip(safe, safe[1:])), f"after done: {safe}"
        for stamp in [std.Time(sec=0, nanosec=0), std.Time(sec=2**31 - 1, nanosec=999_999_999)]:
            message = state()
            message.header.stamp = stamp
            answered(message, f"a state stamped {stamp}")
        stale_before = drops()["stale"]
        burst = [state() for _ in range(10)]
        for message in burst:
            robot.joint_states.write(message)
        time.sleep(5 / CONTROL_RATE)
        burst_answers = robot.take_commands()
        robot.wait_for("the burst counted", learner, lambda: robot.take_commands() is not None and drops()["stale"] + len(burst_answers) - stale_before >= 10, timeout=10)
        assert 1 <= len(burst_answers) <= 3 and drops()["stale"] - stale_before + len(burst_answers) == 10, (burst_answers, drops())
        answered(None, "a state after the burst")
        # The same state again, stamp and all (a stepped robot's re-publication): not a new
        # one, so no command answers it; the next fresh state is answered as ever.
        repeated = state()
        answered(repeated, "a state about to be repeated")
        before = len(robot.commands)
        robot.joint_states.write(repeated)
        expect("duplicate")
        time.sleep(3 / CONTROL_RATE)
        robot.take_commands()
        assert robot.commands[before:] == [], f"a repeated state was answered: {robot.commands[before:]}"
        answered(None, "a state after the repeat")
        summary = learner.summary(stop=True)
        robot.take_commands()
    finally:
        learner.kill()
        robot.close()

    commands = [c[0] for _, c in robot.commands]
    assert all(np.isfinite(c) and LOW <= c <= HIGH for c in commands), commands
    # From 0.0 (an effort's start), within the rate limit, but for the exit command.
    changes = np.abs(np.diff([0.0] + commands[:-1]))
    assert changes.max() <= max_change + 1e-12, changes.max()
    assert commands[-1] == 0.0, "the exit command is the safe command"
    assert summary["drops"]["not_finite"] == counted["not_finite"] == 8, summary["drops"]
    assert summary["drops"]["wrong_size"] == counted["wrong_size"] == 4, summary["drops"]
    assert summary["drops"]["duplicate"] == 1, summary["drops"]
    # The fifty done flags ended one episode.
    assert summary["episodes"] == 2, summary


def learner_subscriptions(participant, learner, topics):
    """The learner's DDS readers on `topics` (DDS names), as discovery announces them."""
    from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsSubscription

    builtin = BuiltinDataReader(participant, BuiltinTopicDcpsSubscription)
    found = {}

    def all_seen():
        for e in builtin.take(N=100):
            if getattr(e, "topic_name", None) in topics:
                found[e.topic_name] = e
        learner.alive("the learner's readers")
        return len(found) == len(topics)

    deadline = time.time() + DEADLINE_S
    while not all_seen():
        assert time.time() < deadline, f"the learner's readers on {topics}: only {sorted(found)}"
        time.sleep(0.02)
    return found


@pytest.mark.parametrize("override", [False, True], ids=["default-qos", "qos-override"])
def test_commands_disabled_send_the_safe_command_and_sensors_are_best_effort(tmp_path, override):
    """With enable_commands false the learner keeps observing but only ever sends the safe
    command, and stores nothing. Its sensor subscriptions are best effort, its reward and done
    subscriptions reliable, unless a qos_overrides parameter says otherwise."""
    params = ["safe_command:=[0.25]", "enable_commands:=false", "watchdog_timeout:=5.0"]
    if override:
        params.append("qos_overrides./dac/joint_states.subscription.reliability:=reliable")
    robot = Robot(DOMAINS["disabled"], 1000, safe_command=[0.25])
    learner = Learner(DOMAINS["disabled"], tmp_path / "checkpoint", params)
    try:
        readers = learner_subscriptions(robot.participant, learner, {"rt/dac/joint_states", "rt/dac/robot_reward", "rt/dac/robot_done"})
        robot.connect(learner, lambda: robot.take_commands() or robot.stats)
        for _ in range(20):
            robot.publish_state()
            time.sleep(2 / CONTROL_RATE)
            robot.take_commands()
        summary = learner.summary(stop=True)
        robot.take_commands()
    finally:
        learner.kill()
        robot.close()
    reliable = {topic: isinstance(e.qos[Policy.Reliability], Policy.Reliability.Reliable) for topic, e in readers.items()}
    assert reliable == {"rt/dac/joint_states": override, "rt/dac/robot_reward": True, "rt/dac/robot_done": True}, reliable
    commands = [c for _, c in robot.commands]
    # Ramping from 0.0 (an effort's start) to 0.25 needs no rate limit here: all 0.25.
    assert commands and all(c == [0.25] for c in commands), commands
    assert summary["transitions"] == 0 and summary["actions"] == 0, summary
    assert summary["robot"]["safe_commands"] >= 20, summary
