"""Every dense MuJoCo task, played through Gymnasium 1.4.0 and through `dac env rollout` from the
same post-reset state with the same actions, gives the same observations, rewards and flags, bit
for bit.

Seeds are drawn per run and printed; set DAC_TEST_SEED to replay one.
"""

import json
import os
import secrets
import subprocess

import gymnasium as gym
import numpy as np
import pytest

from conftest import dac_binary

DENSE_TASKS = [
    "HalfCheetah-v5",
    "Hopper-v5",
    "Walker2d-v5",
    "Ant-v5",
    "Humanoid-v5",
    "HumanoidStandup-v5",
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
]
# Episodes per task are played until this many steps have been compared (tasks that fall early
# get several episodes) or MAX_EPISODES have run.
MIN_STEPS = 1000
MAX_EPISODES = 40
SEGMENT = 25  # steps per action regime


def action_sequence(rng, low, high, steps):
    """Segments of uniform actions over the box, saturated actions at the bounds, and actions up
    to 1.5x the bounds (Gymnasium does not clip them; MuJoCo clamps ctrl internally)."""
    centre, half = (high + low) / 2, (high - low) / 2
    actions = []
    for start in range(0, steps, SEGMENT):
        n = min(SEGMENT, steps - start)
        regime = (start // SEGMENT) % 3
        if regime == 0:
            seg = rng.uniform(low, high, size=(n, len(low)))
        elif regime == 1:
            seg = np.where(rng.random((n, len(low))) < 0.5, low, high)
        else:
            seg = centre + half * rng.uniform(-1.5, 1.5, size=(n, len(low)))
        actions.append(seg)
    return np.concatenate(actions).astype(np.float32)


def gym_episode(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    data = env.unwrapped.data
    init = {"qpos": data.qpos.tolist(), "qvel": data.qvel.tolist()}
    lines = [{"step": 0, "obs": obs.tolist()}]
    for t, action in enumerate(actions, start=1):
        obs, reward, terminated, truncated, _ = env.step(action)
        lines.append(
            {
                "step": t,
                "obs": obs.tolist(),
                "reward": float(reward),
                "terminated": bool(terminated),
                "truncated": bool(truncated),
            }
        )
        if terminated or truncated:
            break
    return init, lines


def dac_episode(tmp_path, task, init, actions):
    actions_file = tmp_path / "actions.csv"
    # repr of the float32 value as a float64 parses back to exactly that float32.
    actions_file.write_text("\n".join(",".join(repr(float(v)) for v in row) for row in actions) + "\n")
    init_file = tmp_path / "init.json"
    init_file.write_text(json.dumps(init))
    out = subprocess.run(
        [dac_binary(), "env", "rollout", "--task", task, "--actions", str(actions_file), "--init-state", str(init_file)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines()]


def first_difference(expected, got):
    """(step, field, largest absolute difference) of the first line that differs, else None."""
    for want, have in zip(expected, got):
        for field in ("obs", "reward", "terminated", "truncated"):
            if want.get(field) != have.get(field):
                a, b = np.asarray(want.get(field), float), np.asarray(have.get(field), float)
                diff = float(np.max(np.abs(a - b))) if a.shape == b.shape else float("inf")
                return want["step"], field, diff
    if len(expected) != len(got):
        return min(len(expected), len(got)), "length", float("inf")
    return None


@pytest.mark.parametrize("task", DENSE_TASKS)
def test_rollout_matches_gymnasium_bit_for_bit(task, tmp_path):
    seed = int(os.environ.get("DAC_TEST_SEED", secrets.randbelow(2**31)))
    print(f"{task}: seed {seed} (replay with DAC_TEST_SEED={seed})")
    rng = np.random.default_rng(seed)
    env = gym.make(task)
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    compared = 0
    for episode in range(MAX_EPISODES):
        actions = action_sequence(rng, low, high, 1000)
        init, expected = gym_episode(env, seed + episode, actions)
        got = dac_episode(tmp_path, task, init, actions[: len(expected) - 1])
        difference = first_difference(expected, got)
        assert difference is None, f"{task} seed {seed} episode {episode}: first difference at step {difference[0]} in {difference[1]}, largest |diff| {difference[2]:.3g}"
        compared += len(expected) - 1
        if compared >= MIN_STEPS:
            break
    ended_by_limit = expected[-1]["truncated"]
    print(f"{task}: {compared} steps over {episode + 1} episodes identical; last episode {'truncated' if ended_by_limit else 'terminated'}")
