"""Gradient estimators of section 4.3 against the exact gradient (4.5) and identities.

Statistical tests use fixed seeds. "Unbiased" means: every entry's z-score is below the
Bonferroni threshold for a family-wise level of 1e-3 over the S x A entries.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats
from tests.helpers import random_theta, terminating_mdp

from pgexplore.envs import crossroads
from pgexplore.estimators import (
    EstimatorParams,
    EstimatorSpec,
    init_critic,
    regularizer_gradient,
    returns,
)
from pgexplore.estimators import estimate as _estimate
from pgexplore.estimators import estimate_minibatch as _estimate_minibatch
from pgexplore.estimators.diagnostics import gradcheck
from pgexplore.estimators.estimators import REGISTRY, _update_critic, scatter_add
from pgexplore.estimators.names import ESTIMATORS
from pgexplore.exact import entropy_gradient, log_barrier_gradient
from pgexplore.policies import policy_cdf, softmax_policy
from pgexplore.sampling import env_tables, rollout

LEVEL = 1e-3

# Compiled once per shape, as the engine calls them (eagerly, every call would compile its
# scans anew: most of this module's time).
estimate = jax.jit(_estimate, static_argnums=(5, 6))
estimate_minibatch = jax.jit(_estimate_minibatch, static_argnums=(5, 6))
discounted_returns = jax.jit(returns.discounted_returns)
lambda_returns = jax.jit(returns.lambda_returns)
nstep_targets = jax.jit(returns.nstep_targets, static_argnums=4)
td_targets = jax.jit(returns.td_targets)


def z_threshold(n_entries):
    return stats.norm.ppf(1 - LEVEL / (2 * n_entries))


UNBIASED = [
    EstimatorSpec("reinforce"),
    EstimatorSpec("reinforce-baseline", baseline="running"),
    EstimatorSpec("reinforce-baseline", baseline="constant"),
    EstimatorSpec("actor-critic"),
    EstimatorSpec("nstep", n=3),
    EstimatorSpec("td-lambda"),
]


@pytest.mark.parametrize("spec", UNBIASED, ids=lambda s: f"{s.name}-{s.baseline}")
def test_estimators_are_unbiased_on_a_random_terminating_mdp(spec):
    m = terminating_mdp(seed=5)
    theta = np.asarray(random_theta(5, m.n_states, m.n_actions))
    # horizon 120: P(no termination) = 0.75^120 < 1e-14, so truncation bias is negligible.
    rep = gradcheck(m, spec, EstimatorParams(lambda_=0.02, baseline=0.3), theta=theta,
                    sampling="start", episodes=20_000, horizon=120, seed=11)
    assert rep["max_abs_z"] < z_threshold(m.n_states * m.n_actions), rep["max_abs_z"]
    assert rep["C2_observed"] == pytest.approx(1.0, abs=0.1)


@pytest.mark.parametrize("name", ["reinforce", "td-lambda"])
def test_estimators_are_unbiased_on_crossroads_with_uniform_resets(name):
    m = crossroads(depth=3)
    rep = gradcheck(m, EstimatorSpec(name), EstimatorParams(lambda_=0.01), sampling="uniform",
                    episodes=20_000, horizon=150, seed=3)
    assert rep["max_abs_z"] < z_threshold(m.n_states * 4)


def test_truncated_reinforce_stays_within_the_bias_bound_of_theorem_4_7():
    m = crossroads(depth=3)  # gamma = 3/4, no termination before the goal
    g = m.gamma
    for beta, H in ((0.5, 8), (0.25, 12)):
        rep = gradcheck(m, EstimatorSpec("reinforce"), EstimatorParams(beta=beta),
                        sampling="uniform", episodes=20_000, horizon=H, seed=4)
        bound = 2 / (1 - g) * (g ** np.floor(beta * H) + g ** ((1 - beta) * H))  # J2 + J3
        slack = 4 * np.linalg.norm(rep["stderr"])
        assert rep["bias_norm"] <= bound + slack


def test_the_literal_form_without_gamma_t_is_biased():
    m = terminating_mdp(seed=6, p_end=0.1)  # long episodes make the missing gamma^t visible
    theta = np.asarray(random_theta(6, m.n_states, m.n_actions))
    kwargs = dict(theta=theta, sampling="start", episodes=20_000, horizon=200, seed=6)
    literal = gradcheck(m, EstimatorSpec("reinforce", discount_weight=False), EstimatorParams(),
                        **kwargs)
    weighted = gradcheck(m, EstimatorSpec("reinforce"), EstimatorParams(), **kwargs)
    threshold = z_threshold(m.n_states * m.n_actions)
    assert literal["max_abs_z"] > threshold  # rejected at family-wise level 1e-3
    assert weighted["max_abs_z"] < threshold  # same trajectories, with gamma^t: not rejected
    assert literal["bias_norm"] > 5 * weighted["bias_norm"]


def _trajs(m, n, H, seed=0):
    env = env_tables(m)
    cdf = policy_cdf(softmax_policy(random_theta(seed, m.n_states, m.n_actions)))
    keys = jax.random.split(jax.random.key(seed), n)
    return env, jax.vmap(lambda k: rollout(k, env, cdf, 0, H))(keys)


def _one(trajs, i):
    return jax.tree.map(lambda x: x[i], trajs)


def test_minibatch_is_the_mean_of_single_estimates_4_13():
    m = terminating_mdp(7)
    env, trajs = _trajs(m, 8, 40)
    theta = random_theta(7, m.n_states, m.n_actions)
    spec, params = EstimatorSpec("reinforce"), EstimatorParams(lambda_=0.1)
    critic = init_critic(m.n_states)
    g_mb, _ = estimate_minibatch(trajs, theta, critic, env.terminal, env.gamma, 40, spec, params)
    singles = [estimate(_one(trajs, i), theta, critic, env.terminal, env.gamma, 40, spec, params)[0]
               for i in range(8)]
    np.testing.assert_allclose(g_mb, np.mean(singles, axis=0), atol=1e-6)


def test_running_baseline_is_the_per_state_mean_of_q_hat():
    m = terminating_mdp(8)
    env, trajs = _trajs(m, 6, 30, seed=8)
    spec = EstimatorSpec("reinforce-baseline", baseline="running")
    critic = init_critic(m.n_states)
    sums, counts = np.zeros(m.n_states), np.zeros(m.n_states)
    theta = random_theta(8, m.n_states, m.n_actions)
    for i in range(6):
        traj = _one(trajs, i)
        _, critic = estimate(traj, theta, critic, env.terminal, env.gamma, 30, spec, EstimatorParams())
        q = np.asarray(discounted_returns(traj, env.gamma))
        for t in range(int(traj.length)):
            s = int(traj.states[t])
            sums[s] += q[t]
            counts[s] += 1
    seen = counts > 0
    np.testing.assert_allclose(np.asarray(critic.V)[seen], sums[seen] / counts[seen], rtol=1e-5)


def test_windowed_running_baseline_is_the_plain_rule():
    # b <- (min(n, W) b + the new Q-hat's sum) / (min(n, W) + m), per state and update, as a
    # plain float loop over the visits; W = 0 is the mean over every visit (the test above).
    m = terminating_mdp(8)
    env, trajs = _trajs(m, 12, 30, seed=18)
    theta = random_theta(8, m.n_states, m.n_actions)
    spec, W = EstimatorSpec("reinforce-baseline", baseline="running"), 3
    critic = init_critic(m.n_states)
    b, n = [0.0] * m.n_states, [0.0] * m.n_states
    for i in range(12):
        traj = _one(trajs, i)
        _, critic = estimate(traj, theta, critic, env.terminal, env.gamma, 30, spec,
                             EstimatorParams(baseline_window=float(W)))
        q = np.asarray(discounted_returns(traj, env.gamma))
        visits = {}
        for t in range(int(traj.length)):
            visits.setdefault(int(traj.states[t]), []).append(float(q[t]))
        for s, qs in visits.items():
            earlier = min(n[s], W)
            b[s] = (earlier * b[s] + sum(qs)) / (earlier + len(qs))
            n[s] = earlier + len(qs)
    assert max(n) > W  # the window was reached
    np.testing.assert_allclose(np.asarray(critic.V), b, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("window", [0, 5])
def test_windowed_running_baseline_tracks_a_shift_in_the_returns(window):
    # 50 updates of return 0, then k of return 1, one visit each: every visit averaged gives
    # k / (50 + k); a window W gives 1 - (W / (W + 1))^k (an exponential average).
    spec = EstimatorSpec("reinforce-baseline", baseline="running")
    params = EstimatorParams(baseline_window=float(window))
    critic, states, mask = init_critic(2), jnp.asarray([0]), jnp.asarray([True])
    for q in [0.0] * 50 + [1.0] * 20:
        critic = _update_critic(critic, states, jnp.asarray([q]), mask, spec, params)
    expected = 20 / 70 if window == 0 else 1 - (window / (window + 1)) ** 20
    assert float(critic.V[0]) == pytest.approx(expected, rel=1e-5)


def test_critic_update_is_the_tabular_batch_rule():
    m = terminating_mdp(9)
    env, trajs = _trajs(m, 16, 30, seed=9)
    repeats = [i for i in range(16) if len(set(np.asarray(trajs.states[i])[: int(trajs.length[i])]))
               < int(trajs.length[i])]
    traj = _one(trajs, repeats[0])  # a state seen twice: the scaled step below
    V0 = jnp.asarray(np.random.default_rng(0).uniform(size=m.n_states), jnp.float32)
    V0 = V0.at[m.n_states - 1].set(0.0)
    critic = init_critic(m.n_states, V0)
    params = EstimatorParams(critic_lr=0.3)
    _, new = estimate(traj, random_theta(9, m.n_states, m.n_actions), critic, env.terminal,
                      env.gamma, 30, EstimatorSpec("actor-critic"), params)
    V, errors = np.asarray(V0, np.float64), {}
    r = np.asarray(traj.rewards)
    states = [*np.asarray(traj.states)[: int(traj.length)], int(traj.last_state)]
    for t in range(int(traj.length)):
        s, s2 = states[t], states[t + 1]
        v2 = 0.0 if m.terminal[s2] else V[s2]
        errors.setdefault(s, []).append((1 - 0.9) * r[t] + 0.9 * v2 - V[s])
    expected = V.copy()
    for s, e in errors.items():
        expected[s] += (1 - (1 - 0.3) ** len(e)) / len(e) * sum(e)
    np.testing.assert_allclose(np.asarray(new.V), expected, atol=1e-5)


@pytest.mark.parametrize("n", [1, 30, 200])
def test_critic_stays_bounded_when_a_state_repeats_in_a_trajectory(n):
    # n visits an update with the same target q: V_k = q + (V_0 - q)(1 - lr)^(n k), as n k
    # single steps of lr give; the summed step lr n (> 2 for n >= 30) would diverge.
    spec, params = EstimatorSpec("actor-critic"), EstimatorParams(critic_lr=0.1)
    critic, states = init_critic(2), jnp.zeros(n, jnp.int32)
    for k in range(1, 6):
        critic = _update_critic(critic, states, jnp.full(n, 0.5), jnp.ones(n, bool), spec, params)
        assert float(critic.V[0]) == pytest.approx(0.5 - 0.5 * 0.9 ** (n * k), rel=1e-4, abs=1e-6)


def _sequential_sums(x, idx, values):
    """The scatter's definition as a float32 loop: bin idx[t] += values[t], t = 0, 1, ..."""
    out = np.array(x, np.float32)
    for t, i in enumerate(idx):
        out[i] = np.float32(out[i] + np.float32(values[t]))
    return out


