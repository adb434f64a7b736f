"""The benchmark's measures and intervals against independent computations."""

import math

import numpy as np
import pytest

from pgexplore.experiments import measures
from pgexplore.experiments.matrix_table import tied_for_best


def _brute_calls_to_solve(err, calls, v):
    """The definition read literally: the first k such that every episode from k on is solved."""
    for k in range(len(err)):
        if all(e <= 0.1 * v for e in err[k:]):
            return float(calls[k])
    return math.inf


def test_calls_to_solve_first_solve_first_reward_and_regret_on_hand_made_curves():
    calls = np.arange(1, 9)
    # V* = 1: solved (<= 0.1) at episodes 2, 3, 6, 7; a relapse at 4 and 5
    err = np.array([0.5, 0.2, 0.05, 0.1, 0.3, 0.11, 0.0, 0.05])
    assert measures.calls_to_solve(err, calls, 1.0) == 7.0
    assert measures.calls_to_first_solve(err, calls, 1.0) == 3.0
    assert measures.calls_to_solve(np.array([0.05, 0.0]), calls[:2], 1.0) == 1.0
    assert measures.calls_to_solve(np.array([0.0, 0.5]), calls[:2], 1.0) == math.inf
    assert measures.calls_to_first_solve(np.array([0.5, 0.5]), calls[:2], 1.0) == math.inf
    assert measures.first_reward(np.array([0.0, np.nan, 0.0, 0.2, 1.0]), calls[:5]) == 4.0
    assert measures.first_reward(np.zeros(3), calls[:3]) == math.inf
    np.testing.assert_allclose(measures.regret(err), [sum(err[: k + 1]) for k in range(8)])
    with pytest.raises(ValueError, match="every episode"):
        measures.calls_to_solve(np.array([0.5, np.nan, 0.0]), calls[:3], 1.0)


def test_calls_to_solve_matches_the_literal_definition_on_random_curves():
    rng = np.random.default_rng(3)
    for _ in range(200):
        K = int(rng.integers(1, 30))
        err = rng.choice([0.0, 0.05, 0.1, 0.2, 0.9], size=K)
        calls = np.cumsum(rng.integers(1, 3, size=K))
        assert measures.calls_to_solve(err, calls, 1.0) == _brute_calls_to_solve(err, calls, 1.0)


def test_log_points_start_at_one_end_at_the_budget_and_increase():
    p = measures.log_points(10_000)
    assert p[0] == 1 and p[-1] == 10_000 and np.all(np.diff(p) > 0) and 30 <= p.size <= 48
    assert list(measures.log_points(3)) == [1, 2, 3]


def test_wilson_interval_is_its_closed_form():
    z = 1.959963984540054  # the 97.5% normal quantile
    for k, n in ((0, 20), (7, 20), (20, 20), (1, 1), (13, 40)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo, hi = measures.wilson_interval(k, n)
        assert lo == pytest.approx(max(centre - half, 0.0), abs=1e-12)
        assert hi == pytest.approx(min(centre + half, 1.0), abs=1e-12)
        assert lo <= p <= hi


def _numpy_bootstrap(x, statistic, resamples, seed):
    """A plain percentile bootstrap: resample runs with replacement, take the 2.5% and 97.5%
    quantiles of the statistic."""
    rng = np.random.default_rng(seed)
    stats = statistic(x[rng.integers(0, x.size, size=(resamples, x.size))], axis=1)
    return np.quantile(stats, [0.025, 0.975])


@pytest.mark.parametrize("statistic", [np.median, np.mean])
def test_bootstrap_interval_matches_a_plain_numpy_bootstrap(statistic):
    """Two independent bootstraps of 10,000 resamples: their bounds agree to within the Monte
    Carlo error of a 2.5% quantile (measured over 30 seeds of the NumPy one: at most 0.6% of
    the data's range apart here; the tolerance is 3%)."""
    x = np.random.default_rng(11).gamma(2.0, 300.0, size=20).round()
    lo, hi = measures.bootstrap_interval(x, statistic)
    ref = _numpy_bootstrap(x, statistic, 10_000, seed=5)
    tol = 0.03 * (x.max() - x.min())
    assert lo == pytest.approx(ref[0], abs=tol) and hi == pytest.approx(ref[1], abs=tol)
    assert lo <= statistic(x) <= hi
    # seeded: the same interval twice
    assert measures.bootstrap_interval(x, statistic) == [lo, hi]


def test_bootstrap_interval_with_unsolved_runs_and_edge_cases():
    x = np.array([10.0, 20, 30, 40, 50, 60, 70, np.inf, np.inf, np.inf])
    lo, hi = measures.bootstrap_interval(x, np.median)
    assert lo <= np.median(x) <= hi and np.isfinite(lo) and hi == math.inf
    # the plain bootstrap with inf as a large number has the same lower bound region
    ref = _numpy_bootstrap(np.where(np.isfinite(x), x, 1e12), np.median, 10_000, seed=1)
    assert lo == pytest.approx(ref[0], abs=10.0) and ref[1] > 70
    assert measures.bootstrap_interval(np.full(5, np.inf), np.median) == [math.inf, math.inf]
    assert measures.bootstrap_interval(np.full(5, 3.0), np.mean) == [3.0, 3.0]
    assert all(math.isnan(v) for v in measures.bootstrap_interval(np.array([3.0]), np.mean))


def test_tied_for_best_is_the_overlap_with_the_fewest_median_calls():
    def cell(a, m, lo, hi):
        return {"algorithm": a, "median_calls_to_solve": m, "median_calls_to_solve_ci95": [lo, hi]}

    cells = [cell("a", 41, 33, 49), cell("b", 81, 45, 100), cell("c", 81, 60, 100),
             cell("d", math.inf, 30, math.inf), cell("e", 41, math.nan, math.nan)]
    assert tied_for_best(cells) == {"a", "b", "e"}
    assert tied_for_best([cell("d", math.inf, 5, math.inf)]) == set()
