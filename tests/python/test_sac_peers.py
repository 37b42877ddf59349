"""The SAC peers of `dac bench train` (sac_peers.py) train what the bench says they train: the
settings it passes reach each library's model, the networks have the widths asked for, the
entropy coefficient stays fixed, and updates start after learning_starts, one per env step. So
the bench times SB3 and SBX doing the same work per step as `dac train --algo sac`, less the V
network that only the authors' SAC trains."""

import numpy as np
import pytest

from conftest import needs_torch

needs_torch()

import sac_peers  # noqa: E402

OBS, ACTION = 17, 6  # HalfCheetah-v5


def layer_shapes_sb3(module):
    import torch

    return [tuple(m.weight.shape[::-1]) for m in module.modules() if isinstance(m, torch.nn.Linear)]


def layer_shapes_sbx(params):
    """(inputs, outputs) of every dense kernel in a flax parameter tree, in layer order."""
    shapes = []

    def walk(tree):
        for key in sorted(tree, key=lambda k: (len(k), k)):
            value = tree[key]
            if key == "kernel":
                shapes.append(tuple(np.shape(value)))
            elif hasattr(value, "keys"):
                walk(value)

    walk(params)
    return shapes


def critic_shapes(library, model):
    if library == "sb3":
        return [layer_shapes_sb3(q) for q in model.critic.q_networks]
    params = model.policy.qf_state.params["params"]
    # SBX vmaps one critic over its ensemble: every kernel has a leading axis of n_critics.
    shapes = layer_shapes_sbx(params)
    return [[s[1:] for s in shapes]] * shapes[0][0]


def actor_shapes(library, model):
    if library == "sb3":
        return layer_shapes_sb3(model.actor)
    return layer_shapes_sbx(model.policy.actor_state.params["params"])


@pytest.mark.parametrize("library", sac_peers.LIBRARIES)
def test_the_peers_train_the_benchmarked_sac(library):
    args = sac_peers.parse_args(
        [f"--library={library}", "--learning-starts=100", "--start-at=150", "--hidden", "32", "48",
         "--batch-size=64", "--learning-rate=1e-3", "--gamma=0.98", "--tau=0.01", "--reward-scale=4"]
    )
    model = sac_peers.make_model(args)
    assert (model.batch_size, model.gamma, model.tau, model.learning_starts) == (64, 0.98, 0.01, 100)
    assert (model.train_freq.frequency, model.gradient_steps) == (1, 1)
    assert model.learning_rate == pytest.approx(1e-3)

    model.learn(100)
    assert model._n_updates == 0, "updates before learning_starts"
    model.learn(50, reset_num_timesteps=False)
    assert model._n_updates == 50, "one update per env step after learning_starts"

    hidden = [(OBS, 32), (32, 48)]
    actor = actor_shapes(library, model)
    assert actor[:2] == hidden
    assert sorted(actor[2:]) == [(48, ACTION), (48, ACTION)], "mean and log std heads"
    critics = critic_shapes(library, model)
    assert len(critics) == 2
    for critic in critics:
        assert critic == [(OBS + ACTION, 32), (32, 48), (48, 1)]
    # The entropy coefficient is fixed at 1 / reward_scale, not learnt.
    if library == "sb3":
        assert model.ent_coef_optimizer is None
        assert model.ent_coef_tensor.item() == pytest.approx(0.25)
    else:
        assert type(model.ent_coef).__name__ == "ConstantEntropyCoef"
        assert model.ent_coef.ent_coef_init == pytest.approx(0.25)
