"""Exact solvers against textbook tables, closed forms and identities of chapters 1, 3, 4."""

import itertools

import numpy as np
import pytest
from tests.helpers import random_policy

from pgexplore.envs import crossroads, gridworld, multipath, recycling_robot_levels
from pgexplore.exact import (
    error,
    evaluate_policy,
    exploitation_coefficient,
    max_visitation,
    mismatch_coefficient,
    optimal_actions,
    optimal_explorative_policy,
    policy_iteration,
    policy_value,
    regret,
    solve_lp,
    state_action_visitation,
    state_visitation,
    truncated_value,
    value_iteration,
)

# Sutton & Barto (2018), Figure 3.2 (equiprobable policy) and Figure 3.5 (V*), gamma = 0.9,
# in their unnormalized convention, rounded to one decimal.
SB_EQUIPROBABLE = [[3.3, 8.8, 4.4, 5.3, 1.5], [1.5, 3.0, 2.3, 1.9, 0.5], [0.1, 0.7, 0.7, 0.4, -0.4],
                   [-1.0, -0.4, -0.4, -0.6, -1.2], [-1.9, -1.3, -1.2, -1.4, -2.0]]
SB_OPTIMAL = [[22.0, 24.4, 22.0, 19.4, 17.5], [19.8, 22.0, 19.8, 17.8, 16.0],
              [17.8, 19.8, 17.8, 16.0, 14.4], [16.0, 17.8, 16.0, 14.4, 13.0],
              [14.4, 16.0, 14.4, 13.0, 11.7]]


def test_gridworld_matches_sutton_barto_tables():
    m = gridworld()
    V = evaluate_policy(m, np.full((25, 4), 0.25), 0.9).V / (1 - 0.9)
    np.testing.assert_allclose(V.reshape(5, 5), SB_EQUIPROBABLE, atol=0.05 + 1e-9)
    V_star = policy_iteration(m, 0.9).V / (1 - 0.9)
    np.testing.assert_allclose(V_star.reshape(5, 5), SB_OPTIMAL, atol=0.05 + 1e-9)
    # Figure 3.5's optimal policy in A = r0c1: every action is optimal; in r0c0 only east.
    acts = optimal_actions(policy_iteration(m, 0.9).Q)
    assert acts[1] == [0, 1, 2, 3] and acts[0] == [2]


def test_value_iteration_policy_iteration_and_lp_agree(rand_mdp):
    vi = value_iteration(rand_mdp, tol=1e-12)
    pi = policy_iteration(rand_mdp)
    lp = solve_lp(rand_mdp)
    np.testing.assert_allclose(vi.V, pi.V, atol=1e-10)
    np.testing.assert_allclose(lp, pi.V, atol=1e-8)
    # Bellman optimality (1.23) holds at the fixed point and no policy beats it.
    np.testing.assert_allclose(pi.Q.max(axis=1), pi.V, atol=1e-12)
    rng = np.random.default_rng(5)
    for _ in range(20):
        V = evaluate_policy(rand_mdp, random_policy(rng, rand_mdp.n_states, 3)).V
        assert np.all(V <= pi.V + 1e-12)


def test_value_is_the_discounted_sum_it_defines(rand_mdp):
    # (1.11) by brute force: (1 - g) sum_t g^t rho P_pi^t r_pi, truncated where g^t < 1e-16.
    rng = np.random.default_rng(1)
    pi = random_policy(rng, rand_mdp.n_states, rand_mdp.n_actions)
    g = rand_mdp.gamma
    P_pi = np.einsum("sa,sat->st", pi, rand_mdp.P)
    r_pi = (pi * rand_mdp.r).sum(1)
    x, total = np.eye(rand_mdp.n_states), np.zeros(rand_mdp.n_states)
    for t in range(400):
        total += g**t * x @ r_pi
        x = x @ P_pi
    np.testing.assert_allclose(evaluate_policy(rand_mdp, pi).V, (1 - g) * total, atol=1e-12)
    assert truncated_value(rand_mdp, pi, 400, rho="uniform") == pytest.approx(
        (1 - g) * total.mean(), abs=1e-12)
    assert truncated_value(rand_mdp, pi, 0) == 0.0


