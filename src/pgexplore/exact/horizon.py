"""The finite-horizon episodic setting's exact quantities, by backward induction.

An episode is H steps h = 0, ..., H - 1 (the papers' h = 1, ..., H, shifted by one), a policy
is non-stationary, pi (H, S, A) with pi[h] the rule of step h, and values are the expected sum
of the episode's H rewards, discounted by gamma (default 1: undiscounted, as Azar, Osband and
Munos 2017, eq. (1), and Osband, Russo and Van Roy 2013 state it). They are not normalized:
(1.11)'s (1 - gamma) has no meaning at gamma = 1. Backward induction (Puterman 1994, sec. 4.5):

    V_H = 0,   Q_h(s, a) = r(s, a) + gamma sum_s' P(s'|s, a) V_{h+1}(s'),
    V*_h(s) = max_a Q*_h(s, a),   V^pi_h(s) = sum_a pi_h(a|s) Q^pi_h(s, a).

Terminal states are absorbing with reward 0 (``FiniteMDP``), so an episode that ends early
collects nothing more. One code path serves dense and successor-list MDPs: every backup is one
product with the solver's (S A) x S kernel (``exact.solver``).
"""

from __future__ import annotations

import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.exact.solver import solver
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def _horizon(H: object) -> int:
    if isinstance(H, bool) or not isinstance(H, int | np.integer) or H < 1:
        raise InvalidArgumentError(f"horizon H = {H!r}: expected an integer >= 1")
    return int(H)


def _gamma(gamma: object) -> float:
    g = float(gamma)
    if not 0.0 <= g <= 1.0:
        raise InvalidArgumentError(f"gamma = {gamma!r}: expected a discount in [0, 1]")
    return g


def optimal_stages(mdp: FiniteMDP | SparseMDP, H: int, gamma: float = 1.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(V*, Q*): V* (H + 1, S) with V*[H] = 0, Q* (H, S, A), by backward induction."""
    H, g = _horizon(H), _gamma(gamma)
    kernel, r = solver(mdp).kernel, mdp.r
    S, A = r.shape
    V = np.zeros((H + 1, S))
    Q = np.empty((H, S, A))
    for h in range(H - 1, -1, -1):
        Q[h] = r + g * (kernel @ V[h + 1]).reshape(S, A)
        V[h] = Q[h].max(axis=1)
    return V, Q


def as_stages(pi: np.ndarray, H: int, shape: tuple[int, int]) -> np.ndarray:
    """A policy as (H, S, A): a stationary (S, A) one repeated H times, or (H, S, A) as given;
    any other shape, or a row that is not a distribution, is refused naming it."""
    pi = np.asarray(pi, dtype=float)
    if pi.shape == shape:
        pi = np.broadcast_to(pi, (H, *shape))
    if pi.shape != (H, *shape):
        raise InvalidArgumentError(f"policy of shape {pi.shape}: expected {(H, *shape)} "
                                   f"(one rule per step) or {shape} (stationary)")
    bad = np.argwhere((pi < 0).any(axis=-1) | (np.abs(pi.sum(axis=-1) - 1.0) > 1e-8))
    if bad.size:
        h, s = (int(x) for x in bad[0])
        raise InvalidArgumentError(f"policy row pi[{h}][{s}] = {pi[h, s].tolist()} is not a "
                                   "distribution over actions")
    return pi


def policy_stages(mdp: FiniteMDP | SparseMDP, pi: np.ndarray, H: int, gamma: float = 1.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(V^pi, Q^pi) of a non-stationary policy pi (H, S, A) (or a stationary (S, A) one):
    V^pi (H + 1, S) with V^pi[H] = 0, Q^pi (H, S, A)."""
    H, g = _horizon(H), _gamma(gamma)
    kernel, r = solver(mdp).kernel, mdp.r
    S, A = r.shape
    pi = as_stages(pi, H, (S, A))
    V = np.zeros((H + 1, S))
    Q = np.empty((H, S, A))
    for h in range(H - 1, -1, -1):
        Q[h] = r + g * (kernel @ V[h + 1]).reshape(S, A)
        V[h] = np.sum(pi[h] * Q[h], axis=1)
    return V, Q


def greedy_stages(Q: np.ndarray) -> np.ndarray:
    """The greedy non-stationary policy of Q (H, S, A): mass split evenly over argmax ties."""
    best = Q.max(axis=-1, keepdims=True) <= Q
    return best / best.sum(axis=-1, keepdims=True)


def start_value(mdp: FiniteMDP | SparseMDP, V: np.ndarray) -> float:
    """V_0(s0) averaged over the start distribution mu: the episode's value (V (H + 1, S))."""
    return float(mdp.start @ V[0])
