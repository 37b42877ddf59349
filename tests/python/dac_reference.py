"""An independent PyTorch implementation of one DAC update, for cross-checks and `dac bench learner`.

It follows the paper and the authors' losses, written the way a PyTorch user would: networks as
plain tensors with autograd, each loss differentiated with respect to its own network only
(torch.autograd.grad), one torch.optim.Adam per network, then the target-V EMA. Nothing in it is
derived from the Rust code's gradients: it shares only the parameter names and the config.

As a script it is the PyTorch side of `dac bench learner`: it builds the networks and a batch,
prints {"ready": true}, and for every "round" line on stdin times that many updates and prints
{"ms_per_update": ...} (wall-clock, torch.set_num_threads(--threads)).
"""

import math

import numpy as np
import torch
from bench_helper import helper_args, random_setup, serve, timed

HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
LOG_SIGMA_MIN, LOG_SIGMA_MAX = -20.0, 2.0
SQUASH_EPS = 1e-6
BUFFER_ACTION_SHRINK = 1e-3
RATIO_EPS = 1e-20


class Mlp:
    """A ReLU network whose first layer has one weight matrix per input (x @ W + b layout)."""

    def __init__(self, name, params, input_names, layers):
        self.first = [f"{name}.0.weight{suffix}" for suffix in input_names]
        self.rest = [f"{name}.{l}.weight" for l in range(1, layers)]
        self.biases = [f"{name}.{l}.bias" for l in range(layers)]
        self.names = self.first + self.rest + self.biases
        self.p = {n: torch.tensor(params[n], dtype=torch.float32, requires_grad=True) for n in self.names}

    def __call__(self, *inputs):
        x = self.p[self.biases[0]]
        for name, inp in zip(self.first, inputs):
            x = x + inp @ self.p[name]
        for name, bias in zip(self.rest, self.biases[1:]):
            x = torch.relu(x) @ self.p[name] + self.p[bias]
        return x

    def parameters(self):
        return [self.p[n] for n in self.names]


def make_mlp(name, params, two_inputs):
    layers = sum(1 for n in params if n.startswith(f"{name}.") and n.endswith(".bias"))
    return Mlp(name, params, ["_obs", "_action"] if two_inputs else [""], layers)