def test_proposition_1_18_lemma_4_1_and_equation_1_7(rand_mdp):
    rng = np.random.default_rng(2)
    pi = random_policy(rng, rand_mdp.n_states, rand_mdp.n_actions)
    g = rand_mdp.gamma
    V, Q, A = evaluate_policy(rand_mdp, pi)
    np.testing.assert_allclose((pi * Q).sum(axis=1), V, atol=1e-13)  # (1.13)
    np.testing.assert_allclose(Q, (1 - g) * rand_mdp.r + g * rand_mdp.P @ V, atol=1e-13)  # (1.14)
    np.testing.assert_allclose((pi * A).sum(axis=1), 0, atol=1e-13)
    for s0 in range(rand_mdp.n_states):
        d_sa = state_action_visitation(rand_mdp, pi, rho=s0)
        assert (d_sa * rand_mdp.r).sum() == pytest.approx(V[s0], abs=1e-13)  # (4.2)
        d = state_visitation(rand_mdp, pi, rho=s0)
        np.testing.assert_allclose(d_sa, pi * d[:, None], atol=1e-15)  # (1.7)
        assert d.sum() == pytest.approx(1.0, abs=1e-13)
        assert d[s0] >= (1 - g) - 1e-15  # the start state's own weight, Corollary 4.6


def test_visitation_matches_its_definition_by_power_series(rand_mdp):
    rng = np.random.default_rng(3)
    pi = random_policy(rng, rand_mdp.n_states, rand_mdp.n_actions)
    g = rand_mdp.gamma
    P_pi = np.einsum("sa,sat->st", pi, rand_mdp.P)
    x = rand_mdp.start.copy()
    d = np.zeros(rand_mdp.n_states)
    for t in range(400):
        d += (1 - g) * g**t * x
        x = x @ P_pi
    np.testing.assert_allclose(state_visitation(rand_mdp, pi), d, atol=1e-12)  # (1.5), (1.26)


def test_performance_difference_lemma_4_2(rand_mdp):
    rng = np.random.default_rng(4)
    g = rand_mdp.gamma
    for _ in range(5):
        pi, pi2 = (random_policy(rng, rand_mdp.n_states, rand_mdp.n_actions) for _ in range(2))
        A2 = evaluate_policy(rand_mdp, pi2).A
        for s0 in range(rand_mdp.n_states):
            lhs = policy_value(rand_mdp, pi, rho=s0) - policy_value(rand_mdp, pi2, rho=s0)
            rhs = (state_action_visitation(rand_mdp, pi, rho=s0) * A2).sum() / (1 - g)
            assert lhs == pytest.approx(rhs, abs=1e-12)


def test_crossroads_closed_forms():
    for H in (1, 5, 20):
        m = crossroads(depth=H)
        g = H / (H + 1)
        V = policy_iteration(m).V
        # Always forward: the reward 1 arrives at step H, V*(s_i) = (1 - g) g^(H - i).
        np.testing.assert_allclose(V[: H + 1], (1 - g) * g ** (H - np.arange(H + 1)), rtol=1e-12)
        assert m.n_states == H + 2 and m.n_actions == 4 and m.terminal_states == (H + 1,)
        # Uniform policy hits the goal from s0 with probability ~ (1/4)^H per attempt.
        assert policy_value(m, np.full((H + 2, 4), 0.25)) < 4.0 ** (-H) * 1.01 + 1e-300


