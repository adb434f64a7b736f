"""``maxent``: MaxEnt exploration (Hazan, Kakade, Singh and Van Soest 2019, "Provably
Efficient Maximum Entropy Exploration"), tabular, as Algorithm 5 with another inner reward:
the Frank-Wolfe step's reward, the smoothed entropy gradient -log(d-hat + sigma) - 1 (sigma =
1/S) mapped affinely onto [0, 1] (the linear subproblem's maximizer is the same). The uniform
mixture of the members is Frank-Wolfe with step 1/(n + 1). It never ends its exploration early.
"""

from __future__ import annotations

import jax.numpy as jnp

from pgexplore.methods.explore import build as explore_build
from pgexplore.methods.explore import method as explore
from pgexplore.methods.explore.config import MaxentConfig


def entropy_reward(dhat, K, terminal, params):
    """log((1 + sigma)/(d-hat + sigma)) / log((1 + sigma)/sigma), 0 on terminal states."""
    sigma = 1.0 / dhat.shape[0]
    grad = jnp.log((1.0 + sigma) / (dhat + sigma)) / jnp.log((1.0 + sigma) / sigma)
    return jnp.where(terminal, 0.0, grad), jnp.asarray(False)


INNER = explore.InnerReward(entropy_reward)


def build(config, run, ctx):
    return explore_build.build(config, run, ctx, inner_step_for_budget=False)


METHOD = explore.make_method("maxent", INNER, MaxentConfig, build)
