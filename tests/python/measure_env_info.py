"""Measures how soon a late-joining `dac learner` (no task: its shapes come from EnvInfo) gets
rclpy's EnvInfo, which the rclpy sim published before the learner started, reliable and
transient-local: `python tests/python/measure_env_info.py [RUNS] [DAC_BINARY...]`. For each
binary (default: the dev build), RUNS times (default 5) at each delay between the sim's start and
the learner's, the time from the sim seeing the learner's endpoints to the learner's first
action (which needs the EnvInfo); prints the median per binary and delay, side by side.

Fast DDS (rclpy's) matches the learner first and sends its EnvInfo and a HEARTBEAT before the
learner has discovered the writer; a reader that drops that HEARTBEAT waits for the next one,
Fast DDS's heartbeat period (3 s) later. Each run is in a private network namespace, domain 66."""

import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from conftest import dac_binary, node_env, stop  # noqa: E402
from rclpy_helpers import NetNamespace, finish_peer, start_peer  # noqa: E402

DOMAIN = 66
DELAYS_S = [0.3, 1.0, 2.0]


def first_answer_s(binary, delay, tmp):
    ns = NetNamespace()
    # The peer signals its learner when done: a stand-in, as the learner starts after the peer.
    stand_in = subprocess.Popen(["sleep", "600"])
    try:
        peer = start_peer(ns, DOMAIN, "sim", dict(task="InvertedPendulum-v5", seed=3, max_episode_steps=8, steps=5,
                                                  learner_pid=stand_in.pid, leave_deadline_s=0.1), tmp / "peer.log")
        time.sleep(delay)
        with open(tmp / "learner.log", "w") as log:
            learner = ns.popen([binary, "learner", "--out", str(tmp / "run"), "--ros-args", "-p", "checkpoint_interval:=0",
                                "-p", "hidden:=[32,32]"], env=node_env(DOMAIN), stdout=subprocess.DEVNULL, stderr=log)
        try:
            return finish_peer(peer, tmp / "peer.log", timeout=60)["first_answer_s"]
        finally:
            stop(learner)
    finally:
        stand_in.kill()
        stand_in.wait()
        ns.close()


def main():
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    binaries = sys.argv[2:] or [dac_binary()]
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="env_info_"))
    medians = {}
    for binary in binaries:
        for delay in DELAYS_S:
            times = [first_answer_s(binary, delay, tmp) for _ in range(runs)]
            medians[binary, delay] = statistics.median(times)
            print(f"{binary} delay {delay} s: {' '.join(f'{t:.3f}' for t in times)}", file=sys.stderr)
    print("first action after the sim saw the learner (median of %d runs, s)" % runs)
    print("delay_s  " + "  ".join(binaries))
    for delay in DELAYS_S:
        print(f"{delay:7.1f}  " + "  ".join(f"{medians[b, delay]:.3f}" for b in binaries))


if __name__ == "__main__":
    main()
