"""The exact side at scale: V* on successor lists, the exploitation coefficient's S control
problems by sparse policy iteration, and ``solve`` on MDPs of any size (issue "Exact answers
at scale"). Each against the dense solvers as the reference."""

import json

import numpy as np
import pytest

from pgexplore.cli import main
from pgexplore.envs import random_mdp
from pgexplore.exact import control, optimal_actions, solve
from pgexplore.exact.solver import solver
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import sparse_from_dense, sparse_mdp


def _cases():
    """30 random MDPs: 10 to 100 states, dense and 3-successor kernels, gamma 0.9 to 0.999."""
    for seed in range(30):
        yield random_mdp(n_states=10 + 3 * seed, n_actions=2 + seed % 3,
                         branching=None if seed % 2 else 3, seed=seed,
                         gamma=(0.9, 0.99, 0.999)[seed % 3])


def test_v_star_on_successor_lists_equals_the_dense_solver():
    for m in _cases():
        ref = solve(m)
        for mdp in (m, sparse_from_dense(m)):  # the dense solver up to 32 states, lists beyond
            V, Q = solver(mdp).optimal(m.gamma)
            np.testing.assert_allclose(V, ref.V, atol=1e-10, rtol=0)
            np.testing.assert_allclose(Q, ref.Q, atol=1e-10, rtol=0)
            assert optimal_actions(Q) == optimal_actions(ref.Q)


def _max_visitation_loop(m: FiniteMDP, mu: np.ndarray) -> np.ndarray:
    """The per-state reference: one dense policy iteration per target state s, reward 1{s}."""
    S, A = m.n_states, m.n_actions
    out = np.empty(S)
    for s in range(S):
        r = np.zeros((S, A))
        r[s] = 1.0
        with_r = FiniteMDP(P=m.P, r=r, start=m.start, gamma=m.gamma, terminal=())
        out[s] = float(mu @ solve(with_r).V)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_the_exploitation_coefficients_problems_equal_the_per_state_loop(seed):
    m = random_mdp(n_states=6 + 2 * seed, n_actions=3, branching=None if seed % 2 else 2,
                   seed=seed, gamma=(0.8, 0.95, 0.99)[seed % 3])
    for mu in (np.asarray(m.start), np.full(m.n_states, 1.0 / m.n_states)):
        ref = _max_visitation_loop(m, mu)
        np.testing.assert_allclose(control.max_visitation(m, mu=mu), ref, atol=1e-10, rtol=0)
        np.testing.assert_allclose(control.max_visitation(sparse_from_dense(m), mu=mu), ref,
                                   atol=1e-10, rtol=0)


def test_unreachable_states_are_never_visited_and_a_terminal_target_counts():
    # 0 -> 1 -> 2 (terminal); 3 unreachable from 0
    P = np.zeros((4, 1, 4))
    P[0, 0, 1] = P[1, 0, 2] = P[3, 0, 0] = 1.0
    m = FiniteMDP(P, np.zeros((4, 1)), start=[1, 0, 0, 0], terminal=[2], gamma=0.5)
    d = control.max_visitation(m)
    np.testing.assert_allclose(d, [0.5, 0.25, 0.25, 0.0])  # (1 - g) g^t, the loop at 2 summed
    np.testing.assert_allclose(d, _max_visitation_loop(m, np.asarray(m.start)), atol=1e-12)


def _random_sparse_file(path, S, A=4, K=5, seed=0):
    rng = np.random.default_rng(seed)
    succ = np.sort(np.stack([rng.choice(S, K, replace=False) for _ in range(S * A)]), axis=1)
    prob = rng.dirichlet(np.ones(K), size=S * A)
    rows = [[s, a, int(succ[s * A + a, k]), float(prob[s * A + a, k])]
            for s in range(S) for a in range(A) for k in range(K)]
    rewards = [[s, 0, 1.0] for s in range(0, S, 97)]
    path.write_text(json.dumps({"n_states": S, "n_actions": A, "gamma": 0.9, "transitions": rows,
                                "rewards": rewards}))
    return path


