"""The SB3 reference curve (sb3_reference.py) trains the SAC it says it does and evaluates as
`dac train` does: our config's settings reach the model, its entropy coefficient is SB3's tuned
one, and every evaluation is one deterministic episode on an env of its own, every
--eval-interval env steps."""

from conftest import needs_torch

needs_torch()

import sb3_reference  # noqa: E402


def test_the_reference_trains_sb3_sac_with_our_settings_and_evaluates_deterministically():
    args = sb3_reference.parse_args(
        ["--task=Hopper-v5", "--steps=300", "--eval-interval=100", "--learning-starts=100",
         "--hidden", "32", "32", "--batch-size=32", "--learning-rate=1e-3", "--out=unused.csv"]
    )
    model, rows = sb3_reference.train(args)
    assert (model.batch_size, model.learning_starts, model.learning_rate) == (32, 100, 1e-3)
    assert model.ent_coef == "auto" and model.target_entropy == -3.0
    assert [r[0] for r in rows] == [100, 200, 300]
    assert rows[0][2] == 1.0, "SB3's tuned coefficient starts at 1 and has not moved before updates"
    assert rows[2][2] < 1.0, "it is tuned once updates start"
    # The third evaluation, replayed: the same deterministic policy from the same reset seed.
    import gymnasium as gym

    replayed = sb3_reference.evaluate(model, gym.make("Hopper-v5"), args.seed + 1 + 2)
    assert replayed == rows[2][1]
