"""Stable-Baselines3's SAC (PyTorch) and SBX's (JAX), the peers of `dac bench train`.

Each trains on Gymnasium's task with the settings `dac bench train` passes from its own config
(batch size, hidden widths, learning rate, gamma, tau; the defaults below are the authors'), one
update per env step, random actions and no updates for the first `learning_starts` steps, and
the entropy coefficient fixed at 1 / reward_scale, as in the authors' SAC. Their SAC trains Q1, Q2 and the policy and keeps EMA
targets of both Q networks; the authors' SAC that `dac train` runs also trains a V network and
keeps the EMA target of V instead.

As a script it speaks the helper protocol of bench_helper.py: it trains to --start-at env steps
(past learning_starts, so that every timed step updates and the JIT has compiled), prints
{"ready": true}, and for every "round" line on stdin times --steps more steps of model.learn,
then a quarter as many updates alone (model.train, minibatches from the same buffer), and prints
{"ms_per_step": ..., "ms_per_update": ...}. --threads bounds the library's threads: torch.set_num_threads for
SB3; for SBX the process is pinned to that many CPUs before XLA starts, which is what bounds
XLA's CPU thread pools.
"""

import argparse
import os

LIBRARIES = ("sb3", "sbx")


def settings(args):
    """SAC's keyword arguments, the same for both libraries."""
    return {
        "learning_rate": args.learning_rate,
        "buffer_size": 1_000_000,
        "learning_starts": args.learning_starts,
        "batch_size": args.batch_size,
        "tau": args.tau,
        "gamma": args.gamma,
        "train_freq": 1,
        "gradient_steps": 1,
        "ent_coef": 1.0 / args.reward_scale,
        "policy_kwargs": {"net_arch": args.hidden},
    }


def make_model(args):
    import gymnasium as gym

    if args.library == "sb3":
        from stable_baselines3 import SAC

        extra = {"device": "cpu"}
    else:
        from sbx import SAC

        extra = {}
    return SAC("MlpPolicy", gym.make(args.task), seed=args.seed, verbose=0, **settings(args), **extra)


def add_settings_arguments(parser):
    """The task, seed, threads and what settings() reads but the entropy coefficient."""
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--task", default="HalfCheetah-v5")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-rate", type=float, default=3e-4)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--tau", type=float, default=0.005)
    parser.add_argument("--hidden", type=int, nargs="+", default=[256, 256])


def parse_args(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--library", choices=LIBRARIES, required=True)
    add_settings_arguments(parser)
    parser.add_argument("--start-at", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=200, help="env steps per round")
    parser.add_argument("--reward-scale", type=float, default=5.0)
    args = parser.parse_args(argv)
    if args.start_at <= args.learning_starts:
        parser.error("--start-at must be past --learning-starts")
    return args


def main():
    args = parse_args()
    if args.library == "sbx":
        # Before XLA starts: its CPU thread pools size themselves to the CPUs allowed.
        os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[: args.threads]))
    import torch

    torch.set_num_threads(args.threads)
    from bench_helper import serve, timed

    model = make_model(args)
    model.learn(args.start_at)

    def learn(steps):
        model.learn(steps, reset_num_timesteps=False)

    def train(updates):
        model.train(gradient_steps=updates, batch_size=args.batch_size)

    updates = max(1, args.steps // 4)
    train(updates)  # SBX compiles its loop of this many updates once
    serve(lambda: {**timed(learn, args.steps, "step"), **timed(train, updates, "update")})


if __name__ == "__main__":
    main()
