"""The JAX peer of `dac bench learner` (dac_jax.py) against the PyTorch reference (dac_reference.py),
which the Rust update is checked against: the same weights, batches and noise, 3 consecutive
updates, every loss, gradient and parameter within the tolerance of test_dac_crosscheck.py (a
relative error of 1e-4). So the bench's JAX figures time the same update as the others.

The noise is clipped to [-2, 2] so that no sample saturates tanh in float32: there log(1 - a^2 +
1e-6) is ill-conditioned (near |u| = 8 one ulp of tanh(u) moves it by up to ~0.1), and PyTorch's and
XLA's tanh differ by that ulp; with an unclipped draw one such row moved a loss by 4.6e-4."""

import numpy as np
import pytest

from conftest import needs_torch

torch = needs_torch()

from dac_jax import DacJax  # noqa: E402 (the imports after the skip)
from bench_helper import random_setup  # noqa: E402
from dac_reference import DacReference  # noqa: E402
from test_dac_crosscheck import TOLERANCE, relative_error  # noqa: E402

ACTION_SIZE = 6


@pytest.mark.parametrize("alpha", [0.5, "adaptive", 1.0, 0.0])
def test_the_jax_update_matches_pytorch(alpha):
    torch.set_num_threads(1)
    params, config, arrays = random_setup(17, ACTION_SIZE, [64, 64], alpha, 64, 0)
    batch = {k: torch.from_numpy(v) for k, v in arrays.items()}
    reference = DacReference(params, config, ACTION_SIZE)
    ported = DacJax({k: np.asarray(v) for k, v in params.items()}, config, ACTION_SIZE)
    generator = torch.Generator().manual_seed(1)
    worst = {"loss": 0.0, "grad": 0.0, "param": 0.0}
    for k in range(3):
        eps = torch.randn((64, ACTION_SIZE), generator=generator).clamp(-2.0, 2.0)
        theirs_losses, theirs_grads = reference.update(batch, eps)
        ours_losses, ours_grads = ported.update({key: v.numpy() for key, v in batch.items()}, eps.numpy())
        assert set(ours_losses) == set(theirs_losses) and set(ours_grads) == set(theirs_grads)
        for name, theirs in theirs_losses.items():
            error = abs(float(ours_losses[name]) - theirs) / max(abs(theirs), 1.0)
            worst["loss"] = max(worst["loss"], error)
            assert error <= TOLERANCE, f"update {k}: {name} loss {float(ours_losses[name])} vs PyTorch {theirs}"
        for name, theirs in theirs_grads.items():
            error = relative_error(np.asarray(ours_grads[name]), theirs)
            worst["grad"] = max(worst["grad"], error)
            assert error <= TOLERANCE, f"update {k}: gradient of {name} off by {error:.2e}"
        for name, theirs in reference.params().items():
            error = relative_error(np.asarray(ported.params[name]), theirs, floor=config["learning_rate"] * theirs.numel() ** 0.5)
            worst["param"] = max(worst["param"], error)
            assert error <= TOLERANCE, f"after update {k}: {name} off by {error:.2e}"
    print(f"alpha {alpha}: worst relative errors {worst}")
