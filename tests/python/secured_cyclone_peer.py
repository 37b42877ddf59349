"""A secured Cyclone DDS peer: Debian's Cyclone DDS 0.10.2 with its own DDS Security plugins
(libdds_security_{auth,ac,crypto}.so), through the cyclonedds Python binding built against it
(launch_scripts/setup.sh --with-secure-cyclone makes that venv; the PyPI wheel has no security).
Run by test_secured_cyclone.py in a private network namespace, under that venv's Python:

    python secured_cyclone_peer.py sim|learner KEYSTORE PEER_ENCLAVE NODE_ENCLAVE

`sim`: the peer steps InvertedPendulum-v5 against a secured `dac learner` (enclave NODE_ENCLAVE)
and checks that the learner stored exactly the transitions it stepped. `learner`: the peer
answers a secured `dac sim`'s observations and checks that the sim stepped every step. Exits 0
on success and prints a JSON line of what happened; exits PEER_BROKE when its own Cyclone DDS
broke (see `fsm_spin_share`), as the case then checked nothing of the nodes.
"""

import ctypes
import faulthandler
import functools
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
import traceback

import conftest

# Should the binding crash while the peer runs, the Python stack it crashed in goes to stderr,
# which the test shows.
faulthandler.enable()

TASK, SEED, STEPS = "InvertedPendulum-v5", 4, 200
PLUGINS = "/usr/lib/x86_64-linux-gnu/libddsc0debian"
# The exit status of a peer whose own Cyclone DDS froze (EX_TEMPFAIL).
PEER_BROKE = 75
# The nodes log their side of the handshake and key exchange (RustDDS is silent by default),
# which the test shows should a case fail.
HANDSHAKE_LOGS = ["--log-level", "rustdds::discovery::secure_discovery:=info", "--log-level", "rustdds::security:=warn"]


def security_config(enclave):
    """Cyclone's <Security> element for the files of `enclave` (a folder of an sros2 keystore)."""
    files = {name: f"file:{enclave / name}" for name in ("identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s", "permissions.p7s")}

    def library(plugin, name):
        return f'<Library path="{PLUGINS}/libdds_security_{plugin}.so" initFunction="init_{name}" finalizeFunction="finalize_{name}"/>'

    return (
        "<Security><Authentication>" + library("auth", "authentication")
        + f"<IdentityCA>{files['identity_ca.cert.pem']}</IdentityCA><IdentityCertificate>{files['cert.pem']}</IdentityCertificate>"
        + f"<PrivateKey>{files['key.pem']}</PrivateKey></Authentication>"
        + "<AccessControl>" + library("ac", "access_control")
        + f"<PermissionsCA>{files['permissions_ca.cert.pem']}</PermissionsCA><Governance>{files['governance.p7s']}</Governance>"
        + f"<Permissions>{files['permissions.p7s']}</Permissions></AccessControl>"
        + "<Cryptographic>" + library("crypto", "crypto") + "</Cryptographic></Security>"
    )


def node_env(keystore, enclave):
    """A secured node's environment: enforced, over loopback, in domain 0 (the namespace is ours)."""
    env = dict(os.environ, ROS_DOMAIN_ID="0", ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce",
               ROS_SECURITY_KEYSTORE=str(keystore), ROS_SECURITY_ENCLAVE_OVERRIDE=enclave)
    env.pop("CYCLONEDDS_URI", None)
    return env


def start_node(command, keystore, enclave):
    """A secured node of ours that dies with this peer (PR_SET_PDEATHSIG): should the Cyclone
    binding crash this process, the node must not linger and hold the test's pipes open."""
    libc = ctypes.CDLL(None, use_errno=True)
    pr_set_pdeathsig = 1
    return subprocess.Popen(
        command,
        env=node_env(keystore, enclave),
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: libc.prctl(pr_set_pdeathsig, signal.SIGKILL),
    )


class Matched(ctypes.Structure):
    """dds_publication_matched_status_t and dds_subscription_matched_status_t (the same layout)."""
    _fields_ = [("total_count", ctypes.c_uint32), ("total_count_change", ctypes.c_int32),
                ("current_count", ctypes.c_uint32), ("current_count_change", ctypes.c_int32), ("last_handle", ctypes.c_uint64)]


@functools.cache
def ddsc():
    """The Cyclone DDS C library the binding loaded."""
    from cyclonedds.internal import load_cyclonedds

    return load_cyclonedds()


def matched_count(entity, reader):
    """The current matched count of a writer or reader, from the C library (the 0.10 binding
    does not expose it)."""
    status = Matched()
    call = ddsc().dds_get_subscription_matched_status if reader else ddsc().dds_get_publication_matched_status
    assert call(ctypes.c_int32(entity._ref), ctypes.byref(status)) == 0
    return status.current_count


