"""The Rust DAC update against two independent implementations: the jax.jit one (dac_jax.py) and
the PyTorch one (dac_reference.py), on the native backend in every mode and on the candle one in
the adaptive mode (the in-tree cross-check holds candle to native in every mode). JAX's side runs
in every test run; PyTorch's where PyTorch is installed (`launch_scripts/test.sh --with-torch`).

`dac debug trace` writes the initial weights, and for each of 5 consecutive updates the batch,
the policy noise, the losses, every gradient and every parameter after the step (HalfCheetah
sizes, 256-256 networks, batch 256). The reference starts from the same weights, is fed the same
batches and noise, and must agree on every loss, every gradient and every parameter after every
update, to a relative error of at most 1e-4: per loss relative to max(|theirs|, 1); per gradient
|ours - theirs| / |theirs| in the Euclidean norm, where |theirs| is at least that gradient's RMS
norm over the 5 updates; per parameter tensor the same, except that the norm it is relative to
is at least that of one Adam step (lr on every element), the scale at which parameters change. A
bias (or its gradient) crossing zero is otherwise compared relative to almost nothing.
"""

import json
import subprocess

import numpy as np
import pytest
import safetensors.numpy

from conftest import dac_binary, needs_torch

TOLERANCE = 1e-4
UPDATES = 5
LOSS_KEYS = {"q1": "q1_loss", "q2": "q2_loss", "v": "v_loss", "policy": "policy_loss", "ratio": "ratio_loss", "alpha": "alpha_loss"}
BATCH_KEYS = ["obs", "action", "reward", "next_obs", "terminated"]


def relative_error(ours, theirs, floor=1e-12):
    ours, theirs = np.asarray(ours, dtype=np.float64), np.asarray(theirs, dtype=np.float64)
    return float(np.linalg.norm(ours - theirs) / max(float(np.linalg.norm(theirs)), floor))


class JaxSide:
    """dac_jax.DacJax behind the comparison's interface: numpy in, floats and numpy arrays out. It
    runs in float64, so it is the exact update that ours, in float32, approximates: XLA's float32
    tanh is a few ulps off others', and where a sample saturates tanh, log(1 - a^2 + 1e-6) makes
    that a 1e-4 difference in the policy's gradient (float32 against float32: 7e-5 seen)."""

    def __init__(self, initial, config):
        import jax

        from dac_jax import DacJax

        self.x64 = lambda: jax.enable_x64(True)
        with self.x64():
            self.dac = DacJax(as_float64(initial), config, config["action_size"])

    def update(self, batch, eps):
        with self.x64():
            losses, grads = self.dac.update(as_float64(batch), eps.astype(np.float64))
        return {k: float(v) for k, v in losses.items()}, {k: np.asarray(v) for k, v in grads.items()}

    def params(self):
        return {k: np.asarray(v) for k, v in self.dac.params.items()}


def as_float64(arrays):
    return {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}


class TorchSide:
    """dac_reference.DacReference behind the same interface."""

    def __init__(self, initial, config):
        self.torch = needs_torch()
        self.torch.set_num_threads(1)
        from dac_reference import DacReference

        self.dac = DacReference(initial, config, config["action_size"])

    def update(self, batch, eps):
        as_tensor = self.torch.tensor
        losses, grads = self.dac.update({k: as_tensor(v) for k, v in batch.items()}, as_tensor(eps))
        return losses, {k: v.numpy() for k, v in grads.items()}

    def params(self):
        return {k: v.detach().numpy() for k, v in self.dac.params().items()}


REFERENCES = {"jax": JaxSide, "pytorch": TorchSide}


def gradient_scales(steps):
    """Each gradient's scale over the traced updates: the RMS of its norm. A gradient is compared
    relative to at least that, so that one crossing zero at some update (an output bias's, a mean
    of residuals that cancel to 1e-3 of their size) is not compared relative to almost nothing:
    there the order of the float32 sum, which is XLA's own, decides the digits compared."""
    names = [key[len("grad."):] for key in steps[0] if key.startswith("grad.")]
    return {name: float(np.sqrt(np.mean([np.sum(np.asarray(step[f"grad.{name}"], np.float64) ** 2) for step in steps]))) for name in names}


