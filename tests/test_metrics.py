"""Exact metrics at bounded cost: dense and sparse evaluation, the metric grid, the regret."""

from dataclasses import replace

import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, prepare, run
from pgexplore.engine.metrics import dense_values, sparse_values
from pgexplore.engine.program import METRIC_POINTS, grid_for_points, grid_points, metric_sweeps
from pgexplore.exact import evaluate_policy, policy_value, truncated_value
from pgexplore.mdp.io import load_mdp
from pgexplore.sampling.tables import env_tables


def _policies(rng, R, S, A):
    logits = rng.normal(size=(R, S, A)) * 2
    pi = np.exp(logits)
    return pi / pi.sum(-1, keepdims=True)


@pytest.mark.parametrize("spec", ["random:n_states=40,n_actions=3,seed=2", "crossroads:depth=50",
                                  "deepsea:size=10", "frozenlake:map=8x8", "taxi"])
def test_sparse_values_match_the_float64_solver_cold_and_warm(spec):
    m = load_mdp(spec)
    g, S, A = m.gamma, m.n_states, m.n_actions
    env = env_tables(m, g)
    prob = jnp.diff(env.succ_cdf, axis=-1, prepend=0.0)
    rng = np.random.default_rng(0)
    pi = _policies(rng, 3, S, A)
    rho = np.full(S, 1.0 / S)
    H = 17
    want_v = [policy_value(m, p, g, rho) for p in pi]
    want_h = [truncated_value(m, p, H, g, rho) for p in pi]
    want_V = np.stack([evaluate_policy(m, p, g).V for p in pi])
    # |V - V^pi| <= 1e-6 up to float32 rounding, about 4.8e-7 |V| / (1 - gamma) (the module's
    # stated accuracy; taxi's rewards reach 20), so the bound below is that, doubled.
    tol = 2 * (1e-6 + 4.8e-7 * max(np.abs(want_V).max(), 1.0) / (1 - g))
    # cold, a wrong warm start, and one near V^pi (which the loop starts from instead of V_H)
    for V0 in (np.zeros((3, S)), rng.random((3, S)), want_V + 1e-3 * rng.standard_normal((3, S))):
        v, vh, V = sparse_values(env.succ, prob, env.r, env.gamma, jnp.asarray(pi, jnp.float32),
                                 jnp.asarray(rho, jnp.float32), jnp.int32(H),
                                 jnp.asarray(V0, jnp.float32), metric_sweeps(g))
        np.testing.assert_allclose(np.asarray(v), want_v, atol=tol)
        np.testing.assert_allclose(np.asarray(vh), want_h, atol=1e-5)
        # MacQueen's stop bounds the error in every state, not only in rho's mean
        np.testing.assert_allclose(np.asarray(V), want_V, atol=tol)
        # without the truncated value: every run from V0, the same accuracy
        v, vh, V = sparse_values(env.succ, prob, env.r, env.gamma, jnp.asarray(pi, jnp.float32),
                                 jnp.asarray(rho, jnp.float32), jnp.int32(H),
                                 jnp.asarray(V0, jnp.float32), metric_sweeps(g), truncated=False)
        np.testing.assert_allclose(np.asarray(v), want_v, atol=tol)
        np.testing.assert_allclose(np.asarray(V), want_V, atol=tol)
        np.testing.assert_array_equal(np.asarray(vh), np.asarray(v))


def test_dense_and_sparse_values_agree():
    m = load_mdp("random:n_states=12,n_actions=3,seed=5")
    g, S, A = m.gamma, m.n_states, m.n_actions
    env = env_tables(m, g)
    pi = jnp.asarray(_policies(np.random.default_rng(1), 4, S, A), jnp.float32)
    rho = jnp.asarray(m.start, jnp.float32)
    dv, dh = dense_values(jnp.asarray(m.P, jnp.float32), env.r, env.gamma, pi, rho, jnp.int32(9), 16)
    sv, sh, _ = sparse_values(env.succ, jnp.diff(env.succ_cdf, axis=-1, prepend=0.0), env.r,
                              env.gamma, pi, rho, jnp.int32(9), jnp.zeros((4, S)), metric_sweeps(g))
    np.testing.assert_allclose(np.asarray(sv), np.asarray(dv), atol=2e-5)
    np.testing.assert_allclose(np.asarray(sh), np.asarray(dh), atol=2e-6)
    fv, fh = dense_values(jnp.asarray(m.P, jnp.float32), env.r, env.gamma, pi, rho, jnp.int32(9), 16,
                          truncated=False)
    np.testing.assert_array_equal(np.asarray(fv), np.asarray(dv))
    np.testing.assert_array_equal(np.asarray(fh), np.asarray(dv))


