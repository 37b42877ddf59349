"""Our nodes as real ROS 2 sees them: rclpy (ROS 2 Jazzy's wheels, rmw_fastrtps_cpp) beside
`dac learner` and `dac sim` running against each other, all in a private network namespace
(rclpy_helpers.py), ROS domain 60.

- The graph (what `ros2 node list`, `ros2 topic list -t` and `ros2 node info` print): both nodes
  in /dac; every /dac topic with its dac_msgs type, published and subscribed by the right node
  with the documented QoS; /clock and /rosout; one type per topic.
- What they publish decodes in rclpy: LearnerStats on /dac/stats, rcl_interfaces/Log on /rosout
  from both nodes, rosgraph_msgs/Clock on /clock, which a node with use_sim_time follows.
- The parameters through rclpy's own parameter client (what `ros2 param` uses): list, get with
  types, describe, set pause_learning (accepted), set alpha (refused, with the reason).
"""

import math
import subprocess

import pytest

from conftest import dac_binary, node_env, stop
from rclpy_helpers import NetNamespace, require_rclpy, run_peer

require_rclpy()

# rclpy tests use ROS domains 60-69 (the others: 100-232; main.sh 42); each runs in a network
# namespace of its own besides, so that nothing else can hear it.
DOMAIN = 60
TASK = "InvertedPendulum-v5"
LEARNER_PARAMS = ["-p", "seed:=7", "-p", "warmup_steps:=100", "-p", "learning_starts:=100", "-p", "batch_size:=32", "-p", "hidden:=[32,32]"]
DAC_TOPICS = {
    "/dac/observation": "dac_msgs/msg/Observation",
    "/dac/reward": "dac_msgs/msg/Reward",
    "/dac/action": "dac_msgs/msg/Action",
    "/dac/env_info": "dac_msgs/msg/EnvInfo",
    "/dac/stats": "dac_msgs/msg/LearnerStats",
}
LEARNER, SIM = "/dac/dac_learner", "/dac/dac_sim"


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    """The learner and a sim in lockstep in a private network namespace: (namespace, nodes, tmp)."""
    tmp = tmp_path_factory.mktemp("rclpy_graph")
    ns = NetNamespace()
    nodes = {}
    env = node_env(DOMAIN)
    try:
        with open(tmp / "nodes.log", "w") as log:
            nodes["learner"] = ns.popen([dac_binary(), "learner", "--task", TASK, "--out", str(tmp / "run"), "--ros-args", *LEARNER_PARAMS],
                                        env=env, stdout=subprocess.DEVNULL, stderr=log)
            nodes["sim"] = ns.popen([dac_binary(), "sim", "--task", TASK], env=env, stdout=subprocess.DEVNULL, stderr=log)
        yield ns, nodes, tmp
    finally:
        for proc in nodes.values():
            stop(proc)
        ns.close()


def peer(running, scenario, args, timeout=90):
    ns, nodes, tmp = running
    for name, proc in nodes.items():
        assert proc.poll() is None, f"dac {name} exited ({proc.returncode}); see {tmp / 'nodes.log'}"
    return run_peer(ns, DOMAIN, scenario, args, tmp / f"peer_{scenario}.log", timeout)


@pytest.fixture(scope="module")
def graph(running):
    return peer(running, "graph", dict(nodes=[["/dac", "dac_learner"], ["/dac", "dac_sim"]], topics=[*DAC_TOPICS, "/clock", "/rosout"]))


def test_rclpy_lists_both_nodes_in_dac(graph):
    nodes = {(ns, name) for name, ns in graph["nodes"]}
    assert {("/dac", "dac_learner"), ("/dac", "dac_sim")} <= nodes, nodes
    # Each node once (a participant that re-announces must not show up twice).
    names = [(ns, name) for name, ns in graph["nodes"]]
    assert names.count(("/dac", "dac_learner")) == 1 and names.count(("/dac", "dac_sim")) == 1, names


def test_rclpy_sees_the_dac_topics_with_their_dac_msgs_types(graph):
    topics = graph["topics"]
    for topic, type_name in DAC_TOPICS.items():
        assert type_name in topics.get(topic, []), (topic, topics.get(topic))
    assert "rosgraph_msgs/msg/Clock" in topics["/clock"], topics["/clock"]
    assert "rcl_interfaces/msg/Log" in topics["/rosout"], topics["/rosout"]


def test_every_topic_but_clock_has_exactly_one_type(graph):
    several = {t: types for t, types in graph["topics"].items() if len(types) != 1 and t != "/clock"}
    assert not several, several


def test_clock_has_exactly_one_type(graph):
    # ros2-client 0.12.1's spinner announced its /clock reader as builtin_interfaces/msg/Time;
    # vendor/ros2-client announces it as rosgraph_msgs/msg/Clock (vendor/README.md).
    assert graph["topics"]["/clock"] == ["rosgraph_msgs/msg/Clock"]


