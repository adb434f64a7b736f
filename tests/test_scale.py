"""Every command at scale: the built-in families stored dense or as successor lists by size,
and no dense solve above the small-MDP limit in ``run`` or its summary."""

import numpy as np
import pytest
import scipy.linalg

from pgexplore.algorithms import RunConfig, prepare, run, summarize
from pgexplore.exact import policy_iteration
from pgexplore.exact import solver as solver_module
from pgexplore.exact import sparse as sparse_exact
from pgexplore.exact.solver import solver
from pgexplore.mdp import sparse
from pgexplore.mdp.builder import Transitions
from pgexplore.mdp.io import load_mdp
from pgexplore.mdp.sparse import SparseMDP

FAMILIES = ["deepsea:size=6", "deepsea:size=5,deterministic=false,layout_seed=3",
            "riverswim:n_states=7", "combination-lock:horizon=4",
            "combination-lock:horizon=3,trap=dead,n_actions=3", "multipath",
            "random:n_states=25,branching=3,seed=2", "stochastic-chain:n_states=6",
            "crossroads:depth=5,layout_seed=1"]


def _dense_of_lists(m: SparseMDP) -> np.ndarray:
    """A plain loop: the dense kernel the successor lists describe."""
    P = np.zeros((m.n_states, m.n_actions, m.n_states))
    for s in range(m.n_states):
        for a in range(m.n_actions):
            for s2, p in zip(m.succ[s, a], m.prob[s, a], strict=True):
                P[s, a, s2] += p
    return P


