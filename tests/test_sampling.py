"""Sampling engine: reference equality, determinism, batching, compilation, Visit, counters."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats
from tests.helpers import random_theta, terminating_mdp

from pgexplore.envs import crossroads, random_mdp
from pgexplore.exact import state_visitation
from pgexplore.policies import (
    deterministic_policy,
    policy_cdf,
    project_to_simplex,
    sample_from_cdf,
    softmax_policy,
    uniform_policy,
)
from pgexplore.sampling import (
    Counters,
    OnlineState,
    env_tables,
    exact_cdf,
    reset,
    reset_model,
    rollout,
    rollout_from_uniforms,
    sample_episode,
    sample_online_episode,
    visit,
    visit_model,
)
from pgexplore.sampling.models import visit_runs
from pgexplore.sampling.rollout import _count
from pgexplore.sampling.threefry import counter_uniform
from pgexplore.speed import reference


def test_rollout_and_reinforce_equal_the_numpy_reference():
    m = terminating_mdp()
    env = env_tables(m)
    # The reference samples from the dense rows; the engine from successor lists.
    P_cdf = exact_cdf(m.P).astype(np.float32)
    r, term = (np.asarray(x) for x in (env.r, env.terminal))
    H = 30
    theta = random_theta(0, m.n_states, m.n_actions)
    pi = softmax_policy(theta)
    cdf = policy_cdf(pi)
    from pgexplore.estimators import EstimatorParams, EstimatorSpec, estimate, init_critic

    spec, params = EstimatorSpec("reinforce"), EstimatorParams(beta=0.6, lambda_=0.05)
    roll = jax.jit(rollout_from_uniforms)
    est = jax.jit(lambda traj: estimate(traj, theta, init_critic(m.n_states), env.terminal,
                                        env.gamma, H, spec, params)[0])
    for i in range(100):
        k1, k2 = jax.random.split(jax.random.key(i))
        ua, us = jax.random.uniform(k1, (H,)), jax.random.uniform(k2, (H,))
        s0 = i % (m.n_states - 1)
        traj = roll(env, cdf, s0, ua, us)
        states, actions, rewards, length, terminated, last = reference.rollout(
            P_cdf, r, term, np.asarray(cdf), s0, np.asarray(ua), np.asarray(us))
        assert int(traj.length) == length and bool(traj.terminated) == terminated
        assert int(traj.last_state) == last
        np.testing.assert_array_equal(np.asarray(traj.states)[:length], states)
        np.testing.assert_array_equal(np.asarray(traj.actions)[:length], actions)
        g = est(traj)
        g_ref = reference.reinforce_gradient(states, actions, rewards, np.asarray(pi), 0.9, 0.6, H, 0.05)
        np.testing.assert_allclose(np.asarray(g), g_ref, atol=2e-6)


def test_same_key_same_trajectory_jitted_batched_or_not():
    m = terminating_mdp(1)
    env = env_tables(m)
    cdf = policy_cdf(softmax_policy(random_theta(1, m.n_states, m.n_actions)))
    model = reset_model(m.start)

    def one(k):
        return sample_episode(k, env, model, cdf, 25, Counters.zero())

    keys = jax.random.split(jax.random.key(7), 10)
    eager = [one(k) for k in keys[:3]]
    jitted = jax.jit(one)
    batched10 = jax.jit(jax.vmap(one))(keys)
    batched1 = jax.jit(jax.vmap(one))(keys[:1])
    for i in range(3):
        for a, b in zip(jax.tree.leaves(eager[i]), jax.tree.leaves(jitted(keys[i])), strict=True):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(jax.tree.leaves(eager[i]), jax.tree.leaves(batched10), strict=True):
            np.testing.assert_array_equal(a, b[i])
    for a, b in zip(jax.tree.leaves(batched1), jax.tree.leaves(batched10), strict=True):
        np.testing.assert_array_equal(a[0], b[0])
    assert not np.array_equal(batched10[0].actions[0], batched10[0].actions[1])


def test_no_recompilation_after_the_first_call():
    traces = []
    m = terminating_mdp(2)
    env = env_tables(m)

    @jax.jit
    def run(keys, theta, env):
        traces.append(1)  # Python side effect: runs once per trace (compilation)
        cdf = policy_cdf(softmax_policy(theta))
        return jax.vmap(lambda k: rollout(k, env, cdf, 0, 20).length)(keys)

    for i in range(5):
        theta = random_theta(i, m.n_states, m.n_actions)
        env_i = env._replace(gamma=jnp.float32(0.5 + 0.1 * i))  # new numbers, same shapes
        run(jax.random.split(jax.random.key(i), 8), theta, env_i)
    assert len(traces) == 1


def test_terminated_and_truncated_are_kept_apart():
    m = crossroads(depth=3)
    env = env_tables(m)
    forward = policy_cdf(deterministic_policy(jnp.zeros(m.n_states, jnp.int32), 4))
    long = rollout(jax.random.key(0), env, forward, 0, 10)
    short = rollout(jax.random.key(0), env, forward, 0, 3)
    assert bool(long.terminated) and not bool(long.truncated) and int(long.length) == 4
    assert float(long.rewards.sum()) == 1.0
    assert bool(short.truncated) and not bool(short.terminated) and int(short.length) == 3
    assert int(short.last_state) == 3


def test_inverse_cdf_never_picks_zero_mass():
    cdf = policy_cdf(jnp.array([[0.3, 0.7, 0.0, 0.0], [0.0, 1e-30, 0.0, 1.0 - 1e-30]]))
    for u in (0.0, 0.3, 0.999, 1 - 2**-24):
        assert int(sample_from_cdf(cdf[0], u)) in (0, 1)
        assert int(sample_from_cdf(cdf[1], u)) in (1, 3)


def test_simplex_projection_against_bisection():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 5)) * 2
    p = np.asarray(project_to_simplex(jnp.asarray(x)))
    for row, proj in zip(x, p, strict=True):
        lo, hi = row.min() - 1, row.max()
        for _ in range(200):  # find tau with sum max(x - tau, 0) = 1
            tau = (lo + hi) / 2
            lo, hi = (tau, hi) if np.maximum(row - tau, 0).sum() > 1 else (lo, tau)
        np.testing.assert_allclose(proj, np.maximum(row - tau, 0), atol=1e-5)
    assert np.allclose(p.sum(1), 1, atol=1e-5) and (p >= 0).all()


def test_softmax_policy_is_stable_for_huge_logits():
    pi = softmax_policy(jnp.array([[1e4, -1e4, 0.0], [-1e30, -1e30, 5.0]]))
    assert bool(jnp.all(jnp.isfinite(pi))) and np.allclose(pi.sum(1), 1)


# Chi-squared tests at level 1e-3 each, fixed keys: Visit and ensembles follow (1.5), (5.19).

def _chi2_pvalue(samples, probs):
    counts = np.bincount(np.asarray(samples), minlength=probs.size)
    keep = probs > 0
    assert counts[~keep].sum() == 0
    return stats.chisquare(counts[keep], counts.sum() * probs[keep] / probs[keep].sum()).pvalue


@pytest.mark.parametrize("seed", [0, 1])
def test_visit_returns_states_distributed_as_d_pi(seed):
    m = random_mdp(n_states=7, n_actions=3, seed=seed, gamma=0.8)
    env = env_tables(m)
    pi = softmax_policy(random_theta(seed, 7, 3))
    cdf = policy_cdf(pi)
    keys = jax.random.split(jax.random.key(seed), 40_000)
    s, steps = jax.jit(jax.vmap(lambda k: visit(k, env, cdf, 2)))(keys)
    d = state_visitation(m, np.asarray(pi), 0.8, 2)
    assert _chi2_pvalue(s, d) > 1e-3
    # Steps before stopping are Geometric: mean gamma / (1 - gamma) = 4.
    assert abs(float(steps.mean()) - 4.0) < 4 * float(steps.std()) / np.sqrt(steps.size)


def test_ensemble_visitation_is_the_mean_5_19_and_mixture_with_s0():
    m = crossroads(depth=4)
    env = env_tables(m)
    pols = jnp.stack([softmax_policy(random_theta(i, m.n_states, 4, 2.0)) for i in range(3)])
    base = reset_model(m.start)
    keys = jax.random.split(jax.random.key(3), 60_000)
    d_mean = np.mean([state_visitation(m, np.asarray(p), rho=0) for p in pols], axis=0)
    s, _ = jax.jit(jax.vmap(lambda k: reset(k, env, visit_model(base, pols, 1.0))))(keys)
    assert _chi2_pvalue(s, d_mean) > 1e-3
    mix = 0.5 * d_mean + 0.5 * np.eye(m.n_states)[0]  # ensemble(s0, pi~), Algorithm 4 line 6
    s, _ = jax.jit(jax.vmap(lambda k: reset(k, env, visit_model(base, pols, 0.5))))(keys)
    assert _chi2_pvalue(s, mix) > 1e-3


@pytest.mark.parametrize("mdp, max_steps", [
    ("terminating", 10_000), ("terminating", 3), ("crossroads", 10_000), ("random", 10_000)])
def test_visit_runs_is_a_vmap_of_visit_bit_for_bit(mdp, max_steps):
    """The hand-batched loop against JAX's batching of the one-run loop: states and steps,
    with terminal states, the step cap binding, a deterministic and a stochastic MDP."""
    m = {"terminating": terminating_mdp(2), "crossroads": crossroads(depth=4),
         "random": random_mdp(n_states=7, n_actions=3, seed=4, gamma=0.95)}[mdp]
    env = env_tables(m)
    R = 37
    keys = jax.random.split(jax.random.key(9), R)
    cdfs = jnp.stack([policy_cdf(softmax_policy(random_theta(i, m.n_states, m.n_actions, 2.0)))
                      for i in range(R)])
    s0 = jnp.arange(R, dtype=jnp.int32) % m.n_states
    want = jax.jit(jax.vmap(lambda k, c, s: visit(k, env, c, s, max_steps)))(keys, cdfs, s0)
    got = jax.jit(lambda k, c, s: visit_runs(k, env, c, s, max_steps))(keys, cdfs, s0)
    for w, g, name in zip(want, got, ("state", "steps"), strict=True):
        np.testing.assert_array_equal(np.asarray(g), np.asarray(w), err_msg=name)
    steps = np.asarray(got[1])
    assert steps.max() <= max_steps and len(np.unique(steps)) > 3  # runs stop at different steps


def test_visit_steps_match_an_eager_python_loop():
    """The while_loop against a plain Python loop drawing the same random numbers."""
    m = terminating_mdp(3)
    env = env_tables(m)
    cdf = policy_cdf(uniform_policy(m.n_states, m.n_actions))
    visit_jit = jax.jit(lambda k: visit(k, env, cdf, 0))
    for i in range(20):
        key = jax.random.key(100 + i)
        s_jit, steps_jit = visit_jit(key)
        s, steps = 0, 0
        while not bool(env.terminal[s]):
            # Step i's (stop, action, next-state) uniforms: counter i of the key.
            u_stop, u_a, u_s = (float(u) for u in counter_uniform(key, steps, 3))
            if u_stop < 1 - 0.9:
                break
            a = reference.sample_index(np.asarray(cdf[s]), u_a)
            row = exact_cdf(m.P[s, a]).astype(np.float32)
            s = reference.sample_index(row, u_s)
            steps += 1
        assert (int(s_jit), int(steps_jit)) == (s, steps)


def test_counters_charge_visit_and_rollout_steps_to_the_real_model():
    m = terminating_mdp(4)
    env = env_tables(m)
    cdf = policy_cdf(uniform_policy(m.n_states, m.n_actions))
    model = visit_model(reset_model(m.start), uniform_policy(m.n_states, m.n_actions), 1.0)

    def episodes(key, n):
        def body(c, k):
            k_reset, _ = jax.random.split(k)
            _, vsteps = reset(k_reset, env, model)
            traj, c = sample_episode(k, env, model, cdf, 15, c)
            return c, (vsteps, traj.valid.sum())
        return jax.lax.scan(body, Counters.zero(), jax.random.split(key, n))

    counters, (vsteps, lengths) = jax.jit(episodes, static_argnums=1)(jax.random.key(0), 50)
    assert int(counters.resets) == 50
    assert int(counters.steps) == int(vsteps.sum() + lengths.sum())
    assert int(vsteps.sum()) > 0


def test_online_model_resets_only_at_termination():
    m = crossroads(depth=2)  # s0 -> s1 -> s2 -> goal (terminal)
    env = env_tables(m)
    forward = policy_cdf(deterministic_policy(jnp.zeros(m.n_states, jnp.int32), 4))
    online, counters = OnlineState.fresh(), Counters.zero()
    starts = []
    for i in range(4):  # horizon 2: s0,s1 | s2 -> goal (terminated) | s0,s1 | s2 -> goal
        traj, online, counters = sample_online_episode(
            jax.random.key(i), env, env.start_cdf, forward, 2, online, counters)
        starts.append(int(traj.states[0]))
    assert starts == [0, 2, 0, 2]
    assert int(counters.resets) == 2 and int(counters.steps) == 6


@pytest.mark.parametrize("n_actions", [1, 2, 4, 16, 17, 40])
def test_row_operations_match_numpy_on_both_sides_of_the_unroll_limit(n_actions):
    """policies.row_* unroll rows of up to ROW_UNROLL actions; both paths against NumPy."""
    from pgexplore.policies import ROW_UNROLL, pick, row_cumsum, row_max, row_sum

    assert ROW_UNROLL == 16
    rng = np.random.default_rng(n_actions)
    x = rng.normal(size=(3, 5, n_actions)).astype(np.float32) * 10
    x64 = x.astype(np.float64)
    np.testing.assert_array_equal(np.asarray(row_max(jnp.asarray(x))), x.max(-1, keepdims=True))
    np.testing.assert_allclose(np.asarray(row_sum(jnp.asarray(x))), x64.sum(-1, keepdims=True),
                               rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(np.asarray(row_cumsum(jnp.asarray(x))), np.cumsum(x64, -1),
                               rtol=1e-5, atol=1e-4)
    idx = rng.integers(0, n_actions, size=(3, 5))
    np.testing.assert_array_equal(np.asarray(pick(jnp.asarray(x), jnp.asarray(idx))),
                                  np.take_along_axis(x, idx[..., None], -1)[..., 0])
    theta = x.copy()
    theta[0, 0, -1] = 1e30                      # one huge logit: that row is one-hot
    z = np.exp(theta.astype(np.float64) - theta.max(-1, keepdims=True))
    pi = z / z.sum(-1, keepdims=True)
    np.testing.assert_allclose(np.asarray(softmax_policy(jnp.asarray(theta))), pi, rtol=1e-5, atol=1e-7)
    cdf = np.cumsum(pi, -1).astype(np.float32)
    u = rng.random((3, 5)).astype(np.float32)
    expected = [[reference.sample_index(cdf[i, j], float(u[i, j])) for j in range(5)] for i in range(3)]
    np.testing.assert_array_equal(np.asarray(sample_from_cdf(jnp.asarray(cdf), jnp.asarray(u))), expected)


@pytest.mark.parametrize("H", [1, 7, 200, 1001])
def test_trajectory_length_count_is_exact_under_vmap(H):
    rng = np.random.default_rng(H)
    masks = rng.random((13, H)) < rng.uniform(size=(13, 1))
    masks[0], masks[1] = True, False
    got = jax.jit(jax.vmap(_count))(jnp.asarray(masks))
    assert got.dtype == jnp.int32
    np.testing.assert_array_equal(np.asarray(got), masks.sum(axis=1))
