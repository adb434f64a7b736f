"""The finite MDP value (thesis Definition 1.2) and its validation (its checks are
``mdp.checks.dense_parts``, beside those it shares with the sparse MDP).

A :class:`FiniteMDP` holds dense float64 arrays ``P[s, a, s']`` (S x A x S) and ``r[s, a]``
(S x A), a start distribution, an optional default discount, the terminal states and names.
Terminal states are made absorbing with zero reward when the MDP is built (Remark after
Definition 1.35); the original terminal set is kept in ``terminal`` so that samplers can end
episodes there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.checks import check_gamma, dense_parts


@dataclass(frozen=True, eq=False)
class FiniteMDP:
    """A finite MDP M = (S, A, P, r) with start distribution (thesis Def 1.2, 1.34, 1.35).

    Attributes:
        P: (S, A, S) transition probabilities ``P[s, a, s'] = P(s'|s, a)``, float64.
        r: (S, A) expected rewards ``r(s, a)`` in the user's units, float64.
        start: (S,) start distribution (the s0 of an online model, or mu of a mu-reset model).
        gamma: default discount factor in [0, 1), or None when the MDP does not fix one.
        terminal: (S,) bool mask of the original terminal states (absorbing, zero reward).
        state_names, action_names: unique names, ``s0..`` and ``a0..`` by default.
        reward_noise: (S, A) standard deviations sigma(s, a) of Gaussian reward noise, or
            None: the sampler draws r(s, a) + sigma(s, a) eps, eps ~ N(0, 1); ``r`` stays the
            mean, which every exact quantity uses. Give a number for every pair or an array.

    Build it with ``FiniteMDP(P, r, start=..., ...)``: the arrays are validated, upcast to
    float64, rows renormalized to sum exactly to 1, terminal rows replaced by self-loops with
    zero reward, and stored read-only. Errors name the offending entry.
    """

    P: np.ndarray
    r: np.ndarray
    start: np.ndarray | None = None
    gamma: float | None = None
    terminal: object = ()
    state_names: Sequence[str] | None = None
    action_names: Sequence[str] | None = None
    name: str = "mdp"
    meta: dict = field(default_factory=dict)
    reward_noise: object = None
    n_states: int = field(init=False)  # S and A, from P's shape
    n_actions: int = field(init=False)

    def __post_init__(self) -> None:
        parts = dense_parts(self.P, self.r, self.start, self.gamma, self.terminal,
                            self.state_names, self.action_names, self.reward_noise)
        for name, value in parts._asdict().items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "n_states", parts.P.shape[0])
        object.__setattr__(self, "n_actions", parts.P.shape[1])

    # -- sizes and lookups -------------------------------------------------------------
    @property
    def terminal_states(self) -> tuple[int, ...]:
        return tuple(int(s) for s in np.flatnonzero(self.terminal))

    def state_index(self, state: int | str) -> int:
        """Index of a state given by index or by name."""
        return _lookup(state, self.state_names, "state")

    def action_index(self, action: int | str) -> int:
        """Index of an action given by index or by name."""
        return _lookup(action, self.action_names, "action")

    def resolve_gamma(self, gamma: float | None) -> float:
        """Return ``gamma`` if given, else the MDP's own; raise if neither exists."""
        if gamma is not None:
            return check_gamma(gamma)
        if self.gamma is None:
            raise InvalidArgumentError(
                f"MDP {self.name!r} has no default gamma: pass one (e.g. --gamma 0.9)"
            )
        return self.gamma

    def replace(self, **changes: object) -> FiniteMDP:
        """Return a copy with some fields changed (validated again)."""
        fields = dict(
            P=self.P, r=self.r, start=self.start, gamma=self.gamma, terminal=self.terminal,
            state_names=self.state_names, action_names=self.action_names, name=self.name,
            meta=dict(self.meta), reward_noise=self.reward_noise,
        )
        fields.update(changes)
        return FiniteMDP(**fields)  # type: ignore[arg-type]

    def __repr__(self) -> str:
        return (
            f"FiniteMDP(name={self.name!r}, n_states={self.n_states}, "
            f"n_actions={self.n_actions}, gamma={self.gamma}, "
            f"terminal={list(self.terminal_states)}"
            + (")" if self.reward_noise is None else
               f", reward_noise up to {float(self.reward_noise.max()):g})")
        )