def test_every_endpoint_belongs_to_a_node(graph):
    # ros2-client 0.12.1's spinner created its /clock reader outside the node, so it was in no
    # node's ros_discovery_info entry (rclpy showed _NODE_NAME_UNKNOWN_); vendor/ros2-client
    # creates it as the node's (vendor/README.md).
    unknown = [(t, e) for t, es in graph["endpoints"].items() for e in es if "_UNKNOWN_" in e["node"]]
    assert not unknown, unknown


@pytest.mark.xfail(strict=True, reason="ros2-client 0.12 announces no type hash (USER_DATA typehash=RIHS01_...) on its "
                                       "endpoints: rclpy reports INVALID for every endpoint of our nodes, a RIHS01 hash for "
                                       "its own; Jazzy matches by type name regardless")
def test_our_endpoints_carry_type_hashes(graph):
    ours = [(t, e["node"], e["type_hash"]) for t, es in graph["endpoints"].items() for e in es if e["node"] in (LEARNER, SIM)]
    assert ours and all(h.startswith("RIHS01_") for _, _, h in ours), ours


def endpoints(graph, topic, kind):
    return {(e["node"], e["type"], e["reliable"], e["transient_local"]) for e in graph["endpoints"].get(topic, []) if e["kind"] == kind}


def test_each_endpoint_belongs_to_its_node_with_the_documented_qos(graph):
    # (node, type, reliable, transient-local): publishers reliable and volatile but EnvInfo
    # (transient-local), /clock best effort; the learner's subscriptions reliable.
    assert endpoints(graph, "/dac/observation", "publisher") == {(SIM, DAC_TOPICS["/dac/observation"], True, False)}
    assert endpoints(graph, "/dac/reward", "publisher") == {(SIM, DAC_TOPICS["/dac/reward"], True, False)}
    assert endpoints(graph, "/dac/env_info", "publisher") == {(SIM, DAC_TOPICS["/dac/env_info"], True, True)}
    assert endpoints(graph, "/dac/action", "publisher") == {(LEARNER, DAC_TOPICS["/dac/action"], True, False)}
    assert endpoints(graph, "/dac/stats", "publisher") == {(LEARNER, DAC_TOPICS["/dac/stats"], True, False)}
    assert (SIM, "rosgraph_msgs/msg/Clock", False, False) in endpoints(graph, "/clock", "publisher")
    for topic in ("/dac/observation", "/dac/reward", "/dac/env_info"):
        subscribers = {(node, type_name) for node, type_name, reliable, _ in endpoints(graph, topic, "subscription") if reliable}
        assert (LEARNER, DAC_TOPICS[topic]) in subscribers, (topic, endpoints(graph, topic, "subscription"))
    assert (SIM, DAC_TOPICS["/dac/action"]) in {(n, t) for n, t, *_ in endpoints(graph, "/dac/action", "subscription")}
    # What `ros2 node info /dac/dac_learner` prints: its parameter services.
    services = graph["by_node"][LEARNER]["services"]
    for name in ("list_parameters", "get_parameters", "set_parameters", "describe_parameters"):
        assert f"{LEARNER}/{name}" in services, sorted(services)
    assert graph["by_node"][LEARNER]["publishers"]["/dac/action"] == [DAC_TOPICS["/dac/action"]]


@pytest.fixture(scope="module")
def heard(running, graph):
    return peer(running, "listen", dict(seconds=4.0))


def test_rclpy_decodes_learner_stats(heard):
    stats = heard["stats"]
    assert len(stats) >= 3, stats  # once a second
    steps = [s["env_steps"] for s in stats]
    assert steps == sorted(steps) and steps[-1] > steps[0] > 0, steps
    assert stats[-1]["updates"] > 0 and stats[-1]["episodes"] > 0, stats[-1]
    assert all(s["alpha"] == 0.5 for s in stats), [s["alpha"] for s in stats]
    assert all(s["dropped"] == [0] * 7 for s in stats), [s["dropped"] for s in stats]
    assert all((s["updates_discarded"], s["transitions_removed"], s["learning_halted"]) == (0, 0, False) for s in stats), stats
    # Stamped with wall time by the learner (no use_sim_time): within the run, in order.
    stamps = [s["stamp_ns"] for s in stats]
    assert stamps == sorted(stamps) and stamps[0] > 1.6e18, stamps


def ours(logs):
    return [log for log in logs if log["name"] != "rclpy_peer" and not log["name"].startswith("rclpy")]


def test_rclpy_decodes_the_nodes_rosout(heard):
    # Both nodes log a line as they start; /rosout is transient-local, so rclpy, started later,
    # still gets them.
    logs = ours(heard["logs"])
    by_node = {}
    for log in logs:
        by_node.setdefault(log["name"].rsplit(".", 1)[-1], []).append(log)
    assert {"dac_learner", "dac_sim"} <= set(by_node), sorted({log["name"] for log in heard["logs"]})
    assert any("recording into" in log["msg"] for log in by_node["dac_learner"]), by_node["dac_learner"]
    assert any("stepping InvertedPendulum-v5" in log["msg"] for log in by_node["dac_sim"]), by_node["dac_sim"]
    assert all(log["level"] == 20 for log in logs), logs  # INFO
    assert all(log["file"].endswith(".rs") and log["line"] > 0 and log["stamp_ns"] > 1.6e18 for log in logs), logs


