"""A Cyclone DDS peer (the cyclonedds Python binding, dac_msgs types generated from msg/) that
plays the SIM against `dac learner`, stepping a Gymnasium task in lockstep by the step protocol
(docs/nodes.md, "The step protocol"), and a launcher for the learner it steps against.

The peer publishes EnvInfo (reliable, transient-local, keep-last 1), Observation and Reward
(reliable, volatile), and /clock (best effort, keep-last 1, as rclcpp's and our nodes' time
sources subscribe) with a sim time that starts at 0 and advances one control period per step.
Every observation and reward is stamped with the sim time it reached. It keeps its own log of
every transition, as the learner must store it: observations and actions float32, rewards
float64, the flags.

As `dac sim` does in lockstep, it publishes an observation again when its action has not come
within a timeout (the learner answers with the action it sent for it). That happens at the very
start now and then: the peer has matched the learner's action writer, but that writer has not
matched the peer's action reader yet, so the first Action goes to no one (volatile).

It also watches the builtin topics, so that a test can tell when another participant on the
same domain id (a test running at the same time) used the step protocol's topics.
"""

import json
import signal
import subprocess
import time

import gymnasium as gym
import numpy as np
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
from cyclonedds.core import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import dac_msgs_idl
from conftest import dac_binary, node_env

# The step protocol's topics (the learner in the default namespace).
TOPICS = {"rt/dac/env_info", "rt/dac/observation", "rt/dac/reward", "rt/dac/action", "rt/clock"}
# A learner small enough to train in a short test: it learns from the 100th transition on.
SMALL_LEARNER = ["-p", "warmup_steps:=100", "-p", "learning_starts:=100", "-p", "batch_size:=32", "-p", "hidden:=[32,32]"]


def start_learner(domain, checkpoint, *, steps=None, params=(), stderr=None):
    """`dac learner --json` on `domain` with no task (so that its shapes come from EnvInfo),
    the SMALL_LEARNER parameters and `params`; stdout is a pipe (the JSON summary)."""
    command = [dac_binary(), "learner", "--out", str(checkpoint.parent), "--json"]
    if steps is not None:
        command += ["--steps", str(steps)]
    command += ["--ros-args", *SMALL_LEARNER, *params]
    return subprocess.Popen(command, env=node_env(domain), stdout=subprocess.PIPE, stderr=stderr, text=True)


