"""Exact gradients against finite differences and JAX autodiff; Theorem 3.1, Prop 3.7."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.envs import crossroads, nonconcave
from pgexplore.exact import (
    entropy,
    entropy_gradient,
    evaluate_policy,
    log_barrier,
    log_barrier_gradient,
    objective,
    objective_gradient,
    policy_value,
    softmax,
    value_gradient_direct,
    value_gradient_softmax,
)


@pytest.fixture(autouse=True)
def _float64_jax():
    """Autodiff checks run in float64, scoped so other tests keep JAX's float32 default."""
    with jax.enable_x64(True):
        yield


def _jax_value(mdp, mu, gamma):
    """V^pi(mu) = mu^T (I - g P_pi)^{-1} (1 - g) r_pi written in jax.numpy, independently."""
    P, r, mu = jnp.asarray(mdp.P), jnp.asarray(mdp.r), jnp.asarray(mu)
    S = mdp.n_states

    def value_of_pi(pi):
        P_pi = jnp.einsum("sa,sat->st", pi, P)
        V = jnp.linalg.solve(jnp.eye(S) - gamma * P_pi, (1 - gamma) * (pi * r).sum(1))
        return mu @ V

    return value_of_pi


def _fd(f, x, h=1e-6):
    g = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[idx] = h
        g[idx] = (f(x + e) - f(x - e)) / (2 * h)
    return g


@pytest.mark.parametrize("mu", ["start", "uniform"])
def test_softmax_gradient_matches_autodiff_and_finite_differences(rand_mdp, mu):
    from pgexplore.exact import as_distribution

    rng = np.random.default_rng(0)
    theta = rng.normal(size=(rand_mdp.n_states, rand_mdp.n_actions))
    g = rand_mdp.gamma
    m = as_distribution(rand_mdp, mu)
    exact = value_gradient_softmax(rand_mdp, theta, g, m)
    auto = jax.grad(lambda t: _jax_value(rand_mdp, m, g)(jax.nn.softmax(t, axis=1)))(theta)
    np.testing.assert_allclose(exact, np.asarray(auto), atol=1e-12)
    fd = _fd(lambda t: policy_value(rand_mdp, softmax(t), g, m), theta)
    np.testing.assert_allclose(exact, fd, atol=1e-8)


def test_direct_gradient_matches_autodiff(rand_mdp):
    rng = np.random.default_rng(1)
    pi = rng.dirichlet(np.ones(rand_mdp.n_actions), size=rand_mdp.n_states)
    g = rand_mdp.gamma
    exact = value_gradient_direct(rand_mdp, pi, g, rand_mdp.start)
    auto = jax.grad(_jax_value(rand_mdp, rand_mdp.start, g))(pi)
    np.testing.assert_allclose(exact, np.asarray(auto), atol=1e-12)


def test_regularizers_and_objective_gradients():
    rng = np.random.default_rng(2)
    theta = rng.normal(size=(4, 3)) * 3
    np.testing.assert_allclose(log_barrier_gradient(theta), _fd(log_barrier, theta), atol=1e-8)
    np.testing.assert_allclose(entropy_gradient(theta), _fd(entropy, theta), atol=1e-8)
    # Definition 3.5: R = mean log pi = -mean_s KL(Unif, pi(.|s)) - log|A|.
    pi = softmax(theta)
    kl = (np.log(1 / 3) - np.log(pi)).mean(axis=1) * 1.0
    assert log_barrier(theta) == pytest.approx(-kl.mean() - np.log(3))
    m = crossroads(depth=2)
    th = rng.normal(size=(m.n_states, m.n_actions))
    exact = objective_gradient(m, th, 0.1)
    fd = _fd(lambda t: objective(m, t, 0.1), th)
    np.testing.assert_allclose(exact, fd, atol=1e-8)


def test_gradient_carries_the_normalization_of_4_5(rand_mdp):
    # (4.5): dV/dtheta_{s,a} = d(s, a) A(s, a) / (1 - gamma) in the normalized convention.
    from pgexplore.exact import state_action_visitation

    theta = np.zeros((rand_mdp.n_states, rand_mdp.n_actions))
    pi = softmax(theta)
    d_sa = state_action_visitation(rand_mdp, pi)
    A = evaluate_policy(rand_mdp, pi).A
    np.testing.assert_allclose(value_gradient_softmax(rand_mdp, theta),
                               d_sa * A / (1 - rand_mdp.gamma), atol=1e-14)


def test_softmax_is_stable_for_huge_logits():
    theta = np.array([[1e4, -1e4, 0.0], [1e300, 1e300, -1e300]])
    pi = softmax(theta)
    assert np.all(np.isfinite(pi)) and np.allclose(pi.sum(1), 1)
    np.testing.assert_allclose(pi[1], [0.5, 0.5, 0.0])


def test_log_barrier_gradient_is_finite_at_near_deterministic_policies():
    theta = np.array([[1e4, -1e4, 0.0], [-1e30, 1e30, 5.0]])
    g = log_barrier_gradient(theta)
    assert np.all(np.isfinite(g)) and np.all(np.abs(g) <= 1.0)
    assert np.isfinite(objective_gradient(crossroads(depth=1), np.full((3, 4), [1e4, 0, 0, 0]), 1.0)).all()


def test_deterministic_policies_have_vanishing_gradient(rand_mdp):
    # Lemma 3.2: at (nearly) deterministic softmax policies the gradient is ~ 0.
    rng = np.random.default_rng(3)
    theta = np.zeros((rand_mdp.n_states, rand_mdp.n_actions))
    theta[np.arange(rand_mdp.n_states), rng.integers(0, 3, rand_mdp.n_states)] = 60.0
    assert np.abs(value_gradient_softmax(rand_mdp, theta)).max() < 1e-20


def test_theorem_3_1_counterexample_numbers():
    m = nonconcave(reward=1.0, gamma=0.9)
    g = 0.9
    unit = (1 - g) * g * 1.0  # the thesis' "gamma r", times (1 - gamma) in the normalized (1.11)
    l1, l3 = np.log(1), np.log(3)
    theta1 = np.zeros((5, 2))
    theta1[0] = [l1, l3]
    theta1[1] = [l3, l1]
    theta2 = -theta1
    mid = (theta1 + theta2) / 2
    v1, v2, vm = (policy_value(m, softmax(t), g, 0) for t in (theta1, theta2, mid))
    assert v1 == pytest.approx(9 / 16 * unit)
    assert v2 == pytest.approx(1 / 16 * unit)
    assert vm == pytest.approx(1 / 4 * unit)
    assert v1 + v2 > 2 * vm  # not concave


@pytest.mark.parametrize("H", [4, 8, 12])
def test_proposition_3_7_gradient_bound(H):
    m = crossroads(depth=H)
    g = H / (H + 1)
    rng = np.random.default_rng(H)
    worst = 0.0
    for _ in range(200):
        # Policies with pi(forward|s) <= 1/4 everywhere; the remainder spread at random.
        p_good = rng.uniform(0, 0.25, size=m.n_states)
        rest = rng.dirichlet(np.ones(3), size=m.n_states) * (1 - p_good)[:, None]
        pi = np.column_stack([p_good, rest])
        grad = value_gradient_direct(m, pi, g, 0) / (1 - g)  # the unnormalized gradient
        worst = max(worst, float(np.linalg.norm(grad)))
    assert worst <= (1 / 3) ** (H / 4)