def trace(tmp_path, *args):
    """`dac debug trace` into tmp_path; its config and initial weights."""
    subprocess.run([dac_binary(), "debug", "trace", "--out", str(tmp_path), *args], check=True)
    config = json.loads((tmp_path / "config.json").read_text())
    return config, safetensors.numpy.load_file(tmp_path / "initial.safetensors")


@pytest.mark.parametrize("reference", REFERENCES)
@pytest.mark.parametrize("alpha,policy_q,backend", [("0.5", "min", "native"), ("adaptive", "min", "native"), ("1", "min", "native"),
                                                    ("0", "min", "native"), ("0.5", "q1", "native"), ("adaptive", "min", "candle")])
def test_every_loss_gradient_and_parameter_matches_the_reference(tmp_path, alpha, policy_q, backend, reference):
    config, initial = trace(tmp_path, "--alpha", alpha, "--policy-q", policy_q, "--updates", str(UPDATES), "--backend", backend)
    assert config["adam_epsilon"] == "pytorch"
    theirs_side = REFERENCES[reference](initial, config)

    expected_nets = {"policy", "q1", "q2", "v", "v_target"} | ({"ratio"} if alpha in ("0.5", "adaptive") else set()) | ({"alpha"} if alpha == "adaptive" else set())
    assert {name.split(".")[0] for name in initial} == expected_nets

    steps = [safetensors.numpy.load_file(tmp_path / f"update_{k}.safetensors") for k in range(UPDATES)]
    grad_scale = gradient_scales(steps)
    worst = {"loss": 0.0, "grad": 0.0, "param": 0.0}
    for k, step in enumerate(steps):
        ours = json.loads((tmp_path / f"update_{k}.json").read_text())
        losses, grads = theirs_side.update({key: step[f"batch.{key}"] for key in BATCH_KEYS}, step["eps"])

        for name, theirs in losses.items():
            error = abs(ours[LOSS_KEYS[name]] - theirs) / max(abs(theirs), 1.0)
            worst["loss"] = max(worst["loss"], error)
            assert error <= TOLERANCE, f"update {k}: {name} loss {ours[LOSS_KEYS[name]]} vs {reference} {theirs}"
        ours_grads = {key[len("grad."):] for key in step if key.startswith("grad.")}
        assert ours_grads == set(grads), "the same parameters are trained on both sides"
        for name, theirs in grads.items():
            error = relative_error(step[f"grad.{name}"], theirs, floor=grad_scale[name])
            worst["grad"] = max(worst["grad"], error)
            assert error <= TOLERANCE, f"update {k}: gradient of {name} off by {error:.2e}"
        for name, theirs in theirs_side.params().items():
            error = relative_error(step[f"param.{name}"], theirs, floor=config["learning_rate"] * theirs.size ** 0.5)
            worst["param"] = max(worst["param"], error)
            assert error <= TOLERANCE, f"after update {k}: {name} off by {error:.2e}"
    print(f"{reference}: alpha {alpha} policy_q {policy_q} backend {backend}: worst relative errors {worst}")


@pytest.mark.parametrize("reference", REFERENCES)
def test_the_check_notices_a_wrong_gradient(tmp_path, reference):
    """A reference with a different discount must disagree: the comparison has teeth."""
    config, initial = trace(tmp_path, "--updates", "1")
    config["gamma"] = 0.98
    theirs_side = REFERENCES[reference](initial, config)
    step = safetensors.numpy.load_file(tmp_path / "update_0.safetensors")
    _, grads = theirs_side.update({key: step[f"batch.{key}"] for key in BATCH_KEYS}, step["eps"])
    assert relative_error(step["grad.q1.2.weight"], grads["q1.2.weight"]) > 10 * TOLERANCE
