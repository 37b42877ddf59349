"""Secured nodes against an independent DDS Security implementation: Debian's Cyclone DDS 0.10.2
with its own plugins (secured_cyclone_peer.py, under the venv setup.sh --with-secure-cyclone
makes), each run in a private network namespace. The peer plays the sim against a secured
`dac learner` and the learner against a secured `dac sim`, with keystores `dac security` makes
under both of its governances and one sros2_keystore.sh makes with the openssl command line
(sros2's defaults: its governance, one domain id), and in both handshake roles: DDS Security
derives a participant's GUID from its certificate's subject, and the lower GUID sends the
handshake request, so the peer's enclave name decides who begins."""

import hashlib
import os
import signal
import subprocess
import sys
import warnings

import pytest

from conftest import ROOT, dac_binary
from secured_cyclone_peer import PEER_BROKE

PYTHON = ROOT / ".deps" / "secure-cyclone" / "bin" / "python"
PEER = ROOT / "tests" / "python" / "secured_cyclone_peer.py"


def guid_prefix(keystore, enclave):
    """The first 6 bytes of a secured participant's GUID (DDS Security 9.3.3): a set top bit,
    then the first 47 bits of the SHA-256 of its certificate's subject (DER)."""
    from cryptography import x509

    cert = x509.load_pem_x509_certificate((keystore / "enclaves" / enclave.lstrip("/") / "cert.pem").read_bytes())
    bits = int.from_bytes(hashlib.sha256(cert.subject.public_bytes()).digest()[:6], "big") >> 1
    return (bits | 1 << 47).to_bytes(6, "big")


# (peer's role, peer's enclave, the node's enclave): against each node, once with the node
# beginning the handshake (its GUID the lower) and once with the peer beginning it.
CASES = [
    ("sim", "/dac/peer", "/dac/learner"),
    ("sim", "/dac/peer_1", "/dac/learner"),
    ("learner", "/dac/peer", "/dac/sim"),
    ("learner", "/cyclone/learner", "/dac/sim"),
]


@pytest.fixture(scope="module")
def peer_python():
    if not PYTHON.exists():
        if os.environ.get("DAC_REQUIRE_RCLPY") == "1":
            pytest.fail(f"{PYTHON} is missing: launch_scripts/setup.sh --with-secure-cyclone makes it")
        pytest.skip("no secured Cyclone DDS peer (launch_scripts/setup.sh --with-secure-cyclone)")
    return PYTHON


# How the keystore is made: `dac security` under its governances, or sros2_keystore.sh.
KEYSTORES = ["dac", "dac-sros2", "openssl-sros2"]


def keystore(path, made_by):
    enclaves = sorted({"/dac/learner", "/dac/sim"} | {peer for _, peer, _ in CASES})
    if made_by == "openssl-sros2":
        subprocess.run(["bash", str(PEER.parent / "sros2_keystore.sh"), str(path), "0", *enclaves], check=True, capture_output=True)
        return path
    governance = {"dac": "dac", "dac-sros2": "sros2"}[made_by]
    subprocess.run([dac_binary(), "security", "create-keystore", str(path), "--governance", governance], check=True, capture_output=True)
    for enclave in enclaves:
        subprocess.run([dac_binary(), "security", "create-enclave", str(path), enclave], check=True, capture_output=True)
    return path


@pytest.mark.parametrize("made_by", KEYSTORES)
def test_the_cases_cover_both_handshake_roles_against_each_node(tmp_path, made_by):
    keys = keystore(tmp_path / "keystore", made_by)
    begins = [guid_prefix(keys, node) < guid_prefix(keys, peer) for _, peer, node in CASES]
    assert begins == [True, False, True, False], begins


def peer_broke(done):
    """Why the Cyclone peer itself broke in a finished run, None if it did not. Debian's Cyclone
    0.10.2 does now and then, more often on a loaded CPU: its security state machine's timer
    heap gets corrupted, and the thread that runs it crashes (SIGSEGV in
    ddsrt_fibheap_extract_min, from a core dump) or loops for good there (the peer finds that
    itself: secured_cyclone_peer.fsm_spin_share). Such a run checked nothing of the nodes."""
    if done.returncode == -signal.SIGSEGV:
        return "crashed (SIGSEGV)"
    if done.returncode == PEER_BROKE:
        return "froze: " + done.stdout.strip().splitlines()[-1]
    return None


@pytest.mark.parametrize("made_by", KEYSTORES)
@pytest.mark.parametrize("role,peer_enclave,node_enclave", CASES)
def test_a_secured_cyclone_peer_steps_with_the_secured_nodes(tmp_path, peer_python, made_by, role, peer_enclave, node_enclave):
    keys = keystore(tmp_path / "keystore", made_by)
    script = f'ip link set lo up && exec "{peer_python}" "{PEER}" {role} "{keys}" {peer_enclave} {node_enclave}'

    # A run in which the peer broke is run once more with a fresh peer (and nodes): the case is
    # skipped, with what the peer printed, only if that one breaks too.
    for attempt in (1, 2):
        done = subprocess.run(["unshare", "-n", "sh", "-c", script], cwd=PEER.parent, capture_output=True, text=True, timeout=120)
        broke = peer_broke(done)
        if broke is None:
            break
        warnings.warn(f"run {attempt}: the Cyclone peer {broke}; it checked nothing of the nodes")
    else:
        pytest.skip(f"the Cyclone peer {broke} in both runs: " + (done.stdout + done.stderr)[-2000:])
    assert done.returncode == 0, done.stdout + done.stderr
    print(done.stdout, file=sys.stderr)
