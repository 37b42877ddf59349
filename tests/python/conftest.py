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
