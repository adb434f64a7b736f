"""``ucbvi``: model-based optimism (Azar, Osband and Munos 2017, UCBVI), in discounted form: at
the start of each episode it plans on the empirical model P-hat(s'|s, a) = n(s, a, s')/n(s, a)
with the known rewards (``optimism.optimistic_sweeps`` with V(s) = max_a Q(s, a)), and acts
greedily on Q for the episode. ``rewards``: ``auto`` (the default) plans with the
table's r(s, a) on an MDP without reward noise and with the mean reward drawn at (s, a),
r-hat(s, a), on one with noise; ``known`` or ``empirical`` force either. The paper's analysis
takes rewards as known; with learned rewards the same bonus covers them (its c V_max
sqrt(L/n) is at least the Hoeffding width c r_max sqrt(L/n) of a reward in [0, r_max], as
the unknown-reward analyses fold it in), so no separate reward bonus is added.
The bonus is Hoeffding's (UCBVI-CH, the default) or Bernstein's (UCBVI-BF, ``bonus =
"bernstein"``); the paper's episodic H becomes V_max = r_max/(1 - gamma), T = episodes x H
the steps of the budget, delta = 0.1, and c is ``bonus_scale`` (default 1e-3: the sweep
of docs/baselines.md).
Planning is UCBVI_SWEEPS sweeps of value iteration per episode, warm-started from the last
episode's Q (the optimistic values only fall as counts grow, so they converge over episodes
rather than within one). This discounted form is stationary, and at c = 1e-3 its bonus is
tiny: an unvisited pair's V_max does the exploring, as R-max with m = 1 would. It is not the
paper's algorithm.

In the finite setting (``setting = finite``) ``ucbvi`` is the paper's: a plan per episode by
backward induction over the H steps (``stage_plan``), Q_h capped at H r_max, the greedy rule
of each step's Q_h, and UCBVI-CH's bonus c H r_max L sqrt(1/n) (or UCBVI-BF's three terms,
the third from the visits of each state at each step) with c = ``stage_bonus_scale``: the
paper's under preset ``theory`` (UCBVI-CH's 7; 1 for UCBVI-BF, whose constants sit in its
terms), else UCBVI_STAGE_SCALE = 0.003, measured
(docs/baselines.md, "The finite setting").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import (
    UCBVI_BF_PAPER_SCALE,
    UCBVI_DELTA,
    UCBVI_PAPER_SCALE,
    UCBVI_STAGE_SCALE,
    UCBVI_SWEEPS,
    UcbviConfig,
    check_setting_keys,
)
from pgexplore.methods.value.family import act_greedy
from pgexplore.methods.value.optimism import (
    MODEL,
    model_counts,
    model_rewards,
    optimistic_sweeps,
    target_width,
)


class UcbviParams(NamedTuple):
    bonus: jax.Array     # c
    log_term: jax.Array  # L


class UcbviStageParams(NamedTuple):
    """The finite setting's numbers (``stage_plan``): its c and L."""

    stage_bonus: jax.Array
    log_term: jax.Array


def ucbvi_plan(Q0: jax.Array, trans: jax.Array, visits: jax.Array, env, c: jax.Array,
               r_max: jax.Array, log_term: jax.Array, sweeps: int,
               bonus: str = "hoeffding", r: jax.Array | None = None) -> jax.Array:
    """UCBVI's optimistic Q (module docstring) by ``sweeps`` sweeps of value iteration from
    Q0 on the empirical model of the counts ``trans`` (S, A, K) (slot k: successor
    env.succ[s, a, k]) with rewards r (default the table's); (S, A)."""
    return optimistic_sweeps(Q0, lambda Q: jnp.max(Q, axis=-1), trans, visits, env, c, r_max,
                             log_term, sweeps, bonus, r)


