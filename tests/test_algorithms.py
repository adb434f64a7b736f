"""Algorithms 1, 2, 5: schedules, budgets, learning behaviour and the runner's guarantees."""

import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, prepare, run, summarize
from pgexplore.engine.metrics import dense_values
from pgexplore.envs import crossroads
from pgexplore.errors import InvalidArgumentError
from pgexplore.exact import policy_value, softmax, truncated_value
from pgexplore.methods.pg.schedule import StepRule, decaying_steps, phase_lengths, theory_step_constant
from pgexplore.methods.pg.steps import safe_theta

FAST = dict(runs=4, episodes=300, checkpoint_every=100)


@pytest.mark.parametrize("estimator", ["reinforce", "reinforce-baseline", "actor-critic"])
def test_the_return_record_is_the_normalized_discounted_return(estimator):
    from pgexplore.estimators.estimators import EstimatorSpec
    from pgexplore.methods.pg.policy_gradient import discounted_return as _discounted_return
    from pgexplore.sampling.rollout import Trajectory

    rng = np.random.default_rng(3)
    H, g = 63, 0.95
    r = (rng.random(H) * (rng.random(H) < 0.4)).astype(np.float32)
    r[40:] = 0.0  # ended at t = 40
    traj = Trajectory(jnp.zeros(H, jnp.int32), jnp.zeros(H, jnp.int32), jnp.asarray(r),
                      jnp.arange(H) < 40, jnp.int32(0), jnp.int32(40), jnp.bool_(True),
                      jnp.bool_(False))
    want = (1 - g) * sum(g**t * float(r[t]) for t in range(H))
    got = float(_discounted_return(traj, jnp.float32(g), EstimatorSpec(name=estimator)))
    assert got == pytest.approx(want, rel=1e-6)


def test_theory_constants_and_schedule_shapes():
    g = 20 / 21
    c = theory_step_constant(g, 0.0, 22)
    assert 1e-4 < c < 2e-4  # "about 1e-4 on crossroads depth 20"
    k = np.arange(5)
    np.testing.assert_allclose(decaying_steps(2.0, k), 2.0 / (np.sqrt(k + 3) * np.log2(k + 3)))
    assert phase_lengths(20, 1) == [1, 2, 4, 8, 5]  # doubling, cut at the budget
    rule = StepRule("theory", g, 22, mismatch=3.0)
    H = rule.horizons(np.arange(1000))
    assert np.all(np.log(np.arange(1000) + 1) / np.log(1 / g) - 1e-9 <= H)
    assert rule.lam(1000 ** (-1 / 6)) == pytest.approx(1000 ** (-1 / 6) * (1 - g) / 6)


@pytest.mark.parametrize("algorithm", ["pg", "phased", "explore"])
def test_budget_is_exactly_the_calls_to_the_real_model(algorithm):
    cfg = RunConfig(mdp="crossroads:depth=3", algorithm=algorithm, explore_steps=2,
                    estimate_episodes=10, **FAST)
    program, states, curves = run(cfg)
    assert program.schedule.episodes == 300
    s = summarize(program, states)
    assert s["sampling_calls"] == [300] * 4
    np.testing.assert_array_equal(curves["calls"][:, -1], 300)
    # Steps: Visit's plus the trajectories'; at least the recorded trajectory lengths.
    assert all(st >= ln for st, ln in zip(s["decision_epochs"], curves["length"].sum(1), strict=True))
    if algorithm != "explore":
        np.testing.assert_array_equal(s["decision_epochs"], curves["length"].sum(1))


def test_safe_theta_respects_the_floor_and_stays_close():
    import jax.numpy as jnp

    theta = jnp.array([[5.0, 0.0, -5.0], [0.0, 0.0, 0.0]])
    out = np.asarray(safe_theta(theta, 1 / 6))
    pi = softmax(out)
    assert pi.min() >= 1 / 6 - 1e-6
    assert pi[0].argmax() == 0
    np.testing.assert_allclose(pi[1], 1 / 3, atol=1e-6)


