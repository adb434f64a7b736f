"""Algorithm 5's state and static choices, and the inner-reward parameter of the method."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.estimators.estimators import CriticState, EstimatorSpec
from pgexplore.methods.explore.pieces import (
    AllMembers,
    CumulativeCounts,
    FreshCounts,
    NoRestarts,
    NoReuse,
    Pool,
    Restarts,
    Reuse,
)
from pgexplore.methods.pg.steps import Optimizer, UpdateRule, init_optimizer
from pgexplore.sampling.models import Counters


class InnerReward(NamedTuple):
    """The reward of the inner problems. task(dhat, K, terminal, params) -> ((S,) reward,
    stop): from the estimate d-hat^n and K^n, and whether the run ends its exploration here.
    adds_reward: the inner problems learn from r + task (else from task alone).
    continues: the final stage continues the inner policy (else it starts from 0, or from the
    task policy with reuse)."""

    task: Callable
    adds_reward: bool = False
    continues: bool = False


def _known(dhat, K, terminal, params):
    """Algorithm 5's r^n = 1{K^n}; an empty K^n ends the run's exploration (``stop_empty``)."""
    return K.astype(jnp.float32) * 1.0, params.stop_empty & ~jnp.any(K)


KNOWN = InnerReward(_known)


@dataclass(frozen=True)
class ExploreStatic:
    """Algorithm 5's compiled choices: pg's (spec, truncates), the update rule (pg's, and
    ``state_rms`` where the inner updates scale each state's row by its own running mean,
    ``rms-state``; the final stage keeps the global scale), steps N, ensemble_size E
    iterates kept per step, and its variants as pieces (``pieces``): restarts, counts
    (d-hat^n's), pool (the cover's members), reuse (the task policy)."""

    spec: EstimatorSpec
    truncates: bool
    update: UpdateRule
    steps: int
    ensemble_size: int
    restarts: NoRestarts | Restarts
    counts: FreshCounts | CumulativeCounts
    pool: AllMembers | Pool
    reuse: NoReuse | Reuse


class ExploreState(NamedTuple):
    """One run of Algorithm 5. reward: the inner problem's (S, A) reward; d_counts: the Visit
    counts behind d-hat; ensemble (N + 1 or P, E, S, A): the cover pi~, row 0 pi^0 (uniform);
    dhat_hist, k_hist (max(N, 1), S): d-hat^n and K^n; members: policies in the cover;
    step_on: this step's iterates are being stored; final: the run is in its final stage;
    theta_task / task_rms: with reuse, the task policy and its rms state ((1, 1) otherwise);
    target: the slot this step's member goes to; newest: the last completed member's slot;
    exclude: a slot Visit leaves out (the one being replaced, -1: none); member_counts: with
    a pool, each slot's Visit counts ((1, 1) otherwise)."""

    theta: jax.Array
    critic: CriticState
    counters: Counters
    opt: Optimizer
    reward: jax.Array
    d_counts: jax.Array
    ensemble: jax.Array
    dhat_hist: jax.Array
    k_hist: jax.Array
    members: jax.Array
    step_on: jax.Array
    final: jax.Array
    theta_task: jax.Array
    task_rms: jax.Array
    target: jax.Array
    newest: jax.Array
    exclude: jax.Array
    member_counts: jax.Array


def init(static, params) -> ExploreState:
    """One run's start, as NumPy arrays (the driver stacks and places them)."""
    S, A, own = static.n_states, static.n_actions, static.own
    N, E, f32 = own.steps, own.ensemble_size, np.float32
    return ExploreState(
        theta=np.zeros((S, A), f32), critic=CriticState(np.zeros(S, f32), np.zeros(S, f32)),
        counters=Counters(np.zeros((), np.int32), np.zeros((), np.int32)),
        opt=init_optimizer(S, A, own.update),
        reward=np.asarray(params.env.r), d_counts=np.zeros(S, f32),
        ensemble=np.full((own.pool.slots(N), E, S, A), 1.0 / A, f32),
        dhat_hist=np.zeros((max(N, 1), S), f32), k_hist=np.zeros((max(N, 1), S), bool),
        members=np.ones((), np.int32), step_on=np.zeros((), bool), final=np.asarray(False),
        theta_task=np.zeros(own.reuse.task_shape(S, A), f32), task_rms=np.zeros(2, f32),
        target=np.ones((), np.int32), newest=np.zeros((), np.int32),
        exclude=np.full((), -1, np.int32),
        member_counts=np.zeros(own.pool.counts_shape(S), f32))
