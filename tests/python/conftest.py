"""Shared helpers for the checks against third-party implementations."""

import os
import pathlib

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
