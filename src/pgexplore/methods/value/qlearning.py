"""``qlearning``: epsilon-greedy tabular Q-learning (Watkins 1989; the thesis' "Further
improvements"), online: each step acts epsilon-greedily on the current Q and updates

    Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))    (0 after a terminal s').

Q starts at 0; alpha = ``learning_rate`` (default 0.1) and epsilon = ``epsilon_greedy``
(default 0.1), the constants of Sutton and Barto's tabular examples.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import QLearningConfig
from pgexplore.methods.value.family import greedy_policy


class QParams(NamedTuple):
    epsilon: jax.Array
    alpha: jax.Array


def _act(params, values):
    eps = params.own.extra.epsilon
    return (1.0 - eps) * greedy_policy(values) + eps / values.shape[0]


def _learn(static, params, st, s, a, r, nxt, alive, t):
    env, q = params.env, st.table
    v_next = jnp.where(env.terminal[nxt], 0.0, jnp.max(q[nxt]))
    new = q[s, a] + params.own.extra.alpha * (r + env.gamma * v_next - q[s, a])
    return st._replace(table=q.at[s, a].set(jnp.where(alive, new, q[s, a])))


def _host(config, ctx, schedule) -> value_based.Host:
    return value_based.Host(QParams(jnp.float32(config.epsilon_greedy),
                                    jnp.float32(config.learning_rate)))


METHOD = value_based.make_method("qlearning", QLearningConfig, _act, value_based.Learner(_learn),
                                 host=_host)