class PeerSim:
    """The sim side of the step protocol over `participant`, stepping a Gymnasium `task`."""

    def __init__(self, participant, task, seed, max_episode_steps=None, env_id=0, action_timeout=1.0):
        self.types = types = dac_msgs_idl.types()
        self.env = gym.make(task, max_episode_steps=max_episode_steps) if max_episode_steps else gym.make(task)
        self.task, self.seed, self.env_id = task, seed, env_id
        self.low = self.env.action_space.low.astype(np.float32)
        self.high = self.env.action_space.high.astype(np.float32)
        self.observation_size = self.env.observation_space.shape[0]
        self.action_size = self.env.action_space.shape[0]
        self.control_period = float(self.env.unwrapped.dt)
        self.period_ns = round(self.control_period * 1e9)

        reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(100))
        latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
        clock = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1))
        deep = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(1000))

        def topic(name, type_name):
            return Topic(participant, name, types[type_name])

        self.env_info_writer = DataWriter(participant, topic("rt/dac/env_info", "EnvInfo"), qos=latched)
        self.observation_writer = DataWriter(participant, topic("rt/dac/observation", "Observation"), qos=reliable)
        self.reward_writer = DataWriter(participant, topic("rt/dac/reward", "Reward"), qos=reliable)
        self.clock_writer = DataWriter(participant, topic("rt/clock", "Clock"), qos=clock)
        self.action_reader = DataReader(participant, topic("rt/dac/action", "Action"), qos=deep)
        self.endpoints = [BuiltinDataReader(participant, BuiltinTopicDcpsPublication), BuiltinDataReader(participant, BuiltinTopicDcpsSubscription)]
        self.participants_seen = set()
        self.own_key, self.domain = participant.guid.bytes, participant.domain_id

        self.sim_time_ns = 0
        # Every /clock time published, in order (ns).
        self.clock_published = []
        # Every transition stepped: dicts of key (episode, step of the observation), obs,
        # action, reward, next_obs, terminated, truncated.
        self.transitions = []
        # Every Action taken: (message, time.time() when taken, the latest /clock published then).
        self.actions = []
        # Actions that answered no pending observation (or had the wrong size).
        self.unexpected = []
        self.episode = 0
        self.pending = None  # the Observation awaiting its Action
        self.pending_data = None  # its data, float32
        # As `dac sim` does in lockstep: an observation unanswered for action_timeout seconds
        # is published again (the learner answers it with the action it sent for it); the
        # (episode, step) of each re-publication.
        self.action_timeout, self.pending_since, self.republished = action_timeout, 0.0, []

    # --- messages ---------------------------------------------------------------------------
    def _header(self):
        t = self.types
        return t["Header"](stamp=t["Time"](sec=self.sim_time_ns // 10**9, nanosec=self.sim_time_ns % 10**9), frame_id="")

    def _publish_clock(self):
        t = self.types
        self.clock_writer.write(t["Clock"](clock=t["Time"](sec=self.sim_time_ns // 10**9, nanosec=self.sim_time_ns % 10**9)))
        self.clock_published.append(self.sim_time_ns)

    def publish_env_info(self):
        spec_limit = self.env.spec.max_episode_steps or 0
        self.env_info_writer.write(self.types["EnvInfo"](
            header=self._header(), task=self.task, env_id=self.env_id,
            observation_size=self.observation_size, action_size=self.action_size,
            action_low=[float(v) for v in self.low], action_high=[float(v) for v in self.high],
            control_period=self.control_period, max_episode_steps=spec_limit))

    def matched(self):
        """Whether the learner's observation, reward and /clock readers and its action writer
        are matched."""
        return all(status.current_count > 0 for status in (
            self.observation_writer.get_publication_matched_status(), self.reward_writer.get_publication_matched_status(),
            self.clock_writer.get_publication_matched_status(), self.action_reader.get_subscription_matched_status()))

    def _note_participants(self):
        """Notes the participants of every endpoint on the step protocol's topics."""
        for reader in self.endpoints:
            for e in reader.take(N=100):
                if getattr(e, "topic_name", None) in TOPICS:
                    self.participants_seen.add(e.participant_key.bytes)

    def _note_the_learner(self):
        """Once matched: the participant of the learner's action writer."""
        (handle,) = self.action_reader.get_matched_publications()
        self.learner_key = self.action_reader.get_matched_publication_data(handle).participant_key.bytes

    def assert_alone_with_the_learner(self):
        """No participant but the peer's and the learner's ever had an endpoint on the step
        protocol's topics: no other test on the same domain id took part."""
        self._note_participants()
        others = self.participants_seen - {self.own_key, self.learner_key}
        assert not others, f"{len(others)} other participants used the topics on domain {self.domain}: another test on the same domain id?"

    def learner_participant(self):
        """The participant key (the ROS gid) of the learner."""
        return self.learner_key

    # --- the step protocol --------------------------------------------------------------------
    def start(self):
        """/clock at 0, then the seeded reset: Observation(0, 0)."""
        self._publish_clock()
        self._reset(self.seed)

    def _reset(self, seed):
        obs, _ = self.env.reset(seed=seed)
        data = np.asarray(obs, dtype=np.float32)
        msg = self.types["Observation"](header=self._header(), env_id=self.env_id, episode=self.episode, step=0, data=data.tolist())
        self._publish_pending(msg, data)

    def _step(self, action):
        a = np.asarray(action.data, dtype=np.float32)
        native = self.low + (np.clip(a, -1, 1) + np.float32(1)) * np.float32(0.5) * (self.high - self.low)
        obs, reward, terminated, truncated, _ = self.env.step(native)
        self.sim_time_ns += self.period_ns
        self._publish_clock()
        data = np.asarray(obs, dtype=np.float32)
        t = self.types
        previous = self.pending
        msg = t["Observation"](header=self._header(), env_id=self.env_id, episode=previous.episode, step=previous.step + 1,
                               data=data.tolist(), applied_action=a.tolist(), terminated=bool(terminated), truncated=bool(truncated))
        self.observation_writer.write(msg)
        self.reward_writer.write(t["Reward"](header=self._header(), env_id=self.env_id, episode=msg.episode, step=msg.step, reward=float(reward)))
        self.transitions.append(dict(key=(previous.episode, previous.step), obs=self.pending_data, action=a, reward=np.float64(reward),
                                     next_obs=data, terminated=bool(terminated), truncated=bool(truncated)))
        if terminated or truncated:
            self.episode += 1
            self._reset(None)
        else:
            self.pending, self.pending_data, self.pending_since = msg, data, time.monotonic()

    def _publish_pending(self, msg, data):
        self.observation_writer.write(msg)
        self.pending, self.pending_data, self.pending_since = msg, data, time.monotonic()

    def pump(self):
        """Takes the actions that came and steps with each that answers the pending observation
        (re-publishing that one if it waited too long); whether any came."""
        got = False
        for action in self.action_reader.take(N=100):
            if not isinstance(action, self.types["Action"]):
                continue  # a writer leaving
            got = True
            self.actions.append((action, time.time(), self.clock_published[-1]))
            p = self.pending
            if (action.env_id, action.episode, action.step) == (p.env_id, p.episode, p.step) and len(action.data) == self.action_size:
                self._step(action)
            else:
                self.unexpected.append(action)
        if not got and time.monotonic() > self.pending_since + self.action_timeout:
            self.republished.append((self.pending.episode, self.pending.step))
            self._publish_pending(self.pending, self.pending_data)
        return got

    def assert_answered_once_each(self, summary):
        """Every action the peer took answered its pending observation, but for the learner's
        answers to re-published observations (copies of the actions it sent for them). The
        learner counted each re-published observation it took as a duplicate (all but those of
        the observation left pending when it stopped) and dropped nothing else."""
        unexpected = {id(a) for a in self.unexpected}
        sent = {(a.episode, a.step): list(a.data) for a, _, _ in self.actions if id(a) not in unexpected}
        assert all(sent.get((a.episode, a.step)) == list(a.data) for a in self.unexpected), self.unexpected
        assert len(self.unexpected) <= len(self.republished)
        assert summary["actions"] == len(self.actions) - len(self.unexpected), (summary["actions"], len(self.actions), len(self.unexpected))
        left_pending = (self.pending.episode, self.pending.step)
        taken = sum(key != left_pending for key in self.republished)
        drops = dict(summary["drops"])
        assert drops.pop("duplicate") == taken and all(n == 0 for n in drops.values()), (summary["drops"], self.republished)

    def begin(self, learner, deadline_s=60):
        """Publishes EnvInfo, waits for the learner's endpoints, and publishes the first
        observation."""
        self.publish_env_info()
        deadline = time.time() + deadline_s
        while not self.matched():
            assert learner.poll() is None, f"the learner exited ({learner.returncode}) before it matched the peer"
            assert time.time() < deadline, "the learner's endpoints did not match the peer's"
            time.sleep(0.01)
        self._note_the_learner()
        self.start()

    def serve(self, learner, deadline_s=60):
        """Steps against `learner` from the start until it exits; its JSON summary."""
        deadline = time.time() + deadline_s
        self.begin(learner, deadline_s)
        while learner.poll() is None:
            if time.time() > deadline:
                raise AssertionError(f"the learner did not stop within {deadline_s} s: {self.stuck(learner)}")
            if not self.pump():
                self._note_participants()
                time.sleep(0.0002)
        self.pump()
        self.assert_alone_with_the_learner()
        return summary_of(learner)

    def stuck(self, learner):
        """What the peer and the learner (stopped with SIGTERM for its summary) were at."""
        self._note_participants()
        others = len(self.participants_seen - {self.own_key, getattr(self, "learner_key", None)})
        p = self.pending
        state = (f"{len(self.transitions)} steps, waiting for Action({p.episode}, {p.step})" if p else "not started") + f", {others} other participants on the topics"
        try:
            learner.send_signal(signal.SIGTERM)
            out, _ = learner.communicate(timeout=10)
            return f"{state}; the learner's summary after SIGTERM: {out.strip() or '(none)'}"
        except subprocess.TimeoutExpired:
            return f"{state}; the learner did not stop on SIGTERM either"


def summary_of(learner):
    """The JSON summary of a learner that has exited, after checking that it exited cleanly."""
    assert learner.returncode == 0, f"the learner failed ({learner.returncode})"
    return json.loads(learner.stdout.read())


def assert_replay_is_the_log(replay_path, transitions, count, env_id=0):
    """The learner's replay buffer file holds exactly the first `count` transitions of the
    peer's log, in order, bit for bit."""
    from safetensors.numpy import load_file  # from requirements-torch.txt, which test.sh installs

    stored = load_file(str(replay_path))
    log = transitions[:count]
    assert len(log) == count, f"the peer stepped {len(transitions)} transitions, fewer than {count}"
    assert stored["observation"].shape[0] == count, {k: v.shape for k, v in stored.items()}

    def column(name, dtype):
        return np.array([t[name] for t in log], dtype=dtype)

    # Bit for bit: compare the bytes (0.0 and -0.0 differ, NaN equals itself).
    for ours, theirs, dtype in [("obs", "observation", np.float32), ("action", "action", np.float32),
                                ("next_obs", "next_observation", np.float32), ("reward", "reward", np.float64)]:
        expected = column(ours, dtype)
        got = stored[theirs]
        assert got.dtype == dtype and got.shape == expected.shape, (theirs, got.dtype, got.shape, expected.shape)
        if got.tobytes() != expected.tobytes():
            row = next(i for i in range(count) if got[i].tobytes() != expected[i].tobytes())
            raise AssertionError(f"{theirs} differs first at transition {row} {log[row]['key']}: stored {got[row]!r}, the peer's {expected[row]!r}")
    for flag in ("terminated", "truncated"):
        assert stored[flag].tolist() == [int(t[flag]) for t in log], flag
    assert stored["env_id"].tolist() == [env_id] * count
    assert list(zip(stored["episode"].tolist(), stored["step"].tolist())) == [t["key"] for t in log]
