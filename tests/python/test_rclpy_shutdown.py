"""Our nodes leave real ROS 2's graph when they exit: rclpy (ROS 2 Jazzy's wheels,
rmw_fastrtps_cpp, Fast DDS 2.14) watches `dac learner` / `dac sim`, each alone in a private
network namespace (rclpy_helpers.py) on ROS domain 63, sends it SIGTERM, and times how long its
node name and every DDS endpoint of its participant stay in rclpy's graph.

On exit RustDDS disposes the participant (SPDP DATA(p[UD])) and its endpoints (SEDP
DATA(w[UD]) / DATA(r[UD])). Fast DDS takes the disposed instance of such a message from its
PID_KEY_HASH inline QoS only: it drops a serialized key longer than 16 bytes ("Ignoring
Serialized Payload for too large key-only data"), and RustDDS 0.15.1 sent the key alone (the
GUID in PL_CDR, 28 bytes). So Fast DDS ignored the disposes and kept the endpoints, shown under
_NODE_NAME_UNKNOWN_, until the participant's lease ran out (about 50 s), while the node name
went at once (ros_discovery_info). vendor/rustdds sends PID_KEY_HASH too (vendor/README.md).
Alone, as here, `dac sim` waits for a learner; it used to take SIGTERM as a request to stop only
once one came, and died of it before (exit -15, no disposes at all).

The bound is one of disposal, not of speed: a dispose heard is acted on in milliseconds, one
ignored costs the lease (tens of seconds). It is counted from the process's exit (the disposes
go out just before it), with a second's margin for a loaded machine.
"""

import subprocess

import pytest

from conftest import dac_binary, node_env, stop
from rclpy_helpers import NetNamespace, finish_peer, require_rclpy, start_peer

require_rclpy()

DOMAIN = 63
TASK = "InvertedPendulum-v5"
GONE_AFTER_EXIT_S = 1.0
# Long enough to tell a disposal from a lease running out, which takes tens of seconds.
LEAVE_DEADLINE_S = 10
NODES = {
    "learner": (["learner", "--task", TASK], ["/dac/action", "/dac/observation"]),
    "sim": (["sim", "--task", TASK], ["/dac/observation", "/dac/action"]),
}


@pytest.fixture(scope="module", params=sorted(NODES))
def left(request, tmp_path_factory):
    """rclpy's timings of one of our nodes leaving on SIGTERM, and its exit status."""
    which = request.param
    command, topics = NODES[which]
    tmp = tmp_path_factory.mktemp(f"rclpy_shutdown_{which}")
    ns = NetNamespace()
    try:
        extra = ["--out", str(tmp / "run")] if which == "learner" else []
        with open(tmp / "node.log", "w") as log:
            node = ns.popen([dac_binary(), *command, *extra], env=node_env(DOMAIN), stdout=subprocess.DEVNULL, stderr=log)
        try:
            peer = start_peer(ns, DOMAIN, "shutdown", dict(node=["/dac", f"dac_{which}"], topics=topics, pid=node.pid,
                                                             leave_deadline_s=LEAVE_DEADLINE_S), tmp / "peer.log")
            result = finish_peer(peer, tmp / "peer.log", timeout=LEAVE_DEADLINE_S + 60)
        finally:
            code = stop(node)
        return which, result, code
    finally:
        ns.close()


def test_the_node_exits_cleanly_on_sigterm(left):
    which, result, code = left
    assert code == 0, (which, code)
    assert result["exited_s"] is not None and result["exited_s"] < LEAVE_DEADLINE_S, result


def test_the_node_leaves_the_node_list_at_once(left):
    which, result, _ = left
    assert result["node_gone_s"] is not None and result["node_gone_s"] <= result["exited_s"] + GONE_AFTER_EXIT_S, result


def test_every_endpoint_of_its_participant_leaves_within_a_second_of_its_exit(left):
    which, result, _ = left
    assert result["endpoints_before"], result
    assert result["endpoints_gone_s"] is not None, (
        f"dac {which}'s endpoints still in rclpy's graph {LEAVE_DEADLINE_S} s after SIGTERM "
        f"(exited after {result['exited_s']} s): {result['endpoints_after']}")
    assert result["endpoints_gone_s"] <= result["exited_s"] + GONE_AFTER_EXIT_S, result