@pytest.mark.parametrize("A", [2, 3, 4, 7, 8, 10, 12])
def test_safe_theta_leaves_states_above_the_floor_bit_for_bit(A):
    """eta = 0 keeps a state's logits exactly (theta = 0 included, which the driver's leaving
    out of the restart branch relies on); a state below the floor is mixed onto it."""
    import jax.numpy as jnp

    rng = np.random.default_rng(A)
    theta = rng.normal(size=(6, A)).astype(np.float32) * 0.1
    theta[0] = 0.0
    theta[5] = [8.0] + [-8.0] * (A - 1)          # far below a floor of 1 / (2A)
    eps = 1.0 / (2 * A)
    out = np.asarray(safe_theta(jnp.asarray(theta), jnp.float32(eps)))
    above = softmax(theta.astype(np.float64)).min(axis=1) >= eps
    assert above[:5].all() and not above[5]
    np.testing.assert_array_equal(out[:5], theta[:5])
    assert softmax(out[5].astype(np.float64)).min() == pytest.approx(eps, rel=1e-4)


# Horizons on both sides of max_horizon's top bit, and the smallest programs (max_horizon 1).
@pytest.mark.parametrize("H, max_horizon", [(7, 20), (16, 20), (20, 20), (0, 20), (31, 31),
                                            (1, 1), (0, 1)])
def test_engine_exact_values_match_the_float64_solver(H, max_horizon):
    import jax.numpy as jnp

    from pgexplore.sampling import env_tables

    m = crossroads(depth=4)
    rng = np.random.default_rng(0)
    env = env_tables(m)
    # One policy (S, A) and a batch of three (3, S, A), each against the float64 solver.
    for pis in (rng.dirichlet(np.ones(4), size=m.n_states), rng.dirichlet(np.ones(4), size=(3, m.n_states))):
        v, vt = dense_values(jnp.asarray(m.P, jnp.float32), env.r, env.gamma,
                             jnp.asarray(pis, jnp.float32), jnp.asarray(m.start, jnp.float32),
                             jnp.int32(H), max_horizon)
        assert v.shape == vt.shape == pis.shape[:-2]
        for pi, vi, vti in zip(pis.reshape(-1, m.n_states, 4), np.ravel(v), np.ravel(vt), strict=True):
            assert float(vi) == pytest.approx(policy_value(m, pi), abs=1e-6)
            assert float(vti) == pytest.approx(truncated_value(m, pi, H), abs=1e-6)


def test_recycling_phased_error_goes_to_zero_with_sublinear_regret():
    cfg = RunConfig(mdp="recycling-levels", algorithm="phased", sampling="uniform", runs=10,
                    episodes=8000, step_size=10.0, checkpoint_every=4000)
    _, _, curves = run(cfg)
    # The median run: a single run can end far from the optimum (seen with one random stream:
    # 1 of 10 runs averaged err 0.75 over its last 100 episodes while the other nine ended
    # below 0.14), which moves the mean but is not what "goes to zero" is about.
    # The error is on the default metric grid (every 16th episode here): its points among the
    # last 100 episodes.
    final = np.nanmean(curves["error"][:, -100:], axis=1)
    assert np.median(final) < 0.15 * curves["error"][:, 0].mean()
    # Fit: least squares of log regret(k) on log k at k = 500, 1000, 2000, 4000, 7999.
    ks = np.array([500, 1000, 2000, 4000, 7999])
    slope = np.polyfit(np.log(ks), np.log(curves["regret"].mean(axis=0)[ks]), 1)[0]
    assert slope < 1.0


def test_exploration_beats_phased_gradient_on_crossroads_10_from_s0():
    common = dict(mdp="crossroads:depth=10", sampling="start", runs=20, episodes=4000,
                  estimator="reinforce-baseline", step_size=10000.0, checkpoint_every=2000)
    _, st2, _ = prog2 = run(RunConfig(algorithm="phased", **common))
    common5 = {k: v for k, v in common.items() if k not in ("estimator", "step_size")}
    _, st5, _ = prog5 = run(RunConfig(algorithm="explore", **common5))
    e2 = np.array(summarize(prog2[0], st2)["final_error"])
    e5 = np.array(summarize(prog5[0], st5)["final_error"])
    assert e5.mean() < e2.mean()
    assert (e5 < 0.5 * e2.max()).sum() >= 2  # some exploring runs actually solved the task


