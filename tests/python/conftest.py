"""Shared helpers for the checks against third-party implementations."""

import os
import pathlib
import signal
import subprocess
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

# CYCLONEDDS_URI for the Python DDS peers: loopback only, unicast discovery, as the nodes run
# by default (they open DDS on 127.0.0.1 unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise).
LOOPBACK = (
    '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><General><Interfaces>'
    '<NetworkInterface address="127.0.0.1" multicast="false"/></Interfaces>'
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    '<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers>'
    "</Discovery></Domain></CycloneDDS>"
)


def dac_binary():
    """The `dac` binary under test: $DAC_BIN, else the dev build the test command makes."""
    path = pathlib.Path(os.environ.get("DAC_BIN", ROOT / "target" / "debug" / "dac"))
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: build it first (launch_scripts/test.sh does)")
    return str(path)


def needs_torch():
    """PyTorch, for the checks of the PyTorch and SB3 peers. It is not in the test command's setup
    (PyPI's Linux wheel brings ~6 GB of CUDA libraries): where it is missing the calling test or
    module is skipped, unless DAC_REQUIRE_TORCH=1 (`launch_scripts/test.sh --with-torch`) makes
    that a failure."""
    if os.environ.get("DAC_REQUIRE_TORCH") == "1":
        import torch

        return torch
    return pytest.importorskip("torch", reason="PyTorch is not installed (launch_scripts/test.sh --with-torch installs it)")


def node_env(domain):
    """The environment for a node of ours on `domain`, over loopback."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), CYCLONEDDS_URI=LOOPBACK)


def loopback_participant(domain):
    """A Cyclone DDS participant on `domain` that talks over loopback only."""
    from cyclonedds.domain import DomainParticipant

    # Cyclone reads its configuration when the domain is first created in this process.
    os.environ["CYCLONEDDS_URI"] = LOOPBACK
    return DomainParticipant(domain)


def wait_for(what, poll, nodes, deadline_s=30, state=None):
    """poll() until it returns something truthy, failing after deadline_s (with what state()
    says, if given) or if one of the `nodes` ({name: Popen}) exits."""
    deadline = time.time() + deadline_s
    while True:
        for name, proc in nodes.items():
            assert proc.poll() is None, f"dac {name} exited ({proc.returncode}) before {what}"
        got = poll()
        if got:
            return got
        if time.time() > deadline:
            pytest.fail(f"no {what} within {deadline_s} s" + (f": {state()}" if state else ""))
        time.sleep(0.02)


def stop(proc, timeout=30):
    """SIGTERM, then SIGKILL if it has not exited within `timeout` s; its exit status."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


class ServiceClient:
    """A client of a node's service `name` (e.g. "dac/dac_learner/list_parameters") over ROS's
    Enhanced request-id mapping, with `request` and `response` its IDL types. The only client:
    replies go to every reader."""

    def __init__(self, participant, name, request, response):
        from cyclonedds.core import Policy, Qos
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration

        qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(1))
        self.requests = DataWriter(participant, Topic(participant, f"rq/{name}Request", request), qos=qos)
        self.replies = DataReader(participant, Topic(participant, f"rr/{name}Reply", response), qos=qos)
        self.response = response

    def call(self, request, nodes):
        wait_for("match with the service", lambda: self.requests.get_publication_matched_status().current_count
                 and self.replies.get_subscription_matched_status().current_count, nodes)
        self.replies.take(N=10)
        # Right after the match a request or its reply can still be lost (each side discovers
        # the other on its own, and volatile samples are not replayed): ask again after a while.
        # The requests are idempotent, but every request sent may be answered: the replies to
        # the copies are collected too, so that none is taken for the next call's.
        sent, replies, resend_at = 0, [], 0

        def reply():
            nonlocal sent, resend_at
            if time.time() >= resend_at:
                self.requests.write(request)
                sent, resend_at = sent + 1, time.time() + 2
            replies.extend(r for r in self.replies.take(N=10) if isinstance(r, self.response))
            return replies

        first = wait_for(f"reply to {request}", reply, nodes)[0]
        copies_until = time.time() + 3
        while len(replies) < sent and time.time() < copies_until:
            replies.extend(r for r in self.replies.take(N=10) if isinstance(r, self.response))
            time.sleep(0.02)
        return first