@pytest.mark.parametrize(("spec", "mode"), [("crossroads:depth=5", "dense"),
                                            ("crossroads:depth=40", "sparse"),
                                            ("deepsea:size=6", "levels")])
def test_metrics_on_a_grid_equal_the_every_episode_metrics_at_the_grid_points(spec, mode):
    """The metrics never change the runs: on a grid of 7 the runs' records are the same, and
    the values at the grid points are the every-episode values, the same bits for the dense
    and levels ways; the sparse way starts its sweeps from the V of the previous grid point,
    another point than every episode's, so within its tolerance."""
    base = RunConfig(mdp=spec, sampling="uniform", runs=3, episodes=300, checkpoint_every=100,
                     step_size=100.0)
    p1, s1, c1 = run(base.replace(metrics_every=1))
    p7, s7, c7 = run(base.replace(metrics_every=7))
    assert p1.static.metrics == p7.static.metrics == mode
    grid = np.flatnonzero(p7.schedule.metric)
    assert grid[0] == 0 and grid[-1] == 299 and np.all(np.diff(grid)[:-1] == 7)
    np.testing.assert_array_equal(np.asarray(s1.own.theta), np.asarray(s7.own.theta))
    np.testing.assert_array_equal(c1["ret"], c7["ret"])
    off = np.setdiff1d(np.arange(300), grid)
    assert np.isnan(c7["value"][:, off]).all() and np.isfinite(c7["value"][:, grid]).all()
    if mode in ("dense", "levels"):
        np.testing.assert_array_equal(c1["value"][:, grid], c7["value"][:, grid])
    else:
        np.testing.assert_allclose(c1["value"][:, grid], c7["value"][:, grid], atol=3e-5)


@pytest.mark.parametrize(("spec", "mode"), [("crossroads:depth=5", "dense"),
                                            ("crossroads:depth=40", "sparse"),
                                            ("deepsea:size=6", "levels")])
def test_full_regret_sums_the_error_and_leaves_the_values(spec, mode):
    """``regret = "full"``: the regret is (1.30), the running sum of the recorded error (a
    float64 cumsum of it, computed here), the runs and their values the truncated mode's
    (the same bits dense and by levels; sparse within its tolerance, its sweeps starting
    from V0 alone)."""
    base = RunConfig(mdp=spec, sampling="uniform", runs=3, episodes=200, checkpoint_every=100,
                     step_size=100.0, metrics_every=1)
    pt, st, ct = run(base)
    pf, sf, cf = run(base.replace(regret="full"))
    assert pf.static.metrics == mode and not pf.static.truncated and pt.static.truncated
    np.testing.assert_array_equal(np.asarray(st.own.theta), np.asarray(sf.own.theta))
    if mode in ("dense", "levels"):
        np.testing.assert_array_equal(ct["value"], cf["value"])
    else:
        np.testing.assert_allclose(ct["value"], cf["value"], atol=3e-5)
    np.testing.assert_allclose(cf["regret"], np.cumsum(cf["error"].astype(np.float64), axis=1),
                               rtol=1e-12)


@pytest.mark.parametrize(("spec", "kw"), [
    ("recycling-levels", dict(algorithm="phased", step_size=10.0)),
    ("crossroads:depth=5", dict(algorithm="pg", step_size=1000.0)),
    ("frozenlake", dict(algorithm="pg", step_size=50.0)),
])
@pytest.mark.parametrize("K", [5, 25])
def test_interpolated_regret_is_within_the_stated_bound(spec, kw, K):
    """Regret off the grid sums linearly interpolated terms. Where the term is monotone
    between grid points the error is at most (K - 1)/2 times the total variation of the grid
    terms (the bound of docs/metrics.md); measured to hold per run on these three MDPs."""
    base = RunConfig(mdp=spec, sampling="uniform", runs=6, episodes=2000, checkpoint_every=1000, **kw)
    _, _, exact = run(base.replace(metrics_every=1))
    _, _, grid = run(base.replace(metrics_every=K))
    term = np.diff(np.concatenate([np.zeros((6, 1)), exact["regret"]], axis=1), axis=1)
    points = np.unique(np.r_[np.arange(0, 2000, K), 1999])
    bound = (K - 1) / 2 * np.abs(np.diff(term[:, points], axis=1)).sum(axis=1)
    err = np.abs(grid["regret"][:, -1] - exact["regret"][:, -1])
    assert np.all(err <= bound + 1e-6), (err, bound)
    # at the grid points the summed terms are the exact ones, so the regret is exact there
    # up to the interpolation behind it
    assert np.all(np.isfinite(grid["regret"]))


