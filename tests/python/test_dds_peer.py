"""`dac sim` against an independent DDS peer: the cyclonedds Python binding, with the dac_msgs
types generated from msg/ (dac_msgs_idl.py), plays the learner over loopback.

The peer answers every observation with the action 0 and records what the sim published; the
sim's first episode must be exactly `dac env rollout` of the same task, seed and actions (the
observations as float32, rewards and flags), every reward must match its observation's key, and
the sim must end each episode and start the next by itself.
"""

import json
import os
import subprocess
import time

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import dac_msgs_idl
from conftest import LOOPBACK, dac_binary, wait_for

TASK, SEED, EPISODES = "InvertedPendulum-v5", 5, 3


def take_rewards(reader, types, into):
    for r in reader.take(N=100):
        if isinstance(r, types["Reward"]):
            into[(r.episode, r.step)] = r.reward


def test_an_independent_peer_steps_our_sim_as_the_learner(tmp_path):
    domain = 150 + os.getpid() % 40
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), CYCLONEDDS_URI=LOOPBACK)
    os.environ["CYCLONEDDS_URI"] = LOOPBACK
    types = dac_msgs_idl.types()
    participant = DomainParticipant(domain)
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000))
    observations = DataReader(participant, Topic(participant, "rt/dac/observation", types["Observation"]), qos=qos)
    rewards = DataReader(participant, Topic(participant, "rt/dac/reward", types["Reward"]), qos=qos)
    actions = DataWriter(participant, Topic(participant, "rt/dac/action", types["Action"]), qos=qos)

    sim = subprocess.Popen([dac_binary(), "sim", "--task", TASK, "--seed", str(SEED), "--episodes", str(EPISODES), "--json"],
                           env=env, stdout=subprocess.PIPE, text=True)
    seen, reward_of = [], {}
    deadline = time.time() + 60
    try:
        while sim.poll() is None:
            assert time.time() < deadline, "the sim did not finish"
            # Invalid samples (no data: a writer leaving) come too; keep the messages.
            for obs in observations.take(N=100):
                if not isinstance(obs, types["Observation"]):
                    continue
                seen.append(obs)
                if not seen[1:]:
                    # A volatile reader gets only what is written once it has matched the writer,
                    # and the sim's first reward answers the first action: act only once the
                    # reward reader has matched (it may lag the observation reader).
                    wait_for("the reward reader to match the sim's writer",
                             lambda: rewards.get_subscription_matched_status().current_count, {"sim": sim})
                if not (obs.terminated or obs.truncated):
                    actions.write(types["Action"](env_id=obs.env_id, episode=obs.episode, step=obs.step, data=[0.0]))
            take_rewards(rewards, types, reward_of)
            time.sleep(0.001)
        take_rewards(rewards, types, reward_of)
    finally:
        if sim.poll() is None:
            sim.kill()
    summary = json.loads(sim.stdout.read())
    assert summary["episodes"] == EPISODES and summary["timeouts"] == 0, summary

    episodes = sorted({o.episode for o in seen})
    assert episodes == list(range(EPISODES))
    first = [o for o in seen if o.episode == 0]
    assert [o.step for o in first] == list(range(len(first))), "every step, in order, once"
    assert first[0].applied_action == [] and all(o.applied_action == [0.0] for o in first[1:])

    csv = tmp_path / "zeros.csv"
    csv.write_text("0.0\n" * (len(first) - 1))
    rollout = subprocess.run([dac_binary(), "env", "rollout", "--task", TASK, "--actions", str(csv), "--seed", str(SEED)],
                             check=True, capture_output=True, text=True).stdout.splitlines()
    expected = [json.loads(line) for line in rollout]
    assert len(expected) == len(first)
    missing = [o.step for o in first[1:] if (0, o.step) not in reward_of]
    assert not missing, f"no reward came for steps {missing} of episode 0 ({len(reward_of)} rewards in all)"
    for ours, theirs in zip(first, expected):
        assert list(ours.data) == list(np.float32(theirs["obs"])), f"step {ours.step}"
        if ours.step > 0:
            assert reward_of[(0, ours.step)] == theirs["reward"]
            assert (ours.terminated, ours.truncated) == (theirs["terminated"], theirs["truncated"])
    assert first[-1].terminated or first[-1].truncated
