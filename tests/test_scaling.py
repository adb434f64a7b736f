"""DeepSea's scaling (``benchmark --scaling``): bsuite's learning time against its own
definition, the slopes against known power laws, and the grid end to end."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pgexplore.cli import main
from pgexplore.experiments import measures
from pgexplore.experiments.matrix import read_table
from pgexplore.experiments.matrix_rows import (
    SCALING_SIZES,
    SCALING_STOCHASTIC_SIZES,
    scaling_rows,
)
from pgexplore.experiments.scaling import growth, scaling_table


def bsuite_reference(ret, calls, threshold=0.8, after=1):
    """bsuite's ``find_solution`` as a plain loop: total_bad_episodes / episode < threshold at
    the first episode (from 1) that qualifies."""
    bad = 0
    for k, (r, c) in enumerate(zip(ret, calls, strict=True), start=1):
        bad += not (r > 0)  # NaN is not > 0: bad
        if k >= after and bad / k < threshold:
            return float(c)
    return float("inf")


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(st.floats(-1, 1), st.just(float("nan"))), min_size=1, max_size=60),
       st.integers(1, 30), st.sampled_from([0.5, 0.8, 0.9]))
def test_bsuite_learning_is_bsuites_definition(ret, after, threshold):
    calls = np.cumsum(np.arange(1, len(ret) + 1) % 3 + 1)  # calls need not be 1 an episode
    assert measures.bsuite_learning(np.array(ret), calls, threshold, after) == \
        bsuite_reference(ret, calls, threshold, after)


def test_on_deterministic_deepsea_a_positive_return_is_bsuites_good_episode():
    """bsuite's bad episode is a move left on the diagonal (its mapping's action 1 is right);
    the return is positive exactly when there is none: 400 random action sequences of
    DeepSea 6 (the mapping drawn as bsuite draws it), each rolled out in the MDP."""
    from pgexplore.gym import FiniteMDPEnv
    from pgexplore.mdp.io import load_mdp

    N, layout = 6, 3
    mapping = np.random.RandomState(layout).binomial(1, 0.5, [N, N])
    env = FiniteMDPEnv(load_mdp(f"deepsea:size={N},layout_seed={layout}"))
    rng = np.random.default_rng(0)
    seen = set()
    for i in range(400):
        # half the sequences follow the diagonal's right moves up to a random step
        good_until = rng.integers(0, N + 1) if i % 2 else 0
        actions = [int(mapping[t, t]) if t < good_until else int(rng.integers(2))
                   for t in range(N)]
        s, _ = env.reset(seed=i)
        total, row, col, left_on_diagonal = 0.0, 0, 0, False
        for a in actions:
            left_on_diagonal |= (row == col) and a != mapping[row, col]
            s, r, *_ = env.step(a)
            total += r
            row, col = divmod(s, N) if s < N * N else (N, col)
        seen.add(left_on_diagonal)
        assert (total > 0) == (not left_on_diagonal), actions
    assert seen == {True, False}


def test_growth_recovers_a_power_law_within_its_interval():
    """Runs c N^b times log-normal noise (b = 1.7, 300 runs a size, seed 1): the slope's 95%
    interval holds b, and noiseless runs give b exactly with a zero-width interval."""
    sizes = [20, 30, 50, 70, 100]
    rng = np.random.default_rng(1)
    runs = [3.0 * n ** 1.7 * rng.lognormal(0, 0.5, 300) for n in sizes]
    g = growth(sizes, runs)
    lo, hi = g["slope_ci95"]
    assert lo < 1.7 < hi and lo < g["slope"] < hi and hi - lo < 0.2
    assert g["fit_sizes"] == sizes and g["unreached"] == []
    exact = growth(sizes, [np.full(5, 2.0 * n ** 2.5) for n in sizes])
    assert exact["slope"] == pytest.approx(2.5, abs=1e-12)
    assert exact["slope_ci95"] == pytest.approx([2.5, 2.5], abs=1e-12)


def test_growth_leaves_out_sizes_below_the_fit_and_unreached_ones_and_names_them():
    """N = 10 is below the fit; at N = 70 most runs are not reached (inf): left out and named.
    At N = 50, 9 of 20 runs are inf: the median is reached, but a resample often is not, so
    the upper bound is inf."""
    inf = np.inf
    runs = {10: np.full(20, 5.0), 20: np.full(20, 100.0), 30: np.full(20, 300.0),
            50: np.r_[np.full(11, 1000.0), np.full(9, inf)], 70: np.r_[np.full(9, 9.0), [inf] * 11]}
    g = growth(list(runs), list(runs.values()))
    assert g["fit_sizes"] == [20, 30, 50] and g["unreached"] == [70]
    x = np.log([20, 30, 50])
    assert g["slope"] == pytest.approx(np.polyfit(x, np.log([100, 300, 1000]), 1)[0], rel=1e-12)
    assert g["slope_ci95"][1] == inf
    one = growth([10, 20, 70], [runs[10], runs[20], runs[70]])
    assert np.isnan(one["slope"]) and one["fit_sizes"] == [20] and one["unreached"] == [70]


def test_the_scaling_rows_are_the_issues_sizes_in_both_settings():
    for finite in (False, True):
        rows = scaling_rows(False, finite)
        assert [r.sea_size for r in rows if r.family == "deepsea"] == list(SCALING_SIZES)
        assert [r.sea_size for r in rows if r.family == "deepsea-stochastic"] == list(
            SCALING_STOCHASTIC_SIZES)
        assert all(r.budget == 20_000 and r.horizon == (r.sea_size if finite else None)
                   for r in rows)
        assert all(("deterministic=false" in r.spec) == (r.family == "deepsea-stochastic")
                   for r in rows)


def test_the_scaling_grid_writes_its_slopes_and_figure(tmp_path, capsys):
    """``benchmark --scaling --quick`` on two sizes: per-run measures in the table (bsuite's
    on the deterministic rows only, each run's equal to ``measures.bsuite_learning`` of its
    curves), scaling.json's medians and slopes from them, the page's section and figure."""
    from pgexplore.report.reproduce import load_curves

    out = tmp_path / "s"
    argv = ["benchmark", "--scaling", "--quick", "--only", "ucbvi", "--only", "deepsea:size=20",
            "--only", "deepsea:size=30", "--runs", "2", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    settings_, table = read_table(out / "benchmark.json")
    assert settings_["scaling"] is True and {r["budget"] for r in table} == {2000}
    for r in table:
        assert len(r["calls_to_solve_runs"]) == 2 == len(r["calls_to_first_solve_runs"])
    cell = out / "cells" / "ucbvi__deepsea_size-20__g0"
    curves = load_curves(cell)
    by = {r["mdp"]: r for r in table}
    assert by["deepsea:size=20"]["bsuite_learning_runs"][0] == measures.bsuite_learning(
        curves["ret"][0], curves["calls"][0])
    entries = json.loads((out / "scaling.json").read_text())
    (e,) = entries
    assert (e["algorithm"], e["family"], e["sizes"]) == ("ucbvi", "deepsea", [20, 30])
    solve = e["measures"]["solve"]
    runs = [np.asarray(by[f"deepsea:size={n}"]["calls_to_solve_runs"]) for n in (20, 30)]
    assert solve["median"] == [float(np.median(x)) for x in runs]
    if np.isfinite(solve["median"]).all():
        assert solve["slope"] == pytest.approx(
            np.log(solve["median"][1] / solve["median"][0]) / np.log(30 / 20), rel=1e-9)
    assert scaling_table(table)[0]["measures"]["bsuite"]["median"] == \
        e["measures"]["bsuite"]["median"]
    page = (out / "benchmark.html").read_text()
    assert "how the cost of exploration grows with N" in page and "scaling_deepsea.png" in page
    assert (out / "scaling_deepsea.png").stat().st_size > 10_000


def test_the_finite_scaling_grid_runs_at_h_equal_n(tmp_path, capsys):
    out = tmp_path / "f"
    argv = ["benchmark", "--scaling", "--setting", "finite", "--quick", "--only", "ucbvi",
            "--only", "deepsea:size=10", "--runs", "2", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    _, table = read_table(out / "benchmark.json")
    assert [(r["mdp"], r["setting"], r["horizon"]) for r in table] == [
        ("deepsea:size=10", "finite", 10)]
    (e,) = json.loads((out / "scaling.json").read_text())
    assert (e["setting"], e["sizes"]) == ("finite", [10])
    assert "finite setting" in (out / "benchmark.html").read_text()
