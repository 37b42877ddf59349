"""`dac learner` against an independent DDS peer playing the SIM: the cyclonedds Python binding
(dac_msgs types generated from msg/) steps a Gymnasium task in lockstep by the step protocol
(peer_sim.py), over loopback. The learner is given no task: it must take its shapes from the
peer's EnvInfo.

- What the learner stores is what the peer stepped: its checkpoint's replay buffer holds the
  peer's transitions in order, bit for bit, and its summary counts them and the episodes, with
  no drops (but a duplicate per observation the peer had to publish again).
- Its Action stamps are the wall clock, or, under use_sim_time, the peer's /clock.
- SIGTERM: it stops cleanly (checkpoint, summary) and leaves the ROS graph at once.
"""

import os
import signal
import time

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsParticipant
from cyclonedds.core import InstanceState, Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros_graph_idl as idl
from conftest import loopback_participant, stop, wait_for
from peer_sim import PeerSim, assert_replay_is_the_log, start_learner, summary_of

# Hopper: an 11-value observation, 3 actions, a reward that varies; with a 20-step limit the
# (mostly random) actions give episodes that end both ways, terminated and truncated.
TASK, SEED, LIMIT = "Hopper-v5", 3, 20
STEPS = 400
# One domain per test, in 190-199 (test_dds_peer.py has 150-189, test_ros_graph.py 230-232, the
# Rust tests 100-229). A test on the same id at the same time is told apart from a failure by
# PeerSim.assert_alone_with_the_learner.
DOMAINS = [190 + (os.getpid() + k) % 10 for k in range(3)]
DEADLINE_S = 60


def stamp_ns(header):
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def run_learner_against_the_peer(tmp_path, domain, params=()):
    participant = loopback_participant(domain)
    peer = PeerSim(participant, TASK, SEED, max_episode_steps=LIMIT)
    checkpoint = tmp_path / "checkpoint"
    with open(tmp_path / "learner.log", "w") as log:
        learner = start_learner(domain, checkpoint, steps=STEPS, params=params, stderr=log)
        try:
            summary = peer.serve(learner, DEADLINE_S)
        finally:
            stop(learner)
    return peer, summary, checkpoint


def assert_learner_stored_the_peer_transitions(peer, summary, checkpoint):
    assert summary["transitions"] == STEPS, summary
    # Lockstep: one update per transition from the learning_starts-th (100) on, all done.
    assert summary["updates"] == STEPS - 100 + 1, summary
    peer.assert_answered_once_each(summary)
    # The learner answers the observation pending when it stops: the peer may step once more.
    assert STEPS <= len(peer.transitions) <= STEPS + 1
    assert_replay_is_the_log(checkpoint / "replay.safetensors", peer.transitions, STEPS)

    stored = peer.transitions[:STEPS]
    ends = [i for i, t in enumerate(stored) if t["terminated"] or t["truncated"]]
    assert summary["episodes"] == len(ends)
    assert any(stored[i]["terminated"] for i in ends) and any(stored[i]["truncated"] for i in ends), "both kinds of end covered"
    last_episode = [t["reward"] for t in stored[ends[-2] + 1:ends[-1] + 1]]
    assert summary["last_episode_return"] == sum(last_episode)


def test_the_learner_stores_exactly_what_an_independent_sim_stepped(tmp_path):
    started = time.time()
    peer, summary, checkpoint = run_learner_against_the_peer(tmp_path, DOMAINS[0])
    assert_learner_stored_the_peer_transitions(peer, summary, checkpoint)
    # Without use_sim_time the stamps are the wall clock, although /clock runs.
    for action, received, _ in peer.actions:
        assert started - 1 <= stamp_ns(action.header) / 1e9 <= received + 0.1, (action.header, received)


def test_under_use_sim_time_the_actions_are_stamped_with_the_peer_clock(tmp_path):
    peer, summary, checkpoint = run_learner_against_the_peer(tmp_path, DOMAINS[1], ["-p", "use_sim_time:=true"])
    assert_learner_stored_the_peer_transitions(peer, summary, checkpoint)
    published = set(peer.clock_published)
    assert max(published) == (len(peer.transitions)) * peer.period_ns
    stamps = []
    for action, _, latest_clock in peer.actions:
        stamp = stamp_ns(action.header)
        assert stamp in published, f"Action({action.episode}, {action.step}) stamped {stamp} ns: not a time the peer published"
        assert stamp <= latest_clock, f"Action({action.episode}, {action.step}) stamped {stamp} ns, ahead of /clock ({latest_clock} ns)"
        stamps.append(stamp)
    assert stamps == sorted(stamps)
    # The peer publishes /clock, then the observation, and waits for its answer; the learner
    # reads /clock when it stamps the answer: it has that time by then.
    lagging = [(a.episode, a.step, stamp_ns(a.header), clock) for a, _, clock in peer.actions if stamp_ns(a.header) != clock]
    assert not lagging, f"{len(lagging)} of {len(peer.actions)} actions stamped with an older /clock: {lagging[:5]}"