def test_crossroads_20_without_coverage_sees_no_reward_but_exploration_goes_deep():
    from pgexplore.exact import state_visitation

    cfg = RunConfig(mdp="crossroads:depth=20", algorithm="phased", sampling="start", runs=10,
                    episodes=4000, checkpoint_every=2000)
    _, _, curves = run(cfg)
    # No episode ever earned a reward, so the value part of every estimate was exactly 0.
    assert np.all(curves["ret"] == 0.0)
    cfg = cfg.replace(algorithm="explore")
    program, states, _ = run(cfg)
    mu = np.array(summarize(program, states)["exploration"]["mu_exact"])[:, -1]   # (runs, S)
    uniform = state_visitation(program.mdp, np.full((22, 4), 0.25), rho=0)
    deep = slice(15, 21)
    ratio = mu[:, deep].sum(axis=1) / uniform[deep].sum()
    # Per run the ratio is heavy-tailed (from about 1 to 3e5), so the test counts runs: over
    # 60 runs (6 seeds) 48 exceeded 100; with p = 0.8 per run, fewer than 5 of 10 has
    # probability 0.006.
    assert (ratio > 100).sum() >= 5, ratio


def test_run_i_does_not_depend_on_the_number_of_runs():
    base = RunConfig(mdp="crossroads:depth=3", algorithm="explore", explore_steps=2,
                     estimate_episodes=10, runs=1, episodes=300, checkpoint_every=100)
    _, s1, c1 = run(base)
    import jax

    # 1 run: one device; 4: two per host device; 3: padded to 4 for each call, cut back after.
    for runs in (4, 3):
        _, s, c = run(base.replace(runs=runs, checkpoint_every=70))
        assert np.asarray(s.own.theta).shape[0] == runs and c["error"].shape[0] == runs
        # Every leaf of run 0's state (the ensemble included), not only theta.
        for path, leaf in jax.tree_util.tree_leaves_with_path(s1):
            other = jax.tree_util.tree_leaves_with_path(s)
            np.testing.assert_array_equal(np.asarray(leaf)[0], np.asarray(dict(other)[path])[0],
                                          err_msg=f"runs={runs} {jax.tree_util.keystr(path)}")
        for k in c1:  # ret is NaN on Visit-only estimate episodes
            np.testing.assert_array_equal(c1[k][0], c[k][0], err_msg=f"runs={runs} {k}")
        assert not np.array_equal(np.asarray(s.own.theta)[0], np.asarray(s.own.theta)[runs - 1])


