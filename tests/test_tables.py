"""Sparse successor tables, the large random MDP, and sampling-only programs."""

import importlib
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, prepare
from pgexplore.engine.driver import advance, initial_states, run_keys
from pgexplore.engine.metrics import solve_dominant
from pgexplore.engine.program import prepare_tables
from pgexplore.envs import crossroads, random_mdp
from pgexplore.envs.random_mdp import random_successors
from pgexplore.errors import InvalidArgumentError, InvalidMDPError
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.policies import policy_cdf, softmax_policy
from pgexplore.sampling import (
    env_tables,
    exact_cdf,
    rollout,
    rollout_from_uniforms,
    sparse_env_tables,
    successor_lists,
)
from pgexplore.sampling.rollout import rollout_uniforms
from pgexplore.sampling.tables import dense_kernel, is_deterministic
from pgexplore.speed import reference


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_successor_lists_encode_the_dense_kernel(seed):
    m = random_mdp(n_states=9, n_actions=3, branching=1 + seed * 3, seed=seed)
    env = env_tables(m)
    assert env.succ.shape[-1] == 1 + seed * 3
    np.testing.assert_allclose(np.asarray(dense_kernel(env)), m.P, atol=1e-6)
    succ, prob = successor_lists(m.P)
    assert (np.diff(succ, axis=-1) > 0).all(), "successors in increasing state order"
    np.testing.assert_allclose(prob.sum(-1), 1.0)


@pytest.mark.parametrize("joint", [True, False])
def test_sparse_rollout_equals_the_reference_on_successor_lists(joint, monkeypatch):
    """Both loops of a stochastic MDP (rows of the policy CDF, then of the reward, successors
    and their CDF; or the rewards gathered after the loop) against the NumPy loop, on the
    successor lists and on the dense rows, with a terminal state that cuts trajectories
    short."""
    rollout_module = importlib.import_module("pgexplore.sampling.rollout")
    if not joint:
        monkeypatch.setattr(rollout_module, "_joint_rows", lambda env, pi_cdf, horizon: False)
    base = random_mdp(n_states=12, n_actions=4, branching=3, seed=5)
    m = FiniteMDP(base.P, base.r, start=base.start, gamma=0.9, terminal=[11])
    env = env_tables(m)
    succ, prob = successor_lists(np.asarray(dense_kernel(env), np.float64))
    cdf = exact_cdf(prob).astype(np.float32)
    pi = softmax_policy(jnp.asarray(np.random.default_rng(0).normal(size=(12, 4)), jnp.float32))
    pi_cdf = policy_cdf(pi)
    assert rollout_module._joint_rows(env, pi_cdf, 60) == joint
    # a fresh function: jit's cache would otherwise hand back the other loop's trace
    roll = jax.jit(lambda *args: rollout_from_uniforms(*args))
    cut = 0
    for i in range(50):
        ka, ks = jax.random.split(jax.random.key(i))
        ua, us = jax.random.uniform(ka, (60,)), jax.random.uniform(ks, (60,))
        traj = roll(env, pi_cdf, i % 11, ua, us)
        states, actions, rewards, length, terminated, last = reference.rollout(
            cdf, m.r, m.terminal, np.asarray(pi_cdf), i % 11, np.asarray(ua), np.asarray(us),
            succ=succ)
        # and the dense-row reference picks the same states from the same uniforms
        dense = reference.rollout(exact_cdf(m.P).astype(np.float32), m.r, m.terminal,
                                  np.asarray(pi_cdf), i % 11, np.asarray(ua), np.asarray(us))
        assert int(traj.length) == length and bool(traj.terminated) == terminated
        np.testing.assert_array_equal(np.asarray(traj.states)[:length], states)
        np.testing.assert_array_equal(np.asarray(traj.actions)[:length], actions)
        np.testing.assert_allclose(np.asarray(traj.rewards)[:length], rewards, rtol=1e-6)
        assert not np.asarray(traj.rewards)[length:].any()
        assert dense[0] == states and int(traj.last_state) == last == dense[-1]
        cut += terminated and length < 60
    assert cut > 0, "some trajectory ends at the terminal state"