@pytest.mark.parametrize("S", [4_000, pytest.param(20_000, marks=pytest.mark.slow)])
def test_solve_takes_a_large_transitions_file_and_says_what_it_skipped(tmp_path, capsys, S):
    """Beyond the coefficient's 3,000 states (CI: 4,000; ``-m slow``: 20,000)."""
    path = _random_sparse_file(tmp_path / "big.json", S)
    assert main(["solve", str(path), "--json"]) == 0
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    out = json.loads(captured.out)
    assert len(out["V_star"]) == S and out["exploitation_coefficient"] is None
    assert f"{S:,} states" in out["skipped"]["exploitation_coefficient"]
    assert out["d_star"] is not None and out["mismatch_coefficient_uniform"] >= 1.0
    # the same values as the successor-list solver called directly
    from pgexplore.mdp.io import load_mdp

    m = load_mdp(path)
    V, _ = solver(m).optimal(0.9)
    np.testing.assert_allclose(out["V_star"], V, atol=1e-12)


def test_solve_json_marks_skipped_fields(capsys):
    assert main(["solve", "crossroads:depth=3", "--json", "--no-coefficients"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("d_star", "mismatch_coefficient_uniform", "exploitation_coefficient"):
        assert out[key] is None and out["skipped"][key] == "--no-coefficients"
    assert main(["solve", "crossroads:depth=3", "--json"]) == 0
    full = json.loads(capsys.readouterr().out)
    assert full["skipped"] == {} and full["exploitation_coefficient"] > 0
    assert main(["solve", "crossroads:depth=3"]) == 0
    assert "exploitation coefficient (Def 3.11)" in capsys.readouterr().out


def test_solve_of_a_small_sparse_mdp_matches_the_dense_one():
    m = random_mdp(n_states=12, n_actions=3, branching=2, seed=4, gamma=0.9)
    s = sparse_from_dense(m)
    lists = sparse_mdp(s.succ, s.prob, s.r, s.start, np.flatnonzero(s.terminal), 0.9)
    V, Q = solver(lists).optimal(0.9)
    ref = solve(m)
    np.testing.assert_allclose(V, ref.V, atol=1e-10)
    np.testing.assert_allclose(Q, ref.Q, atol=1e-10)
    assert control.max_visitation(lists).sum() == pytest.approx(
        _max_visitation_loop(m, np.asarray(m.start)).sum(), abs=1e-10)


def test_graph_refuses_an_unreadable_drawing_politely(tmp_path, capsys):
    assert main(["graph", "taxi", "-o", str(tmp_path / "taxi.svg")]) == 2
    err = capsys.readouterr().err
    assert "500 states" in err and "--max-states 500" in err and ".dot" in err
    assert len(err.strip().splitlines()) == 1
    assert main(["graph", "taxi", "-o", str(tmp_path / "taxi.dot")]) == 0
    assert (tmp_path / "taxi.dot").read_text().startswith("digraph")


@pytest.mark.parametrize("seed", range(5))
def test_the_sparse_lp_gives_the_dense_lps_explorative_policy(seed):
    """Definition 3.14's LP with sparse constraint matrices against the same LP built dense."""
    from scipy.optimize import linprog

    from pgexplore.exact import optimal_explorative_policy
    from pgexplore.exact.coefficients import occupancy_constraints

    m = random_mdp(n_states=5 + seed, n_actions=2 + seed % 2, branching=None if seed % 2 else 2,
                   seed=seed, gamma=0.9)
    S, A = m.n_states, m.n_actions
    mu = np.asarray(m.start)
    dense_eq, b = occupancy_constraints(m, 0.9, mu)
    sparse_eq, _ = occupancy_constraints(m, 0.9, mu, sparse=True)
    np.testing.assert_allclose(sparse_eq.toarray(), dense_eq)
    A_ub = np.hstack([-np.repeat(np.eye(S), A, axis=1), np.ones((S, 1))])
    res = linprog(np.r_[np.zeros(S * A), -1.0], A_ub=A_ub, b_ub=np.zeros(S),
                  A_eq=np.hstack([dense_eq, np.zeros((S, 1))]), b_eq=b,
                  bounds=[(0, None)] * (S * A + 1), method="highs")
    got = optimal_explorative_policy(m, mu=mu)
    assert got.d_tilde == pytest.approx(-res.fun, abs=1e-9)
    d_sa = np.clip(res.x[:-1].reshape(S, A), 0, None)
    pi = d_sa / d_sa.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(got.policy, pi, atol=1e-7)
