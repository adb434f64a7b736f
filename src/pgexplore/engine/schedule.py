"""What the loop reads of a method's schedule (``Schedule``: one row per call to the real
sampling model), and the episodes' horizons H^k every family chooses from: a constant, the
practical ceil(3 / (1 - gamma)), or the theory preset's log horizons (Theorem 5.1). A family's
own columns (the policy-gradient family's step sizes, restarts, ...) live in its schedule
(``methods.pg.schedule``, ``methods.explore.schedule``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from pgexplore.errors import InvalidArgumentError


@dataclass(frozen=True)
class Schedule:
    """What the loop reads of a method's schedule, one row per call to the real sampling model:
    ``horizon`` H^n (episodes,), the trajectory length the loop evaluates the regret term
    with, the ``metric`` flag (``with_metric_grid``), and the method's own per-episode columns
    ``own`` (name -> (episodes,) array, e.g. ``PgSchedule``'s), which the loop hands to the
    method's episode in ``row`` with ``horizon``, ``metric`` and ``active`` and never reads;
    ``hint(k)``: what the message of a table that turned NaN at episode k adds (``PgSchedule``:
    the step size there)."""

    horizon: np.ndarray
    own: dict = field(default_factory=dict)
    metric: np.ndarray | None = None
    hint: Callable[[int], str] = lambda k: ""
    episodes: int = field(init=False)  # the budget, and the longest H^n
    max_horizon: int = field(init=False)

    def __post_init__(self) -> None:
        if self.metric is None:
            object.__setattr__(self, "metric", np.ones(self.horizon.shape, bool))
        object.__setattr__(self, "episodes", int(self.horizon.shape[0]))
        object.__setattr__(self, "max_horizon", int(self.horizon.max(initial=0)))

    def with_metric_grid(self, every: int) -> Schedule:
        """The same schedule with the metrics on episodes 0, every, 2 every, ... and the last."""
        k = np.arange(self.episodes)
        return replace(self, metric=(k % every == 0) | (k == self.episodes - 1))

    def as_arrays(self) -> dict[str, np.ndarray]:
        """Every column by name, the loop's and the method's."""
        return {**self.own, "horizon": self.horizon, "metric": self.metric}


def log_horizons(gamma: float, k: np.ndarray, scale: float, min_horizon: int) -> np.ndarray:
    """H^k = max(min_horizon, ceil(scale log_{1/gamma}(k + 1))) (Theorem 5.1; Thm 4.7's 2/min)."""
    if gamma == 0:
        return np.full(k.shape, max(1, min_horizon), dtype=np.int32)
    h = np.ceil(scale * np.log(k + 1.0) / np.log(1.0 / gamma))
    return np.maximum(h, min_horizon).astype(np.int32)


# The longest horizon a run takes: episodes of H steps hold H-step buffers per run, and
# ceil(3 / (1 - gamma)) passes int32 near gamma = 1 - 1e-9. Also the discount's bound: an
# effective horizon 3 / (1 - gamma) beyond it makes V* (value iteration) and every
# episode's rollout unboundedly long.
MAX_HORIZON = 1_000_000


def check_discount(gamma: float) -> None:
    """Refuse a discount whose effective horizon 3 / (1 - gamma) passes MAX_HORIZON, naming
    both, before anything is solved or allocated."""
    if gamma > 0 and 3.0 / (1.0 - gamma) > MAX_HORIZON:
        raise InvalidArgumentError(
            f"gamma = {gamma!r}: its effective horizon 3/(1 - gamma) = "
            f"{3.0 / (1.0 - gamma):,.0f} steps is over the cap of {MAX_HORIZON:,} (episodes and "
            "the exact solves would grow without bound); use gamma <= "
            f"{1 - 3.0 / MAX_HORIZON}")


def practical_horizon(gamma: float) -> int:
    """ceil(3 / (1 - gamma)): the effective horizon, three times over (gamma^H ~ e^-3)."""
    return max(1, math.ceil(3.0 / (1.0 - gamma)))


def episode_horizons(preset: str, gamma: float, k: np.ndarray, horizon: int | None = None,
                     scale: float = 1.0, min_horizon: int = 1) -> np.ndarray:
    """H^k of episodes k: a given constant ``horizon``; else the practical preset's
    ``practical_horizon``, or the theory preset's ``log_horizons``."""
    if horizon is not None:
        return np.full(k.shape, horizon, dtype=np.int32)
    if preset == "practical":
        return np.full(k.shape, practical_horizon(gamma), dtype=np.int32)
    return log_horizons(gamma, k, scale, min_horizon)
