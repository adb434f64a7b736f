"""The levels of an acyclic MDP and the exact evaluation by them (``engine.levels``)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pgexplore.engine.levels import acyclic_levels, level_values
from pgexplore.envs import from_spec


def _lists(spec):
    from pgexplore.exact.solver import solver

    mdp = from_spec(spec)
    lists = solver(mdp).lists
    return mdp, lists.succ, lists.prob


def _check_order(levels, succ, prob):
    """Every state in one level; every successor other than itself strictly below it."""
    S = succ.shape[0]
    level_of = np.full(S + 1, -1)
    for lvl, row in enumerate(levels):
        for s in row[row < S]:
            assert level_of[s] == -1, f"state {s} in two levels"
            level_of[s] = lvl
    assert (level_of[:S] >= 0).all()
    for s in range(S):
        nxt = succ[s][(prob[s] > 0) & (succ[s] != s)]
        assert (level_of[nxt] < level_of[s]).all(), f"state {s}: a successor not below it"
        if level_of[s] > 0:  # the longest path: some successor one level down
            assert (level_of[nxt] == level_of[s] - 1).any()


@pytest.mark.parametrize("spec", ["deepsea:size=8", "deepsea:size=8,deterministic=false"])
def test_deepsea_levels_are_its_rows(spec):
    _, succ, prob = _lists(spec)
    levels = acyclic_levels(succ, prob)
    assert levels.shape == (9, 8)  # the terminal alone, then rows 7, 6, ..., 0
    _check_order(levels, succ, prob)
    np.testing.assert_array_equal(levels[-1], np.arange(8))  # row 0 is the top level


@pytest.mark.parametrize("spec", ["riverswim", "crossroads:depth=5", "gridworld"])
def test_a_cycle_gives_none(spec):
    _, succ, prob = _lists(spec)
    assert acyclic_levels(succ, prob) is None


@st.composite
def dag_mdps(draw):
    """A random MDP whose edges go up a random order of its states (a DAG) or to itself."""
    S = draw(st.integers(2, 12))
    A = draw(st.integers(1, 3))
    K = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    order = rng.permutation(S)  # order[i] may reach order[j] for j > i, or itself
    rank = np.argsort(order)
    succ = np.empty((S, A, K), np.int64)
    for s in range(S):
        later = order[rank[s] + 1:]
        choices = np.concatenate([[s], later])
        succ[s] = rng.choice(choices, size=(A, K))
    prob = rng.dirichlet(np.ones(K), size=(S, A)) * (rng.random((S, A, K)) < 0.8)
    prob[..., 0] += prob.sum(-1) == 0  # every row has some mass
    prob /= prob.sum(-1, keepdims=True)
    return succ, prob, rng


@settings(max_examples=60, deadline=None)
@given(dag_mdps())
def test_levels_of_random_dags_order_every_edge_and_a_back_edge_breaks_them(mdp):
    succ, prob, _ = mdp
    levels = acyclic_levels(succ, prob)
    assert levels is not None
    _check_order(levels, succ, prob)
    edges = [(s, t) for s in range(succ.shape[0]) for t in succ[s][prob[s] > 0] if t != s]
    if edges:  # the reverse of an edge closes a cycle
        s, t = edges[0]
        K = succ.shape[-1]
        back_succ = np.concatenate([succ, np.full((*succ.shape[:2], 1), s)], axis=-1)
        back_prob = np.concatenate([prob, np.zeros((*prob.shape[:2], 1))], axis=-1)
        back_prob[t, 0, :K] *= 0.5
        back_prob[t, 0, K] = 0.5
        assert acyclic_levels(back_succ, back_prob) is None


def _float64_values(succ, prob, r, gamma, pi):
    """V^pi (1.11) by a dense float64 solve of (I - gamma P_pi) V = (1 - gamma) r_pi."""
    S = succ.shape[0]
    P = np.zeros((S, S))
    for s in range(S):
        for a in range(succ.shape[1]):
            np.add.at(P[s], succ[s, a], pi[s, a] * prob[s, a])
    return np.linalg.solve(np.eye(S) - gamma * P, (1 - gamma) * (pi * r).sum(-1))


@settings(max_examples=40, deadline=None)
@given(dag_mdps(), st.sampled_from([0.5, 0.9, 0.99]))
def test_level_values_equal_a_float64_solve_on_random_dags(mdp, gamma):
    succ, prob, rng = mdp
    S, A, _ = succ.shape
    r = rng.random((S, A))
    pis = rng.dirichlet(np.ones(A), size=(3, S))
    levels = acyclic_levels(succ, prob)
    V = level_values(jnp.asarray(levels), jnp.asarray(succ, jnp.int32),
                     jnp.asarray(prob, jnp.float32), jnp.asarray(r, jnp.float32),
                     jnp.float32(gamma), jnp.asarray(pis, jnp.float32))
    for i in range(3):
        np.testing.assert_allclose(np.asarray(V[i]), _float64_values(succ, prob, r, gamma, pis[i]),
                                   rtol=2e-5, atol=2e-6)


@pytest.mark.parametrize("spec", ["deepsea:size=12", "deepsea:size=12,deterministic=false"])
def test_level_values_equal_the_solver_and_do_not_depend_on_the_number_of_runs(spec):
    from pgexplore.exact import evaluate_policy

    mdp, succ, prob = _lists(spec)
    rng = np.random.default_rng(3)
    pis = rng.dirichlet(np.ones(2), size=(5, mdp.n_states))
    args = (jnp.asarray(acyclic_levels(succ, prob)), jnp.asarray(succ, jnp.int32),
            jnp.asarray(prob, jnp.float32), jnp.asarray(mdp.r, jnp.float32), jnp.float32(mdp.gamma))
    V5 = np.asarray(level_values(*args, jnp.asarray(pis, jnp.float32)))
    V2 = np.asarray(level_values(*args, jnp.asarray(pis[:2], jnp.float32)))
    np.testing.assert_array_equal(V5[:2], V2)
    for i in range(5):
        exact = evaluate_policy(mdp, pis[i]).V
        np.testing.assert_allclose(V5[i], exact, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("regret", ["truncated", "full"])
def test_a_run_by_levels_records_the_sweeps_values_and_the_same_runs(monkeypatch, regret):
    """DeepSea's program evaluates by levels; forced to the warm-started sweeps (as if it had
    a cycle) the same runs record the same values within the sweeps' tolerance (1e-6 of a
    normalized value, 3e-5 float32 slack), and the regret terms alike."""
    from pgexplore.algorithms import RunConfig, run
    from pgexplore.engine import program

    cfg = RunConfig(mdp="deepsea:size=10,deterministic=false", algorithm="ucbvi", runs=3,
                    episodes=150, checkpoint_every=150, metrics_every=1, regret=regret)
    p_levels, _s_levels, c_levels = run(cfg)
    monkeypatch.setattr(program, "acyclic_levels", lambda succ, prob: None)
    p_sweeps, _s_sweeps, c_sweeps = run(cfg)
    assert (p_levels.static.metrics, p_sweeps.static.metrics) == ("levels", "sparse")
    np.testing.assert_array_equal(c_levels["ret"], c_sweeps["ret"])
    np.testing.assert_allclose(c_levels["value"], c_sweeps["value"], atol=3e-5)
    np.testing.assert_allclose(c_levels["regret"], c_sweeps["regret"], atol=3e-5 * 150)