def play_sim(participant, keystore, node_enclave):
    import peer_sim

    class SecuredPeerSim(peer_sim.PeerSim):
        def matched(self):
            writers = (self.observation_writer, self.reward_writer, self.clock_writer)
            return all(matched_count(w, False) > 0 for w in writers) and matched_count(self.action_reader, True) > 0

        def _note_the_learner(self):
            self._note_participants()
            (self.learner_key,) = self.participants_seen - {self.own_key}

    peer = SecuredPeerSim(participant, TASK, SEED, max_episode_steps=50)
    with tempfile.TemporaryDirectory() as run:
        command = [conftest.dac_binary(), "learner", "--out", run, "--json", "--steps", str(STEPS), "--ros-args", *peer_sim.SMALL_LEARNER, *HANDSHAKE_LOGS]
        learner = start_node(command, keystore, node_enclave)
        try:
            started = time.monotonic()
            summary = peer.serve(learner, 60)
        finally:
            learner.kill()
        assert summary["transitions"] == STEPS, summary
        # No drop but the duplicates of observations the peer published again (its first action
        # can go to no one: the learner's action writer has not matched the peer's reader yet).
        peer.assert_answered_once_each(summary)
        peer_sim.assert_replay_is_the_log(pathlib.Path(run) / "checkpoint" / "replay.safetensors", peer.transitions, STEPS)
    return {"transitions": summary["transitions"], "seconds": round(time.monotonic() - started, 2)}


def play_learner(participant, keystore, node_enclave):
    """Answers every observation of a secured `dac sim --steps STEPS` with the zero action (and
    takes its rewards: the sim waits for a reward subscription too)."""
    import dac_msgs_idl
    from cyclonedds.core import Policy, Qos
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    types = dac_msgs_idl.types()
    reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(100))
    observations = DataReader(participant, Topic(participant, "rt/dac/observation", types["Observation"]), qos=reliable)
    rewards = DataReader(participant, Topic(participant, "rt/dac/reward", types["Reward"]), qos=reliable)
    actions = DataWriter(participant, Topic(participant, "rt/dac/action", types["Action"]), qos=reliable)
    command = [conftest.dac_binary(), "sim", "--task", TASK, "--seed", str(SEED), "--steps", str(STEPS), "--json", "--ros-args", *HANDSHAKE_LOGS]
    sim = start_node(command, keystore, node_enclave)
    started, answered = time.monotonic(), set()
    try:
        while sim.poll() is None:
            assert time.monotonic() < started + 60, f"the sim did not finish: {len(answered)} steps answered"
            got = False
            for obs in observations.take(N=100):
                if isinstance(obs, types["Observation"]) and not (obs.terminated or obs.truncated):
                    got = True
                    answered.add((obs.episode, obs.step))
                    actions.write(types["Action"](env_id=obs.env_id, episode=obs.episode, step=obs.step, data=[0.0]))
            rewards.take(N=100)
            if not got:
                time.sleep(0.0005)
    finally:
        sim.kill()
    summary = json.loads(sim.stdout.read())
    assert sim.returncode == 0 and summary["steps"] == STEPS, summary
    return {"steps": summary["steps"], "seconds": round(time.monotonic() - started, 2)}


def fsm_spin_share(seconds=2.0):
    """The share of `seconds` that Cyclone's security state machine thread ("fsm") spent on a
    CPU, None if there is no such thread. It sleeps between handshake events, so while the peer
    waits it stays near 0; over 0.1, the peer calls itself broken. Debian's 0.10.2 now and then
    corrupts that thread's timer heap when a handshake completes under load (about one case in
    80 with the CPU saturated, none in 86 on a quiet one): the thread then loops for good in
    ddsrt_fibheap_extract_min holding its lock (gdb), the key exchange stops halfway and the
    peer sends nothing more, not even its lease. (Upstream fixed one race of that heap in 11.0,
    eclipse-cyclonedds #1548; 0.10.x has no such fix.)"""

    def cpu_seconds():
        for task in pathlib.Path("/proc/self/task").iterdir():
            if (task / "comm").read_text().strip() == "fsm":
                # utime and stime, fields 14 and 15 of stat (counted from the state, field 3).
                fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
                return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        return None

    before = cpu_seconds()
    time.sleep(seconds)
    after = cpu_seconds()
    return None if before is None or after is None else (after - before) / seconds


def main():
    role, keystore, peer_enclave, node_enclave = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3], sys.argv[4]
    enclave_dir = keystore / "enclaves" / peer_enclave.lstrip("/")
    os.environ["CYCLONEDDS_URI"] = conftest.LOOPBACK.replace("</Domain>", security_config(enclave_dir) + "</Domain>")
    from cyclonedds.domain import DomainParticipant

    participant = DomainParticipant(0)
    try:
        played = (play_sim if role == "sim" else play_learner)(participant, keystore, node_enclave)
    except AssertionError:
        traceback.print_exc()
        spin = fsm_spin_share()
        state = "none" if spin is None else f"{spin:.0%} of a CPU while the peer waits"
        if spin is not None and spin > 0.1:
            print(json.dumps({"peer_broke": f"Cyclone's security state machine thread spins ({state})"}), flush=True)
            os._exit(PEER_BROKE)
        print(f"Cyclone's security state machine thread: {state}", file=sys.stderr, flush=True)
        os._exit(1)
    print(json.dumps(played), flush=True)
    # Deleting a secured participant can crash Debian's Cyclone 0.10.2 (SIGSEGV in its teardown,
    # a timer thread clearing memory the interpreter still used: seen in a core dump, in about
    # one case in 250): the run is over and reported, so leave without deleting it.
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