def _lookup(key: int | str, names: tuple[str, ...], what: str) -> int:
    if isinstance(key, str):
        try:
            return names.index(key)
        except ValueError:
            raise InvalidArgumentError(f"unknown {what} {key!r}; known: {', '.join(names)}") from None
    if isinstance(key, (bool, np.bool_)) or not isinstance(key, (int, np.integer)):
        raise InvalidArgumentError(f"{what} must be an index or a name, got {key!r}")
    if not 0 <= int(key) < len(names):
        raise InvalidArgumentError(f"{what} {key} is out of range [0, {len(names)})")
    return int(key)


def normalize_rewards(mdp: FiniteMDP) -> tuple[FiniteMDP, float, float]:
    """Map rewards affinely onto [0, 1] (thesis Remark in 1.1.1): r' = (r - r_inf)/(r_sup - r_inf).

    ``r_inf`` and ``r_sup`` are taken over every entry, absorbing states' zeros included, so that
    every normalized value is the same affine image of the original one,
    ``V'(s) = (V(s) - r_inf) / (r_sup - r_inf)`` for every policy (normalized values average the
    reward, Lemma 4.1). Note: when ``r_inf < 0`` absorbing states then earn ``-r_inf/(r_sup -
    r_inf)`` per step. A constant reward maps to 0. Returns (mdp', r_inf, r_sup).
    """
    lo, hi = float(mdp.r.min()), float(mdp.r.max())
    scale = hi - lo
    r = np.zeros_like(mdp.r) if scale == 0 else (mdp.r - lo) / scale
    # Built without terminal states (their rows are already absorbing) so that the shifted
    # absorbing reward survives; the terminal mask is then restored for the samplers.
    out = FiniteMDP(
        P=mdp.P, r=r, start=mdp.start, gamma=mdp.gamma, terminal=(),
        state_names=mdp.state_names, action_names=mdp.action_names,
        name=mdp.name, meta={**mdp.meta, "reward_affine": (lo, hi)},
        reward_noise=None if mdp.reward_noise is None or scale == 0 else mdp.reward_noise / scale,
    )
    object.__setattr__(out, "terminal", mdp.terminal)
    return out, lo, hi


def reachable_states(mdp: FiniteMDP, sources: np.ndarray | None = None) -> np.ndarray:
    """Bool mask of the states visitable from the support of ``sources`` (thesis 5.2, Fact)."""
    src = mdp.start if sources is None else np.asarray(sources, dtype=np.float64)
    adj = mdp.P.max(axis=1) > 0  # (S, S): some action moves s to s' with positive probability
    seen = src > 0
    frontier = seen.copy()
    while frontier.any():
        nxt = adj[frontier].any(axis=0) & ~seen
        seen |= nxt
        frontier = nxt
    return seen


def restrict_to_reachable(mdp: FiniteMDP) -> tuple[FiniteMDP, np.ndarray]:
    """Drop the states not visitable from the start distribution (Fact in thesis 5.2).

    Returns ``(mdp', index)`` where ``index[i]`` is the original index of state i of mdp'.
    Transitions out of visitable states never reach the dropped ones, so rows still sum to 1.
    """
    keep = reachable_states(mdp)
    index = np.flatnonzero(keep)
    P = mdp.P[np.ix_(index, np.arange(mdp.n_actions), index)]
    out = FiniteMDP(
        P=P, r=mdp.r[index], start=mdp.start[index], gamma=mdp.gamma,
        terminal=mdp.terminal[index],
        state_names=[mdp.state_names[i] for i in index], action_names=mdp.action_names,
        name=mdp.name, meta={**mdp.meta, "original_states": index.tolist()},
        reward_noise=None if mdp.reward_noise is None else mdp.reward_noise[index],
    )
    return out, index


def isclose_mdp(a: FiniteMDP, b: FiniteMDP, atol: float = 0.0) -> bool:
    """True when two MDPs have the same arrays (within ``atol``), start and terminal set."""
    return (
        a.P.shape == b.P.shape
        and np.allclose(a.P, b.P, rtol=0, atol=atol)
        and np.allclose(a.r, b.r, rtol=0, atol=atol)
        and np.allclose(a.start, b.start, rtol=0, atol=atol)
        and (a.reward_noise is None) == (b.reward_noise is None)
        and (a.reward_noise is None or np.allclose(a.reward_noise, b.reward_noise, rtol=0, atol=atol))
        and bool(np.array_equal(a.terminal, b.terminal))
        and (a.gamma == b.gamma or (a.gamma is not None and b.gamma is not None
                                    and math.isclose(a.gamma, b.gamma)))
    )
