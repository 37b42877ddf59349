"""The step protocol with rclpy (ROS 2 Jazzy's wheels, rmw_fastrtps_cpp) on the other side, every
dac_msgs message both ways, each test in a private network namespace (rclpy_helpers.py) and a ROS
domain of its own (61, 62).

- rclpy plays the SIM against `dac learner` (no task: its shapes come from rclpy's EnvInfo),
  stepping Gymnasium's InvertedPendulum-v5 with 8-step episodes: EnvInfo, Observation and
  Reward go from rclpy to our learner, Action and the live Transitions from our learner to
  rclpy. Every step is answered once and in order with a finite action in [-1, 1]; the
  learner's live Transitions are the steps rclpy made, bit for bit; on SIGTERM it exits cleanly
  with its checkpoint and leaves rclpy's node list at once.
- rclpy plays the LEARNER against `dac sim`: EnvInfo, Observation, Reward and /clock go from our
  sim to rclpy, Action from rclpy to our sim, and the episode rclpy saw is `dac env rollout` of
  the same seed and actions, bit for bit.
"""

import json
import math
import struct
import subprocess

import pytest

from conftest import dac_binary, node_env, stop
from rclpy_helpers import NetNamespace, finish_peer, require_rclpy, run_peer, start_peer

require_rclpy()

TASK = "InvertedPendulum-v5"
SMALL_LEARNER = ["-p", "warmup_steps:=100", "-p", "learning_starts:=100", "-p", "batch_size:=32", "-p", "hidden:=[32,32]"]
# A learner that leaves the graph cleanly is gone well before this (a dead one stays until its
# lease runs out, tens of seconds).
LEAVE_S = 5
# rclpy's actions as the learner, in [-1, 1], and in InvertedPendulum's native [-3, 3]: values
# whose mapping low + (a + 1) / 2 * (high - low) is exact in float32 in any order.
ACTIONS = [0.0, 0.125, -0.25, 0.0625]
NATIVE = {0.0: 0.0, 0.125: 0.375, -0.25: -0.75, 0.0625: 0.1875}


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """rclpy as the sim against `dac learner` for 300 steps, then SIGTERM: (the peer's log, the
    learner's exit status and JSON summary, its run folder)."""
    domain, steps = 61, 300
    tmp = tmp_path_factory.mktemp("rclpy_sim")
    ns = NetNamespace()
    try:
        with open(tmp / "learner.log", "w") as log:
            learner = ns.popen([dac_binary(), "learner", "--out", str(tmp / "run"), "--json", "--ros-args", *SMALL_LEARNER,
                                "-p", "checkpoint_interval:=0", "-p", "publish_transitions:=true"],
                               env=node_env(domain), stdout=subprocess.PIPE, stderr=log, text=True)
        try:
            peer = start_peer(ns, domain, "sim", dict(task=TASK, seed=3, max_episode_steps=8, steps=steps, learner_pid=learner.pid),
                              tmp / "peer.log")
            result = finish_peer(peer, tmp / "peer.log", timeout=120)
            code = learner.wait(timeout=30)
            out = learner.stdout.read()
            summary = json.loads(out) if code == 0 else dict(failed=code, stdout=out)
            (tmp / "summary.json").write_text(json.dumps(summary))
        finally:
            stop(learner)
    finally:
        ns.close()
    return result, code, summary, tmp / "run"


def test_rclpy_sim_every_step_answered_once_in_order(sim_run):
    log, code, summary, _ = sim_run
    transitions = log["transitions"]
    assert len(transitions) == 300
    # The first answer to each observation, in the order they came, and the answers again (the
    # learner's copies of its answer to an observation rclpy had to publish again).
    first, copies = {}, []
    for a in log["actions"]:
        key = tuple(a["key"])
        if key in first:
            copies.append(a)
        else:
            first[key] = a
    assert list(first) == [(0, *t["key"]) for t in transitions], "every step answered, in order"
    republished = {(0, *k) for k in log["republished"]}
    assert all(tuple(a["key"]) in republished and a["data"] == first[tuple(a["key"])]["data"] for a in copies), (copies, republished)
    assert sorted(map(tuple, log["unexpected"])) == sorted(tuple(a["key"]) for a in copies)
    # The learner answered each observation once (and the one left pending when it stopped,
    # which rclpy no longer took), counted every re-published one it took as a duplicate, and
    # dropped nothing else.
    assert summary["actions"] in (300, 301), summary
    drops = dict(summary["drops"])
    assert drops.pop("duplicate") <= len(log["republished"]) and all(n == 0 for n in drops.values()), summary["drops"]


