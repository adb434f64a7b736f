"""The step rules of the policy-gradient methods: the minibatch sum (4.13), the ``decay`` and
``rms`` rules, and the floor-safe restart point (Algorithm 2 line 9)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.engine.metrics import pairwise_sum
from pgexplore.methods.pg.schedule import RMS_DECAY
from pgexplore.policies import row_max, row_sum, softmax_policy


class Optimizer(NamedTuple):
    """What a step rule carries. grad_sum: the estimates summed since the last update ((1, 1)
    when no update sums several); grad_n: how many; rms: (2,) the ``rms`` rule's running mean
    of ||g||^2 and its update count ((S + 1, 2) per state, ``rms_state_scale``)."""

    grad_sum: jax.Array
    grad_n: jax.Array
    rms: jax.Array


class UpdateRule(NamedTuple):
    """What an update compiles in (static; branches a schedule never takes are left out):
    ``accumulates``, the minibatch sum over episodes (4.13); ``normalizes``, the ``rms``
    scale; ``state_rms``, the per-state scale (``rms_state_scale``)."""

    accumulates: bool = False
    normalizes: bool = False
    state_rms: bool = False


def init_optimizer(n_states: int, n_actions: int, rule: UpdateRule) -> Optimizer:
    """A fresh rule's state as NumPy arrays."""
    return Optimizer(np.zeros((n_states, n_actions) if rule.accumulates else (1, 1), np.float32),
                     np.zeros((), np.int32),
                     np.zeros((n_states + 1, 2) if rule.state_rms else 2, np.float32))


def fresh(opt: Optimizer) -> Optimizer:
    """A stage starts: no minibatch in progress, no running scale."""
    return jax.tree.map(jnp.zeros_like, opt)


def _running_scale(rms: jax.Array, norm2: jax.Array) -> tuple[jax.Array, jax.Array]:
    """One step of the ``rms`` recursion for state(s) rms (..., 2) = (v, updates so far) and
    squared norm(s) norm2 (...): (1 / sqrt(v-hat), the updated (v, n)), v-hat bias-corrected."""
    v = RMS_DECAY * rms[..., 0] + (1.0 - RMS_DECAY) * norm2
    n = rms[..., 1] + 1.0
    v_hat = v / (1.0 - RMS_DECAY ** n)
    return jax.lax.rsqrt(jnp.where(v_hat > 0.0, v_hat, 1.0)), jnp.stack([v, n], axis=-1)


def rms_scale(rms: jax.Array, grad: jax.Array, alpha: jax.Array, apply: jax.Array,
              normalize: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(the step's alpha, the new running state) of the ``rms`` rule for ``grad``: alpha /
    sqrt(v-hat) with v the running mean of ||grad||^2 (decay RMS_DECAY, bias-corrected), rms =
    (v, updates so far); ``alpha`` as it is where not ``normalize``."""
    # A sum of exactly zero (no reward seen) carries no scale and is not averaged in. The
    # scale is one number per run, applied by a product (a division fused into the table's
    # update rounded differently under XLA's two CPU emitters).
    norm2 = pairwise_sum((grad * grad).reshape(-1))
    inv, moved = _running_scale(rms, norm2)
    return (jnp.where(normalize, alpha * inv, alpha),
            jnp.where(apply & normalize & (norm2 > 0.0), moved, rms))


def rms_state_scale(rms: jax.Array, grad: jax.Array, alpha: jax.Array, apply: jax.Array,
                    normalize: jax.Array, final: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``rms_scale`` per state for grad (S, A): alpha / sqrt(v-hat_s) (S, 1), v_s the running
    mean of ||grad_s||^2 over the updates with grad_s != 0, each row bias-corrected by its own
    count; rms (S + 1, 2), the last row the global rule's state, which applies when ``final``
    (the final stage keeps the global scale; both are carried, only the one applied moves)."""
    g_alpha, g_rms = rms_scale(rms[-1], grad, alpha, apply, normalize & final)
    rows = rms[:-1]
    norm2 = row_sum(grad * grad)[..., 0]
    inv, moved = _running_scale(rows, norm2)
    moves = apply & normalize & ~final & (norm2 > 0.0)
    rows = jnp.where(moves[:, None], moved, rows)
    per_state = jnp.where(normalize, alpha * inv, alpha)[:, None]
    return (jnp.where(final, g_alpha, per_state), jnp.concatenate([rows, g_rms[None]]))


def update(theta: jax.Array, opt: Optimizer, grad: jax.Array, alpha: jax.Array,
           apply: jax.Array, normalize: jax.Array, rule: UpdateRule,
           final: jax.Array | None = None) -> tuple[jax.Array, Optimizer]:
    """theta after one more estimate: summed into the minibatch, applied when ``apply``
    (theta += alpha sum, ``decay``; or alpha sum / sqrt(v-hat), ``rms``, v the running mean
    of ||sum||^2 with decay RMS_DECAY, bias-corrected; the scale of the sum cancels).
    ``rule`` (static) compiles in the sum, the rms scale and the per-state scale (``final``
    then picks the global one)."""
    if rule.accumulates:
        grad = opt.grad_sum + grad
    rms = opt.rms
    if rule.state_rms:
        alpha, rms = rms_state_scale(rms, grad, alpha, apply, normalize, final)
    elif rule.normalizes:
        alpha, rms = rms_scale(rms, grad, alpha, apply, normalize)
    step = alpha * grad
    if rule.accumulates:
        return (jnp.where(apply, theta + step, theta),
                Optimizer(jnp.where(apply, 0.0, grad), jnp.where(apply, 0, opt.grad_n + 1), rms))
    return theta + step, opt._replace(rms=rms)


def safe_theta(theta: jax.Array, epsilon_pp: jax.Array) -> jax.Array:
    """The logits closest to ``theta`` (mixing toward uniform) with pi(a|s) >= epsilon_pp.

    pi' = (1 - eta) pi + eta / A per state with the smallest eta in [0, 1] that works
    (Algorithm 2 line 9). A state already above the floor (eta = 0) keeps its logits as they
    are, so theta = 0 (uniform) is returned unchanged, bit for bit (log pi recentred gave up to
    5e-7 instead of 0 for 7, 8, 10, 11 or 12 actions).
    """
    A = theta.shape[1]
    pi = softmax_policy(theta)
    low = -row_max(-pi)
    eta = jnp.clip((epsilon_pp - low) / jnp.maximum(1.0 / A - low, 1e-30), 0.0, 1.0)
    mixed = (1.0 - eta) * pi + eta / A
    out = jnp.log(mixed)
    return jnp.where(eta > 0.0, out - row_sum(out) / A, theta)