@pytest.mark.parametrize("runs, devices, expected", [
    (1, 2, (1, 1)), (2, 1, (1, 2)), (2, 2, (2, 2)), (3, 2, (2, 4)), (25, 2, (2, 26)),
    (100, 2, (2, 100)), (10, 8, (5, 10)), (100, 8, (8, 104)), (3, 8, (3, 3)), (9, 4, (3, 9)),
])
def test_device_split_gives_each_device_at_most_its_share(runs, devices, expected):
    from pgexplore.engine.placement import device_split

    d, padded = device_split(runs, devices)
    assert (d, padded) == expected
    # Independently of the rule's arithmetic: every device used holds the same share, no more
    # than ceil(R / devices), and the padding is below one share.
    share = padded // d
    assert padded % d == 0 and 1 <= d <= devices and padded >= runs
    assert share == -(-runs // devices)
    assert padded - runs < share


# Each MDP failed one way before: the gridworld with YNNPACK's reductions (R <= 8 against 13),
# the random MDP with a lone run's metrics compiled as a batch of one (R = 1 and 2). At R = 100
# XLA compiles fewer of the loops as single kernels than at R <= 13 (runtime.configure's small-loop
# threshold is in bytes), which must not change a number either.
@pytest.mark.parametrize("mdp", ["gridworld", "random:n_states=40,n_actions=3"])
def test_exact_metrics_do_not_depend_on_the_number_of_runs(mdp):
    """Run i's curves are the same bits for R = 1, 2, 4, 13 and 100 (last bits changed)."""
    from pgexplore.runtime import jaxlib_is_tested

    if not jaxlib_is_tested():
        pytest.skip("the bit-for-bit claim is made for the jaxlib releases pgexplore.runtime knows")
    base = RunConfig(mdp=mdp, algorithm="pg", sampling="uniform", runs=1, episodes=60,
                     checkpoint_every=60)
    curves = {R: run(base.replace(runs=R))[2] for R in (1, 2, 4, 13, 100)}
    for R in (2, 4, 13, 100):
        for k in ("ret", "length", "value", "error", "regret"):
            np.testing.assert_array_equal(curves[1][k][0], curves[R][k][0], err_msg=f"R={R} {k}")
    for k in ("value", "error", "regret"):
        np.testing.assert_array_equal(curves[4][k], curves[13][k][:4], err_msg=k)


def test_config_errors_name_the_key(tmp_path):
    from pgexplore.engine.config import load_toml

    with pytest.raises(InvalidArgumentError, match="algorithm = 'ppo'"):
        RunConfig(algorithm="ppo")
    with pytest.raises(InvalidArgumentError, match="runs = 0"):
        RunConfig(runs=0)
    with pytest.raises(InvalidArgumentError, match="seed = -1"):
        RunConfig(seed=-1)
    with pytest.raises(InvalidArgumentError, match="gamma = nan"):
        RunConfig(gamma=float("nan"))
    with pytest.raises(InvalidArgumentError, match="constant_step = true needs a step_size"):
        RunConfig(constant_step=True)
    bad = tmp_path / "c.toml"
    bad.write_text('mdp = "gridworld"\nepisodez = 3\n')
    with pytest.raises(InvalidArgumentError, match="unknown key 'episodez'"):
        load_toml(bad)
    bad.write_text('runs = "ten"\n')
    with pytest.raises(InvalidArgumentError, match="'runs' must be int"):
        load_toml(bad)
    bad.write_text('runs = true\n')
    with pytest.raises(InvalidArgumentError, match="'runs' must be int"):
        load_toml(bad)
    bad.write_text('runs = [1\n')
    with pytest.raises(InvalidArgumentError, match="not valid TOML"):
        load_toml(bad)


def test_prepare_resolves_lambda_from_the_mismatch_coefficient():
    p = prepare(RunConfig(mdp="crossroads:depth=3", sampling="uniform", episodes=64))
    g = 3 / 4
    want = 64 ** (-1 / 6) * (1 - g) / (2 * p.mismatch)
    assert p.schedule.own["lambda_"][0] == pytest.approx(want, rel=1e-6)
    p0 = prepare(RunConfig(mdp="crossroads:depth=3", sampling="start", episodes=64))
    assert p0.mismatch == float("inf") and p0.schedule.own["lambda_"][0] == 0.0


# 1: one device; 4: two per host device (shard_map); 3: padded to 4 on the host per call.
@pytest.mark.parametrize("runs", [1, 3, 4])
def test_the_engine_compiles_once_per_program_shape(runs):
    from pgexplore.engine.driver import advance, initial_states
    from pgexplore.engine.placement import chunk_program, run_keys, run_mesh

    cfg = RunConfig(mdp="crossroads:depth=6", algorithm="phased", sampling="uniform", runs=runs,
                    episodes=300, checkpoint_every=100)
    program = prepare(cfg)
    compiled = chunk_program(program.static, run_mesh(runs))
    states = initial_states(program, runs)
    keys = run_keys(0, range(runs))
    states, _ = advance(program, states, keys, 0, 100)
    size = compiled._cache_size()
    assert size >= 1
    for start in (100, 200):  # later chunks, and new numbers (another mu, rho, step size)
        states, _ = advance(program, states, keys, start, 100)
    other = prepare(cfg.replace(sampling="start", rho="uniform", step_size=3.0, lambda_=0.1))
    assert other.static == program.static
    advance(other, initial_states(other, runs), keys, 0, 100)
    assert compiled._cache_size() == size


def test_algorithm_5_program_does_not_copy_the_ensemble_per_episode():
    """A structural check on the compiled program (not a timing): the (N + 1, E, S, A)
    ensemble is copied once on entry, never inside the episode loop. Copies inside the loop
    (once per branch it passed through, and two to order Visit's read before the in-place
    write) made an explore chunk 5x slower (benchmarks/README.md)."""
    import re

    from pgexplore.engine.driver import chunk_rows, initial_states
    from pgexplore.engine.placement import chunk_program, run_keys

    program = prepare(RunConfig(mdp="crossroads:depth=6", algorithm="explore", runs=3,
                                explore_steps=2, estimate_episodes=10, episodes=400,
                                checkpoint_every=100))
    states, keys = initial_states(program, 3), run_keys(0, range(3))
    rows, episodes = chunk_rows(program, 0, 100)
    text = chunk_program(program.static, None).lower(program.params, states, keys, rows,
                                                     episodes).compile().as_text()
    shape = "f32[3,{}]".format(",".join(str(n) for n in states.own.ensemble.shape[1:]))
    copies = re.findall(re.escape(shape) + r"\{[0-9,]*\} copy\(", text)
    assert text.count(shape) > 0 and len(copies) <= 1, copies


@pytest.mark.parametrize("algorithm", ["pg", "phased"])
def test_branches_left_out_of_the_program_change_no_number(algorithm):
    """The restart mixing, the lambda = 0 test and the cut to H^k are compiled in only where
    the schedule can take them; compiled in anyway, they give the same iterates."""
    import dataclasses

    from pgexplore.engine.driver import advance, initial_states
    from pgexplore.engine.placement import run_keys

    cfg = RunConfig(mdp="crossroads:depth=4", algorithm=algorithm, sampling="uniform", runs=3,
                    episodes=200, checkpoint_every=200)
    lean = prepare(cfg)
    assert lean.static.own.restarts == (algorithm == "phased")
    assert not lean.static.own.spec.skip_zero_lambda and not lean.static.own.truncates
    own = lean.static.own
    full_static = dataclasses.replace(lean.static, own=dataclasses.replace(
        own, restarts=True, truncates=True,
        spec=dataclasses.replace(own.spec, skip_zero_lambda=True)))
    full = dataclasses.replace(lean, static=full_static)
    keys = run_keys(0, range(3))
    a, _ = advance(lean, initial_states(lean, 3), keys, 0, 200)
    b, _ = advance(full, initial_states(full, 3), keys, 0, 200)
    np.testing.assert_allclose(np.asarray(a.own.theta), np.asarray(b.own.theta), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(a.own.counters.steps), np.asarray(b.own.counters.steps))


def test_only_algorithm_5_compiles_with_the_older_emitters(monkeypatch):
    """Algorithm 5's program gets XLA's older fusion emitters (compile time), on the tested
    jaxlib releases, unless XLA_FLAGS names the option; the others keep XLA's defaults. Every
    program carries ``runtime.program_options``."""
    from pgexplore.engine import placement as driver

    small = dict(mdp="crossroads:depth=3", runs=2, episodes=300, checkpoint_every=100)
    explore = prepare(RunConfig(algorithm="explore", explore_steps=2, estimate_episodes=10,
                                **small)).static
    emitter = "xla_cpu_use_fusion_emitters"
    for algorithm in ("pg", "phased"):
        options = driver.compiler_options(prepare(RunConfig(algorithm=algorithm, **small)).static)
        assert emitter not in (options or {})
        assert (options or {}) == driver.program_options()
    monkeypatch.setattr(driver, "jaxlib_is_tested", lambda: True)
    assert driver.compiler_options(explore)[emitter] is False
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=true")
    assert emitter not in (driver.compiler_options(explore) or {})
    monkeypatch.delenv("XLA_FLAGS")
    monkeypatch.setattr(driver, "jaxlib_is_tested", lambda: False)
    assert emitter not in (driver.compiler_options(explore) or {})


@pytest.mark.parametrize("mdp", ["crossroads:depth=5", pytest.param(
    "random:n_states=9,n_actions=3", marks=pytest.mark.slow)])  # CI: the crossroads
def test_algorithm_5_numbers_do_not_depend_on_the_fusion_emitters(mdp):
    """The emitters change compile time and speed, not a number: states and records of an
    Algorithm 5 chunk are the same bits with XLA's default emitters and its older ones."""
    from functools import partial

    import jax

    from pgexplore.engine.driver import chunk_rows, initial_states
    from pgexplore.engine.loop import run_chunk
    from pgexplore.engine.placement import run_keys

    program = prepare(RunConfig(mdp=mdp, algorithm="explore", runs=3, explore_steps=2,
                                estimate_episodes=20, episodes=600, checkpoint_every=600,
                                metrics_every=1))
    states, keys = initial_states(program, 3), run_keys(0, range(3))
    rows, episodes = chunk_rows(program, 0, 600)
    args = (program.params, states, keys, rows, episodes)
    outs = [jax.jit(partial(run_chunk, program.static), compiler_options=options)(*args)
            for options in (None, {"xla_cpu_use_fusion_emitters": False})]
    for a, b in zip(*(jax.tree.leaves(o) for o in outs), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert np.isfinite(np.asarray(outs[0][1].floats)[:, 1]).all()  # the metrics were computed
