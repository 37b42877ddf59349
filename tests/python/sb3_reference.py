"""Stable-Baselines3's SAC as a reference curve for `dac experiment` (experiments/half_cheetah.toml).

It trains with sac_peers.py's settings (the networks, batch, learning rate, gamma, tau and
learning start of our config) and SB3's own entropy tuning (ent_coef "auto", target entropy
-dim(A)), and evaluates the way `dac train` does: after every --eval-interval env steps, one
episode of the deterministic policy on an env of its own. The CSV it writes (env_steps,
eval_return, ent_coef) is what an experiment file's [[references]] reads.

    .venv/bin/python tests/python/sb3_reference.py --seed 0 --steps 100000 \\
        --out results/half_cheetah/sb3_sac_seed_0.csv

SB3 acts uniformly at random until learning_starts, where its updates start; `dac train` starts
its updates at the same step but acts at random through the task's warm-up (10000 steps on
HalfCheetah).
"""

import argparse
import csv
import os

import sac_peers


def evaluate(model, env, seed):
    """One episode with the deterministic action; its return."""
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        done = terminated or truncated
    return total


def make_model(args):
    import gymnasium as gym
    from stable_baselines3 import SAC

    kwargs = {**sac_peers.settings(args), "ent_coef": "auto"}
    return SAC("MlpPolicy", gym.make(args.task), seed=args.seed, verbose=0, device="cpu", **kwargs)


def train(args):
    """Trains for args.steps, evaluating every args.eval_interval; the rows of the CSV."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(args.threads)
    model = make_model(args)
    eval_env = gym.make(args.task)
    rows = []

    def evaluate_if_due(model):
        last = rows[-1][0] if rows else 0
        if model.num_timesteps % args.eval_interval == 0 and model.num_timesteps > last:
            ent_coef = float(torch.exp(model.log_ent_coef.detach()))
            episode_seed = args.seed + 1 + len(rows)
            rows.append((model.num_timesteps, evaluate(model, eval_env, episode_seed), ent_coef))

    class Evaluate(BaseCallback):
        # At a rollout's start the previous step's update is done, as `dac train` evaluates.
        def _on_rollout_start(self):
            evaluate_if_due(self.model)

        def _on_step(self):
            return True

    model.learn(args.steps, callback=Evaluate())
    evaluate_if_due(model)  # the last step, which no rollout follows
    return model, rows


def parse_args(argv=None):
    parser = argparse.ArgumentParser()
    sac_peers.add_settings_arguments(parser)
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--eval-interval", type=int, default=1000)
    parser.add_argument("--out", required=True, help="the CSV to write")
    args = parser.parse_args(argv)
    args.reward_scale = 1.0  # read by sac_peers.settings, whose fixed ent_coef is replaced here
    return args


def main():
    args = parse_args()
    _, rows = train(args)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    staging = args.out + ".partial"
    with open(staging, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["env_steps", "eval_return", "ent_coef"])
        writer.writerows(rows)
    os.replace(staging, args.out)


if __name__ == "__main__":
    main()
