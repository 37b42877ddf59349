"""`dac debug probe` against an independent computation from the checkpoint's files: a short
`dac train` run on the maze (DAC, alpha 0.5) leaves a checkpoint, which numpy reads with
safetensors and evaluates in float64.

What the probe computes without sampling (V, the buffer term, alpha) must agree to float32
precision. What it averages over samples of the policy (entropy, log R - log alpha, the mean
action) is compared with the exact expectations, by 40 x 40-point Gauss-Hermite quadrature
over the policy's Gaussian, within 5 standard errors of the probe's sample mean per state.
"""

import csv
import subprocess

import numpy as np
import pytest
import safetensors.numpy

from conftest import dac_binary

ALPHA = 0.5
SAMPLES = 400
STATES = 48


def mlp(w, name, *inputs):
    """ReLU MLP as the checkpoint names its layers (two-input nets split the first layer)."""
    if len(inputs) == 1:
        h = inputs[0] @ w[f"{name}.0.weight"]
    else:
        h = inputs[0] @ w[f"{name}.0.weight_obs"] + inputs[1] @ w[f"{name}.0.weight_action"]
    h = np.maximum(h + w[f"{name}.0.bias"], 0)
    h = np.maximum(h @ w[f"{name}.1.weight"] + w[f"{name}.1.bias"], 0)
    return h @ w[f"{name}.2.weight"] + w[f"{name}.2.bias"]


def policy(w, obs):
    head = mlp(w, "policy", obs)
    half = head.shape[1] // 2
    return head[:, :half], np.clip(head[:, half:], -20.0, 2.0)


def log_pi(mu, log_sigma, u):
    """log pi of a = tanh(u), the authors' squash correction included."""
    z = (u - mu) / np.exp(log_sigma)
    gaussian = -0.5 * z**2 - log_sigma - 0.5 * np.log(2 * np.pi)
    return (gaussian - np.log(1 - np.tanh(u) ** 2 + 1e-6)).sum(axis=1)


def ratio_log(w, obs, action):
    r = 1 / (1 + np.exp(-mlp(w, "ratio", obs, action)[:, 0]))
    return np.log(r + 1e-20)


@pytest.fixture(scope="module")
def probed(tmp_path_factory):
    root = tmp_path_factory.mktemp("probe")
    run = root / "run"
    subprocess.run(
        [dac_binary(), "train", "--task", "FourRoomMaze-v0", "--steps", "1300", "--seed", "3", "--out", str(run), "--quiet"],
        check=True,
        capture_output=True,
    )
    out = root / "probe.csv"
    subprocess.run(
        [dac_binary(), "debug", "probe", str(run), "--out", str(out), "--samples", str(SAMPLES), "--seed", "1"],
        check=True,
        capture_output=True,
    )
    with open(out) as f:
        rows = list(csv.DictReader(f))
    weights = {k: v.astype(np.float64) for k, v in safetensors.numpy.load_file(run / "checkpoint" / "learner.safetensors").items()}
    replay = safetensors.numpy.load_file(run / "checkpoint" / "replay.safetensors")
    return rows, weights, replay, run


def test_one_row_per_buffer_transition_oldest_first(probed):
    rows, _, replay, _ = probed
    assert len(rows) == len(replay["observation"]) == 1300
    assert [int(r["step"]) for r in rows[:3]] == [0, 1, 2]
    for row, obs, action in zip(rows, replay["observation"], replay["action"]):
        assert [float(row["obs_0"]), float(row["obs_1"])] == pytest.approx(obs.tolist(), abs=1e-6)
        assert [float(row["action_0"]), float(row["action_1"])] == pytest.approx(action.tolist(), abs=1e-6)


def test_the_values_without_sampling_match(probed):
    rows, w, replay, _ = probed
    obs = replay["observation"].astype(np.float64)
    a_d = replay["action"].astype(np.float64)
    v = mlp(w, "v", obs)[:, 0]
    mu, log_sigma = policy(w, obs)
    u_d = np.arctanh(a_d - np.sign(a_d) * 1e-3)
    buffer_term = np.clip(ratio_log(w, obs, a_d) - np.log(ALPHA) - log_pi(mu, log_sigma, u_d), -2, 2)
    column = lambda name: np.array([float(r[name]) for r in rows])
    np.testing.assert_allclose(column("v"), v, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(column("buffer_term"), buffer_term, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(column("alpha"), ALPHA)
    mixed = ALPHA * column("pi_term") + (1 - ALPHA) * column("buffer_term")
    np.testing.assert_allclose(column("intrinsic"), mixed, rtol=1e-5, atol=1e-5)


def test_the_sampled_figures_match_their_expectations(probed):
    rows, w, replay, _ = probed
    picked = np.linspace(0, len(rows) - 1, STATES).astype(int)
    obs = replay["observation"][picked].astype(np.float64)
    mu, log_sigma = policy(w, obs)
    # Quadrature nodes for u ~ N(mu, sigma^2) per state: 40 x 40 points on the two dimensions.
    x, weights = np.polynomial.hermite.hermgauss(40)
    x1, x2 = np.meshgrid(x, x, indexing="ij")
    p = (np.outer(weights, weights) / np.pi).ravel()
    z = np.stack([x1.ravel(), x2.ravel()], axis=1) * np.sqrt(2)
    for k, i in enumerate(picked):
        u = mu[k] + np.exp(log_sigma[k]) * z
        s = np.repeat(obs[k : k + 1], len(u), axis=0)
        figures = {
            "entropy": -log_pi(np.repeat(mu[k : k + 1], len(u), 0), np.repeat(log_sigma[k : k + 1], len(u), 0), u),
            "log_ratio": ratio_log(w, s, np.tanh(u)) - np.log(ALPHA),
            "mean_action_0": np.tanh(u[:, 0]),
            "mean_action_1": np.tanh(u[:, 1]),
        }
        for name, values in figures.items():
            mean = float(p @ values)
            sd = float(np.sqrt(max(p @ values**2 - mean**2, 0.0)))
            ours = float(rows[i][name])
            assert abs(ours - mean) <= 5 * sd / np.sqrt(SAMPLES) + 1e-5, (name, i, ours, mean, sd)


def test_a_states_file_leaves_the_buffer_columns_empty(probed, tmp_path):
    _, w, _, run = probed
    states = tmp_path / "states.csv"
    states.write_text("10.5,20.5\n90.5,90.5\n")
    out = tmp_path / "probe.csv"
    subprocess.run([dac_binary(), "debug", "probe", str(run), "--states", str(states), "--out", str(out)], check=True, capture_output=True)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert [(r["obs_0"], r["obs_1"]) for r in rows] == [("10.5", "20.5"), ("90.5", "90.5")]
    v = mlp(w, "v", np.array([[10.5, 20.5], [90.5, 90.5]]))[:, 0]
    np.testing.assert_allclose([float(r["v"]) for r in rows], v, rtol=1e-4, atol=1e-4)
    for r in rows:
        assert r["episode"] == r["action_0"] == r["buffer_term"] == r["intrinsic"] == ""
    states.write_text("10.5,nan\n")
    bad = subprocess.run([dac_binary(), "debug", "probe", str(run), "--states", str(states), "--out", str(out)], capture_output=True, text=True)
    assert bad.returncode != 0 and "state 1 is not finite" in bad.stderr, bad.stderr
