"""``rlsvi``: randomized least-squares value iteration, tabular (Osband, Van Roy, Russo and Wen
2019, "Deep exploration via randomized value functions", JMLR), in discounted form.

At each episode's start it draws one standard normal eps(s, a) per pair and runs value
iteration on the empirical model with a randomized backup: tabular RLSVI's Bayesian
regression of each Q(s, a) on its n(s, a) targets, with prior N(mu0, sigma^2/lambda) and
noise variance sigma^2, gives the posterior mean and a draw around it,

    Q(s, a) = (n (r-hat(s, a) + gamma sum_s' P-hat(s'|s, a) V(s')) + lambda mu0)/(n + lambda)
              + sigma r_max eps(s, a)/sqrt(n + lambda),   V(s) = max_a Q(s, a),

with P-hat = n(s, a, s')/n(s, a), r-hat the table's r (``rewards = known``) or the mean
reward drawn (``empirical``; ``auto``, the default, picks empirical on an MDP with reward
noise), sigma = ``noise_scale`` in units of r_max = max |r| (so the noise of an unvisited
pair is sigma r_max/sqrt(lambda); default 0.1, measured (exploration LOG.md) against 0.3, 1 and
3: larger noise keeps exploring after the optimum is found), lambda = ``prior_count``
(default 1: the noise scale sigma/sqrt(n + 1)) and mu0 = ``prior_mean`` V_max (a
normalized value (1.11), default 0: the paper's zero prior mean). The source's finite horizon
draws fresh noise at each step h; in discounted form one draw per pair and episode enters every
sweep (a randomly perturbed MDP, solved approximately): ``sweeps`` sweeps (default H, the
episode's horizon), warm-started from the last episode's Q. It then acts greedily for the
episode.

In the finite setting (``setting = finite``) ``rlsvi`` is tabular RLSVI in the papers'
finite-horizon form (Osband et al. 2019; Russo 2019): each episode draws fresh noise
eps_j(s, a) for every stage j (j steps to go) and regresses backwards from V_0 = 0,

    Q_j(s, a) = (n (r-hat(s, a) + gamma sum_s' P-hat(s'|s, a) V_{j-1}(s')) + lambda mu0)/(n + lambda)
                + sigma r_max eps_j(s, a)/sqrt(n + lambda),   V_j = max_a Q_j (0 at terminal states),

with sigma = ``stage_noise_scale`` (default RLSVI_STAGE_NOISE_SCALE = 0.3, measured against
0.03, 0.1, 1 and 3 in docs/baselines.md, "The finite setting"; ``noise_scale`` is the
discounted form's) and mu0 = ``prior_mean`` H r_max, then acts with Q_{H-t} at step t
(``stage_plan``); nothing is clipped. Every Q_j regresses on the data of every step, since the MDPs here are
time-homogeneous (rlberry-research's default, ``stage_dependent = False``); a
time-inhomogeneous model would regress stage j on its own period's data alone. ``sweeps`` has
no meaning there and is refused. rlberry-research's ``RLSVIAgent`` differs by construction: a
noise std of scale/sqrt(n) + V_max,h/n on the reward with n counted from 1, a uniform
pseudo-transition in P-hat, and Q clipped at V_max.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import (
    RLSVI_STAGE_NOISE_SCALE,
    RlsviConfig,
    check_setting_keys,
)
from pgexplore.methods.value.family import act_greedy
from pgexplore.methods.value.optimism import MODEL, model_rewards
from pgexplore.sampling.tables import reward_scale


class RlsviParams(NamedTuple):
    sigma: jax.Array  # noise scale x r_max
    count: jax.Array  # lambda
    mean: jax.Array   # mu0 x V_max


def rlsvi_plan(Q0, eps, trans, visits, env, r, p: RlsviParams, sweeps: int) -> jax.Array:
    """The randomized Q (S, A) of the module docstring, unnormalized: ``sweeps`` sweeps from Q0
    with the noise eps (S, A), counts ``trans`` (S, A, K) and ``visits`` (S, A), rewards r."""
    gamma = env.gamma
    p_hat = trans / jnp.maximum(visits, 1.0)[..., None]
    weight = visits / (visits + p.count)
    fixed = (1.0 - weight) * p.mean + p.sigma * eps / jnp.sqrt(visits + p.count)

    def sweep(Q, _):
        V = jnp.where(env.terminal, 0.0, jnp.max(Q, axis=-1))
        target = r + gamma * jnp.sum(p_hat * V[env.succ], axis=-1)
        return weight * target + fixed, None

    return jax.lax.scan(sweep, Q0, None, length=sweeps)[0]


def stage_plan(eps, trans, visits, env, r, p: RlsviParams) -> jax.Array:
    """The finite setting's randomized plan (module docstring): eps (H, S, A), eps[j - 1] the
    noise of stage j; counts ``trans`` (S, A, K) and ``visits`` (S, A), rewards r (S, A).
    Returns (H, S, A), [j - 1] the Q with j steps to go, unnormalized."""
    gamma = env.gamma
    p_hat = trans / jnp.maximum(visits, 1.0)[..., None]
    weight = visits / (visits + p.count)
    prior = (1.0 - weight) * p.mean
    scale = p.sigma / jnp.sqrt(visits + p.count)

    def back(V, e):
        target = r + gamma * jnp.sum(p_hat * V[env.succ], axis=-1)
        Q = weight * target + prior + scale * e
        return jnp.where(env.terminal, 0.0, jnp.max(Q, axis=-1)), Q

    return jax.lax.scan(back, jnp.zeros(visits.shape[0], visits.dtype), eps)[1]


def _plan(static, params, states, n, keys):
    env, own = params.env, params.own.extra
    if static.setting == "finite":
        def staged(st, key):
            eps = jax.random.normal(key, (static.max_horizon, *st.table.shape), st.table.dtype)
            r = model_rewards(static, st)
            return stage_plan(eps, st.extra.trans, st.visits, env, env.r if r is None else r, own)

        return states, jax.vmap(staged)(states, keys)
    sweeps = static.own.options or static.max_horizon

    def one(st, key):
        eps = jax.random.normal(key, st.table.shape, st.table.dtype)
        r = model_rewards(static, st)
        return st._replace(table=rlsvi_plan(st.table, eps, st.extra.trans, st.visits, env,
                                            env.r if r is None else r, own, sweeps))

    return jax.vmap(one)(states, keys), None


def _host(config, ctx, schedule) -> value_based.Host:
    check_setting_keys("rlsvi", config, ctx.horizon is not None,
                       (("noise_scale", "stage_noise_scale"),), ("sweeps",))
    r_max = reward_scale(ctx.env)
    sigma = config.noise_scale
    if ctx.horizon is not None:
        sigma = RLSVI_STAGE_NOISE_SCALE if config.stage_noise_scale is None else \
            config.stage_noise_scale
    return value_based.Host(
        RlsviParams(jnp.float32(sigma * r_max),
                    jnp.float32(config.prior_count),
                    jnp.float32(config.prior_mean * r_max * value_based.value_steps(ctx))),
        config.sweeps, config.rewards)


METHOD = value_based.make_method("rlsvi", RlsviConfig, act_greedy, MODEL, host=_host, plan=_plan,
                                 settings=("discounted", "finite"))