class Graph:
    """The ROS graph as a Cyclone participant sees it: ros_discovery_info (each participant's
    latest node list, by gid) and the builtin DCPSParticipant topic (which participants are
    alive), with when each participant was seen disposed and when a node left its list."""

    def __init__(self, participant):
        qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(100))
        self.discovery = DataReader(participant, Topic(participant, "ros_discovery_info", idl.ParticipantEntitiesInfo), qos=qos)
        self.participants = BuiltinDataReader(participant, BuiltinTopicDcpsParticipant)
        self.nodes = {}  # gid -> node names in its latest ParticipantEntitiesInfo
        self.alive = set()  # participant keys
        self.disposed_at = {}  # participant key -> time.monotonic() when seen not alive
        self.node_left_at = {}  # (gid, node name) -> time.monotonic() when a list without it came

    def poll(self):
        for info in self.discovery.take(N=100):
            if isinstance(info, idl.ParticipantEntitiesInfo):
                gid = bytes(info.gid.data)
                names = {n.node_name for n in info.node_entities_info_seq}
                for gone in self.nodes.get(gid, set()) - names:
                    self.node_left_at.setdefault((gid, gone), time.monotonic())
                self.nodes[gid] = names
        for p in self.participants.take(N=100):
            key = p.key.bytes
            if p.sample_info.instance_state == InstanceState.Alive:
                self.alive.add(key)
            else:
                self.alive.discard(key)
                self.disposed_at.setdefault(key, time.monotonic())

    def nodes_of(self, gid):
        """The nodes of participant `gid` as `ros2 node list` shows them: its latest list while
        it is alive."""
        return self.nodes.get(gid, set()) if gid in self.alive else set()


def leave_the_graph_on_sigterm(tmp_path, domain, steps_before=150):
    """Runs the learner against the peer for `steps_before` steps, sends it SIGTERM, and watches
    the graph until it has left and exited. Seconds from SIGTERM to: its participant disposed,
    a node list from it without dac_learner, dac_learner gone from the graph (either), its exit
    (None for what did not happen within DEADLINE_S); the peer, the learner's summary and its
    checkpoint."""
    participant = loopback_participant(domain)
    graph = Graph(participant)
    peer = PeerSim(participant, TASK, SEED, max_episode_steps=LIMIT)
    checkpoint = tmp_path / "checkpoint"
    with open(tmp_path / "learner.log", "w") as log:
        learner = start_learner(domain, checkpoint, params=["-p", "checkpoint_interval:=0"], stderr=log)
        try:
            peer.begin(learner, DEADLINE_S)
            gid = peer.learner_participant()

            def listed_and_learning():
                peer.pump()
                graph.poll()
                return len(peer.transitions) >= steps_before and "dac_learner" in graph.nodes_of(gid)

            wait_for(f"dac_learner in the graph and {steps_before} steps", listed_and_learning, {"learner": learner}, DEADLINE_S,
                     state=lambda: f"nodes {graph.nodes_of(gid)}; {peer.stuck(learner)}")
            learner.send_signal(signal.SIGTERM)
            signalled = time.monotonic()
            exited_at = gone_at = None
            while time.monotonic() < signalled + DEADLINE_S:
                peer.pump()  # the answer to the observation pending may still come
                graph.poll()
                now = time.monotonic()
                if exited_at is None and learner.poll() is not None:
                    exited_at = now
                if gone_at is None and "dac_learner" not in graph.nodes_of(gid):
                    gone_at = now
                if exited_at is not None and gone_at is not None and gid in graph.disposed_at:
                    break
                time.sleep(0.005)
        finally:
            stop(learner)
    summary = summary_of(learner)
    peer.assert_alone_with_the_learner()
    times = [graph.disposed_at.get(gid), graph.node_left_at.get((gid, "dac_learner")), gone_at, exited_at]
    return [None if t is None else t - signalled for t in times], peer, summary, checkpoint


# A participant whose process just dies stays in the graph until its lease runs out (about 50 s
# for our nodes as Cyclone sees them): one that leaves cleanly is gone well before this.
LEAVE_S = 5


def test_the_learner_stops_cleanly_and_leaves_the_graph_at_once_on_sigterm(tmp_path):
    steps_before = 150
    (disposed, _, gone, exited), peer, summary, checkpoint = leave_the_graph_on_sigterm(tmp_path, DOMAINS[2], steps_before)
    assert exited is not None and exited < LEAVE_S, f"exited {exited} s after SIGTERM"
    assert disposed is not None and disposed < LEAVE_S, f"the participant was disposed {disposed} s after SIGTERM"
    # What `ros2 node list` shows. (The node list the learner publishes as it closes, without
    # dac_learner, does not always arrive before its participant goes: its disposal is what
    # takes the node out of the graph.)
    assert gone is not None and gone < LEAVE_S, f"dac_learner left the graph {gone} s after SIGTERM"
    # A clean stop: its summary, and the checkpoint it writes on stopping holds every
    # transition it stored.
    stored = summary["transitions"]
    assert stored >= steps_before - 1 and stored <= len(peer.transitions) <= stored + 1, (stored, len(peer.transitions))
    peer.assert_answered_once_each(summary)
    assert_replay_is_the_log(checkpoint / "replay.safetensors", peer.transitions, stored)