@pytest.mark.parametrize("spec", FAMILIES)
def test_a_family_built_as_lists_is_the_same_mdp_as_its_dense_build(spec, monkeypatch):
    dense = load_mdp(spec)
    assert not isinstance(dense, SparseMDP)
    monkeypatch.setattr(sparse, "SPARSE_FROM_BYTES", 0)  # every size beyond the limit
    lists = load_mdp(spec)
    assert isinstance(lists, SparseMDP)
    np.testing.assert_allclose(_dense_of_lists(lists), dense.P, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(lists.r, dense.r)
    np.testing.assert_array_equal(lists.start, dense.start)
    np.testing.assert_array_equal(lists.terminal, dense.terminal)
    assert (lists.reward_noise is None) == (dense.reward_noise is None)
    if dense.reward_noise is not None:
        np.testing.assert_array_equal(lists.reward_noise, dense.reward_noise)
    g = dense.gamma
    V, _ = sparse_exact.optimal_values(lists, g, tol=1e-13)
    scale = max(1.0, np.abs(dense.r).max())  # the lists' tolerance is relative to it
    np.testing.assert_allclose(V, policy_iteration(dense, g).V, rtol=0, atol=1e-10 * scale)
    assert lists.meta == dense.meta


def test_large_builds_hold_no_dense_kernel():
    m = load_mdp("deepsea:size=100")  # 10,001 states: 1.6 GB as a dense kernel
    assert isinstance(m, SparseMDP) and m.succ.shape == (10_001, 2, 1)
    assert not isinstance(load_mdp("deepsea:size=63"), SparseMDP)  # 240 MiB dense
    assert isinstance(load_mdp("deepsea:size=64"), SparseMDP)  # 256.1 MiB
    chain = load_mdp("stochastic-chain:n_states=6000")
    assert isinstance(chain, SparseMDP) and chain.succ.shape == (6000, 2, 2)


def test_transitions_sum_repeats_in_order_and_drop_zero_entries():
    t = Transitions(3, 2)
    t.add(0, 0, [2, 1, 2], [0.25, 0.5, 0.25])
    t.add([1, 2], 1, [0, 0], 1.0)
    t.add(0, 1, 1, 0.0)  # no successor
    t.add(0, 1, 0)
    t.add([1, 2], 0, 2)
    succ, prob = t.lists()
    assert succ.shape == (3, 2, 2)
    np.testing.assert_array_equal(succ[0, 0], [1, 2])
    np.testing.assert_array_equal(prob[0, 0], [0.5, 0.5])
    np.testing.assert_array_equal(succ[0, 1], [0, 0])  # padded with the last successor ...
    np.testing.assert_array_equal(prob[0, 1], [1.0, 0.0])  # ... at probability 0
    dense = np.zeros((3, 2, 3))
    for s in range(3):
        for a in range(2):
            for k in range(2):
                dense[s, a, succ[s, a, k]] += prob[s, a, k]
    np.testing.assert_array_equal(t.dense(), dense)


def _refuse_large(monkeypatch):
    """numpy.linalg.solve and scipy.linalg.solve refuse matrices above the small-MDP limit."""
    calls, limit = [], solver_module.DENSE_MAX_STATES

    def guard(original):
        def solve(a, b, *args, **kwargs):
            n = np.shape(a)[-1]
            calls.append(n)
            if n > limit:
                raise AssertionError(f"a dense {n} x {n} solve")
            return original(a, b, *args, **kwargs)
        return solve

    monkeypatch.setattr(np.linalg, "solve", guard(np.linalg.solve))
    monkeypatch.setattr(scipy.linalg, "solve", guard(scipy.linalg.solve))
    return calls


@pytest.mark.parametrize(("spec", "algorithm"), [
    ("deepsea:size=71", "optimistic-npg"),  # 5,042 states, successor lists
    ("deepsea:size=71", "pg"),
    ("deepsea:size=30,deterministic=false", "ucbvi"),  # 901 states, a dense FiniteMDP
])
def test_run_and_summarize_never_solve_densely_above_the_limit(spec, algorithm, monkeypatch):
    calls = _refuse_large(monkeypatch)
    config = RunConfig(mdp=spec, algorithm=algorithm, runs=2, episodes=30, metrics_every=10,
                       checkpoint_every=30)
    program, states, curves = run(config)
    summary = summarize(program, states)
    assert all(n <= solver_module.DENSE_MAX_STATES for n in calls)  # none was caught and retried
    assert np.isfinite(curves["error"][:, -1]).all()
    # the summary's errors against an independent evaluation on the lists
    mdp = program.mdp
    lists = solver(mdp).lists
    pi = program.method.final_policy(np.asarray(program.method.table(states.own), np.float64)[0])
    v = program.rho @ sparse_exact.policy_values(lists, pi, program.gamma, tol=1e-13)
    v_star = program.rho @ sparse_exact.optimal_values(lists, program.gamma, tol=1e-13)[0]
    assert summary["final_error"][0] == pytest.approx(v_star - v, abs=1e-10)


def test_prepare_computes_v_star_once(monkeypatch):
    calls = []
    original = solver_module.Lists.optimal
    monkeypatch.setattr(solver_module.Lists, "optimal",
                        lambda *a, **k: calls.append(1) or original(*a, **k))
    config = RunConfig(mdp="deepsea:size=12", algorithm="ucbvi", runs=2, episodes=20,
                       checkpoint_every=20)
    program, states, _ = run(config)
    summarize(program, states)
    assert len(calls) == 1
    assert program.optimum.V.shape == (145,) and prepare(config).optimum.Q.shape == (145, 2)


@pytest.mark.parametrize("algorithm", ["optimistic-npg", "pg"])
def test_the_compiled_chunk_takes_the_tables_as_arguments(algorithm):
    """No MDP table is folded into the program as a constant: the lowered chunk of a 901-state
    DeepSea has no large array constant, and its text is longer than a 65-state one's by less
    than a captured (S, A) table would add (S A numbers, at least two characters each)."""
    import re

    from pgexplore.engine.driver import chunk_rows, initial_states, run_keys
    from pgexplore.engine.placement import chunk_program

    texts = []
    for size in (8, 30):
        program = prepare(RunConfig(mdp=f"deepsea:size={size}", algorithm=algorithm, runs=2,
                                    episodes=10, checkpoint_every=10, metrics_every=5))
        rows, episodes = chunk_rows(program, 0, 10)
        lowered = chunk_program(program.static, None).lower(
            program.params, initial_states(program, 2), run_keys(0, range(2)), rows, episodes)
        texts.append(lowered.as_text())
    assert len(texts[1]) - len(texts[0]) < 2 * 901 * 2
    # array constants print as hex (8 digits a float32) or as lists; splats are short
    hex_digits = [len(h) for h in re.findall(r'dense<"0x([0-9A-F]*)">', texts[1])]
    lists = [c.count(",") for c in re.findall(r"dense<\[[^>]*\]>", texts[1])]
    assert max(hex_digits, default=0) < 64 * 8 and max(lists, default=0) < 64


def test_the_exact_gradient_beyond_the_limit_is_the_dense_formula(monkeypatch):
    """``value_gradient_softmax`` of an 82-state MDP (the successor lists) against (2.10) by
    the dense solves; ``gradcheck`` runs on it with no dense solve above the limit."""
    from pgexplore.estimators import EstimatorParams, EstimatorSpec
    from pgexplore.estimators.diagnostics import gradcheck
    from pgexplore.exact import evaluate_policy, softmax, state_visitation, value_gradient_softmax

    m = load_mdp("deepsea:size=9,deterministic=false")
    theta = np.random.default_rng(4).normal(size=(m.n_states, 2))
    g = m.gamma
    pi = softmax(theta)
    mu = np.full(m.n_states, 1.0 / m.n_states)
    values = evaluate_policy(m, pi, g)
    dense = state_visitation(m, pi, g, mu)[:, None] * pi * (values.Q - values.V[:, None]) / (1 - g)
    np.testing.assert_allclose(value_gradient_softmax(m, theta, None, mu), dense, rtol=0, atol=1e-10)
    calls = _refuse_large(monkeypatch)
    rep = gradcheck(m, EstimatorSpec("reinforce"), EstimatorParams(), theta=theta,
                    sampling="uniform", episodes=64, horizon=30)
    assert "max_abs_z" in rep and max(calls, default=0) <= solver_module.DENSE_MAX_STATES


def test_the_gymnasium_env_of_successor_lists_walks_as_the_dense_one(monkeypatch):
    from pgexplore.gym import FiniteMDPEnv

    spec = "deepsea:size=6,deterministic=false"
    dense = FiniteMDPEnv(load_mdp(spec))
    monkeypatch.setattr(sparse, "SPARSE_FROM_BYTES", 0)
    lists = FiniteMDPEnv(load_mdp(spec), render_mode="ansi")
    assert isinstance(lists.mdp, SparseMDP)
    walks = []
    for env in (dense, lists):
        state, _ = env.reset(seed=3)
        actions = np.random.default_rng(0).integers(0, 2, size=300)
        walk = [state]
        for a in actions:
            state, reward, terminated, _, _ = env.step(int(a))
            walk.append((state, reward))
            if terminated:
                state, _ = env.reset()
                walk.append(state)
        walks.append(walk)
    assert walks[0] == walks[1]
    assert lists.render().startswith(f"state {lists.state} (s{lists.state})")
