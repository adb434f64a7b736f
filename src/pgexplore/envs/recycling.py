"""The recycling robot: Example 1.11 (Figure 1.5) and the chapter-6 variant (section 6.1)."""

from __future__ import annotations

import numpy as np

from pgexplore.envs._checks import require_float, require_gamma, require_probability
from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.finite import FiniteMDP


def recycling_robot(
    alpha: float = 0.8,
    beta: float = 0.6,
    r_search: float = 1.0,
    r_wait: float = 0.1,
    r_rescue: float = -3.0,
    gamma: float = 0.9,
) -> FiniteMDP:
    """Recycling robot of Example 1.11: states {high, low}, actions {search, wait, recharge}.

    Transitions as in Figure 1.5: search keeps high w.p. ``alpha`` and keeps low w.p. ``beta``
    (else the battery is depleted and the robot is rescued back to high); wait stays; recharge
    goes to high. Rewards r(s, search) = r_search, r(s, wait) = r_wait, r(s, recharge) = 0.
    The thesis leaves the numbers open: alpha, beta and the rewards are parameters, and
    ``r_rescue`` (Sutton & Barto's -3 for being rescued, the default; 0 gives the thesis'
    rewards exactly) is added in expectation to r(low, search). Start: high. Requires
    r_search > r_wait as the example does.
    """
    alpha = require_probability("alpha", alpha)
    beta = require_probability("beta", beta)
    r_search = require_float("r_search", r_search)
    r_wait = require_float("r_wait", r_wait)
    r_rescue = require_float("r_rescue", r_rescue)
    if not r_search > r_wait:
        raise InvalidArgumentError(
            f"parameter r_search = {r_search} must exceed r_wait = {r_wait} (Example 1.11)"
        )
    HIGH, LOW = 0, 1
    SEARCH, WAIT, RECHARGE = 0, 1, 2
    P = np.zeros((2, 3, 2))
    P[HIGH, SEARCH] = [alpha, 1 - alpha]
    P[LOW, SEARCH] = [1 - beta, beta]
    P[HIGH, WAIT, HIGH] = P[LOW, WAIT, LOW] = 1.0
    P[:, RECHARGE, HIGH] = 1.0
    r = np.array([[r_search, r_wait, 0.0], [r_search + (1 - beta) * r_rescue, r_wait, 0.0]])
    return FiniteMDP(P, r, start=[1.0, 0.0], gamma=require_gamma("gamma", gamma),
                     state_names=["high", "low"], action_names=["search", "wait", "recharge"],
                     name="recycling")


def recycling_robot_levels(
    drop: tuple[float, ...] = (0.5, 0.25, 0.1),
    r_search: float = 1.0,
    r_wait: float = 0.1,
    gamma: float = 0.9,
) -> FiniteMDP:
    """Chapter-6 recycling robot (section 6.1, Figure 6.1d).

    Non-terminal battery levels {high, mid, low}, terminal {depleted, overcharged} (absorbing,
    zero reward). search earns ``r_search`` = 1 and drops the level by one with probability
    ``drop`` = (1/2, 1/4, 1/10) from high to low (low drops to depleted); wait earns 0.1 and
    keeps the level; recharge earns 0 and raises the level by one, so recharging at high
    overcharges. The thesis does not draw the recharge arrows in text: raising one level is our
    reading of "reduces the risk of depleting the battery" together with the overcharged state.
    Start: high; gamma 0.9 (the thesis does not state it).
    """
    if len(drop) != 3:
        raise InvalidArgumentError(f"parameter drop must have 3 entries (high, mid, low), got {drop}")
    drop = tuple(require_probability(f"drop[{i}]", p) for i, p in enumerate(drop))
    r_search = require_float("r_search", r_search)
    r_wait = require_float("r_wait", r_wait)
    HIGH, MID, LOW, DEPLETED, OVER = range(5)
    SEARCH, WAIT, RECHARGE = range(3)
    P = np.zeros((5, 3, 5))
    r = np.zeros((5, 3))
    for level, below, above, p in ((HIGH, MID, OVER, drop[0]), (MID, LOW, HIGH, drop[1]),
                                   (LOW, DEPLETED, MID, drop[2])):
        P[level, SEARCH, below] = p
        P[level, SEARCH, level] += 1 - p
        P[level, WAIT, level] = 1.0
        P[level, RECHARGE, above] = 1.0
        r[level] = [r_search, r_wait, 0.0]
    P[DEPLETED, :, DEPLETED] = P[OVER, :, OVER] = 1.0
    return FiniteMDP(P, r, start=[1, 0, 0, 0, 0], gamma=require_gamma("gamma", gamma),
                     terminal=[DEPLETED, OVER],
                     state_names=["high", "mid", "low", "depleted", "overcharged"],
                     action_names=["search", "wait", "recharge"], name="recycling-levels")
