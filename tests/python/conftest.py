"""Shared helpers for the checks against third-party implementations."""

import os
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]


def dac_binary():
    """The `dac` binary under test: $DAC_BIN, else the dev build the test command makes."""
    path = pathlib.Path(os.environ.get("DAC_BIN", ROOT / "target" / "debug" / "dac"))
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: build it first (launch_scripts/test.sh does)")
    return str(path)