@pytest.mark.parametrize("in_axes", [(0, 0, 0), (None, 0, 0), (0, None, 0), (0, 0, None), (None, 0, None)])
def test_scatter_add_under_vmap_is_the_sequential_sum_of_each_run(in_axes):
    # Values over eight orders of magnitude and repeated bins: a sum in another order would
    # round differently, so this checks the order of t within each bin, bit for bit.
    rng = np.random.default_rng(3)
    B, H, n = 7, 300, 6
    x = rng.standard_normal((B, n)).astype(np.float32)
    idx = rng.integers(0, n, (B, H)).astype(np.int32)
    values = (rng.standard_normal((B, H)) * 10.0 ** rng.uniform(-4, 4, (B, H))).astype(np.float32)
    args = [a[0] if ax is None else a for a, ax in zip((x, idx, values), in_axes, strict=True)]
    got = np.asarray(jax.jit(jax.vmap(scatter_add, in_axes=in_axes))(*map(jnp.asarray, args)))
    for b in range(B):
        x_b, i_b, v_b = (a if ax is None else a[b] for a, ax in zip(args, in_axes, strict=True))
        np.testing.assert_array_equal(got[b], _sequential_sums(x_b, i_b, v_b))
    default = jax.vmap(lambda x, i, v: x.at[i].add(v), in_axes=in_axes)(*map(jnp.asarray, args))
    np.testing.assert_array_equal(got, np.asarray(default))