def test_rclpy_sim_actions_are_finite_and_within_bounds(sim_run):
    log = sim_run[0]
    for a in log["actions"]:
        assert len(a["data"]) == 1 and all(math.isfinite(v) and -1 <= v <= 1 for v in a["data"]), a
    # Stamped with the learner's wall clock, in order.
    stamps = [a["stamp_ns"] for a in log["actions"]]
    assert stamps == sorted(stamps) and stamps[0] > 1.6e18, stamps[:5]
    # Learning changed the policy's actions after warm-up (the first 100 are uniform noise).
    assert len({tuple(a["data"]) for a in log["actions"]}) > 200


def test_rclpy_sim_the_learner_stored_and_published_exactly_the_steps(sim_run):
    log, code, summary, _ = sim_run
    stored = summary["transitions"]
    assert 299 <= stored <= 300, summary
    assert summary["episodes"] == sum(t["terminated"] or t["truncated"] for t in log["transitions"][:stored]), summary
    live = log["live"]
    assert len(live) == stored, (len(live), stored)
    for ours, theirs in zip(live, log["transitions"]):
        assert ours["key"] == theirs["key"] and ours["env_id"] == 0
        for field in ("obs", "action", "next_obs", "reward", "terminated", "truncated"):
            assert ours[field] == theirs[field], (field, ours["key"], ours[field], theirs[field])
    ends = [t for t in log["transitions"] if t["terminated"] or t["truncated"]]
    assert any(t["terminated"] for t in ends) and any(t["truncated"] and not t["terminated"] for t in ends), "both kinds of end covered"


def test_rclpy_sim_sigterm_checkpoint_and_leaving_the_graph(sim_run):
    log, code, summary, run = sim_run
    assert code == 0
    assert log["exited_s"] is not None and log["exited_s"] < LEAVE_S, f"exited {log['exited_s']} s after SIGTERM"
    assert log["left_graph_s"] is not None and log["left_graph_s"] < LEAVE_S, f"left rclpy's node list {log['left_graph_s']} s after SIGTERM"
    checkpoint = run / "checkpoint"
    assert (checkpoint / "replay.safetensors").is_file(), sorted(p.name for p in checkpoint.iterdir()) if checkpoint.exists() else "no checkpoint"


def test_rclpy_sim_a_volatile_env_info_publisher_is_named_at_warn(sim_run):
    # The peer's second EnvInfo publisher is volatile: DDS refuses to match it with the learner's
    # transient-local subscription, and the learner says which topic, peer and policy.
    log_text = (sim_run[3].parent / "learner.log").read_text()
    refused = [line for line in log_text.splitlines() if "a publisher on /dac/env_info" in line]
    assert len(refused) == 1 and "WARN" in refused[0] and "incompatible Durability QoS (ours TransientLocal, theirs Volatile)" in refused[0], log_text[-3000:]


def test_rclpy_sim_the_checkpoint_replay_buffer_is_the_peer_log(sim_run):
    safetensors = pytest.importorskip("safetensors.numpy")  # requirements-torch.txt, which test.sh installs
    import numpy as np

    log, _, summary, run = sim_run
    stored = safetensors.load_file(str(run / "checkpoint" / "replay.safetensors"))
    count = summary["transitions"]
    transitions = log["transitions"][:count]
    for ours, theirs, dtype in (("obs", "observation", np.float32), ("action", "action", np.float32),
                                ("next_obs", "next_observation", np.float32), ("reward", "reward", np.float64)):
        expected = np.array([t[ours] for t in transitions], dtype=dtype)
        assert stored[theirs].tobytes() == expected.tobytes(), theirs
    assert list(zip(stored["episode"].tolist(), stored["step"].tolist())) == [tuple(t["key"]) for t in transitions]