def stage_plan(trans: jax.Array, visits: jax.Array, env, c: jax.Array, r_max: jax.Array,
               log_term: jax.Array, H: int, bonus: str = "hoeffding",
               r: jax.Array | None = None, pis: jax.Array | None = None,
               variance: tuple | None = None, stage_visits: jax.Array | None = None) -> jax.Array:
    """UCBVI's optimistic H-step plan in the finite setting (Azar, Osband and Munos 2017,
    Algorithms 1 and 2), by backward induction on the empirical model P-hat of the counts:
    (H, S, A), stages[j] the Q with j + 1 steps to go,

        Q_{j+1}(s, a) = min(H r_max, r(s, a) + b(s, a) + gamma sum_s' P-hat(s'|s, a) V_j(s')),
        V_j = max_a Q_j (0 at terminal states, V_0 = 0),  Q_{j+1}(s, a) = H r_max where n = 0,

    with UCBVI-CH's bonus b = c H r_max L sqrt(1/n) (their Algorithm 3, bonus_1 = 7 H L
    sqrt(1/n) for rewards in [0, 1], L = ln(5 S A T/delta)) or, with ``bernstein``, UCBVI-BF's
    (Algorithm 4), stage by stage: c (sqrt(8 L Var_{P-hat} V_j / n) + 14 H r_max L / (3 n) +
    sqrt(8 sum_y P-hat(y|s, a) min(10^4 H^3 S^2 A L^2 r_max^2 / N'(y), H^2 r_max^2) / n)),
    N'(y) the visits of y at the next step (``stage_visits`` (H, S), [h, y] at step h; 0 visits
    give the cap H^2 r_max^2, and after the last step the term is 0, V there being known);
    without ``stage_visits`` the third term is left out (optimistic-npg's finite form, and the
    discounted ``optimism`` module, as empirical-Bernstein implementations do). Departure:
    Algorithm 2 also takes the minimum with the last episode's Q_h
    (a device of the proof); rlberry-research's UCBVI does not, nor does this.
    ``pis`` (H, S, A), pis[j] the rule with j + 1 steps to go: the optimistic evaluation of
    that non-stationary policy instead, V_j = sum_a pis[j - 1](a|s) Q_j(s, a) (optimistic-npg's
    finite form); ``variance`` (c_v, Var_r): adds ``optimism.target_width``."""
    gamma = env.gamma
    n = jnp.maximum(visits, 1.0)
    p_hat = trans / n[..., None]
    rewards = env.r if r is None else r
    cap = H * r_max
    S, A = visits.shape
    third = stage_visits is not None and bonus == "bernstein"
    if third:  # N' of the next step at backward step j: [0] none (after the last step)
        later = jnp.concatenate([jnp.full((1, S), jnp.inf, visits.dtype),
                                 jnp.flip(stage_visits, axis=0)[:-1]])
        width = 1e4 * H**3 * S**2 * A * log_term**2 * r_max**2
    else:
        later = None

    def back(V, x):
        pi, counts = x
        nxt = V[env.succ]
        mean = jnp.sum(p_hat * nxt, axis=-1)
        if bonus == "hoeffding":
            b = c * cap * log_term * jnp.sqrt(1.0 / n)
        else:
            var = jnp.maximum(jnp.sum(p_hat * nxt * nxt, axis=-1) - mean * mean, 0.0)
            b = jnp.sqrt(8.0 * log_term * var / n) + 14.0 * cap * log_term / (3.0 * n)
            if counts is not None:
                err = jnp.minimum(width / counts, cap * cap)[env.succ]  # 0 where counts = inf
                b = b + jnp.sqrt(8.0 * jnp.sum(p_hat * err, axis=-1) / n)
            b = c * b
        if variance is not None:
            b = b + target_width(variance[0], variance[1], p_hat, nxt, mean, n, gamma, log_term)
        Q = jnp.where(visits > 0, jnp.minimum(rewards + b + gamma * mean, cap), cap)
        V = jnp.max(Q, axis=-1) if pi is None else jnp.sum(pi * Q, axis=-1)
        return jnp.where(env.terminal, 0.0, V), Q

    V0 = jnp.zeros(S, visits.dtype)
    return jax.lax.scan(back, V0, (pis, later), length=H)[1]


class StageCounts(NamedTuple):
    """The finite setting's tables: ``optimism.ModelCounts``' and the visits of each state at
    each step, N'_h(y) (H, S), UCBVI-BF's third term reads."""

    trans: jax.Array
    reward_sum: jax.Array
    stage_visits: jax.Array


def _tables(static, start=None):
    counts = model_counts(static)
    if static.setting != "finite":
        return counts
    return StageCounts(*counts, np.zeros((static.max_horizon, static.n_states), np.float32))


def _learn(static, params, st, s, a, r, nxt, alive, t):
    st = MODEL.learn(static, params, st, s, a, r, nxt, alive, t)
    if static.setting != "finite":
        return st
    tables = st.extra
    return st._replace(extra=tables._replace(
        stage_visits=tables.stage_visits.at[t, s].add(alive.astype(tables.stage_visits.dtype))))


def _plan(static, params, states, n, keys):
    own = params.own
    if static.setting == "finite":
        def plan(st):
            return stage_plan(st.extra.trans, st.visits, params.env, own.extra.stage_bonus,
                              own.r_max, own.extra.log_term, static.max_horizon,
                              static.own.options, model_rewards(static, st),
                              stage_visits=st.extra.stage_visits)

        return states, jax.vmap(plan)(states)

    def one(st):
        return st._replace(table=ucbvi_plan(st.table, st.extra.trans, st.visits, params.env,
                                            own.extra.bonus, own.r_max, own.extra.log_term,
                                            UCBVI_SWEEPS, static.own.options,
                                            model_rewards(static, st)))

    return jax.vmap(one)(states), None


def _host(config, ctx, schedule) -> value_based.Host:
    check_setting_keys("ucbvi", config, ctx.horizon is not None,
                       (("bonus_scale", "stage_bonus_scale"),))
    S, A = ctx.n_states, ctx.n_actions
    steps = schedule.episodes * schedule.max_horizon
    log_term = jnp.float32(math.log(5 * S * A * steps / UCBVI_DELTA))
    if ctx.horizon is None:
        return value_based.Host(UcbviParams(jnp.float32(config.bonus_scale), log_term),
                                config.bonus, config.rewards)
    c = config.stage_bonus_scale
    if c is None:
        paper = UCBVI_PAPER_SCALE if config.bonus == "hoeffding" else UCBVI_BF_PAPER_SCALE
        c = paper if config.preset == "theory" else UCBVI_STAGE_SCALE
    return value_based.Host(UcbviStageParams(jnp.float32(c), log_term), config.bonus,
                            config.rewards)


METHOD = value_based.make_method("ucbvi", UcbviConfig, act_greedy,
                                 value_based.Learner(_learn, _tables, MODEL.moves), host=_host,
                                 plan=_plan, optimistic=True, settings=("discounted", "finite"))
