"""What ROS 2 tools see of our nodes, checked with an independent DDS peer (the cyclonedds Python
binding, with ROS's own rmw_dds_common and rcl_interfaces types: ros_graph_idl.py) over loopback
while `dac learner` and `dac sim` run against each other.

- The graph: `ros2 node list` and `ros2 node info` read the `ros_discovery_info` topic. Both
  nodes must be there by name in /dac, published reliable and transient-local (so that a tool
  started later still gets them), and the learner's reader and writer gids must be the GUIDs of
  its real DDS endpoints (its /dac/observation reader and /dac/action writer).
- The parameters: `ros2 param list/get/set` call the node's list_parameters, get_parameters and
  set_parameters services. ros2-client serves them with the "Enhanced" RPC mapping: the
  payload is the bare request or reply and the request id travels in the RTPS sample identity,
  so a plain DataWriter/DataReader pair is a client while it is the only one. Every parameter
  in RUN_TIME and READ_AT_START must be listed and read back with its start value and type; a
  run-time one takes a new value of its type and refuses a value of another type; one read at
  start refuses any change, with a reason, and describe_parameters (`ros2 param describe`) says
  read_only for it, and only for it.
- One type per topic: ROS tools refuse a topic announced with two (/clock in particular, which
  every ros2-client process reads).
"""

import os
import signal
import subprocess
import time

import pytest
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
from cyclonedds.core import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import dac_msgs_idl
import ros_graph_idl as idl
from conftest import ServiceClient, dac_binary, loopback_participant, node_env, stop, wait_for

# Other tests use 100-229; DDS's port mapping stops at domain 232 (ports past 65535 beyond it).
DOMAIN = 230 + os.getpid() % 3
TASK = "InvertedPendulum-v5"
LEARNER_ROS_ARGS = ["-p", "seed:=7"]
DEADLINE_S = 30

# Parameters that may change while the node runs: (name, start value, a new value of its type,
# a value of another type).
RUN_TIME = [
    ("use_sim_time", False, True, 1),
    ("pause_learning", False, True, 1),
]
# Parameters read at start: (name, start value from LEARNER_ROS_ARGS or the defaults, another value).
READ_AT_START = [
    ("seed", 7, 8),
    ("task", TASK, "Hopper-v5"),
    ("hidden", [256, 256], [64, 64]),
    ("pacing", "lockstep", "realtime"),
    ("alpha", 0.5, 1.0),
]


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """The learner and a sim running against each other, and a Cyclone participant beside them."""
    env = node_env(DOMAIN)
    participant = loopback_participant(DOMAIN)
    checkpoint = tmp_path_factory.mktemp("learner") / "checkpoint"
    nodes = {}
    try:
        nodes["learner"] = subprocess.Popen([dac_binary(), "learner", "--out", str(checkpoint.parent), "--ros-args", *LEARNER_ROS_ARGS],
                                            env=env, stdout=subprocess.DEVNULL)
        nodes["sim"] = subprocess.Popen([dac_binary(), "sim", "--task", TASK], env=env, stdout=subprocess.DEVNULL)
        yield participant, nodes
    finally:
        for proc in nodes.values():
            proc.send_signal(signal.SIGTERM)
        for proc in nodes.values():
            stop(proc, DEADLINE_S)


def test_the_graph_shows_both_nodes_with_their_endpoints(graph):
    participant, nodes = graph
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(100))
    discovery = DataReader(participant, Topic(participant, "ros_discovery_info", idl.ParticipantEntitiesInfo), qos=qos)
    publications = BuiltinDataReader(participant, BuiltinTopicDcpsPublication)
    subscriptions = BuiltinDataReader(participant, BuiltinTopicDcpsSubscription)
    # Each participant re-publishes its whole node list when it changes: keep the latest per gid.
    latest, writers_of, readers_of = {}, {}, {}

    def learner_listed_whole():
        """The learner's participant gid, once the sim is listed too and the learner with its endpoints."""
        for info in discovery.take(N=100):
            if isinstance(info, idl.ParticipantEntitiesInfo):
                latest[bytes(info.gid.data)] = info
        for reader, into in ((publications, writers_of), (subscriptions, readers_of)):
            for e in reader.take(N=100):
                if hasattr(e, "topic_name"):  # not an endpoint leaving
                    into[(e.participant_key.bytes, e.topic_name)] = e
        by_name = {n.node_name: (gid, n) for gid, info in latest.items() for n in info.node_entities_info_seq}
        if "dac_sim" not in by_name or "dac_learner" not in by_name:
            return None
        gid, learner = by_name["dac_learner"]
        action, observation = writers_of.get((gid, "rt/dac/action")), readers_of.get((gid, "rt/dac/observation"))
        if (action and action.key.bytes in {bytes(g.data) for g in learner.writer_gid_seq}
                and observation and observation.key.bytes in {bytes(g.data) for g in learner.reader_gid_seq}):
            return gid

    learner_gid = wait_for("ros_discovery_info listing dac_sim, and dac_learner with its /dac/action writer and "
                           "/dac/observation reader", learner_listed_whole, nodes)
    names = {(n.node_namespace, n.node_name) for info in latest.values() for n in info.node_entities_info_seq}
    assert {("/dac", "dac_learner"), ("/dac", "dac_sim")} <= names, names
    assert writers_of[(learner_gid, "rt/dac/action")].type_name == "dac_msgs::msg::dds_::Action_"

    writer = writers_of[(learner_gid, "ros_discovery_info")]
    assert writer.type_name == "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
    assert writer.qos[Policy.Durability] == Policy.Durability.TransientLocal
    assert isinstance(writer.qos[Policy.Reliability], Policy.Reliability.Reliable)

    # One type per topic (ROS tools refuse a topic of two): /clock's writer (the sim's) and
    # every node's readers (ros2-client's spinner reads /clock in every process).
    def clock_writer_seen():
        learner_listed_whole()  # takes the endpoints discovered since
        return any(topic == "rt/clock" for _, topic in writers_of)

    wait_for("the sim's /clock writer", clock_writer_seen, nodes)
    types = {}
    for endpoints in (writers_of, readers_of):
        for (_, topic), e in endpoints.items():
            types.setdefault(topic, set()).add(e.type_name)
    assert types["rt/clock"] == {"rosgraph_msgs::msg::dds_::Clock_"}, types["rt/clock"]
    assert all(len(names) == 1 for names in types.values()), {t: n for t, n in types.items() if len(n) > 1}


