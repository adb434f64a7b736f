"""The finite-horizon setting's exact side (``exact.horizon``): backward induction against a
plain loop over Python floats, dense and successor lists alike; a non-stationary policy's value
against Monte Carlo; bad input refused naming it."""

import numpy as np
import pytest

from helpers import terminating_mdp
from pgexplore.envs import random_mdp, riverswim
from pgexplore.errors import InvalidArgumentError
from pgexplore.exact.horizon import greedy_stages, optimal_stages, policy_stages, start_value
from pgexplore.mdp.sparse import sparse_from_dense


def plain_backward(mdp, H, gamma, pi=None):
    """V_h, h = 0..H, by explicit loops over states, actions and successors (optimal if pi is
    None, else of pi (H, S, A))."""
    S, A = mdp.n_states, mdp.n_actions
    P, r = mdp.P.tolist(), mdp.r.tolist()
    V = [[0.0] * S]
    for h in range(H - 1, -1, -1):
        nxt = V[0]
        Q = [[r[s][a] + gamma * sum(P[s][a][t] * nxt[t] for t in range(S)) for a in range(A)]
             for s in range(S)]
        if pi is None:
            V.insert(0, [max(row) for row in Q])
        else:
            V.insert(0, [sum(pi[h][s][a] * Q[s][a] for a in range(A)) for s in range(S)])
    return np.array(V)


MDPS = [lambda: random_mdp(n_states=7, n_actions=3, seed=3), lambda: terminating_mdp(seed=1),
        lambda: riverswim(n_states=6)]


@pytest.mark.parametrize("make", MDPS)
@pytest.mark.parametrize("gamma", [1.0, 0.9])
def test_backward_induction_matches_a_plain_loop_dense_and_lists(make, gamma):
    mdp = make()
    H = 9
    want = plain_backward(mdp, H, gamma)
    for twin in (mdp, sparse_from_dense(mdp)):
        V, Q = optimal_stages(twin, H, gamma)
        np.testing.assert_allclose(V, want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Q.max(axis=-1), want[:-1], rtol=1e-12, atol=1e-12)
    rng = np.random.default_rng(0)
    pi = rng.dirichlet(np.ones(mdp.n_actions), size=(H, mdp.n_states))
    want_pi = plain_backward(mdp, H, gamma, pi.tolist())
    for twin in (mdp, sparse_from_dense(mdp)):
        np.testing.assert_allclose(policy_stages(twin, pi, H, gamma)[0], want_pi,
                                   rtol=1e-12, atol=1e-12)


def test_the_greedy_plan_of_q_star_attains_v_star_and_beats_any_policy():
    mdp = random_mdp(n_states=8, n_actions=3, seed=5)
    V, Q = optimal_stages(mdp, 12)
    np.testing.assert_allclose(policy_stages(mdp, greedy_stages(Q), 12)[0], V, atol=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(5):
        pi = rng.dirichlet(np.ones(3), size=(12, 8))
        assert np.all(policy_stages(mdp, pi, 12)[0] <= V + 1e-12)


def test_a_long_discounted_horizon_tends_to_the_discounted_optimum():
    """|V*_0 - V*_disc| <= gamma^H r_max/(1 - gamma) (unnormalized), Theorem 1.30's V*."""
    from pgexplore.exact.optimality import solve

    mdp = random_mdp(n_states=6, n_actions=2, seed=2, gamma=0.8)
    H = 60
    V, _ = optimal_stages(mdp, H, 0.8)
    v_disc = solve(mdp, 0.8).V / (1 - 0.8)  # normalized (1.11) -> unnormalized
    assert np.max(np.abs(V[0] - v_disc)) <= 0.8 ** H * np.abs(mdp.r).max() / 0.2 + 1e-12


def test_a_non_stationary_policys_value_matches_monte_carlo():
    """20,000 episodes of the policy on the kernel; the exact value must lie within 4 standard
    errors of the mean return (a false failure has probability about 6e-5); seed 7."""
    mdp = random_mdp(n_states=5, n_actions=3, seed=4)
    H, S, A = 6, 5, 3
    rng = np.random.default_rng(7)
    pi = rng.dirichlet(np.ones(A), size=(H, S))
    exact = start_value(mdp, policy_stages(mdp, pi, H)[0])
    n = 20_000
    s = rng.choice(S, size=n, p=mdp.start)
    ret = np.zeros(n)
    for h in range(H):
        u = rng.random(n)
        a = (np.cumsum(pi[h, s], axis=1) < u[:, None]).sum(axis=1).clip(0, A - 1)
        ret += mdp.r[s, a]
        u = rng.random(n)
        s = (np.cumsum(mdp.P[s, a], axis=1) < u[:, None]).sum(axis=1).clip(0, S - 1)
    assert abs(ret.mean() - exact) <= 4 * ret.std() / np.sqrt(n)


@pytest.mark.parametrize("H", [0, -3, 2.5, True, "9"])
def test_a_bad_horizon_is_refused_naming_it(H):
    with pytest.raises(InvalidArgumentError, match="horizon H"):
        optimal_stages(riverswim(), H)


def test_a_bad_policy_is_refused_naming_its_row():
    mdp = riverswim(n_states=4)
    pi = np.full((3, 4, 2), 0.5)
    pi[2, 1] = [0.7, 0.7]
    with pytest.raises(InvalidArgumentError, match=r"pi\[2\]\[1\]"):
        policy_stages(mdp, pi, 3)
    with pytest.raises(InvalidArgumentError, match="expected"):
        policy_stages(mdp, np.full((2, 4, 2), 0.5), 3)
    with pytest.raises(InvalidArgumentError, match="gamma"):
        optimal_stages(mdp, 3, gamma=1.5)