def test_deterministic_mdp_draws_no_next_state_uniforms():
    m = crossroads(depth=6)
    env = env_tables(m)
    assert is_deterministic(env)
    u_a, u_s = rollout_uniforms(jax.random.key(3), env, 40)
    assert u_s is None
    cdf = policy_cdf(jnp.full((m.n_states, m.n_actions), 0.25))
    a = rollout(jax.random.key(3), env, cdf, 0, 40)
    b = rollout_from_uniforms(env, cdf, 0, u_a, jnp.full(40, 0.5))  # u_next is ignored
    np.testing.assert_array_equal(np.asarray(a.states), np.asarray(b.states))
    # the chain moves forward exactly when the action is a0 (a plain loop, independently)
    s, expect = 0, []
    for u in np.asarray(u_a):
        expect.append(s)
        if s == m.n_states - 1:
            continue
        act = reference.sample_index(np.cumsum(np.full(4, 0.25, np.float32)), float(u))
        s = s + 1 if act == 0 else 0
    np.testing.assert_array_equal(np.asarray(a.states), expect)


@pytest.mark.parametrize("joint", [True, False])
@pytest.mark.parametrize("n_actions", [4, 20])
def test_deterministic_rollout_equals_the_reference_with_and_without_joint_rows(
        n_actions, joint, monkeypatch):
    """A deterministic MDP reads rows in its loop (the policy CDF with the state's code, then
    the reward and successor of (s, a)) unless they are large against the horizon or do not
    fit the CDF's float type: either loop gives the NumPy loop's states, actions, rewards and
    lengths on the dense rows, from the same uniforms, with a terminal state that cuts
    trajectories short. Up to ROW_UNROLL actions and above."""
    rollout_module = importlib.import_module("pgexplore.sampling.rollout")

    base = random_mdp(n_states=15, n_actions=n_actions, branching=1, seed=n_actions)
    m = FiniteMDP(base.P, base.r, start=base.start, gamma=0.9, terminal=[14])
    env = env_tables(m)
    pi = softmax_policy(jnp.asarray(np.random.default_rng(1).normal(size=(15, n_actions)) * 2,
                                    jnp.float32))
    pi_cdf = policy_cdf(pi)
    joint_rows = rollout_module._joint_rows
    assert is_deterministic(env) and joint_rows(env, pi_cdf, 120)
    # not when the rows would hold more entries than JOINT_ROW_ENTRIES_PER_STEP per step
    per_step = rollout_module.JOINT_ROW_ENTRIES_PER_STEP
    entries = 15 * (n_actions + 1) + 15 * n_actions * 2
    assert joint_rows(env, pi_cdf, -(-entries // per_step))
    assert not joint_rows(env, pi_cdf, entries // per_step - 1)
    # nor when the successor CDFs have another float type than the policy's
    assert not joint_rows(env, pi_cdf.astype(jnp.float16), 10 ** 6)
    # nor when a code 2 S A does not fit the float type (float16: 11 significant bits)
    for S, fits in ((2 ** 10, True), (2 ** 10 + 1, False)):
        wide = env._replace(succ=jnp.zeros((S, 1, 1), jnp.int32),
                            succ_cdf=jnp.ones((S, 1, 1), jnp.float16))
        assert joint_rows(wide, jnp.ones((S, 1), jnp.float16), 10 ** 6) == fits
    if not joint:
        monkeypatch.setattr(rollout_module, "_joint_rows", lambda env, pi_cdf, horizon: False)
    # a fresh function: jit's cache would otherwise hand back the other loop's trace
    roll = jax.jit(lambda *args: rollout_from_uniforms(*args))
    cut = 0
    for i in range(30):
        ua = jax.random.uniform(jax.random.key(i), (120,))
        traj = roll(env, pi_cdf, i % 15, ua, None)
        states, actions, rewards, length, terminated, last = reference.rollout(
            exact_cdf(m.P).astype(np.float32), m.r, m.terminal, np.asarray(pi_cdf), i % 15,
            np.asarray(ua), np.zeros(120, np.float32))
        assert int(traj.length) == length and int(traj.last_state) == last
        assert bool(traj.terminated) == terminated
        cut += terminated and length < 120
        np.testing.assert_array_equal(np.asarray(traj.states)[:length], states)
        np.testing.assert_array_equal(np.asarray(traj.actions)[:length], actions)
        np.testing.assert_allclose(np.asarray(traj.rewards)[:length], rewards, rtol=1e-6)
        assert not np.asarray(traj.rewards)[length:].any()
    assert cut > 0, "some trajectory ends at the terminal state"


def test_sparse_tables_reject_bad_lists_naming_the_pair():
    succ = np.array([[[0, 1]], [[1, 5]]])
    prob = np.full((2, 1, 2), 0.5)
    with pytest.raises(InvalidMDPError, match=r"succ\[1, 0\]"):
        sparse_env_tables(succ, prob, np.zeros((2, 1)), np.zeros(2, bool), np.ones(2) / 2, 0.9)
    succ[1, 0, 1] = 0
    prob[0, 0] = [0.5, 0.6]
    with pytest.raises(InvalidMDPError, match=r"prob\[0, 0\]"):
        sparse_env_tables(succ, prob, np.zeros((2, 1)), np.zeros(2, bool), np.ones(2) / 2, 0.9)


def test_sparse_tables_reject_bad_shapes_naming_the_array():
    succ, prob = np.zeros((3, 2, 1), int), np.ones((3, 2, 1))
    ok = dict(r=np.zeros((3, 2)), terminal=np.zeros(3, bool), start=np.ones(3) / 3, gamma=0.9)
    sparse_env_tables(succ, prob, **ok)
    for key, bad in (("r", np.zeros((2, 3))), ("terminal", np.zeros(4, bool)),
                     ("start", np.ones(2) / 2)):
        with pytest.raises(InvalidMDPError, match=key):
            sparse_env_tables(succ, prob, **{**ok, key: bad})
    with pytest.raises(InvalidMDPError, match="start is not a distribution"):
        sparse_env_tables(succ, prob, **{**ok, "start": np.ones(3)})
    with pytest.raises(InvalidMDPError, match="integer"):
        sparse_env_tables(succ.astype(float), prob, **ok)


def test_terminal_states_become_absorbing_in_sparse_tables():
    succ = np.array([[[1]], [[0]]])
    env = sparse_env_tables(succ, np.ones((2, 1, 1)), np.zeros((2, 1)), np.array([False, True]),
                            np.array([1.0, 0.0]), 0.9)
    assert np.asarray(env.succ)[1, 0, 0] == 1


def test_random_successors_are_distinct_and_match_random_mdp():
    succ, prob, r = random_successors(300, 4, 6, seed=2)
    assert succ.shape == (300, 4, 6) and (np.diff(succ, axis=-1) > 0).all()
    np.testing.assert_allclose(prob.sum(-1), 1.0)
    m = random_mdp(n_states=300, n_actions=4, branching=6, seed=2)
    dense = np.zeros((300, 4, 300))
    np.put_along_axis(dense, succ, prob, axis=-1)
    np.testing.assert_allclose(m.P, dense, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(m.r, r)


def test_large_random_successors_fit_in_megabytes():
    succ, prob, r = random_successors(10_000, 10, 5, seed=0)
    assert succ.dtype == np.int32 and succ.nbytes + prob.nbytes + r.nbytes < 8 * 2**20


def test_solve_dominant_matches_numpy():
    rng = np.random.default_rng(0)
    for _ in range(5):
        P = rng.dirichlet(np.ones(15), size=15)
        A = np.eye(15) - 0.95 * P
        b = rng.random(15)
        x = solve_dominant(jnp.asarray(A, jnp.float32), jnp.asarray(b, jnp.float32))
        np.testing.assert_allclose(np.asarray(x), np.linalg.solve(A, b), rtol=2e-5, atol=1e-5)


def test_tables_program_samples_like_the_dense_program():
    m = random_mdp(n_states=15, n_actions=3, branching=4, seed=7)
    cfg = RunConfig(mdp="random", sampling="uniform", runs=4, episodes=120, lambda_=0.0,
                    checkpoint_every=60)
    dense = prepare(cfg, m)
    sparse = prepare_tables(cfg, env_tables(m, dense.gamma), dense.gamma)
    keys = run_keys(0, range(4))
    a, _ = advance(dense, initial_states(dense, 4), keys, 0, 120)
    b, rec = advance(sparse, initial_states(sparse, 4), keys, 0, 120)
    np.testing.assert_array_equal(np.asarray(a.own.theta), np.asarray(b.own.theta))
    assert np.isnan(rec["error"]).all()
    with pytest.raises(InvalidArgumentError, match="explore"):
        prepare_tables(cfg.replace(algorithm="explore"), env_tables(m))


def test_metrics_run_finishes_on_two_host_devices():
    """Regression: a LAPACK solve in the episode loop deadlocked two host devices."""
    code = ("from pgexplore.algorithms import RunConfig, run;"
            "run(RunConfig(mdp='crossroads:depth=5', sampling='uniform', runs=4, episodes=300,"
            " checkpoint_every=100))")
    env = {**os.environ, "PGEXPLORE_HOST_DEVICES": "2", "XLA_FLAGS": ""}
    proc = subprocess.run([sys.executable, "-c", code], env=env, timeout=240, capture_output=True)
    assert proc.returncode == 0, proc.stderr[-500:]