@pytest.fixture(scope="module")
def learner_run(tmp_path_factory):
    """rclpy as the learner against `dac sim --seed 5 --episodes 3`, answering step t with ACTIONS[t % 4]:
    (the peer's log, the sim's JSON summary)."""
    domain = 62
    tmp = tmp_path_factory.mktemp("rclpy_learner")
    ns = NetNamespace()
    try:
        with open(tmp / "sim.log", "w") as log:
            sim = ns.popen([dac_binary(), "sim", "--task", TASK, "--seed", "5", "--episodes", "3", "--json"],
                           env=node_env(domain), stdout=subprocess.PIPE, stderr=log, text=True)
        try:
            result = run_peer(ns, domain, "learner", dict(episodes=3, actions=[[a] for a in ACTIONS]), tmp / "peer.log", timeout=120)
            assert sim.wait(timeout=30) == 0
            summary = json.loads(sim.stdout.read())
        finally:
            stop(sim)
    finally:
        ns.close()
    return result, summary, tmp


def test_rclpy_learner_a_best_effort_action_publisher_is_named_at_warn(learner_run):
    log_text = (learner_run[2] / "sim.log").read_text()
    refused = [line for line in log_text.splitlines() if "a publisher on /dac/action" in line]
    assert len(refused) == 1 and "WARN" in refused[0] and "incompatible Reliability QoS" in refused[0], log_text[-3000:]


def test_rclpy_learner_decodes_env_info(learner_run):
    log, _, _ = learner_run
    assert log["env_info"], "no EnvInfo (transient-local) reached rclpy"
    info = log["env_info"][-1]
    assert info == dict(info, task=TASK, env_id=0, observation_size=4, action_size=1, action_low=[-3.0], action_high=[3.0],
                        control_period=0.04, max_episode_steps=1000), info


def test_rclpy_learner_steps_our_sim_as_dac_env_rollout_does(learner_run, tmp_path):
    log, summary, _ = learner_run
    assert summary["episodes"] == 3 and summary["timeouts"] == 0, summary
    first = [o for o in log["observations"] if o["key"][1] == 0]
    assert [o["key"][2] for o in first] == list(range(len(first))), "every step of episode 0, once, in order"
    assert first[0]["applied_action"] == [] and all(o["applied_action"] == [ACTIONS[(o["key"][2] - 1) % 4]] for o in first[1:])
    assert first[-1]["terminated"] or first[-1]["truncated"]
    assert sorted({o["key"][1] for o in log["observations"]}) == [0, 1, 2]
    csv = tmp_path / "actions.csv"
    csv.write_text("".join(f"{NATIVE[a]}\n" for a in (ACTIONS[t % 4] for t in range(len(first) - 1))))
    rollout = subprocess.run([dac_binary(), "env", "rollout", "--task", TASK, "--actions", str(csv), "--seed", "5"],
                             check=True, capture_output=True, text=True).stdout.splitlines()
    expected = [json.loads(line) for line in rollout]
    assert len(expected) == len(first)
    reward_of = {tuple(r["key"]): r["reward"] for r in log["rewards"]}
    for ours, theirs in zip(first, expected):
        assert ours["data"] == [f32(v) for v in theirs["obs"]], ours["key"]
        if ours["key"][2] > 0:
            assert reward_of[tuple(ours["key"])] == theirs["reward"], ours["key"]
            assert (ours["terminated"], ours["truncated"]) == (theirs["terminated"], theirs["truncated"])


def test_rclpy_learner_clock_is_the_sim_time_of_the_steps(learner_run):
    log, _, _ = learner_run
    period_ns = 40_000_000
    clocks = log["clocks"]
    assert clocks and clocks == sorted(clocks), clocks[:10]
    assert all(c % period_ns == 0 for c in clocks), clocks[:10]
    # Observations are stamped with the sim time they reached: step t of an episode at a multiple
    # of the control period, growing across episodes.
    stamps = [o["stamp_ns"] for o in log["observations"]]
    assert stamps == sorted(stamps) and all(s % period_ns == 0 for s in stamps), stamps[:10]
    assert set(stamps) - {0} <= set(clocks) | {stamps[-1]}, sorted(set(stamps) - set(clocks))[:10]
