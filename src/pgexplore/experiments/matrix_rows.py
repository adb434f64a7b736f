"""``pgexplore benchmark``'s rows: the MDPs of the discounted matrix (``FULL_ROWS``, the quick
grid ``QUICK_ROWS``), of the finite-horizon one (``FINITE_ROWS``, ``FINITE_QUICK_ROWS``) and
of DeepSea's scaling (``scaling_rows``), each with its budget in calls, and the crossroads'
information lower bound."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Row:
    """One MDP of the grid: its family, spec (without layout_seed), budget in calls, and the
    chain depth H of the lower bound (crossroads only)."""

    family: str
    spec: str
    budget: int
    depth: int | None = None
    sea_size: int | None = None
    layouts: bool = True   # has a layout_seed
    horizon: int | None = None  # the finite setting's H (None: the discounted setting)


FULL_ROWS = (
    *(Row("crossroads", f"crossroads:depth={d}", b, depth=d)
      for d, b in ((5, 2000), (10, 4000), (20, 20_000), (50, 100_000))),
    *(Row("combination-lock", f"combination-lock:horizon={h}", b)
      for h, b in ((6, 10_000), (11, 20_000), (16, 40_000), (20, 60_000))),
    *(Row("deepsea", f"deepsea:size={n}", 10_000, sea_size=n) for n in (10, 20, 30, 50)),
    *(Row("riverswim", f"riverswim:n_states={n}", 4000 * n // 6, layouts=False) for n in (6, 12)),
    # Stochastic rows (reward noise and slipping moves): bsuite's deep_sea_stochastic and
    # TabulaRL's stochastic chain.
    *(Row("deepsea-stochastic", f"deepsea:size={n},deterministic=false", 10_000, sea_size=n)
      for n in (10, 20, 30)),
    *(Row("stochastic-chain", f"stochastic-chain:n_states={n}", b, layouts=False)
      for n, b in ((10, 2000), (20, 4000), (40, 8000))),
)
QUICK_ROWS = (
    Row("crossroads", "crossroads:depth=5", 2000, depth=5),
    Row("crossroads", "crossroads:depth=10", 4000, depth=10),
    Row("combination-lock", "combination-lock:horizon=6", 6000),
    Row("deepsea", "deepsea:size=10", 6000, sea_size=10),
    Row("riverswim", "riverswim", 4000, layouts=False),
    # one stochastic row (reward noise and slipping moves), so the quick page shows that story
    Row("stochastic-chain", "stochastic-chain:n_states=10", 2000, layouts=False),
)


# The finite-horizon matrix (``setting = finite``): the peers' rows (benchmarks/peers/) at
# their H, gamma 1: Osband et al.'s RiverSwim at H = 20, Strehl and Littman's at H = 20, DeepSea
# at H = N, the stochastic chain at H = N.
FINITE_ROWS = (
    Row("riverswim-osband", "riverswim:variant=osband", 2000, layouts=False, horizon=20),
    *(Row("riverswim", f"riverswim:n_states={n}", b, layouts=False, horizon=20)
      for n, b in ((6, 2000), (12, 4000))),
    *(Row("deepsea", f"deepsea:size={n}", b, sea_size=n, horizon=n)
      for n, b in ((10, 2000), (20, 4000), (30, 10_000))),
    Row("stochastic-chain", "stochastic-chain:n_states=10", 2000, layouts=False, horizon=10),
)
FINITE_QUICK_ROWS = (
    Row("riverswim-osband", "riverswim:variant=osband", 1000, layouts=False, horizon=20),
    Row("deepsea", "deepsea:size=10", 1000, sea_size=10, horizon=10),
    Row("stochastic-chain", "stochastic-chain:n_states=10", 1000, layouts=False, horizon=10),
)


# DeepSea's scaling (``--scaling``, ``experiments.scaling``): bsuite's deep_sea and
# deep_sea_stochastic at every size, 20,000 episodes each (bsuite runs 10,000; the larger sizes
# need more), at H = N in the finite setting.
SCALING_SIZES = (10, 20, 30, 50, 70, 100)
SCALING_STOCHASTIC_SIZES = (10, 20, 30, 50)
SCALING_BUDGET = 20_000
SCALING_QUICK_SIZES = (10, 20, 30)
SCALING_QUICK_BUDGET = 2000


def scaling_rows(quick: bool, finite: bool) -> tuple[Row, ...]:
    """The scaling grid's rows: DeepSea at ``SCALING_SIZES`` and the stochastic DeepSea at
    ``SCALING_STOCHASTIC_SIZES`` on ``SCALING_BUDGET`` calls; quick, both at
    ``SCALING_QUICK_SIZES`` on ``SCALING_QUICK_BUDGET``; finite: H = N."""
    sizes = (SCALING_QUICK_SIZES,) * 2 if quick else (SCALING_SIZES, SCALING_STOCHASTIC_SIZES)
    budget = SCALING_QUICK_BUDGET if quick else SCALING_BUDGET
    return tuple(Row(family, f"deepsea:size={n}{extra}", budget, sea_size=n,
                     horizon=n if finite else None)
                 for family, extra, ns in (("deepsea", "", sizes[0]),
                                           ("deepsea-stochastic", ",deterministic=false",
                                            sizes[1]))
                 for n in ns)


def lower_bound(depth: int, n_actions: int) -> float:
    """Expected episodes to first reach the end of a chain of ``depth`` levels whose good
    action is uniform among ``n_actions`` and whose wrong actions end the episode: each level
    costs (A - 1)/2 failed episodes on average, however the untried actions are ordered, plus
    the successful one: 1 + H (A - 1)/2."""
    return 1.0 + depth * (n_actions - 1) / 2.0
