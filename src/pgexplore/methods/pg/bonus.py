"""``pg-bonus``: Algorithm 1 learning from r + c r_max / sqrt(n(s) + 1), beyond the thesis.

n(s) counts the run's visits of s in its earlier episodes (0 on terminal states): a
count-based exploration bonus in the manner of MBIE-EB (Strehl and Littman 2008), on states,
which decays as the states are visited. Its return is recorded under the MDP's reward. The
practical preset runs REINFORCE with a running baseline, minibatches of 4 and the ``rms``
step of length 0.3 (docs/exploration.md has the sweep behind them and behind c = 1).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.estimators.estimators import scatter_add
from pgexplore.methods.pg import policy_gradient as pg
from pgexplore.methods.pg import schedule as pg_schedule
from pgexplore.methods.pg.config import BONUS_STEP_SIZE, COUNT_BONUS, PgBonusConfig
from pgexplore.sampling.tables import reward_scale


def count_bonus_reward(r: jax.Array, counts: jax.Array, terminal: jax.Array,
                       bonus: jax.Array) -> jax.Array:
    """r(s, a) + bonus / sqrt(n(s) + 1) on the non-terminal states (S, A), n (S,) the visits
    so far."""
    # sqrt and a division, both correctly rounded: rsqrt's vectorized and scalar code gave
    # other bits for a batch of one run than for several.
    return r + jnp.where(terminal, 0.0, bonus / jnp.sqrt(counts + 1.0))[:, None]


def _observe(counts: jax.Array, traj) -> jax.Array:
    return scatter_add(counts, traj.states, traj.valid.astype(counts.dtype))


TASK = pg.TaskReward(init=lambda n_states: np.zeros(n_states, np.float32),
                     reward=count_bonus_reward, observe=_observe)


def build(config, run, ctx):
    c = COUNT_BONUS if config.count_bonus is None else config.count_bonus
    return pg.build(config, run, ctx, pg_schedule.algorithm_1, step_size=BONUS_STEP_SIZE,
                    reward_scale=c * reward_scale(ctx.env))


METHOD = pg.make_method("pg-bonus", pg_schedule.algorithm_1, PgBonusConfig, TASK)._replace(build=build)