def Service(participant, name):
    """A client of one of the learner's parameter services."""
    return ServiceClient(participant, f"dac/dac_learner/{name}", *idl.SERVICES[name])


@pytest.fixture(scope="module")
def services(graph):
    participant, nodes = graph
    clients = {name: Service(participant, name) for name in idl.SERVICES}
    return lambda name, request: clients[name].call(request, nodes)


def test_list_parameters_names_every_parameter(services):
    listed = services("list_parameters", idl.ListParameters_Request(prefixes=[], depth=0)).result.names
    assert {name for name, *_ in RUN_TIME + READ_AT_START} <= set(listed), listed


def test_parameters_are_described_read_only_unless_they_change_at_run_time(services):
    names = [name for name, *_ in RUN_TIME + READ_AT_START]
    described = services("describe_parameters", idl.DescribeParameters_Request(names=names)).descriptors
    assert [d.name for d in described] == names
    read_only = {d.name: d.read_only for d in described}
    run_time = {n for n, *_ in RUN_TIME}
    assert read_only == {name: name not in run_time for name in names}, read_only


def getter_and_setter(services, name):
    def get():
        (value,) = services("get_parameters", idl.GetParameters_Request(names=[name])).values
        return value.type, idl.value_of(value)

    def set_to(value):
        (result,) = services("set_parameters", idl.SetParameters_Request(parameters=[idl.Parameter(name, idl.parameter_value(value))])).results
        return result

    return get, set_to


@pytest.mark.parametrize("name, start, new", READ_AT_START, ids=[p[0] for p in READ_AT_START])
def test_a_parameter_read_at_start_refuses_changes(services, name, start, new):
    get, set_to = getter_and_setter(services, name)
    start_type = idl.parameter_value(start).type
    assert get() == (start_type, start)
    result = set_to(new)
    assert not result.successful and "start" in result.reason, result
    assert get() == (start_type, start)


@pytest.mark.parametrize("name, start, new, wrong_type", RUN_TIME, ids=[p[0] for p in RUN_TIME])
def test_a_run_time_parameter_takes_values_of_its_type_only(services, name, start, new, wrong_type):
    get, set_to = getter_and_setter(services, name)
    start_type = idl.parameter_value(start).type
    assert get() == (start_type, start)
    result = set_to(new)
    assert result.successful, result.reason
    assert get() == (start_type, new)
    result = set_to(wrong_type)
    assert not result.successful, f"{name} took {wrong_type!r}"
    assert result.reason
    assert get() == (start_type, new)
    assert set_to(start).successful, "back as it was, for the tests after"


def test_pause_learning_stops_the_updates_while_the_steps_go_on(graph, services):
    """`ros2 param set /dac/dac_learner pause_learning true` takes effect while the node runs:
    LearnerStats' update count stands still while its env steps go on, and moves again after."""
    participant, nodes = graph
    types = dac_msgs_idl.types()
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
    stats = DataReader(participant, Topic(participant, "rt/dac/stats", types["LearnerStats"]), qos=qos)
    _, set_to = getter_and_setter(services, "pause_learning")

    def next_stats(after_steps=-1):
        """The first LearnerStats with more than `after_steps` env steps."""
        return wait_for(f"LearnerStats past {after_steps} steps", lambda: next(
            (s for s in stats.take(N=10) if isinstance(s, types["LearnerStats"]) and s.env_steps > after_steps), None), nodes)

    started = wait_for("updates", lambda: next((s for s in stats.take(N=10) if isinstance(s, types["LearnerStats"]) and s.updates > 0), None), nodes)
    assert set_to(True).successful
    # A message published before the change took effect may still be in flight: skip one.
    paused = next_stats(next_stats(started.env_steps).env_steps)
    later = next_stats(paused.env_steps + 100)
    assert later.updates == paused.updates, (paused, later)
    assert set_to(False).successful
    resumed = next_stats(next_stats(later.env_steps).env_steps + 100)
    assert resumed.updates > later.updates, (later, resumed)
