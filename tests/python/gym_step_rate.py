"""Gymnasium's env.step rate on one task, for `dac bench env`.

Runs as a helper process so that its rounds interleave with the Rust rounds: it builds the env
and the actions, prints {"ready": true}, then for every "round" line on stdin times one pass over
the actions and prints {"steps_per_s": ...}. Uniform random actions are drawn before timing;
resets on episode end are timed, as in the Rust loop. Time is the thread's CPU time, as on the
Rust side.
"""

import argparse
import json
import sys
import time

import gymnasium as gym
import numpy as np


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--task", required=True)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = gym.make(args.task)
    rng = np.random.default_rng(args.seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, size=(args.steps, len(low))).astype(np.float32)
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        if line.strip() != "round":
            break
        start = time.thread_time()
        env.reset(seed=args.seed)
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        print(json.dumps({"steps_per_s": args.steps / (time.thread_time() - start)}), flush=True)


if __name__ == "__main__":
    main()