def test_scatter_add_nested_vmap_and_unbatched_call():
    rng = np.random.default_rng(4)
    x = jnp.zeros((3, 4, 5), jnp.float32)
    idx = jnp.asarray(rng.integers(0, 5, (3, 4, 50)), jnp.int32)
    values = jnp.asarray(rng.uniform(size=(3, 4, 50)), jnp.float32)
    got = np.asarray(jax.vmap(jax.vmap(scatter_add))(x, idx, values))
    for a in range(3):
        for b in range(4):
            expected = _sequential_sums(np.zeros(5), np.asarray(idx[a, b]), np.asarray(values[a, b]))
            np.testing.assert_array_equal(got[a, b], expected)
            np.testing.assert_array_equal(np.asarray(scatter_add(x[a, b], idx[a, b], values[a, b])),
                                          expected)


def test_scatter_add_differentiates_as_the_linear_map_it_is():
    # d/dvalues_t sum_j c_j out_j = c_{idx_t}, d/dx_j = c_j; also per run under vmap.
    rng = np.random.default_rng(5)
    idx = jnp.asarray(rng.integers(0, 6, (3, 40)), jnp.int32)
    c = jnp.asarray(rng.standard_normal(6), jnp.float32)

    def f(x, v, i):
        return (scatter_add(x, i, v) * c).sum()

    x, v = jnp.zeros((3, 6)), jnp.ones((3, 40))
    gx, gv = jax.vmap(jax.grad(f, argnums=(0, 1)))(x, v, idx)
    np.testing.assert_array_equal(np.asarray(gx), np.broadcast_to(np.asarray(c), (3, 6)))
    np.testing.assert_array_equal(np.asarray(gv), np.asarray(c)[np.asarray(idx)])


