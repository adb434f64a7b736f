"""``pcpg``: PC-PG (Agarwal, Henaff, Kakade and Sun 2020, "PC-PG: Policy Cover Directed
Exploration for Provable Policy Gradient Learning"), tabular, as Algorithm 5 with another
inner reward: the inner problems learn from r + b^n, b^n = c r_max / (1 - gamma) on the poorly
visited states K^n (the tabular indicator bonus; c = ``bonus_scale``, default 1, the
paper's 1/(1 - gamma)), from the cover's own distribution rho_cov (q = 1). Its policy is the
task policy, so the final stage continues it (floored at epsilon_pp), and nothing is reused.
"""

from __future__ import annotations

import jax.numpy as jnp

from pgexplore.methods.explore import build as explore_build
from pgexplore.methods.explore import method as explore
from pgexplore.methods.explore.config import PcpgConfig
from pgexplore.sampling.tables import reward_scale


def _bonus_on_k(dhat, K, terminal, params):
    return K.astype(jnp.float32) * params.bonus, params.stop_empty & ~jnp.any(K)


INNER = explore.InnerReward(_bonus_on_k, adds_reward=True, continues=True)


def build(config, run, ctx):
    bonus = config.bonus_scale * reward_scale(ctx.env) / (1.0 - float(ctx.env.gamma))
    return explore_build.build(config, run, ctx, inner_step_for_budget=False, visit_prob=1.0,
                               bonus=bonus)


METHOD = explore.make_method("pcpg", INNER, PcpgConfig, build)
