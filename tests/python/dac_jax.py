"""A jax.jit port of the DAC update, the JAX peer of `dac bench learner`.

The same update as dac_reference.py (checked against it by test_dac_jax.py), written the way a
JAX user would: the networks as a dict of arrays, every loss in one function, one jax.grad of
their sum (what a loss must not train through goes through jax.lax.stop_gradient, and the
policy reads Q and R with stopped weights, so each network gets its own loss's gradient), Adam
in PyTorch's form, the target-V EMA, all in one jitted function.

As a script it speaks the helper protocol of bench_helper.py: it builds the networks and a batch
(random_setup), prints {"ready": true}, and for every "round" line on stdin times that many
updates and prints {"ms_per_update": ...}. --threads pins the process to that many CPUs before
XLA starts, which is what bounds XLA's CPU thread pools.
"""

import math
import os

HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
LOG_SIGMA_MIN, LOG_SIGMA_MAX = -20.0, 2.0
SQUASH_EPS = 1e-6
BUFFER_ACTION_SHRINK = 1e-3
RATIO_EPS = 1e-20
BETA1, BETA2, ADAM_EPS = 0.9, 0.999, 1e-8


TWO_INPUTS = {"q1", "q2", "ratio"}


def layer_names(params, name):
    """The parameter names of one network: first-layer weights (obs, then action), the other
    layers' weights, the biases."""
    first = [f"{name}.0.weight_obs", f"{name}.0.weight_action"] if name in TWO_INPUTS else [f"{name}.0.weight"]
    layers = sum(1 for n in params if n.startswith(f"{name}.") and n.endswith(".bias"))
    rest = [f"{name}.{l}.weight" for l in range(1, layers)]
    biases = [f"{name}.{l}.bias" for l in range(layers)]
    return first, rest, biases