def test_return_identities():
    m = terminating_mdp(10)
    env, trajs = _trajs(m, 20, 200, seed=10)  # all terminate: 0.75^200 ~ 1e-25
    V = jnp.asarray(np.random.default_rng(1).uniform(size=m.n_states), jnp.float32)
    V = V.at[m.n_states - 1].set(0.0)
    for i in range(20):
        traj = _one(trajs, i)
        assert bool(traj.terminated)
        mask = np.asarray(traj.valid)
        mc = np.asarray(discounted_returns(traj, env.gamma))[mask]
        lam1 = np.asarray(lambda_returns(traj, V, env.terminal, env.gamma, 1.0))[mask]
        lam0 = np.asarray(lambda_returns(traj, V, env.terminal, env.gamma, 0.0))[mask]
        td = np.asarray(td_targets(traj, V, env.terminal, env.gamma))[mask]
        n1 = np.asarray(nstep_targets(traj, V, env.terminal, env.gamma, 1))[mask]
        nbig = np.asarray(nstep_targets(traj, V, env.terminal, env.gamma, 200))[mask]
        np.testing.assert_allclose(lam1, mc, atol=1e-6)   # TD(1) = Monte Carlo
        np.testing.assert_allclose(lam0, td, atol=1e-6)   # TD(0) = one-step TD
        np.testing.assert_allclose(n1, td, atol=1e-6)
        np.testing.assert_allclose(nbig, mc, atol=1e-6)


def test_regularizer_gradients_match_the_exact_module():
    theta = np.random.default_rng(3).normal(size=(5, 4)) * 3
    th = jnp.asarray(theta, jnp.float32)
    np.testing.assert_allclose(regularizer_gradient(th, "log-barrier"), log_barrier_gradient(theta),
                               atol=1e-6)
    np.testing.assert_allclose(regularizer_gradient(th, "entropy"), entropy_gradient(theta), atol=1e-6)


