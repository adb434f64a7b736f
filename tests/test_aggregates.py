"""Aggregates across rows (experiments.aggregates): the profile, IQM and probability of
improvement against a hand computation on a 3-method, 4-row table, and rliable's own
statistic."""

import numpy as np
import pytest

from pgexplore.experiments.aggregates import aggregate, improvement

# regrets of 2 runs a cell, V*(s0) = 1 and K = 100 calls on every row: a run's normalized
# score is 1 - regret / 100
RUNS = {"r1": {"A": [10, 10], "B": [20, 20], "C": [40, 40]},
        "r2": {"A": [30, 30], "B": [15, 15], "C": [15, 15]},
        "r3": {"A": [5, 5], "B": [50, 50], "C": [10, 10]},
        "r4": {"A": [8, 12], "B": [10, 10], "C": [100, 100]}}


def _cells(runs=RUNS, per_run=True):
    return [{"mdp": row, "algorithm": a, "v_star": 1.0, "budget": 100, "regret_mean": float(np.mean(x)),
             "regret_runs": x if per_run else None}
            for row, cells in runs.items() for a, x in cells.items()]


@pytest.fixture(scope="module")
def agg():
    return aggregate(_cells(), reps=200)


def test_profile_iqm_and_improvement_by_hand(agg):
    # ratios to the row's best mean regret (10, 15, 5, 10): A 1 2 1 1, B 2 1 10 1, C 4 1 2 10
    at = {t: agg["tau"].index(t) for t in (1.0, 2.0, 5.0, 10.0)}
    expected = {"A": (0.75, 1, 1, 1), "B": (0.5, 0.75, 0.75, 1), "C": (0.25, 0.5, 0.75, 1)}
    for method, values in expected.items():
        got = [agg["profile"][method]["value"][at[t]] for t in (1.0, 2.0, 5.0, 10.0)]
        assert got == pytest.approx(values), method
    # the steps: every mean ratio within [1, 10], and 1, 2, 5, 10
    assert agg["tau"] == pytest.approx([1, 2, 4, 5, 10])
    # IQM: the middle four of eight scores. A .88 .9 .9 .92; B .8 .8 .85 .85; C .6 .6 .85 .85
    assert [agg["iqm"][m][0] for m in "ABC"] == pytest.approx([0.9, 0.825, 0.725])
    # P(A > B): rows 1, 0, 1 and 1/2 (A's .92, .88 against B's .9, .9); P(A > C): 1, 0, 1, 1
    assert agg["improvement"]["of"] == "A"
    assert agg["improvement"]["over"]["B"][0] == pytest.approx(0.625)
    assert agg["improvement"]["over"]["C"][0] == pytest.approx(0.75)
    assert agg["per_run"] and agg["rows"] == ["r1", "r2", "r3", "r4"] and agg["left_out"] == []


def test_intervals_hold_their_estimate_repeat_and_leave_numpy_alone(agg):
    for method in "ABC":
        pe, lo, hi = agg["iqm"][method]
        assert lo <= pe <= hi
        prof = agg["profile"][method]
        assert all(lo <= v <= hi for v, lo, hi in zip(prof["value"], prof["lo"], prof["hi"], strict=True))
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    again = aggregate(_cells(), reps=200)
    assert np.array_equal(np.random.get_state()[1], before)  # the caller's stream is untouched
    assert again == agg  # the same seed, the same intervals


def test_improvement_is_rliables_statistic():
    from rliable import metrics

    rng = np.random.default_rng(0)
    for nx, ny in ((5, 5), (3, 7)):
        x, y = rng.normal(size=(nx, 4)), rng.normal(size=(ny, 4))
        y[:, 0] = x[0, 0]  # ties
        assert improvement(x, y) == pytest.approx(metrics.probability_of_improvement(x, y))
    same = rng.normal(size=(4, 3))
    assert improvement(same, same) == pytest.approx(0.5)


def test_cells_without_runs_aggregate_their_means_over_rows():
    agg = aggregate(_cells(per_run=False), reps=200)
    assert not agg["per_run"] and agg["runs"] == 1
    # rows where A's mean scores higher than B's: r1, r3, and r4 a tie (A's mean is 10 too)
    assert agg["improvement"]["over"]["B"][0] == pytest.approx(0.625)
    assert all(v[1] != v[1] for v in agg["improvement"]["over"].values())  # no interval


def test_rows_missing_a_method_are_left_out_and_too_few_give_none():
    runs = {**RUNS, "r5": {"A": [1, 1], "B": [2, 2]}}
    assert aggregate(_cells(runs), reps=50)["left_out"] == ["r5"]
    assert aggregate(_cells({"r1": RUNS["r1"]}), reps=50) is None
