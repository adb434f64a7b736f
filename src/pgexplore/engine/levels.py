"""Exact policy values on an acyclic MDP by one backward pass over its levels.

An MDP is acyclic here when its transition graph (an edge s -> s' for every slot with
P(s'|s, a) > 0, any action) has no cycle but self-loops: DeepSea and bsuite's stochastic
DeepSea, the combination lock, every family whose episodes end in an absorbing terminal
within a bounded depth. Its level of a state is the length of the longest path to a state
with no edge but self-loops (level 0: absorbing and terminal states), so every successor of
a state at level l > 0 is itself or lies below l (Kahn's algorithm, a topological order).

Evaluating pi backward through the levels is exact in one pass: with p_s = P_pi(s|s),
(1 - gamma p_s) V(s) = (1 - gamma) r_pi(s) + gamma sum_{s' != s} P_pi(s'|s) V(s'), whose
right-hand side only reads levels already done. That is S A K work and L sequential steps a
point, where the warm-started sweeps of ``metrics.sparse_values`` need up to L sweeps of
S A K each (a change of pi deep in DeepSea reaches the start one level a sweep), and it is
exact to float32 rounding rather than within ``metrics.SWEEP_TOLERANCE``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse as sp

from pgexplore.engine.metrics import pairwise_sum
from pgexplore.exact.control import transition_graph
from pgexplore.policies import row_sum


def acyclic_levels(succ: np.ndarray, prob: np.ndarray) -> np.ndarray | None:
    """The states by level, (L, W) int32, level l's states in row l (ascending) and the
    rows padded with S; None if the graph of succ (S, A, K) over the slots with prob > 0
    (``exact.control.transition_graph``) has a cycle other than a self-loop."""
    graph = transition_graph(np.asarray(succ), np.asarray(prob)).tocoo()
    S = graph.shape[0]
    off = graph.row != graph.col  # self-loops are solved in place, not ordered
    graph = sp.csr_matrix((graph.data[off], (graph.row[off], graph.col[off])), shape=(S, S))
    out_degree = np.diff(graph.indptr)
    into = graph.tocsc()  # column s': the states with an edge to s'
    rows, frontier, done = [], np.flatnonzero(out_degree == 0), 0
    while frontier.size:
        rows.append(frontier)
        done += frontier.size
        preds = into[:, frontier].indices
        np.subtract.at(out_degree, preds, 1)
        touched = np.unique(preds)
        frontier = touched[out_degree[touched] == 0]
    if done < S:
        return None
    levels = np.full((len(rows), max(r.size for r in rows)), S, np.int32)
    for i, r in enumerate(rows):
        levels[i, :r.size] = r
    return levels


def level_values(levels: jax.Array, succ: jax.Array, prob: jax.Array, reward: jax.Array,
                 gamma: jax.Array, pi: jax.Array) -> jax.Array:
    """V^pi (R, S) of policies pi (R, S, A), normalized (1.11), by the backward pass of the
    module docstring over ``levels`` (L, W) (``acyclic_levels``; padding S reads a clipped
    state and its write is dropped). Sums run in a fixed order (``pairwise_sum``,
    ``row_sum``), so run i's values are the same bits for any number of runs."""
    base = (1.0 - gamma) * row_sum(pi * reward)[..., 0]

    def level(V, idx):
        nxt, p = succ[idx], prob[idx]  # (W, A, K)
        stay = nxt == idx[:, None, None]
        pi_l = jnp.take(pi, idx, axis=1, mode="clip")  # (R, W, A)
        ahead = pairwise_sum(jnp.where(stay, 0.0, p) * jnp.take(V, nxt, axis=-1))
        p_self = row_sum(pi_l * pairwise_sum(jnp.where(stay, p, 0.0)))[..., 0]
        other = row_sum(pi_l * ahead)[..., 0]
        value = (jnp.take(base, idx, axis=1, mode="clip") + gamma * other) / (1.0 - gamma * p_self)
        return V.at[:, idx].set(value, mode="drop"), None

    return jax.lax.scan(level, jnp.zeros_like(base), levels)[0]


__all__ = ["acyclic_levels", "level_values"]
