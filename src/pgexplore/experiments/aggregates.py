"""Aggregates across rows (MDPs): how often each method is near the best, computed with rliable
(Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice").

A cell is one method on one row, with its runs' regrets (1.30) over a budget of K calls:
a dict with ``mdp``, ``algorithm``, ``regret_runs`` (R,), ``v_star`` (V*(s0)) and ``budget``
(K). Rows are the MDPs on which every method has a cell; the others are listed as left out.

- **Performance profile** (Dolan and Moré 2002): a cell's ratio is its mean regret over the
  row's best (the lowest mean regret of any method on that row), 1 for the best. rho_m(tau)
  is the share of rows whose ratio is at most tau, for tau in [1, 10]. It is a step
  function, evaluated exactly at every ratio in that range (its steps) and at 1, 2, 5 and 10:
  no grid.
- **Normalized score**: 1 - regret / (V*(s0) K), the mean share of V*(s0) that an episode's
  policy reached over the budget (1: optimal from the first call, 0: no value). It is
  comparable across rows, whatever their reward scale, and needs no other method.
  **IQM** is the interquartile mean of these scores over runs and rows (``metrics.aggregate_iqm``).
- **Probability of improvement** P(X > Y) on the normalized score, per row the Mann-Whitney
  statistic over runs, averaged over rows (``metrics.probability_of_improvement``, computed
  by counting pairs: ``improvement``). It is given for the method with the highest IQM
  against each other method.

Intervals are 95%, rliable's stratified percentile bootstrap: runs are resampled within each
row (the uncertainty of re-running the same rows with other seeds). rliable resamples each
method on its own, so the row's best stays at its point estimate: near tau = 1 the best
method's interval reaches low, since a resample of its own runs can land above its own mean
(the profile's value at 1 is fragile, its intervals say so). Every cell contributes
its first n runs, n the fewest any cell has. Where a cell holds no per-run regrets (it was
measured before they were recorded), each cell is one score, its mean, and the bootstrap
resamples rows instead (``task_bootstrap``); the probability of improvement is then the share
of rows where X scores higher (ties half), with no interval. ``per_run`` in the result says
which was done.

rliable draws from NumPy's global generator (its ``random_state`` argument does not reach
the resampling). ``aggregate`` seeds that generator for its own draws and restores the
caller's state afterwards, so the intervals repeat and the caller's stream is untouched.
"""

from __future__ import annotations

import contextlib

import numpy as np

TAUS = (1.0, 2.0, 5.0, 10.0)  # the profile's values the page writes out
TAU_MAX = 10.0


@contextlib.contextmanager
def _global_seed(seed: int):
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def score_matrix(cells: list[dict]) -> dict:
    """The common rows and each method's regrets as (runs, rows) arrays, with V*(s0) K per
    row. A cell without ``regret_runs`` makes every cell one score, its mean (``per_run``
    False)."""
    methods = list(dict.fromkeys(c["algorithm"] for c in cells))
    by = {(c["mdp"], c["algorithm"]): c for c in cells}
    mdps = list(dict.fromkeys(c["mdp"] for c in cells))
    rows = [m for m in mdps if all((m, a) in by for a in methods)]
    per_run = all(by[(m, a)].get("regret_runs") is not None for m in rows for a in methods)
    n = min((len(by[(m, a)]["regret_runs"]) for m in rows for a in methods), default=0) if per_run else 1

    def runs(c: dict) -> np.ndarray:
        return np.asarray(c["regret_runs"][:n] if per_run else [c["regret_mean"]], float)

    regret = {a: np.stack([runs(by[(m, a)]) for m in rows], axis=1) for a in methods} if rows else {}
    scale = np.asarray([by[(m, methods[0])]["v_star"] * by[(m, methods[0])]["budget"] for m in rows])
    return {"methods": methods, "rows": rows, "left_out": [m for m in mdps if m not in rows],
            "per_run": per_run, "runs": n, "regret": regret, "scale": scale}


def ratios(regret: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each method's regrets over the row's best mean regret (an all-zero row: 1 where zero)."""
    best = np.min([x.mean(axis=0) for x in regret.values()], axis=0)
    out = {}
    for a, x in regret.items():
        with np.errstate(divide="ignore", invalid="ignore"):
            out[a] = np.where(best > 0, x / np.where(best > 0, best, 1.0), np.where(x > 0, np.inf, 1.0))
    return out


def profile_at(ratio: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Dolan-Moré's rho(tau): the share of rows whose mean ratio (over runs) is <= tau."""
    return (ratio.mean(axis=0)[:, None] <= np.asarray(taus)[None, :]).mean(axis=0)


def improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's ``metrics.probability_of_improvement`` by counting pairs: per row, the share
    of run pairs where x > y, ties counted half (the Mann-Whitney U over nx ny), averaged over
    rows. The same statistic; rliable's calls SciPy's mannwhitneyu once a row (about 2.6 ms a
    call on this project's 2-core machine: 100 s a pair at 2,000 resamples), this one a
    broadcast comparison. x: (nx, rows), y: (ny, rows)."""
    gt = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    eq = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(gt + 0.5 * eq))


def aggregate(cells: list[dict], reps: int = 2000, seed: int = 0) -> dict | None:
    """The profile, IQM and probability of improvement of ``cells`` (module docstring), or None
    where fewer than two methods share at least two rows. Values are plain lists (JSON)."""
    from rliable import library as rly
    from rliable import metrics

    m = score_matrix(cells)
    if len(m["methods"]) < 2 or len(m["rows"]) < 2:
        return None
    boot = {"reps": reps, "task_bootstrap": not m["per_run"]}
    ratio = ratios(m["regret"])
    steps = np.concatenate([x.mean(axis=0) for x in ratio.values()])
    taus = np.unique(np.concatenate([TAUS, steps[(steps >= 1) & (steps <= TAU_MAX)]]))
    score = {a: 1.0 - x / m["scale"] for a, x in m["regret"].items()}
    with _global_seed(seed):
        prof, prof_ci = rly.create_performance_profile(
            ratio, taus, custom_profile_func=profile_at, **boot)
        iqm, iqm_ci = rly.get_interval_estimates(
            score, lambda x: np.array([metrics.aggregate_iqm(x)]), **boot)
    best = max(m["methods"], key=lambda a: float(iqm[a][0]))
    others = [a for a in m["methods"] if a != best]
    if m["per_run"]:
        with _global_seed(seed):
            poi, poi_ci = rly.get_interval_estimates(
                {a: [score[best], score[a]] for a in others}, improvement, reps=reps)
    else:  # one score a row: the share of rows where it is higher (ties half), no interval
        poi = {a: improvement(score[best], score[a]) for a in others}
        poi_ci = {a: np.full((2, 1), np.nan) for a in others}
    return {
        "rows": m["rows"], "left_out": m["left_out"], "per_run": m["per_run"], "runs": m["runs"],
        "reps": reps, "seed": seed, "tau": taus.tolist(),
        "profile": {a: {"value": prof[a].tolist(), "lo": prof_ci[a][0].tolist(),
                        "hi": prof_ci[a][1].tolist()} for a in m["methods"]},
        "iqm": {a: [float(iqm[a][0]), float(iqm_ci[a][0][0]), float(iqm_ci[a][1][0])]
                for a in m["methods"]},
        "improvement": {"of": best, "over": {a: [float(poi[a]), float(poi_ci[a][0][0]),
                                                 float(poi_ci[a][1][0])] for a in others}}}
