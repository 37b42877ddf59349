"""The Rust DAC update against the independent PyTorch one (dac_reference.py), on the native backend
in every mode and on the candle one in the adaptive mode (the in-tree cross-check holds candle to
native in every mode).

`dac debug trace` writes the initial weights, and for each of 5 consecutive updates the batch,
the policy noise, the losses, every gradient and every parameter after the step (HalfCheetah
sizes, 256-256 networks, batch 256). The PyTorch reference starts from the same weights, is fed
the same batches and noise, and must agree on every loss, every gradient and every parameter
after every update, to a relative error of at most 1e-4: per loss relative to max(|theirs|, 1);
per gradient |ours - theirs| / |theirs| in the Euclidean norm; per parameter tensor the same,
except that the norm it is relative to is at least that of one Adam step (lr on every element),
the scale at which parameters change: a zero-initialised bias crossing zero after a few steps is
otherwise compared relative to almost nothing.
"""

import json
import subprocess

import pytest
import safetensors.numpy
import torch

from conftest import dac_binary
from dac_reference import DacReference

TOLERANCE = 1e-4
UPDATES = 5
LOSS_KEYS = {"q1": "q1_loss", "q2": "q2_loss", "v": "v_loss", "policy": "policy_loss", "ratio": "ratio_loss", "alpha": "alpha_loss"}


def relative_error(ours, theirs, floor=1e-12):
    ours, theirs = torch.as_tensor(ours, dtype=torch.float64), theirs.to(torch.float64)
    return float(torch.linalg.norm(ours - theirs) / max(float(torch.linalg.norm(theirs)), floor))


@pytest.mark.parametrize("alpha,policy_q,backend", [("0.5", "min", "native"), ("adaptive", "min", "native"), ("1", "min", "native"),
                                                    ("0", "min", "native"), ("0.5", "q1", "native"), ("adaptive", "min", "candle")])
def test_every_loss_gradient_and_parameter_matches_pytorch(tmp_path, alpha, policy_q, backend):
    torch.set_num_threads(1)
    subprocess.run([dac_binary(), "debug", "trace", "--out", str(tmp_path), "--alpha", alpha, "--policy-q", policy_q,
                    "--updates", str(UPDATES), "--backend", backend], check=True)
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["adam_epsilon"] == "pytorch"
    initial = safetensors.numpy.load_file(tmp_path / "initial.safetensors")
    reference = DacReference(initial, config, config["action_size"])

    expected_nets = {"policy", "q1", "q2", "v", "v_target"} | ({"ratio"} if alpha in ("0.5", "adaptive") else set()) | ({"alpha"} if alpha == "adaptive" else set())
    assert {name.split(".")[0] for name in initial} == expected_nets

    worst = {"loss": 0.0, "grad": 0.0, "param": 0.0}
    for k in range(UPDATES):
        trace = safetensors.numpy.load_file(tmp_path / f"update_{k}.safetensors")
        ours = json.loads((tmp_path / f"update_{k}.json").read_text())
        batch = {key: torch.tensor(trace[f"batch.{key}"]) for key in ["obs", "action", "reward", "next_obs", "terminated"]}
        losses, grads = reference.update(batch, torch.tensor(trace["eps"]))

        for name, theirs in losses.items():
            error = abs(ours[LOSS_KEYS[name]] - theirs) / max(abs(theirs), 1.0)
            worst["loss"] = max(worst["loss"], error)
            assert error <= TOLERANCE, f"update {k}: {name} loss {ours[LOSS_KEYS[name]]} vs PyTorch {theirs}"
        ours_grads = {key[len("grad."):] for key in trace if key.startswith("grad.")}
        assert ours_grads == set(grads), "the same parameters are trained on both sides"
        for name, theirs in grads.items():
            error = relative_error(trace[f"grad.{name}"], theirs)
            worst["grad"] = max(worst["grad"], error)
            assert error <= TOLERANCE, f"update {k}: gradient of {name} off by {error:.2e}"
        for name, theirs in reference.params().items():
            error = relative_error(trace[f"param.{name}"], theirs, floor=config["learning_rate"] * theirs.numel() ** 0.5)
            worst["param"] = max(worst["param"], error)
            assert error <= TOLERANCE, f"after update {k}: {name} off by {error:.2e}"
    print(f"alpha {alpha} policy_q {policy_q} backend {backend}: worst relative errors {worst}")


def test_the_check_notices_a_wrong_gradient(tmp_path):
    """A reference with a different discount must disagree: the comparison has teeth."""
    subprocess.run([dac_binary(), "debug", "trace", "--out", str(tmp_path), "--updates", "1"], check=True)
    config = json.loads((tmp_path / "config.json").read_text())
    config["gamma"] = 0.98
    reference = DacReference(safetensors.numpy.load_file(tmp_path / "initial.safetensors"), config, config["action_size"])
    trace = safetensors.numpy.load_file(tmp_path / "update_0.safetensors")
    batch = {key: torch.tensor(trace[f"batch.{key}"]) for key in ["obs", "action", "reward", "next_obs", "terminated"]}
    _, grads = reference.update(batch, torch.tensor(trace["eps"]))
    assert relative_error(trace["grad.q1.2.weight"], grads["q1.2.weight"]) > 10 * TOLERANCE