class DacJax:
    def __init__(self, params, config, action_size):
        import jax
        import jax.numpy as jnp

        self.jax, self.jnp = jax, jnp
        alpha = config["alpha"]
        self.adaptive = alpha == "adaptive"
        self.uses_ratio = self.adaptive or 0.0 < alpha < 1.0
        nets = ["policy", "q1", "q2", "v", "v_target"] + (["ratio"] if self.uses_ratio else []) + (["alpha"] if self.adaptive else [])
        self.names = {net: layer_names(params, net) for net in nets}
        self.trained = [n for net in nets if net != "v_target" for group in self.names[net] for n in group]
        self.params = {n: jnp.asarray(params[n]) for net in nets for group in self.names[net] for n in group}
        self.moments = {n: (jnp.zeros_like(self.params[n]), jnp.zeros_like(self.params[n])) for n in self.trained}
        self.steps = 0
        self.config, self.action_size = config, action_size
        self._update = jax.jit(self._step)

    def net(self, p, name, *inputs):
        jnp = self.jnp
        first, rest, biases = self.names[name]
        x = p[biases[0]]
        for weight, inp in zip(first, inputs):
            x = x + inp @ p[weight]
        for weight, bias in zip(rest, biases[1:]):
            x = self.jax.nn.relu(x) @ p[weight] + p[bias]
        return x

    def losses(self, p, batch, eps):
        """Every loss of one update, {name: scalar}; their sum trains each network on its own."""
        jax, jnp, cfg, A = self.jax, self.jnp, self.config, self.action_size
        sg = jax.lax.stop_gradient
        frozen = {n: sg(v) for n, v in p.items()}
        s, a_d, r, s2, d = batch["obs"], batch["action"], batch["reward"], batch["next_obs"], batch["terminated"]

        head = self.net(p, "policy", s)
        mu, log_sigma = head[:, :A], jnp.clip(head[:, A:], LOG_SIGMA_MIN, LOG_SIGMA_MAX)
        a_pi = jnp.tanh(mu + jnp.exp(log_sigma) * eps)
        log_pi = (-0.5 * eps**2 - log_sigma - HALF_LOG_2PI).sum(1, keepdims=True) - jnp.log(1.0 - a_pi**2 + SQUASH_EPS).sum(1, keepdims=True)
        u_d = jnp.arctanh(a_d - jnp.sign(a_d) * BUFFER_ACTION_SHRINK)
        squash_d = jnp.log(1.0 - jnp.tanh(u_d) ** 2 + SQUASH_EPS).sum(1, keepdims=True)
        z = (u_d - sg(mu)) / jnp.exp(sg(log_sigma))
        log_pi_d = (-0.5 * z**2 - sg(log_sigma) - HALF_LOG_2PI).sum(1, keepdims=True) - squash_d

        y = sg(r * cfg["reward_scale"] + (1.0 - d) * self.net(frozen, "v_target", s2) * cfg["gamma"])
        out = {"q1": 0.5 * jnp.mean((self.net(p, "q1", s, a_d) - y) ** 2), "q2": 0.5 * jnp.mean((self.net(p, "q2", s, a_d) - y) ** 2)}
        q1_pi, q2_pi = self.net(frozen, "q1", s, a_pi), self.net(frozen, "q2", s, a_pi)
        q_pi_min = jnp.minimum(q1_pi, q2_pi)
        q_read = q_pi_min if cfg["policy_q"] == "min" else q1_pi

        if self.uses_ratio:
            alpha = 0.49 * jax.nn.sigmoid(self.net(p, "alpha", s)) + 0.5 if self.adaptive else jnp.full_like(r, cfg["alpha"])
            alpha_c = sg(alpha)
            r_pi = jax.nn.sigmoid(self.net(p, "ratio", s, sg(a_pi)))
            r_pi_read = jax.nn.sigmoid(self.net(frozen, "ratio", s, a_pi))
            r_d = jax.nn.sigmoid(self.net(p, "ratio", s, a_d))
            log_r_pi, log_r_d = jnp.log(r_pi + RATIO_EPS), jnp.log(r_d + RATIO_EPS)
            pi_term = sg(log_r_pi) - jnp.log(alpha_c) - sg(log_pi)
            buffer_term = jnp.clip(sg(log_r_d) - jnp.log(alpha_c) - log_pi_d, -A, A)
            v_target = sg(q_pi_min + alpha_c * pi_term + (1.0 - alpha_c) * buffer_term)
            out["policy"] = jnp.mean(alpha_c * (log_pi - jnp.log(r_pi_read + RATIO_EPS)) - q_read)
            objective = alpha_c * (log_r_pi - jnp.log(alpha_c)) + (1.0 - alpha_c) * (jnp.log(1.0 - r_d + RATIO_EPS) - jnp.log(1.0 - alpha_c))
            out["ratio"] = -jnp.mean(objective)
            if self.adaptive:
                log_alpha = jnp.log(alpha)
                rows = (alpha * (sg(log_r_pi) - log_alpha - sg(log_pi))
                        + (1.0 - alpha) * jnp.clip(sg(log_r_d) - log_alpha - log_pi_d, -A, A)
                        + alpha * cfg["alpha_control"] * A)
                l2 = sum(jnp.sum(p[n] ** 2) for group in self.names["alpha"] for n in group)
                out["alpha"] = jnp.mean(rows) + cfg["alpha_l2"] / 2.0 * l2
        elif cfg["alpha"] >= 1.0:
            v_target = sg(q_pi_min - log_pi)
            out["policy"] = jnp.mean(log_pi - q_read)
        else:
            v_target = sg(q_pi_min)
            out["policy"] = jnp.mean(-q_read)
        out["v"] = 0.5 * jnp.mean((self.net(p, "v", s) - v_target) ** 2)
        return out

    def _step(self, params, moments, steps, batch, eps):
        jax, jnp = self.jax, self.jnp

        def total(p):
            losses = self.losses(p, batch, eps)
            return sum(losses.values()), losses

        grads, losses = jax.grad(total, has_aux=True)(params)
        t = steps + 1
        bias1, bias2 = 1.0 - BETA1**t, 1.0 - BETA2**t
        new_params, new_moments = dict(params), {}
        for n in self.trained:
            m, v = moments[n]
            g = grads[n]
            m = m + (1.0 - BETA1) * (g - m)
            v = v * BETA2 + (1.0 - BETA2) * g * g
            new_params[n] = params[n] - (self.config["learning_rate"] / bias1) * m / (jnp.sqrt(v) / jnp.sqrt(bias2) + ADAM_EPS)
            new_moments[n] = (m, v)
        tau = self.config["tau"]
        for target, source in zip(sum(self.names["v_target"], []), sum(self.names["v"], [])):
            new_params[target] = params[target] * (1.0 - tau) + new_params[source] * tau
        return new_params, new_moments, losses, {n: grads[n] for n in self.trained}

    def update(self, batch, eps):
        """One update; returns the losses (before the step) and every gradient by name."""
        jnp = self.jnp
        batch = {k: jnp.asarray(v) for k, v in batch.items()}
        self.params, self.moments, losses, grads = self._update(self.params, self.moments, self.steps, batch, jnp.asarray(eps))
        self.steps += 1
        return losses, grads


def main():
    from bench_helper import helper_args, random_setup, serve, timed

    args = helper_args()
    # Before XLA starts: its CPU thread pools size themselves to the CPUs allowed.
    os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[: args.threads]))
    import numpy as np

    params, config, batch = random_setup(args.obs_size, args.action_size, args.hidden, args.alpha, args.batch_size, 0)
    dac = DacJax({k: np.asarray(v) for k, v in params.items()}, config, args.action_size)
    rng = np.random.default_rng(0)

    def run(updates):
        for _ in range(updates):
            result = dac.update(batch, rng.standard_normal((args.batch_size, args.action_size)).astype(np.float32))
        dac.jax.block_until_ready(result)

    run(1)  # compiles
    serve(lambda: timed(run, args.updates))


if __name__ == "__main__":
    main()
