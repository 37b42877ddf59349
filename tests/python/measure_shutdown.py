"""Measures how long rclpy (Fast DDS) keeps `dac learner`'s endpoints after it exits:
`python tests/python/measure_shutdown.py [LEAVE_DEADLINE_S] [PCAP]` (the learner alone, in a
private network namespace; with PCAP, tshark captures lo there)."""

import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from conftest import dac_binary, node_env, stop  # noqa: E402
from rclpy_helpers import NetNamespace, start_peer, finish_peer  # noqa: E402

DOMAIN = 61


def main():
    leave = float(sys.argv[1]) if len(sys.argv) > 1 else 70
    pcap = sys.argv[2] if len(sys.argv) > 2 else None
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="shutdown_"))
    ns = NetNamespace()
    capture = None
    try:
        if pcap:
            capture = ns.popen(["tshark", "-q", "-i", "lo", "-w", pcap], stdout=subprocess.DEVNULL, stderr=open(tmp / "tshark.log", "w"))
            time.sleep(2)
        with open(tmp / "learner.log", "w") as log:
            learner = ns.popen([dac_binary(), "learner", "--task", "InvertedPendulum-v5", "--out", str(tmp / "run")],
                               env=node_env(DOMAIN), stdout=subprocess.DEVNULL, stderr=log)
        peer = start_peer(ns, DOMAIN, "shutdown", dict(node=["/dac", "dac_learner"], topics=["/dac/action", "/dac/observation"],
                                                         pid=learner.pid, leave_deadline_s=leave), tmp / "peer.log")
        result = finish_peer(peer, tmp / "peer.log", leave + 60)
        print(json.dumps({k: result[k] for k in ("prefixes", "exited_s", "node_gone_s", "endpoints_gone_s")}))
        print("before:", len(result["endpoints_before"]), "after:", result["endpoints_after"][:5])
        print("return code", stop(learner), "logs in", tmp)
    finally:
        if capture:
            time.sleep(1)
            capture.terminate()
            capture.wait()
        ns.close()


if __name__ == "__main__":
    main()