def test_error_and_regret():
    m = multipath()
    g = m.gamma
    # Path i is chosen at s0; the value is (1 - g) g^len * reward.
    values = [(1 - g) * g**n * r for n, r in zip((1, 3, 5), (0.4, 0.7, 1.0), strict=True)]
    policies = []
    for path in range(3):
        pi = np.zeros(m.n_states, dtype=int)
        pi[0] = path
        policies.append(pi)
        assert policy_value(m, pi) == pytest.approx(values[path], rel=1e-12)
        assert error(m, pi) == pytest.approx(max(values) - values[path], abs=1e-15)
    assert regret(m, policies) == pytest.approx(sum(max(values) - v for v in values), abs=1e-14)
    # (5.2): with horizon 2, only path 0's reward (at t = 1) is inside the window.
    trunc = regret(m, policies, horizons=[2, 2, 2])
    assert trunc == pytest.approx(3 * max(values) - (1 - g) * g * 0.4, abs=1e-14)


def _deterministic_policies(S, A):
    for acts in itertools.product(range(A), repeat=S):
        yield np.array(acts)


def test_exploitation_coefficient_by_enumerating_policies():
    m = recycling_robot_levels()
    g = m.gamma
    # Maximizing one state's visitation is an MDP, so a deterministic policy attains it.
    best = np.zeros(m.n_states)
    for pi in _deterministic_policies(m.n_states, m.n_actions):
        best = np.maximum(best, state_visitation(m, pi, g, "start"))
    np.testing.assert_allclose(max_visitation(m, g, "start"), best, atol=1e-12)
    assert exploitation_coefficient(m, g, "start") == pytest.approx(best.sum(), abs=1e-12)


def test_mismatch_coefficient():
    m = crossroads(depth=3)
    pi = np.zeros(m.n_states, dtype=int)  # always forward
    d = state_visitation(m, pi)
    assert mismatch_coefficient(m, pi, mu="uniform") == pytest.approx(d.max() * m.n_states)
    assert mismatch_coefficient(m, pi, mu="start") == float("inf")  # mu = s0 misses s1..
    mu = np.array([0.25, 0.25, 0.25, 0.125, 0.125])
    assert mismatch_coefficient(m, pi, rho=0, mu=mu) == pytest.approx(np.max(d / mu))


def test_explorative_policy_on_crossroads_closed_forms():
    H = 6
    m = crossroads(depth=H)
    g = m.gamma
    # Over non-terminal states the best is to cycle s0 -> ... -> s_H -> s0 forever (forward H
    # times, then a trap action): d(s_n) = (1 - g) g^n / (1 - g^(H+1)), smallest at s_H.
    ex = optimal_explorative_policy(m, g, "start", exclude_terminal=True)
    cycle = (1 - g) * g ** np.arange(H + 1) / (1 - g ** (H + 1))
    assert ex.d_tilde == pytest.approx(cycle[-1], rel=1e-9)
    np.testing.assert_allclose(ex.visitation[: H + 1], cycle, rtol=1e-7)
    # Over all states (Def 3.14 literally) it beats the thesis' pi^E = "always a0" of 6.2.2,
    # whose visitation is (1 - g) g^n (6.1) with minimum (1 - g) g^H at s_H.
    always_a0 = np.zeros(m.n_states, dtype=int)
    d0 = state_visitation(m, always_a0, g)
    np.testing.assert_allclose(d0[: H + 1], (1 - g) * g ** np.arange(H + 1), rtol=1e-12)
    ex_all = optimal_explorative_policy(m, g, "start")
    assert ex_all.d_tilde > d0.min() * 1.2


def test_explorative_policy_beats_every_policy_we_try(rand_mdp):
    ex = optimal_explorative_policy(rand_mdp, mu="start")
    rng = np.random.default_rng(6)
    candidates = [random_policy(rng, rand_mdp.n_states, 3) for _ in range(200)]
    candidates += list(_deterministic_policies(rand_mdp.n_states, 3))[:300]
    best = max(state_visitation(rand_mdp, pi).min() for pi in candidates)
    assert ex.d_tilde >= best - 1e-9
    assert ex.d_tilde == pytest.approx(state_visitation(rand_mdp, ex.policy).min(), abs=1e-12)
