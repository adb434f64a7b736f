"""Gradient estimators of grad L_lambda(theta) from one trajectory (thesis section 4.3).

Each estimate is  sum_t w_t grad log pi_theta(a_t|s_t) + lambda grad R(theta),  with
grad log pi(a|s) = e_{s,a} - pi(.|s) for the softmax (2.2.1) and R computed exactly. The weight
w_t depends on the estimator:

- ``reinforce`` (4.10): w_t = gamma^t Q-hat_t for t <= floor(beta H); beta = 0 is (4.9).
- ``reinforce-baseline`` (4.12): w_t = gamma^t (Q-hat_t - b(s_t)), b constant, a running
  per-state average of Q-hat (over every visit, or over about the last W: ``baseline_window``),
  or a learned tabular critic V_w.
- ``actor-critic`` (4.3.3): w_t = gamma^t ((1-gamma) r_t + gamma V_w(s_{t+1}) - V_w(s_t)).
- ``nstep`` and ``td-lambda`` (4.3.4): the n-step target or the lambda-return minus V_w(s_t).
- ``npg``: a sampled natural policy gradient for the softmax table (Kakade 2001; Agarwal et
  al. 2019, whose exact NPG step is theta(s, .) += eta A(s, .)/(1 - gamma)): G(s_t, a_t) +=
  (Q-hat_t - b(s_t)) / pi(a_t|s_t), each row then centred (a shift that leaves pi unchanged),
  with the running baseline b and no gamma^t. E[G(s, .)] = N(s) (A(s, .) - its row mean) with
  N(s) the expected visits of s in the trajectory: the Fisher-preconditioned direction, the
  advantage not shrunk by pi(a|s) where an action is rare (tests/test_estimators.py).

The gamma^t factor is what makes these unbiased for the normalized objective:
grad V(mu) = E[sum_t gamma^t Q(s_t, a_t) grad log pi(a_t|s_t)] (policy gradient theorem with
(1.11)). The thesis prints (4.10), (4.12) without it; ``discount_weight=False`` gives that
literal form, which is biased (it weights late steps as much as early ones). Q-hat and the
critic are normalized (a (1 - gamma) factor), also in (4.12).

Each estimator is one entry of ``REGISTRY`` (an ``Estimator``): a pure target function (rlax's
shape: the trajectory and the critic in, per-step targets and their mask out), the baseline it
subtracts, whether its weights carry gamma^t, and its direction (the score sum or the natural
one). ``estimate(...) -> (gradient, new critic)`` and ``init_critic(S)`` serve them all, in the
optax manner; the critic (or running baseline) is updated only after the gradient is computed,
so the baseline never depends on the trajectory it scores. Adding an estimator is one entry
(and its name in ``names.ESTIMATORS``, which the options check without JAX).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from pgexplore.errors import InvalidArgumentError
from pgexplore.estimators.names import BARRIER_STATES, BASELINES, ESTIMATORS, REGULARIZERS
from pgexplore.estimators.returns import (
    discounted_returns,
    lambda_returns,
    nstep_targets,
    td_targets,
)
from pgexplore.policies import log_softmax_policy, row_sum, softmax_policy
from pgexplore.sampling.rollout import Trajectory


@dataclass(frozen=True)
class EstimatorSpec:
    """The static choices of an estimator (they fix the compiled program).

    name: one of ESTIMATORS.  baseline: for reinforce-baseline, one of BASELINES.
    n: the n of ``nstep``.  discount_weight: keep the gamma^t factor (unbiased; False is the
    thesis' literal, biased form).  regularizer: the exact term added, one of REGULARIZERS.
    skip_zero_lambda: test lambda = 0 at run time and skip the term then (a real branch);
    False always computes it (one branch less to compile, for schedules without lambda = 0).
    barrier_states: one of BARRIER_STATES (``barrier_mask``).
    """

    name: str = "reinforce"
    baseline: str = "running"
    n: int = 3
    discount_weight: bool = True
    regularizer: str = "log-barrier"
    skip_zero_lambda: bool = True
    barrier_states: str = "all"

    def __post_init__(self) -> None:
        if self.name not in ESTIMATORS:
            raise InvalidArgumentError(f"unknown estimator {self.name!r}; known: {', '.join(ESTIMATORS)}")
        if self.baseline not in BASELINES:
            raise InvalidArgumentError(f"unknown baseline {self.baseline!r}; known: {', '.join(BASELINES)}")
        if self.regularizer not in REGULARIZERS:
            raise InvalidArgumentError(
                f"unknown regularizer {self.regularizer!r}; known: {', '.join(REGULARIZERS)}"
            )
        if self.barrier_states not in BARRIER_STATES:
            raise InvalidArgumentError(f"unknown barrier_states {self.barrier_states!r}; known: "
                                       f"{', '.join(BARRIER_STATES)}")
        if isinstance(self.n, bool) or not isinstance(self.n, int) or self.n < 1:
            raise InvalidArgumentError(f"n = {self.n!r} must be an integer >= 1")

    @property
    def estimator(self) -> Estimator:
        return REGISTRY[self.name]

    @property
    def baseline_kind(self) -> str:
        """What is subtracted from the target: none | constant | running | critic."""
        kind = self.estimator.baseline
        return self.baseline if kind == "chosen" else kind

    @property
    def uses_critic(self) -> bool:
        return self.baseline_kind in ("running", "critic")

    @property
    def running_baseline(self) -> bool:
        """The critic is the running per-state mean of Q-hat (npg always uses it)."""
        return self.baseline_kind == "running"


class EstimatorParams(NamedTuple):
    """The numbers of an estimator (traced: one compiled function serves a sweep).

    beta: truncation of (4.10) in [0, 1].  lambda_: regularization weight of (4.1).
    td_lambda: the lambda of TD(lambda).  critic_lr: the critic's step size.
    baseline: the constant b of a constant baseline (normalized units).
    baseline_window: W of the running baseline: 0 averages every visit of a state; W >= 1
    counts at most W earlier visits, so that b(s) tracks the returns of the recent policy.
    """

    beta: float = 1.0
    lambda_: float = 0.0
    td_lambda: float = 0.9
    critic_lr: float = 0.1
    baseline: float = 0.0
    baseline_window: float = 0.0


class CriticState(NamedTuple):
    """Tabular critic V_w (S,) and per-state visit counts (S,): the running baseline's n,
    at most W plus the last update's visits with a ``baseline_window`` W."""

    V: jax.Array
    counts: jax.Array


def init_critic(n_states: int, V: jax.Array | None = None) -> CriticState:
    """A critic at 0 (or at the given values, e.g. the exact V^pi for diagnostics)."""
    v = jnp.zeros(n_states, jnp.float32) if V is None else jnp.asarray(V, jnp.float32)
    return CriticState(v, jnp.zeros(n_states, jnp.float32))


@jax.custom_jvp
def scatter_add(x: jax.Array, idx: jax.Array, values: jax.Array) -> jax.Array:
    """x.at[idx].add(values) for indices known to be in 0..n-1 (states and actions of a
    trajectory), added in the order of ``idx``: x (n,), idx and values (H,).

    Skipping the bounds handling (and jnp's wrap of negative indices) makes the scatter 2.5x
    faster on a CPU. Under vmap it is one scatter over R n bins (``_scatter_add_batched``);
    derivatives (it is linear in x and values) go through jnp's scatter.
    """
    return _scatter_add_runs(x, idx, values)


@scatter_add.defjvp
def _scatter_add_jvp(primals, tangents):
    x, idx, values = primals
    dx, _, dvalues = tangents
    return scatter_add(x, idx, values), dx.at[idx].add(dvalues, mode="promise_in_bounds")


@jax.custom_batching.custom_vmap
def _scatter_add_runs(x: jax.Array, idx: jax.Array, values: jax.Array) -> jax.Array:
    return _scatter_add_1d(x, idx, values)


_SCATTER_DIMS = jax.lax.ScatterDimensionNumbers(update_window_dims=(), inserted_window_dims=(0,),
                                                scatter_dims_to_operand_dims=(0,))


def _scatter_add_1d(x: jax.Array, idx: jax.Array, values: jax.Array) -> jax.Array:
    return jax.lax.scatter_add(x, idx[:, None], values, _SCATTER_DIMS,
                               mode=jax.lax.GatherScatterMode.PROMISE_IN_BOUNDS)


@_scatter_add_runs.def_vmap
def _scatter_add_batched(axis_size: int, in_batched: list[bool], x: jax.Array, idx: jax.Array,
                         values: jax.Array) -> tuple[jax.Array, bool]:
    """R scatters as one into R n bins, run i's bin j at i n + j, updates taken step-major.

    JAX's own batching of the scatter pairs every index with its run's number and transposes
    the (H, R) arrays the rollout's loop writes into run-major order; offsetting the bins
    instead reads them as they lie (REINFORCE at R = 100: 91.7 -> 96.6 million steps/s).
    Each bin still gets its updates in the order of t, so the sums are the same bits.
    """
    x, idx, values = (a if batched else jnp.broadcast_to(a, (axis_size, *a.shape))
                      for a, batched in zip((x, idx, values), in_batched, strict=True))
    n = x.shape[-1]
    if x.ndim != 2 or idx.ndim != 2 or values.ndim != 2 or axis_size * n >= 2**31:
        return jax.vmap(_scatter_add_1d)(x, idx, values), True
    flat = (idx + (n * jnp.arange(axis_size, dtype=idx.dtype))[:, None]).T.reshape(-1)
    return _scatter_add_1d(x.reshape(-1), flat, values.T.reshape(-1)).reshape(x.shape), True


def score_sum(traj: Trajectory, pi: jax.Array, weights: jax.Array) -> jax.Array:
    """sum_t weights_t (e_{s_t, a_t} - pi(.|s_t)), scattered into an (S, A) array."""
    # One scatter of H scalars: sum_t w_t e_{s_t, a_t} = W, and sum_t w_t pi(.|s_t) = W 1 pi.
    S, A = pi.shape
    W = scatter_add(jnp.zeros(S * A, pi.dtype), traj.states * A + traj.actions, weights).reshape(S, A)
    return W - row_sum(W) * pi


def npg_sum(traj: Trajectory, pi: jax.Array, weights: jax.Array) -> jax.Array:
    """sum_t weights_t e_{s_t, a_t} / pi(a_t|s_t), each row minus its mean, (S, A)."""
    S, A = pi.shape
    w = weights / pi[traj.states, traj.actions]
    G = scatter_add(jnp.zeros(S * A, pi.dtype), traj.states * A + traj.actions, w).reshape(S, A)
    return G - row_sum(G) / A


def regularizer_gradient(theta: jax.Array, kind: str) -> jax.Array:
    """grad R(theta): (1/S)(1/A - pi) for the log-barrier (3.1), or the entropy's (Def 3.4)."""
    S, A = theta.shape
    if kind == "none":
        return jnp.zeros_like(theta)
    pi = softmax_policy(theta)
    if kind == "log-barrier":
        return (1.0 / A - pi) / S
    logp = log_softmax_policy(theta)
    H = -(pi * logp).sum(axis=1, keepdims=True)
    return -pi * (logp + H) / S


def regularizer_term(theta: jax.Array, V: jax.Array, lambda_: jax.Array,
                     spec: EstimatorSpec) -> jax.Array:
    """lambda grad R(theta) (``spec.regularizer``) on the ``spec.barrier_states``
    (``barrier_mask``; V (S,) the critic's values), skipped (a real branch) when lambda = 0
    and ``spec.skip_zero_lambda``: on a large table it is a few full passes per episode for
    nothing. The mask is applied inside the branch: outside it, XLA's two CPU emitters fused
    the update differently and their bits disagreed."""
    def term(th, V):
        return barrier_mask(lambda_ * regularizer_gradient(th, spec.regularizer), V,
                            spec.barrier_states)

    if not spec.skip_zero_lambda:
        return term(theta, V)
    return jax.lax.cond(lambda_ != 0, term, lambda th, V: jnp.zeros_like(th), theta, V)


def barrier_mask(reg: jax.Array, V: jax.Array, barrier_states: str) -> jax.Array:
    """lambda grad R (S, A) where it applies: every row (``all``, (4.1)), or (``unrewarded``)
    the rows of the states whose critic value V(s) <= 0 (V (S,)), where no positive return
    has been seen yet. There the policy gradient has only seen costs (DeepSea's move cost),
    and the barrier keeps it from making a state deterministic before a reward reaches it; a
    state whose returns were positive learns from them unbiased. A critic-less estimator
    keeps V = 0, so every state counts as unrewarded (docs/exploration.md)."""
    if barrier_states == "all":
        return reg
    return jnp.where(V[:, None] <= 0.0, reg, 0.0)


def monte_carlo_targets(traj: Trajectory, V, terminal, gamma, horizon: int, spec, params):
    """Q-hat_t, the normalized discounted return from step t, on the steps t <= floor(beta H)
    of (4.10) (beta = 0 is (4.9))."""
    t = jnp.arange(traj.rewards.shape[0])
    return discounted_returns(traj, gamma), traj.valid & (t <= jnp.floor(params.beta * horizon))


def td_targets_of(traj: Trajectory, V, terminal, gamma, horizon: int, spec, params):
    """(1 - gamma) r_t + gamma V(s_{t+1}) (4.3.3), on every valid step."""
    return td_targets(traj, V, terminal, gamma), traj.valid


def nstep_targets_of(traj: Trajectory, V, terminal, gamma, horizon: int, spec, params):
    """The n-step target (4.3.4), n = spec.n, on every valid step."""
    return nstep_targets(traj, V, terminal, gamma, spec.n), traj.valid


def lambda_targets_of(traj: Trajectory, V, terminal, gamma, horizon: int, spec, params):
    """The lambda-return (4.3.4), lambda = params.td_lambda, on every valid step."""
    return lambda_returns(traj, V, terminal, gamma, params.td_lambda), traj.valid


class Estimator(NamedTuple):
    """One estimator of section 4.3. targets(traj, V, terminal, gamma, horizon, spec, params)
    -> (target (H,), mask (H,)); baseline: none | constant | running | critic, or ``chosen``
    (the spec's ``baseline``); discounted: its weights carry gamma^t (with
    ``spec.discount_weight``); direction(traj, pi, w) -> (S, A): ``score_sum`` or ``npg_sum``;
    gradient: it estimates grad V (False: the natural direction, which gradcheck cannot
    compare); return_is_first_target: the episode's return is its target at t = 0 (computed
    once)."""

    targets: Callable
    baseline: str
    discounted: bool = True
    direction: Callable = score_sum
    gradient: bool = True
    return_is_first_target: bool = False


def _targets_and_weights(
    traj: Trajectory, critic: CriticState, terminal: jax.Array, gamma: jax.Array, horizon: int,
    spec: EstimatorSpec, params: EstimatorParams,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Per-step (weight w_t, critic target, mask of steps that enter the gradient)."""
    est = spec.estimator
    H = traj.rewards.shape[0]
    discounted = spec.discount_weight and est.discounted
    disc = gamma ** jnp.arange(H).astype(gamma.dtype) if discounted else jnp.ones(H, gamma.dtype)
    target, mask = est.targets(traj, critic.V, terminal, gamma, horizon, spec, params)
    kind = spec.baseline_kind
    if kind == "none":
        adv = target
    elif kind == "constant":
        adv = target - params.baseline
    else:  # the running mean or the critic
        adv = target - critic.V[traj.states]
    return jnp.where(mask, disc * adv, 0.0), target, mask


def _update_critic(
    critic: CriticState, states: jax.Array, targets: jax.Array, mask: jax.Array,
    spec: EstimatorSpec, params: EstimatorParams,
) -> CriticState:
    if not spec.uses_critic:
        return critic
    m = mask.astype(critic.V.dtype)
    n_new = scatter_add(jnp.zeros_like(critic.counts), states, m)
    if spec.running_baseline:
        # The running mean of Q-hat per state over its n earlier visits and this update's m
        # visits. With a window W the earlier mean weighs as min(n, W) visits,
        # b <- (min(n, W) b + sum of the new Q-hat) / (min(n, W) + m): the exact mean until
        # W visits are in, then an exponential average, so that b follows V^{pi_k}(s) as the
        # policy moves (a mean over every visit lags it).
        window = params.baseline_window
        earlier = jnp.where(window > 0, jnp.minimum(critic.counts, window), critic.counts)
        total = earlier * critic.V + scatter_add(jnp.zeros_like(critic.V), states, m * targets)
        counts = earlier + n_new
        V = jnp.where(counts > 0, total / jnp.maximum(counts, 1.0), critic.V)
        return CriticState(V, counts)
    # The batch rule: every visit's error against the critic before the update. A state seen
    # n times would move by lr n times its mean error, past its targets once lr n > 1 and
    # without bound (the critic diverges) once lr n > 2; each visit's step is instead
    # (1 - (1 - lr)^n) / n, which moves V(s) toward a common target as n single steps of lr
    # would (lr itself for one visit).
    delta = scatter_add(jnp.zeros_like(critic.V), states, m * (targets - critic.V[states]))
    lr = params.critic_lr
    step = jnp.where(n_new > 1, (1.0 - (1.0 - lr) ** n_new) / jnp.maximum(n_new, 1.0), lr)
    return CriticState(critic.V + step * delta, critic.counts + n_new)


def estimate(
    traj: Trajectory, theta: jax.Array, critic: CriticState, terminal: jax.Array,
    gamma: jax.Array, horizon: int, spec: EstimatorSpec, params: EstimatorParams,
) -> tuple[jax.Array, CriticState]:
    """One-trajectory estimate of grad L_lambda(theta) (S, A), and the updated critic.

    ``horizon`` is the trajectory length H^k the sampler used (static); ``terminal`` the (S,)
    mask of terminal states (their value is 0).
    """
    pi = softmax_policy(theta)
    w, target, mask = _targets_and_weights(traj, critic, terminal, gamma, horizon, spec, params)
    reg = regularizer_term(theta, critic.V, params.lambda_, spec)
    grad = _direction(traj, pi, w, spec) + reg
    return grad, _update_critic(critic, traj.states, target, mask, spec, params)


def _direction(traj: Trajectory, pi: jax.Array, w: jax.Array, spec: EstimatorSpec) -> jax.Array:
    return spec.estimator.direction(traj, pi, w)


def estimate_minibatch(
    trajs: Trajectory, theta: jax.Array, critic: CriticState, terminal: jax.Array,
    gamma: jax.Array, horizon: int, spec: EstimatorSpec, params: EstimatorParams,
) -> tuple[jax.Array, CriticState]:
    """(4.13): the mean of the one-trajectory estimates over M trajectories (leading axis).

    All M use the same critic; the critic then learns from all M trajectories at once.
    """
    pi = softmax_policy(theta)

    def one(traj):
        w, target, mask = _targets_and_weights(traj, critic, terminal, gamma, horizon, spec, params)
        return _direction(traj, pi, w, spec), target, mask

    grads, targets, masks = jax.vmap(one)(trajs)
    reg = regularizer_term(theta, critic.V, params.lambda_, spec)
    grad = grads.mean(axis=0) + reg
    new = _update_critic(critic, trajs.states.reshape(-1), targets.reshape(-1),
                         masks.reshape(-1), spec, params)
    return grad, new


# npg weighs every visit alike: its step is per state, not discounted from the start.
REGISTRY: dict[str, Estimator] = {
    "reinforce": Estimator(monte_carlo_targets, "none", return_is_first_target=True),
    "reinforce-baseline": Estimator(monte_carlo_targets, "chosen", return_is_first_target=True),
    "actor-critic": Estimator(td_targets_of, "critic"),
    "nstep": Estimator(nstep_targets_of, "critic"),
    "td-lambda": Estimator(lambda_targets_of, "critic"),
    "npg": Estimator(monte_carlo_targets, "running", discounted=False, direction=npg_sum,
                     gradient=False),
}