def test_unrewarded_barrier_applies_only_where_the_critic_is_not_positive():
    """``barrier_states`` unrewarded: the estimate without lambda, plus lambda (1/A - pi(.|s))/S
    (the barrier's gradient (4.5), in NumPy) on the rows where the critic's V(s) <= 0 only;
    ``all`` adds it on every row; one trajectory and a minibatch (4.13) alike."""
    m = terminating_mdp(9)
    env, trajs = _trajs(m, 4, 30, seed=9)
    S, A = m.n_states, m.n_actions
    theta = random_theta(9, S, A)
    V = np.where(np.arange(S) % 2 == 0, 0.4, -0.2)
    V[1] = 0.0
    critic = init_critic(S, jnp.asarray(V, jnp.float32))
    pi = np.exp(np.asarray(theta, np.float64))
    pi /= pi.sum(axis=1, keepdims=True)
    lam = 0.05
    barrier = lam * (1.0 / A - pi) / S
    for states, rows in (("unrewarded", V <= 0), ("all", np.ones(S, bool))):
        spec = EstimatorSpec("reinforce-baseline", barrier_states=states)
        for fn, traj in ((estimate, _one(trajs, 0)), (estimate_minibatch, trajs)):
            args = (traj, theta, critic, env.terminal, env.gamma, 30, spec)
            g, _ = fn(*args, EstimatorParams(lambda_=lam))
            g0, _ = fn(*args, EstimatorParams(lambda_=0.0))
            np.testing.assert_allclose(np.asarray(g) - np.asarray(g0),
                                       np.where(rows[:, None], barrier, 0.0), atol=1e-6)


def test_bad_estimator_names_are_refused():
    from pgexplore.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="unknown barrier_states 'some'"):
        EstimatorSpec("reinforce", barrier_states="some")

    with pytest.raises(InvalidArgumentError, match="unknown estimator 'ppo'"):
        EstimatorSpec("ppo")
    with pytest.raises(InvalidArgumentError, match="n = 0"):
        EstimatorSpec("nstep", n=0)


def test_npg_estimates_the_visit_weighted_advantage():
    """npg: E[G(s, .)] = N(s) (A(s, .) - its row mean), N(s) = sum_{t < H} (mu P_pi^t)(s) the
    expected visits of the non-terminal s (a plain NumPy loop) and A the exact advantage
    (evaluate_policy); z-scores below the Bonferroni threshold at level 1e-3 (seed 11)."""
    from pgexplore.estimators.diagnostics import sample_estimates
    from pgexplore.exact import evaluate_policy
    from pgexplore.exact.gradients import softmax

    m = terminating_mdp(seed=5)
    theta = np.asarray(random_theta(5, m.n_states, m.n_actions), np.float64)
    pi = softmax(theta)
    vals = evaluate_policy(m, pi)
    H, n = 120, 20_000
    samples = sample_estimates(jax.random.key(11), m, theta, m.start, n, H, EstimatorSpec("npg"),
                               EstimatorParams(), vals.V)
    P_pi = np.einsum("sa,sat->st", pi, m.P)
    x, N = np.asarray(m.start, np.float64), np.zeros(m.n_states)
    for _ in range(H):
        N += x
        x = x @ P_pi
    N[m.terminal] = 0.0
    want = N[:, None] * (vals.A - vals.A.mean(axis=1, keepdims=True))
    est = np.asarray(samples.estimates, np.float64)
    z = (est.mean(axis=0) - want) / (est.std(axis=0, ddof=1) / np.sqrt(n) + 1e-12)
    assert np.abs(z[~m.terminal]).max() < z_threshold(m.n_states * m.n_actions)
    assert np.abs(est[:, m.terminal]).max() == 0.0


def test_gradcheck_refuses_npg_which_has_no_exact_gradient():
    from pgexplore.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="natural gradient"):
        gradcheck(crossroads(depth=2), EstimatorSpec("npg"), EstimatorParams(), episodes=10)


def test_every_estimator_name_is_one_registry_entry():
    """The options check the names without JAX (names.ESTIMATORS); each is one entry of the
    registry, and a spec's critic and baseline come from it."""
    assert tuple(REGISTRY) == ESTIMATORS
    kinds = {(n, b): EstimatorSpec(name=n, baseline=b).baseline_kind
             for n in ESTIMATORS for b in ("constant", "running", "critic")}
    assert {kinds[("reinforce-baseline", b)] for b in ("constant", "running", "critic")} == {
        "constant", "running", "critic"}
    assert {kinds[("reinforce", b)] for b in ("constant", "critic")} == {"none"}
    assert {kinds[("npg", b)] for b in ("constant", "critic")} == {"running"}
    assert not EstimatorSpec(name="reinforce-baseline", baseline="constant").uses_critic
    assert EstimatorSpec(name="td-lambda").uses_critic
    assert not EstimatorSpec(name="nstep").running_baseline
