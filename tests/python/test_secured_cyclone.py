"""Secured nodes against an independent DDS Security implementation: Debian's Cyclone DDS 0.10.2
with its own plugins (secured_cyclone_peer.py, under the venv setup.sh --with-secure-cyclone
makes), each run in a private network namespace. The peer plays the sim against a secured
`dac learner` and the learner against a secured `dac sim`, with keystores `dac security` makes
under both of its governances, and in both handshake roles: DDS Security derives a participant's
GUID from its certificate's subject, and the lower GUID sends the handshake request, so the
peer's enclave name decides who begins."""

import hashlib
import os
import subprocess
import sys

import pytest

from conftest import ROOT, dac_binary

PYTHON = ROOT / ".deps" / "secure-cyclone" / "bin" / "python"
PEER = ROOT / "tests" / "python" / "secured_cyclone_peer.py"


def guid_prefix(enclave):
    """The first 6 bytes of a secured participant's GUID (DDS Security 9.3.3): a set top bit,
    then the first 47 bits of the SHA-256 of its certificate's subject (DER, CN=enclave)."""
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, enclave)]).public_bytes()
    bits = int.from_bytes(hashlib.sha256(subject).digest()[:6], "big") >> 1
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


def keystore(path, governance):
    subprocess.run([dac_binary(), "security", "create-keystore", str(path), "--governance", governance], check=True, capture_output=True)
    for enclave in {"/dac/learner", "/dac/sim"} | {peer for _, peer, _ in CASES}:
        subprocess.run([dac_binary(), "security", "create-enclave", str(path), enclave], check=True, capture_output=True)
    return path


def test_the_cases_cover_both_handshake_roles_against_each_node():
    begins = [guid_prefix(node) < guid_prefix(peer) for _, peer, node in CASES]
    assert begins == [True, False, True, False], begins


@pytest.mark.parametrize("governance", ["dac", "sros2"])
@pytest.mark.parametrize("role,peer_enclave,node_enclave", CASES)
def test_a_secured_cyclone_peer_steps_with_the_secured_nodes(tmp_path, peer_python, governance, role, peer_enclave, node_enclave):
    keys = keystore(tmp_path / "keystore", governance)
    script = f'ip link set lo up && exec "{peer_python}" "{PEER}" {role} "{keys}" {peer_enclave} {node_enclave}'
    done = subprocess.run(["unshare", "-n", "sh", "-c", script], cwd=PEER.parent, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    print(done.stdout, file=sys.stderr)
