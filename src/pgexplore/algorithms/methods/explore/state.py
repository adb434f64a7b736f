"""Algorithm 5's state and static choices, and the inner-reward parameter of the method."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.algorithms.steps import Optimizer, init_optimizer
from pgexplore.estimators.estimators import CriticState, EstimatorSpec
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
    """Algorithm 5's compiled choices: pg's (spec, restarts, truncates, accumulates,
    normalizes), and steps N; ensemble_size E iterates kept per step; state_rms: the inner
    updates scale each state's row by its own running mean (``rms-state``; the final stage
    keeps the global scale); cumulative_counts: d^{pi~^n} from the Visits of every member so
    far (else D fresh Visits of pi~^n per step); reuse: the task policy learns from the inner
    trajectories, and the final stage starts from it; pool: at most this many members (0:
    all N + 1), each step's member then replacing the one with the least share of the Visits."""

    spec: EstimatorSpec
    restarts: bool = True
    truncates: bool = True
    accumulates: bool = False
    normalizes: bool = False
    steps: int = 0
    ensemble_size: int = 1
    state_rms: bool = False
    cumulative_counts: bool = False
    reuse: bool = False
    pool: int = 0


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
        opt=init_optimizer(S, A, own.accumulates, own.state_rms),
        reward=np.asarray(params.env.r), d_counts=np.zeros(S, f32),
        ensemble=np.full((own.pool or N + 1, E, S, A), 1.0 / A, f32),
        dhat_hist=np.zeros((max(N, 1), S), f32), k_hist=np.zeros((max(N, 1), S), bool),
        members=np.ones((), np.int32), step_on=np.zeros((), bool), final=np.asarray(False),
        theta_task=np.zeros((S, A) if own.reuse else (1, 1), f32), task_rms=np.zeros(2, f32),
        target=np.ones((), np.int32), newest=np.zeros((), np.int32),
        exclude=np.full((), -1, np.int32),
        member_counts=np.zeros((own.pool, S) if own.pool else (1, 1), f32))