def test_the_rosout_logger_names_follow_rcl(heard):
    assert {log["name"] for log in ours(heard["logs"])} == {"dac.dac_learner", "dac.dac_sim"}


def test_rclpy_decodes_clock_and_a_use_sim_time_node_follows_it(heard):
    clocks = heard["clocks"]
    assert len(clocks) > 10, clocks
    assert clocks == sorted(clocks)
    period_ns = 40_000_000  # InvertedPendulum-v5: 2 substeps of 0.02 s
    assert all((b - a) % period_ns == 0 for a, b in zip(clocks, clocks[1:])), clocks[:20]
    # rclpy's own time source took /clock: the sim-time node's clock is a time the sim published.
    assert heard["sim_time_max_ns"] in set(clocks) | {clocks[-1] + k * period_ns for k in range(1, 100)}, (heard["sim_time_max_ns"], clocks[-5:])
    assert heard["sim_time_max_ns"] >= clocks[0]


GET = ["task", "seed", "alpha", "hidden", "pacing", "pause_learning", "use_sim_time", "gamma", "batch_size"]


@pytest.fixture(scope="module")
def params(running, heard):
    sets = [["pause_learning", True], ["pause_learning", False], ["alpha", 1.0], ["pause_learning", 1]]
    return peer(running, "params", dict(node=LEARNER, get=GET, sets=sets))


def test_rclpy_lists_the_learner_parameters(params):
    assert params["services_ready"]
    assert set(GET) <= set(params["list"]), params["list"]


def test_rclpy_gets_typed_parameter_values(params):
    t = params["parameter_type_ids"]
    got = params["get"]
    assert got["task"] == [t["PARAMETER_STRING"], TASK]
    assert got["seed"] == [t["PARAMETER_INTEGER"], 7]
    assert got["alpha"] == [t["PARAMETER_DOUBLE"], 0.5]
    assert got["hidden"] == [t["PARAMETER_INTEGER_ARRAY"], [32, 32]]
    assert got["pacing"] == [t["PARAMETER_STRING"], "lockstep"]
    assert got["pause_learning"] == [t["PARAMETER_BOOL"], False]
    assert got["use_sim_time"] == [t["PARAMETER_BOOL"], False]
    assert got["batch_size"] == [t["PARAMETER_INTEGER"], 32]
    assert got["gamma"][0] == t["PARAMETER_DOUBLE"] and math.isclose(got["gamma"][1], 0.99)


def test_rclpy_describes_the_parameters(params):
    t = params["parameter_type_ids"]
    assert not isinstance(params["describe"], str), params["describe"]
    assert params["describe"]["alpha"]["type"] == t["PARAMETER_DOUBLE"], params["describe"]
    assert not isinstance(params["types"], str), params["types"]
    assert params["types"]["hidden"] == t["PARAMETER_INTEGER_ARRAY"], params["types"]


READ_AT_START = ["task", "seed", "alpha", "hidden", "pacing", "gamma", "batch_size"]


def test_rclpy_describes_the_parameters_read_at_start_as_read_only(params):
    described = params["describe"]
    assert all(described[name]["read_only"] for name in READ_AT_START), described
    assert not any(described[name]["read_only"] for name in ("pause_learning", "use_sim_time")), described


def test_rclpy_sets_pause_learning_and_is_refused_alpha_with_a_reason(params):
    t = params["parameter_type_ids"]
    pause, resume, alpha, wrong_type = params["sets"]
    assert pause["result"] == [dict(successful=True, reason=pause["result"][0]["reason"])], pause
    assert pause["after"] == [t["PARAMETER_BOOL"], True]
    assert resume["result"][0]["successful"] and resume["after"] == [t["PARAMETER_BOOL"], False], resume
    assert not alpha["result"][0]["successful"] and "start" in alpha["result"][0]["reason"], alpha
    assert alpha["after"] == [t["PARAMETER_DOUBLE"], 0.5], alpha
    assert not wrong_type["result"][0]["successful"] and wrong_type["result"][0]["reason"], wrong_type
    assert wrong_type["after"] == [t["PARAMETER_BOOL"], False], wrong_type
    assert not params["set_atomically_alpha"]["successful"], params["set_atomically_alpha"]


def test_rclpy_hears_the_accepted_changes_on_parameter_events(params):
    changes = [c for e in params["events"] if e["node"] == LEARNER for c in e["changed"]]
    assert ["pause_learning", True] in changes and ["pause_learning", False] in changes, params["events"]
    assert not any(name == "alpha" for name, _ in changes), params["events"]