def test_grid_spacing_keeps_the_point_count_with_first_and_last():
    # against the grid itself (Schedule.with_metric_grid's mask), every size up to 60
    sched = prepare(RunConfig(mdp="crossroads:depth=2", runs=2, episodes=60)).schedule
    for n in range(1, 61):
        short = replace(sched, horizon=sched.horizon[:n], metric=sched.metric[:n])
        for every in range(1, n + 1):
            assert grid_points(n, every) == short.with_metric_grid(every).metric.sum()
        for points in range(2, 12):
            every = grid_for_points(n, points)
            assert 1 <= every <= n and grid_points(n, every) <= points
    # the case that had 4 points where the modelled cost allowed 2.3
    assert grid_points(2000, grid_for_points(2000, 2)) == 2


def test_the_default_grid_is_bounded_by_points_and_by_cost():
    cheap = prepare(RunConfig(mdp="crossroads:depth=5", runs=2, episodes=20_000))
    assert cheap.static.metrics == "dense"
    assert cheap.schedule.metric.sum() <= METRIC_POINTS + 1 and cheap.schedule.metric[-1]
    short = prepare(RunConfig(mdp="crossroads:depth=5", runs=2, episodes=300))
    assert short.schedule.metric.all()  # every episode for a short, cheap run
    taxi = prepare(RunConfig(mdp="taxi", runs=2, episodes=2000))
    assert taxi.static.metrics == "sparse" and taxi.schedule.metric.sum() < 20
    assert taxi.params.P.shape == (1, 1, 1)  # no dense kernel for the metrics
    off = prepare(RunConfig(mdp="taxi", runs=2, episodes=2000, metrics=False))
    assert off.static.metrics == "off"
    # where even the first and last points would cost more than the share, the default is
    # none, and the plan says why; asking for a grid computes it anyway
    deep = prepare(RunConfig(mdp="crossroads:depth=1000", runs=2, episodes=2000))
    assert deep.static.metrics == "off" and "metrics-every" in deep.metrics.reason
    asked = prepare(RunConfig(mdp="crossroads:depth=1000", runs=2, episodes=2000, metrics_every=1000))
    assert asked.static.metrics == "sparse"


@pytest.mark.parametrize("spec", ["crossroads:depth=40", "deepsea:size=6"])
def test_sparse_metrics_of_run_i_do_not_depend_on_the_number_of_runs(spec):
    base = RunConfig(mdp=spec, sampling="uniform", episodes=200, checkpoint_every=100,
                     step_size=100.0, metrics_every=3)
    _, _, c1 = run(base.replace(runs=1))
    _, _, c3 = run(base.replace(runs=3))
    np.testing.assert_array_equal(c1["value"][0], c3["value"][0])
    np.testing.assert_array_equal(c1["regret"][0], c3["regret"][0])


def test_no_metrics_gives_nan_curves_and_still_exact_final_errors(tmp_path):
    from pgexplore.experiments.runner import run_experiment

    cfg = RunConfig(mdp="crossroads:depth=4", runs=2, episodes=100, checkpoint_every=50,
                    metrics=False)
    summary = run_experiment(cfg, tmp_path / "r")
    assert summary["metrics"] == {"mode": "off", "every": 100}
    assert np.all(np.isfinite(summary["final_error"]))
    assert all(r is None for r in summary["regret"])


def test_padding_rows_of_a_chunk_are_no_metric_rows():
    """A chunk longer than what is left is padded with copies of the last row, which is on the
    grid; the copies must not compute the metrics (inactive, their records are dropped)."""
    from pgexplore.engine.driver import chunk_rows

    program = prepare(RunConfig(mdp="taxi", runs=2, episodes=30, metrics_every=7))
    rows, _ = chunk_rows(program, 0, 100)
    metric = np.asarray(rows["metric"])
    assert metric[:30].tolist() == program.schedule.metric.tolist() and metric[29]
    assert not metric[30:].any() and not np.asarray(rows["active"])[30:].any()