class DacReference:
    def __init__(self, params, config, action_size):
        self.config = config
        self.action_size = action_size
        self.policy = make_mlp("policy", params, False)
        self.q1 = make_mlp("q1", params, True)
        self.q2 = make_mlp("q2", params, True)
        self.v = make_mlp("v", params, False)
        self.v_target = make_mlp("v_target", params, False)
        alpha = config["alpha"]
        self.adaptive = alpha == "adaptive"
        self.ratio = make_mlp("ratio", params, True) if self.adaptive or 0.0 < alpha < 1.0 else None
        self.alpha_net = make_mlp("alpha", params, False) if self.adaptive else None
        self.trained = [n for n in [self.policy, self.q1, self.q2, self.v, self.ratio, self.alpha_net] if n is not None]
        lr = config["learning_rate"]
        self.optimisers = [torch.optim.Adam(n.parameters(), lr=lr, betas=(0.9, 0.999), eps=1e-8) for n in self.trained]

    def losses(self, batch, eps):
        """Every loss of one update, as (name, loss, network it trains)."""
        cfg = self.config
        s, a_d, r, s2, d = batch["obs"], batch["action"], batch["reward"], batch["next_obs"], batch["terminated"]
        A = self.action_size

        head = self.policy(s)
        mu, log_sigma = head[:, :A], head[:, A:].clamp(LOG_SIGMA_MIN, LOG_SIGMA_MAX)
        a_pi = torch.tanh(mu + log_sigma.exp() * eps)
        log_pi = (-0.5 * eps**2 - log_sigma - HALF_LOG_2PI).sum(1, keepdim=True) - torch.log(1.0 - a_pi**2 + SQUASH_EPS).sum(1, keepdim=True)
        # Stored actions scored with pi held fixed, pulled in from +-1 before atanh.
        u_d = torch.atanh(a_d - torch.sign(a_d) * BUFFER_ACTION_SHRINK)
        squash_d = torch.log(1.0 - torch.tanh(u_d) ** 2 + SQUASH_EPS).sum(1, keepdim=True)
        z = (u_d - mu.detach()) / log_sigma.detach().exp()
        log_pi_d = (-0.5 * z**2 - log_sigma.detach() - HALF_LOG_2PI).sum(1, keepdim=True) - squash_d

        q1_d, q2_d = self.q1(s, a_d), self.q2(s, a_d)
        q1_pi, q2_pi = self.q1(s, a_pi), self.q2(s, a_pi)
        q_pi_min = torch.minimum(q1_pi, q2_pi)
        q_for_policy = q_pi_min if cfg["policy_q"] == "min" else q1_pi
        v = self.v(s)
        v_next = self.v_target(s2).detach()
        y = (r * cfg["reward_scale"] + (1.0 - d) * v_next * cfg["gamma"]).detach()
        out = [("q1", 0.5 * ((q1_d - y) ** 2).mean(), self.q1), ("q2", 0.5 * ((q2_d - y) ** 2).mean(), self.q2)]

        alpha_cfg = cfg["alpha"]
        if alpha_cfg == "adaptive" or 0.0 < alpha_cfg < 1.0:
            if self.adaptive:
                alpha = 0.49 * torch.sigmoid(self.alpha_net(s)) + 0.5
            else:
                alpha = torch.full_like(r, alpha_cfg)
            alpha_d = alpha.detach()
            r_pi = torch.sigmoid(self.ratio(s, a_pi.detach()))
            r_pi_for_policy = torch.sigmoid(self.ratio(s, a_pi))
            r_d = torch.sigmoid(self.ratio(s, a_d))
            log_r_pi, log_r_d = torch.log(r_pi + RATIO_EPS), torch.log(r_d + RATIO_EPS)
            log_1m_r_d = torch.log(1.0 - r_d + RATIO_EPS)
            pi_term = log_r_pi.detach() - torch.log(alpha_d) - log_pi.detach()
            buffer_term = (log_r_d.detach() - torch.log(alpha_d) - log_pi_d).clamp(-A, A)
            v_target = (q_pi_min + alpha_d * pi_term + (1.0 - alpha_d) * buffer_term).detach()
            policy_loss = (alpha_d * (log_pi - torch.log(r_pi_for_policy + RATIO_EPS)) - q_for_policy).mean()
            ratio_objective = alpha_d * (log_r_pi - torch.log(alpha_d)) + (1.0 - alpha_d) * (log_1m_r_d - torch.log(1.0 - alpha_d))
            out.append(("ratio", -ratio_objective.mean(), self.ratio))
            if self.adaptive:
                target = -cfg["alpha_control"] * A
                log_alpha = torch.log(alpha)
                objective = (
                    alpha * (log_r_pi.detach() - log_alpha - log_pi.detach())
                    + (1.0 - alpha) * (log_r_d.detach() - log_alpha - log_pi_d).clamp(-A, A)
                    - alpha * target
                ).mean()
                l2 = sum((p**2).sum() for p in self.alpha_net.parameters())
                out.append(("alpha", objective + cfg["alpha_l2"] / 2.0 * l2, self.alpha_net))
        elif alpha_cfg >= 1.0:
            v_target = (q_pi_min - log_pi).detach()
            policy_loss = (log_pi - q_for_policy).mean()
        else:
            v_target = q_pi_min.detach()
            policy_loss = (-q_for_policy).mean()
        out.append(("policy", policy_loss, self.policy))
        out.append(("v", 0.5 * ((v - v_target) ** 2).mean(), self.v))
        return out

    def update(self, batch, eps):
        """One update; returns the losses (before the step) and every gradient by name."""
        losses = self.losses(batch, eps)
        grads = {}
        for _, loss, net in losses:
            for name, g in zip(net.names, torch.autograd.grad(loss, net.parameters(), retain_graph=True)):
                net.p[name].grad = g
                grads[name] = g
        for optimiser in self.optimisers:
            optimiser.step()
        tau = self.config["tau"]
        with torch.no_grad():
            for name in self.v_target.names:
                source = self.v.p[name.replace("v_target.", "v.", 1)]
                self.v_target.p[name].copy_(self.v_target.p[name] * (1.0 - tau) + source * tau)
        return {name: float(loss.detach()) for name, loss, _ in losses}, grads

    def params(self):
        nets = self.trained + [self.v_target]
        return {n: net.p[n].detach() for net in nets for n in net.names}


def main():
    args = helper_args()
    torch.set_num_threads(args.threads)
    params, config, batch = random_setup(args.obs_size, args.action_size, args.hidden, args.alpha, args.batch_size, 0)
    batch = {k: torch.from_numpy(v) for k, v in batch.items()}
    dac = DacReference(params, config, args.action_size)
    generator = torch.Generator().manual_seed(0)

    def run(updates):
        for _ in range(updates):
            dac.update(batch, torch.randn((args.batch_size, args.action_size), generator=generator))

    run(1)  # warm-up
    serve(lambda: timed(run, args.updates))


if __name__ == "__main__":
    main()
