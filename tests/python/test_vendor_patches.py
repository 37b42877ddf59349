"""vendor/ holds ros2-client and rustdds as crates.io released them with the changes
vendor/README.md describes, and vendor/patches/ holds each change as a diff against that release.
Checked here: the release (downloaded from crates.io, its checksum the registry's), with every
patch of its crate applied in order, is exactly the vendored source, so that no change goes
without its patch and no patch says other than the code."""

import hashlib
import json
import pathlib
import subprocess
import tarfile
import urllib.request

import pytest

from conftest import ROOT

VENDOR = ROOT / "vendor"
PATCHES = VENDOR / "patches"
# Downloaded once, beside the build.
CACHE = ROOT / "target" / "crates"
CRATES = {"rustdds": "0.15.1", "ros2-client": "0.12.1"}


def index_path(name):
    """The crate's file in crates.io's sparse index (https://doc.rust-lang.org/cargo/reference/registry-index.html)."""
    return f"{name[:2]}/{name[2:4]}/{name}" if len(name) > 3 else f"3/{name[0]}/{name}"


def registry_checksum(name, version):
    with urllib.request.urlopen(f"https://index.crates.io/{index_path(name)}", timeout=60) as response:
        for line in response.read().decode().splitlines():
            entry = json.loads(line)
            if entry["vers"] == version:
                return entry["cksum"]
    raise LookupError(f"{name} {version} is not in crates.io's index")


def release(name, version, into):
    """The crate's release unpacked under `into`, its .crate checked against the index."""
    CACHE.mkdir(parents=True, exist_ok=True)
    archive = CACHE / f"{name}-{version}.crate"
    if not archive.exists():
        url = f"https://static.crates.io/crates/{name}/{name}-{version}.crate"
        with urllib.request.urlopen(url, timeout=60) as response:
            data = response.read()
        partial = archive.with_suffix(".part")
        partial.write_bytes(data)
        partial.rename(archive)
    digest = hashlib.sha256(archive.read_bytes()).hexdigest()
    expected = registry_checksum(name, version)
    if digest != expected:
        archive.unlink()
        raise AssertionError(f"{archive.name}: sha256 {digest}, the registry says {expected}")
    with tarfile.open(archive) as crate:
        crate.extractall(into, filter="data")
    return into / f"{name}-{version}"


def files(tree):
    return {p.relative_to(tree): p.read_bytes() for p in sorted(tree.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("name", sorted(CRATES))
def test_the_release_with_its_patches_is_the_vendored_source(name, tmp_path):
    version = CRATES[name]
    source = release(name, version, tmp_path)
    patches = sorted(PATCHES.glob(f"{name}-*.patch"))
    assert patches, f"no patch for {name} in {PATCHES}"
    for patch in patches:
        # git apply needs no repository (tmp_path is in none); a patch that does not apply
        # cleanly to the release and the patches before it fails here.
        applied = subprocess.run(["git", "apply", "--verbose", str(patch)], cwd=source, capture_output=True, text=True)
        assert applied.returncode == 0, f"{patch.name} does not apply:\n{applied.stderr}"
    # The vendored copy keeps src/ whole; its manifest drops the release's examples, tests and
    # dev-dependencies (vendor/README.md), so only src/ must be equal.
    patched, vendored = files(source / "src"), files(VENDOR / name / "src")
    for path in sorted(set(vendored) - set(patched)):
        pytest.fail(f"vendor/{name}/src/{path} is not in the release: no patch adds it")
    dropped = sorted(set(patched) - set(vendored))
    # ros2-client's binaries (src/bin/) are left out of the vendored copy with its manifest's
    # [[bin]] entries.
    assert all(p.parts[0] == "bin" for p in dropped), f"in the release, not vendored: {dropped}"
    differing = [str(p) for p in sorted(vendored) if patched[p] != vendored[p]]
    assert not differing, f"vendor/{name}/src differs from the release with its patches in: {differing}"


def test_every_patch_belongs_to_a_vendored_crate_and_marks_each_place_it_changes():
    for patch in sorted(PATCHES.iterdir()):
        assert patch.suffix == ".patch", patch.name
        assert any(patch.name.startswith(f"{name}-") for name in CRATES), patch.name
        # Each hunk adds the marker that names the patch, so a reader of the vendored source
        # finds every patched place (grep "dac: vendor/patches").
        marker = f"// dac: vendor/patches/{patch.name} (vendor/README.md)"
        hunks = patch.read_text().split("\n@@ ")[1:]
        assert hunks, patch.name
        for hunk in hunks:
            added = [line[1:].strip() for line in hunk.splitlines() if line.startswith("+")]
            assert marker in added, f"{patch.name}: a hunk without its marker:\n@@ {hunk[:300]}"
