"""RiverSwim (Strehl and Littman 2008, Figure 3): a chain against a current."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma, require_int
from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP

# The two published versions' numbers: (p_up, p_down, small_reward, large_reward, start).
VARIANTS = {"strehl-littman": (0.3, 0.1, 5.0, 10_000.0, "source"),
            "osband": (0.35, 0.05, 0.005, 1.0, "bank")}


def riverswim(
    n_states: int = 6,
    p_up: float | None = None,
    p_down: float | None = None,
    small_reward: float | None = None,
    large_reward: float | None = None,
    gamma: float = 0.95,
    start: str | None = None,
    variant: str = "strehl-littman",
) -> FiniteMDP | SparseMDP:
    """RiverSwim with ``n_states`` states s_0 (river bank) ... s_{n-1} (upstream), actions
    0 = left (with the current) and 1 = right (against it), no terminal state. Two published
    versions (``variant``); a number left None is the variant's.

    ``"strehl-littman"`` (the default; Strehl and Littman 2008, J. Comput. Syst. Sci. 74,
    Figure 3, as their arcs (probability, reward) read):

    - left: s -> max(s - 1, 0) with probability 1; left in s_0 pays ``small_reward`` (5);
    - right in s_0: s_1 with ``p_up`` (0.3), stay 1 - p_up (0.7);
    - right in s_1 .. s_{n-2}: up with p_up (0.3), stay 1 - p_up - p_down (0.6), down with
      ``p_down`` (0.1);
    - right in s_{n-1}: stay with p_up (0.3), paid ``large_reward`` (10,000), else down (0.7).

    Rewards here are expected rewards r(s, a): right in s_{n-1} pays p_up * large_reward
    (3,000). ``start = "source"`` (its default) starts in s_1 or s_2 with probability 1/2 each
    (the source); ``"bank"`` in s_0. gamma 0.95 is the source's.

    ``"osband"`` (Osband, Russo and Van Roy 2013, Figure 2, as TabulaRL's ``make_riverSwim``
    builds it; the finite-horizon literature's, e.g. rlberry and Colosseum): right in s_0 goes
    up with 0.6 and stays with 0.4; in s_1 .. s_{n-2} up 0.35, stay 0.6, down 0.05; in s_{n-1}
    stays with 0.6 (else down) and pays 1 whatever follows; left in s_0 pays 0.005; the start
    is the bank s_0. Its numbers are fixed: only ``n_states`` and ``gamma`` are parameters.
    """
    n = require_int("n_states", n_states, 3, 100_000)
    if variant not in VARIANTS:
        raise InvalidArgumentError(f"parameter variant = {variant!r}: expected one of "
                                   f"{', '.join(map(repr, VARIANTS))}")
    given = {"p_up": p_up, "p_down": p_down, "small_reward": small_reward,
             "large_reward": large_reward, "start": start}
    if variant == "osband":
        fixed = [k for k, v in given.items() if v is not None]
        if fixed:
            raise InvalidArgumentError(f"parameter {fixed[0]} = {given[fixed[0]]!r}: the "
                                       "'osband' variant's numbers are fixed (only n_states "
                                       "and gamma are parameters)")
        return _osband(n, require_gamma("gamma", gamma))
    p_up, p_down, small_reward, large_reward, start = (
        default if v is None else v for v, default in zip(given.values(), VARIANTS[variant],
                                                           strict=True))
    p_up = require_float("p_up", p_up, 0.0, 1.0)
    p_down = require_float("p_down", p_down, 0.0, 1.0 - p_up)
    small_reward = require_float("small_reward", small_reward)
    large_reward = require_float("large_reward", large_reward)
    g = require_gamma("gamma", gamma)
    kernel = Transitions(n, 2)
    s = np.arange(n)
    kernel.add(s, 0, np.maximum(s - 1, 0))
    kernel.add(0, 1, 1, p_up)
    kernel.add(0, 1, 0, 1.0 - p_up)
    middle = s[1:-1]
    kernel.add(middle, 1, middle + 1, p_up)
    kernel.add(middle, 1, middle, 1.0 - p_up - p_down)
    kernel.add(middle, 1, middle - 1, p_down)
    kernel.add(n - 1, 1, n - 1, p_up)
    kernel.add(n - 1, 1, n - 2, 1.0 - p_up)
    r = np.zeros((n, 2))
    r[0, 0] = small_reward
    r[n - 1, 1] += p_up * large_reward
    return _built(kernel, r, _start(n, start), g, "riverswim")


def _start(n: int, start: str) -> np.ndarray:
    mu = np.zeros(n)
    if start == "source":
        mu[[1, 2]] = 0.5
    elif start == "bank":
        mu[0] = 1.0
    else:
        raise InvalidArgumentError(f"parameter start = {start!r}: expected 'source' or 'bank'")
    return mu


def _built(kernel, r, mu, g, name):
    n = r.shape[0]
    return kernel.build(r, mu, g, name, state_names=[f"s{i}" for i in range(n)],
                        action_names=["left", "right"], meta={"good_actions": [1] * n})


def _osband(n: int, g: float) -> FiniteMDP | SparseMDP:
    kernel = Transitions(n, 2)
    s = np.arange(n)
    kernel.add(s, 0, np.maximum(s - 1, 0))
    kernel.add(0, 1, 1, 0.6)
    kernel.add(0, 1, 0, 0.4)
    middle = s[1:-1]
    kernel.add(middle, 1, middle + 1, 0.35)
    kernel.add(middle, 1, middle, 0.6)
    kernel.add(middle, 1, middle - 1, 0.05)
    kernel.add(n - 1, 1, n - 1, 0.6)
    kernel.add(n - 1, 1, n - 2, 0.4)
    r = np.zeros((n, 2))
    r[0, 0] = 0.005
    r[n - 1, 1] = 1.0
    return _built(kernel, r, _start(n, "bank"), g, "riverswim")
