"""What the Python peers of `dac bench learner` and `dac bench train` share, needing neither
PyTorch nor JAX: their command line, a seeded setup of networks and batch, and the helper
protocol (print {"ready": true}, then answer every "round" line on stdin with one JSON line of
figures; any other line ends it)."""

import argparse
import json
import math
import sys
import time

import numpy as np


def random_setup(obs_size, action_size, hidden, alpha, batch_size, seed):
    """Glorot-initialised networks and a batch (NumPy float32 arrays), for timing."""
    rng = np.random.default_rng(seed)

    def glorot(fan_in, fan_out):
        limit = math.sqrt(6.0 / (fan_in + fan_out))
        return rng.uniform(-limit, limit, (fan_in, fan_out)).astype(np.float32)

    params = {}

    def add(name, inputs, output):
        widths = hidden + [output]
        for suffix, n in inputs:
            params[f"{name}.0.weight{suffix}"] = glorot(n, widths[0])
        for l in range(1, len(widths)):
            params[f"{name}.{l}.weight"] = glorot(widths[l - 1], widths[l])
        for l, w in enumerate(widths):
            params[f"{name}.{l}.bias"] = np.zeros((1, w), np.float32)

    add("policy", [("", obs_size)], 2 * action_size)
    for name in ["q1", "q2", "ratio"]:
        add(name, [("_obs", obs_size), ("_action", action_size)], 1)
    for name in ["v", "v_target", "alpha"]:
        add(name, [("", obs_size)], 1)
    config = {"alpha": alpha, "reward_scale": 5.0, "gamma": 0.99, "tau": 0.005, "learning_rate": 3e-4,
              "alpha_control": 2.0, "alpha_l2": 1e-3, "policy_q": "min"}
    f32 = lambda x: np.asarray(x, np.float32)
    batch = {
        "obs": f32(rng.standard_normal((batch_size, obs_size))),
        "action": f32(rng.uniform(-1.0, 1.0, (batch_size, action_size))),
        "reward": f32(rng.standard_normal((batch_size, 1))),
        "next_obs": f32(rng.standard_normal((batch_size, obs_size))),
        "terminated": f32(rng.uniform(size=(batch_size, 1)) < 0.1),
    }
    return params, config, batch


def helper_args():
    """The bench helper's command line (dac_jax.py's too); alpha as a number or "adaptive"."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--alpha", default="0.5", help="a number or 'adaptive'")
    parser.add_argument("--updates", type=int, default=10, help="updates per round")
    parser.add_argument("--obs-size", type=int, default=17)
    parser.add_argument("--action-size", type=int, default=6)
    parser.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--batch-size", type=int, default=256)
    args = parser.parse_args()
    args.alpha = args.alpha if args.alpha == "adaptive" else float(args.alpha)
    return args


def serve(round_figures):
    """The bench helper protocol: {"ready": true}, then for every "round" line on stdin the dict
    round_figures() returns, as one JSON line; any other line ends it."""
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        if line.strip() != "round":
            break
        print(json.dumps(round_figures()), flush=True)


def timed(run, count, unit="update"):
    """{"ms_per_<unit>": ...} of run(count), which returns once they are done."""
    start = time.perf_counter()
    run(count)
    return {f"ms_per_{unit}": (time.perf_counter() - start) * 1e3 / count}
