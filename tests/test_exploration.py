"""Algorithm 5's exploration: greedy optimality, the exact records, the inner solvers' floors,
the departures from the thesis' pseudo-code, and one end-to-end run per target row."""

import json

import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, prepare, run, summarize
from pgexplore.engine.driver import advance, initial_states, run_keys
from pgexplore.engine.summary import greedy_optimal
from pgexplore.errors import InvalidArgumentError
from pgexplore.exact import optimal_actions, solve
from pgexplore.exact.gradients import softmax
from pgexplore.mdp.io import load_mdp
from pgexplore.methods.explore.schedule import explore_shape
from pgexplore.methods.pg.schedule import KIND_INNER

SMALL = dict(mdp="crossroads:depth=4", algorithm="explore", runs=3, episodes=1200,
             explore_steps=3, estimate_episodes=20, checkpoint_every=400, metrics=False)


def test_greedy_optimality_needs_a_unique_optimal_argmax():
    m = load_mdp("crossroads:depth=3")
    acts = optimal_actions(solve(m).Q)
    relevant = ~m.terminal
    theta = np.zeros((m.n_states, m.n_actions))
    # argmax of all-zero logits is a0, crossroads' good action everywhere: still not optimal.
    assert not greedy_optimal(theta, acts, relevant)
    theta[:, 0] = 1.0
    assert greedy_optimal(theta, acts, relevant)
    theta[2, 1] = 1.0  # a tie at s2 between the good action and a trap
    assert not greedy_optimal(theta, acts, relevant)


def test_solved_is_final_error_within_a_tenth_of_v_star():
    program, states, _ = run(RunConfig(mdp="crossroads:depth=3", runs=2, episodes=50,
                                       checkpoint_every=50))
    s = summarize(program, states)
    v = float(program.rho @ program.optimum.V)
    assert s["solved"] == [e <= 0.1 * v for e in s["final_error"]]


def _brute_inner_ratio(mdp, gamma, members, K, mu):
    """The inner ratio by plain loops: V* of the reward 1{K} by value iteration, each iterate's
    V by iterating its Bellman equation, no linear solve."""
    S, A = mdp.n_states, mdp.n_actions
    r = np.repeat(K[:, None].astype(float), A, axis=1)
    r[mdp.terminal] = 0.0

    def fixed_point(backup):  # iterate to a change below 1e-14 (a contraction by gamma)
        V = np.zeros(S)
        while True:
            new = backup(V)
            if np.max(np.abs(new - V)) < 1e-14:
                return new
            V = new

    V = fixed_point(lambda V: ((1 - gamma) * r + gamma * mdp.P @ V).max(axis=1))
    values = []
    for pi in members:
        pi = pi / pi.sum(axis=1, keepdims=True)
        W = fixed_point(lambda W, pi=pi: (pi * ((1 - gamma) * r + gamma * mdp.P @ W)).sum(axis=1))
        values.append(mu @ W)
    return float(np.mean(values) / (mu @ V))


def test_inner_ratio_matches_a_brute_force_evaluation():
    cfg = RunConfig(**SMALL)
    program, states, _ = run(cfg)
    ex = summarize(program, states)["exploration"]
    ens = np.asarray(states.own.ensemble, np.float64)
    checked = 0
    for r in range(cfg.runs):
        for n in range(cfg.options.explore_steps):
            got = ex["inner_ratio"][r][n]
            if got is None or not np.isfinite(got):
                continue
            K = np.asarray(states.own.k_hist)[r, n]
            mu = np.asarray(ex["mu_exact"])[r, n]
            want = _brute_inner_ratio(program.mdp, program.gamma, ens[r, n + 1], K, mu)
            assert got == pytest.approx(want, rel=1e-6)
            checked += 1
    assert checked >= 2


def test_warm_start_is_the_last_iterate_projected_onto_the_floor():
    """theta^{n,0} of step 1 is the last iterate of step 0 mixed toward uniform until
    pi >= explore_epsilon_pp (Alg 5 line 8), not 0; the thesis' preset starts from 0."""
    for eps in (0.05, 0.2):
        program = prepare(RunConfig(**SMALL).replace(explore_epsilon_pp=eps))
        sch = program.schedule.own
        first = np.flatnonzero((sch["kind"] == KIND_INNER) & (sch["phase"] == 1))[0]
        assert not sch["apply"][first]  # a minibatch of 4: theta is still theta^{1,0} after it
        states = initial_states(program, 3)
        keys = run_keys(0, range(3))
        states, _ = advance(program, states, keys, 0, first)
        before = np.asarray(states.own.theta)
        states, _ = advance(program, states, keys, first, 1)
        pi = softmax(np.asarray(states.own.theta, np.float64))
        assert pi.min() >= eps - 1e-6
        assert not np.allclose(np.asarray(states.own.theta), 0.0)
        np.testing.assert_allclose(softmax(before).argmax(-1), pi.argmax(-1))
    theory = prepare(RunConfig(**SMALL).replace(preset="theory"))
    states = initial_states(theory, 3)
    first = np.flatnonzero((theory.schedule.own["kind"] == KIND_INNER)
                           & (theory.schedule.own["phase"] == 1))[0]
    states, _ = advance(theory, states, run_keys(0, range(3)), 0, first + 1)
    assert np.isfinite(np.asarray(states.own.theta)).all()


def test_rms_state_scale_is_the_per_row_recursion_and_leaves_the_final_stage_global():
    """``rms-state`` against the recursion written out in Python floats: per state s, v_s =
    0.99 v_s + 0.01 ||g_s||^2 and n_s + 1 on applied updates with g_s != 0, the step C /
    sqrt(v_s / (1 - 0.99^n_s)); in the final stage the global rule's numbers, rows kept."""
    import jax.numpy as jnp

    from pgexplore.methods.pg.steps import rms_scale, rms_state_scale

    rng = np.random.default_rng(3)
    S, A, C = 3, 2, 0.3
    grads = rng.normal(size=(5, S, A)).astype(np.float32)
    grads[1, 0] = 0.0  # state 0 unvisited in update 1
    grads[3, 2] = 0.0
    applies = [True, True, False, True, True]
    rms = jnp.zeros((S + 1, 2), jnp.float32)
    v, n = [0.0] * S, [0] * S
    for g, apply in zip(grads, applies, strict=True):
        alpha, rms = rms_state_scale(rms, jnp.asarray(g), jnp.float32(C), jnp.asarray(apply),
                                     jnp.asarray(True), jnp.asarray(False))
        for s in range(S):
            norm2 = float(sum(float(x) ** 2 for x in g[s]))
            v_new, n_new = 0.99 * v[s] + 0.01 * norm2, n[s] + 1
            v_hat = v_new / (1 - 0.99 ** n_new)
            expected = C / np.sqrt(v_hat) if v_hat > 0 else C
            assert float(alpha[s, 0]) == pytest.approx(expected, rel=1e-5)
            if apply and norm2 > 0:
                v[s], n[s] = v_new, n_new
        np.testing.assert_allclose(np.asarray(rms[:S]), np.array([v, n], np.float32).T,
                                   rtol=1e-5)
        assert float(rms[S, 1]) == 0.0  # the global rule's state did not move
    g = jnp.asarray(grads[0])
    alpha, after = rms_state_scale(rms, g, jnp.float32(C), jnp.asarray(True), jnp.asarray(True),
                                   jnp.asarray(True))
    g_alpha, g_rms = rms_scale(rms[S], g, jnp.float32(C), jnp.asarray(True), jnp.asarray(True))
    np.testing.assert_array_equal(np.asarray(alpha), np.full((S, 1), float(g_alpha), np.float32))
    np.testing.assert_array_equal(np.asarray(after[S]), np.asarray(g_rms))
    np.testing.assert_array_equal(np.asarray(after[:S]), np.asarray(rms[:S]))


def test_rms_state_is_for_the_inner_problems_only():
    cfg = RunConfig(**SMALL).replace(explore_step_rule="rms-state")
    program, states, _ = run(cfg)
    assert program.static.own.update.state_rms
    assert np.asarray(states.own.opt.rms).shape == (3, program.static.n_states + 1, 2)
    assert np.isfinite(np.asarray(states.own.theta)).all()
    assert not prepare(RunConfig(**SMALL)).static.own.update.state_rms
    with pytest.raises(InvalidArgumentError, match="step_rule"):
        RunConfig(**SMALL).replace(step_rule="rms-state")


def test_final_barrier_is_annealed_to_zero_in_the_final_stage_only():
    """final_lambda regularizes the final stage with the log barrier (4.1), lambda_k =
    final_lambda (1 - k/K) over its K episodes (default 1e-3 for the practical explore; 0
    turns it off); the inner problems keep the lambda rule (0 from s0: the mismatch
    coefficient is infinite), as does every stage without it (the theory preset, MaxEnt and
    PC-PG by default). A given lambda applies to every stage, constant, unless final_lambda is
    given too."""
    def lambdas(**changes):
        program = prepare(RunConfig(**SMALL).replace(**changes))
        sched = program.schedule.own
        final = np.flatnonzero(sched["final_start"])[0]
        inner = np.asarray(sched["kind"][:final]) == KIND_INNER
        return np.asarray(sched["lambda_"][:final])[inner], np.asarray(sched["lambda_"][final:])

    for changes in ({"final_lambda": 0.0}, {"preset": "theory"}, {"algorithm": "pcpg"},
                    {"algorithm": "maxent"}):
        assert not np.concatenate(lambdas(**changes)).any()
    inner, final = lambdas()
    K = final.size
    np.testing.assert_allclose(final, [1e-3 * (K - k) / K for k in range(K)], rtol=1e-6)
    assert final[-1] > 0 and not inner.any()
    annealed = final
    np.testing.assert_array_equal(lambdas(final_lambda=1e-3)[1], annealed)
    inner, final = lambdas(lambda_=0.01)
    np.testing.assert_allclose(final, 0.01, rtol=1e-6)
    np.testing.assert_allclose(inner, 0.01, rtol=1e-6)
    inner, final = lambdas(lambda_=0.01, final_lambda=0.004)
    np.testing.assert_allclose(inner, 0.01, rtol=1e-6)
    np.testing.assert_allclose(final[0], 0.004, rtol=1e-6)
    assert (np.diff(final) < 0).all()
    for changes in ({"preset": "theory"}, {"algorithm": "pcpg"}):
        np.testing.assert_allclose(lambdas(final_lambda=1e-3, **changes)[1], annealed, rtol=1e-6)
    with pytest.raises(InvalidArgumentError, match="final_lambda"):
        RunConfig(mdp="crossroads:depth=4", algorithm="pg", final_lambda=1e-3)
    with pytest.raises(InvalidArgumentError, match="final_lambda"):
        RunConfig(**SMALL).replace(final_lambda=-1.0)


def test_inner_step_lengthens_as_the_inner_problems_shorten():
    """The default inner rms step is 0.3 at >= 237.5 updates per inner problem (crossroads 20's
    20,000 calls: (1000 - 50) / 4) and 0.3 sqrt(237.5 / U) below: at 4,000 calls (150
    episodes, 37.5 updates) 0.3 sqrt(6.33) = 0.755; a given explore_step_size wins."""
    from pgexplore.methods.explore.schedule import inner_rms_step

    assert inner_rms_step(237.5) == pytest.approx(0.3)
    assert inner_rms_step(2000.0) == pytest.approx(0.3)
    assert inner_rms_step(237.5 / 4) == pytest.approx(0.6)

    def inner_alphas(**changes):
        config = dict(mdp="crossroads:depth=10", algorithm="explore", episodes=4000, metrics=False)
        sched = prepare(RunConfig(**{**config, **changes})).schedule.own
        alpha = np.asarray(sched["alpha"])[(np.asarray(sched["kind"]) == KIND_INNER)
                                        & np.asarray(sched["apply"])]
        return np.unique(alpha)

    np.testing.assert_allclose(inner_alphas(), [0.3 * (950 / 4 / 37.5) ** 0.5], rtol=1e-6)
    np.testing.assert_allclose(inner_alphas(episodes=20000), [0.3], rtol=1e-6)
    np.testing.assert_allclose(inner_alphas(explore_step_size=0.5), [0.5], rtol=1e-6)


def test_kept_iterates_never_keep_only_the_first():
    shape = explore_shape(4000, 10, 0.5, 50, 1)
    assert shape.kept_iterates("spaced").tolist() == [shape.inner_episodes - 1]
    assert shape.kept_iterates("last").tolist() == [shape.inner_episodes - 1]
    shape = explore_shape(4000, 10, 0.5, 50, 4)
    assert shape.kept_iterates("last").tolist() == list(range(146, 150))
    spaced = shape.kept_iterates("spaced")
    assert spaced[0] == 0 and spaced[-1] == 149 and spaced.size == 4


def test_k_is_the_counts_threshold_and_shrinks():
    """With cumulative counts d-hat^{pi~^n} = counts / (D |pi~^n|) and beta_n = beta / |pi~^n|
    (the thesis' beta/n with |pi~^0| = 1), so K^n = {counts <= beta D}: K^{n+1} is inside K^n,
    as the analysis after (5.29) assumes."""
    cfg = RunConfig(**SMALL).replace(explore_stop=False, episodes=2000, explore_steps=5)
    program, states, _ = run(cfg)
    K = np.asarray(states.own.k_hist)
    dhat = np.asarray(states.own.dhat_hist)
    beta, D = float(program.params.own.explore_beta), cfg.options.estimate_episodes
    for n in range(cfg.options.explore_steps):
        counts = dhat[:, n] * D * (n + 1)
        want = (counts <= beta * D + 1e-6) & ~program.mdp.terminal
        np.testing.assert_array_equal(K[:, n], want)
        if n:
            assert not (K[:, n] & ~K[:, n - 1]).any()


def test_an_empty_k_ends_exploration_and_adds_no_member():
    """On crossroads depth 2 the uniform policy's Visits see every state, K^n soon empties: the
    practical preset then spends the rest on the final stage (the calls stay the budget); the
    thesis' preset keeps adding members (uniform ones when r^n = 0)."""
    base = dict(mdp="crossroads:depth=2", algorithm="explore", runs=2, episodes=1000,
                explore_steps=4, estimate_episodes=20, checkpoint_every=500, metrics=False)
    program, states, curves = run(RunConfig(**base))
    ex = summarize(program, states)["exploration"]
    assert max(ex["members"]) < 5 and all(np.asarray(states.own.final))
    assert (np.asarray(states.own.counters.resets) == 1000).all()
    stop = min(ex["members"]) - 1  # the first step that found K empty
    assert ex["K_size"][0][stop] == 0
    # after the stop the returns are the task's, episodes are gradient episodes
    assert np.isfinite(curves["ret"][:, -10:]).all()
    theory_program, theory_states, _ = run(RunConfig(**base, preset="theory"))
    assert summarize(theory_program, theory_states)["exploration"]["members"] == [5, 5]


def test_visit_ending_in_a_terminal_state_spends_its_call_on_an_empty_episode():
    """Why Visit may return a terminal state: the walk stepped into it in the real MDP, which
    then ends; returning the state before would not be where the environment is, and a fresh
    Visit would be another call. The episode is charged (one call, the Visit's steps) and its
    trajectory is empty."""
    import jax
    import jax.numpy as jnp

    from pgexplore.policies import policy_cdf
    from pgexplore.sampling.models import visit_runs
    from pgexplore.sampling.tables import env_tables

    m = load_mdp("crossroads:depth=2")
    env = env_tables(m, 0.99)
    good = np.zeros((m.n_states, m.n_actions))
    good[:, 0] = 1.0  # always forward: the walk reaches the terminal state often
    keys = jax.random.split(jax.random.key(0), 2000)
    cdf = jnp.broadcast_to(policy_cdf(jnp.asarray(good, jnp.float32)), (2000, m.n_states, m.n_actions))
    s, steps = visit_runs(keys, env, cdf, jnp.zeros(2000, jnp.int32))
    s, steps = np.asarray(s), np.asarray(steps)
    ended = s == m.n_states - 1
    assert ended.mean() > 0.9  # gamma^3: the walk rarely stops before the end
    assert (steps[ended] == 3).all()  # and it took (and is charged) every step to get there


def test_the_final_stage_resets_from_the_last_ensemble():
    """Alg 5 line 17 writes pi~^{N-1}; the proof of Theorem 5.9 uses pi~^N, which holds the
    last step's member too: the final stage Visits every stored member."""
    cfg = RunConfig(**SMALL).replace(preset="theory")
    _, states, _ = run(cfg)
    assert np.asarray(states.own.members).tolist() == [cfg.options.explore_steps + 1] * cfg.runs


# One run per target row of the exploration issue, reduced to 4 runs (depth 50: slow only) and on
# layouts and seeds that were not used to choose the defaults; ``-m slow`` runs the rows as
# stated (10 runs).
# The rows of docs/exploration.md ("Measured"), with the defaults.
TARGETS = [
    ("crossroads:depth=10,layout_seed=3", 4000, 0.9, {}),
    ("crossroads:depth=20,layout_seed=3", 20000, 0.9, {}),
    ("crossroads:depth=50,layout_seed=3", 100_000, 0.9, {}),
    ("combination-lock:horizon=8,layout_seed=3", 20000, 0.8, {}),
    ("deepsea:size=10,layout_seed=3", 6000, 0.8, {}),
]


def _solved(spec, episodes, runs, seed, options):
    program, states, _ = run(RunConfig(mdp=spec, algorithm="explore", sampling="start", runs=runs,
                                       episodes=episodes, seed=seed, metrics=False,
                                       checkpoint_every=min(episodes, 20000), **options))
    s = summarize(program, states)
    assert s["sampling_calls"] == [episodes] * runs
    return sum(s["solved"])


@pytest.mark.parametrize(("spec", "episodes", "share", "options"),
                         [t for t in TARGETS if "depth=50" not in t[0]])
def test_target_row_reduced(spec, episodes, share, options):
    """CI's reduced rows (depth 50 only in the slow ``test_target_row``)."""
    runs = 4
    assert _solved(spec, episodes, runs, 3, options) >= int(share * runs)


@pytest.mark.slow
@pytest.mark.parametrize(("spec", "episodes", "share", "options"), TARGETS)
def test_target_row(spec, episodes, share, options):
    assert _solved(spec, episodes, 10, 4, options) >= round(share * 10)


@pytest.mark.slow
def test_rms_state_solves_the_inner_problems_of_crossroads_10():
    """docs/exploration.md, "A step per state": the inner ratio's mean over 80 runs at depth 10
    is 0.90 with ``rms-state`` against 0.75 with ``rms``; here 20 runs of one layout (layout 11,
    seed 111, as in ``benchmarks/inner_step_sweep.py``), where they give 0.90 and 0.75, and the
    bounds 0.85 and 0.80 lie between. Both at the step 0.3 they were measured with (the
    default at 4,000 calls is now longer, "A step for the inner budget")."""
    def inner_ratio(rule):
        cfg = RunConfig(mdp="crossroads:depth=10,layout_seed=11", algorithm="explore",
                        sampling="start", runs=20, episodes=4000, seed=111, metrics=False,
                        explore_step_rule=rule, explore_step_size=0.3)
        program, states, _ = run(cfg)
        s = summarize(program, states)
        assert sum(s["solved"]) == 20
        return float(np.nanmean(np.asarray(s["exploration"]["inner_ratio"], float)))

    assert inner_ratio("rms-state") >= 0.85 > 0.80 >= inner_ratio("rms")


@pytest.mark.slow
def test_final_barrier_solves_more_deepsea_runs():
    """docs/exploration.md, "The final stage's log barrier": without it DeepSea 10's move cost
    drives the shallow rows to "left" before the rare reward is seen. Layouts 11-14, 20 runs
    each (seed 100 + layout, as in ``benchmarks/inner_step_sweep.py``), where the default (1e-3
    on the unrewarded states, with the running baseline's window) and ``final_lambda`` 0 solve
    75 and 64 of 80 (74 and 64 before the window); the bounds 70 and 69 lie between."""
    def solved(**changes):
        total = 0
        for layout in (11, 12, 13, 14):
            cfg = RunConfig(mdp=f"deepsea:size=10,layout_seed={layout}", algorithm="explore",
                            sampling="start", runs=20, episodes=6000, seed=100 + layout,
                            metrics=False, **changes)
            program, states, _ = run(cfg)
            total += sum(summarize(program, states)["solved"])
        return total

    assert solved() >= 70 > 69 >= solved(final_lambda=0.0)


def test_barrier_states_default_to_unrewarded_under_the_practical_explorers():
    """The estimator's barrier applies on the unrewarded states (``barrier_mask``) under the
    practical explore, MaxEnt and PC-PG, on every state (4.1) otherwise; a given value wins."""
    def states(**changes):
        return prepare(RunConfig(**SMALL).replace(**changes)).static.own.spec.barrier_states

    assert states() == states(algorithm="maxent") == states(algorithm="pcpg") == "unrewarded"
    assert states(preset="theory") == states(barrier_states="all") == "all"
    assert prepare(RunConfig(mdp="crossroads:depth=4", episodes=20)).static.own.spec.barrier_states == "all"
    with pytest.raises(InvalidArgumentError, match="barrier_states = 'deep'"):
        RunConfig(**SMALL).replace(barrier_states="deep")


def test_baseline_window_defaults_to_5_under_the_practical_explore_and_pcpg():
    """The running baseline weighs at most 5 earlier visits under the practical explore (both
    stages) and PC-PG, every visit (0) elsewhere; a given value wins, a negative one is refused."""
    def window(**changes):
        return float(prepare(RunConfig(**SMALL).replace(**changes)).params.own.estimator.baseline_window)

    assert window() == window(algorithm="pcpg") == 5.0
    assert window(preset="theory") == window(algorithm="maxent") == 0.0
    assert window(algorithm="pcpg", preset="theory") == 0.0
    assert window(algorithm="pg", estimator="reinforce-baseline") == 0.0
    assert window(baseline_window=0) == 0.0 and window(algorithm="pg", baseline_window=7) == 7.0
    with pytest.raises(InvalidArgumentError, match="baseline_window = -1"):
        RunConfig(**SMALL).replace(baseline_window=-1)


def test_reuse_learns_during_exploration_and_starts_the_final_stage():
    """With reuse the task policy learns from the inner trajectories: its error falls before
    the final stage begins (the curve is no longer flat during exploration), and the final
    stage starts from it floored at epsilon_pp; without reuse the curve follows the inner
    policies, which chase the exploration reward, not the task's."""
    base = dict(mdp="crossroads:depth=8", algorithm="explore", runs=4, episodes=3000, seed=5,
                checkpoint_every=3000, metrics_every=25, explore_stop=False)
    errors = {}
    for reuse in (False, True):
        program, states, curves = run(RunConfig(**base, explore_reuse=reuse))
        final = int(np.flatnonzero(program.schedule.own["final_start"])[0])
        before = curves["error"][:, :final]
        errors[reuse] = np.nanmin(before, axis=1) / float(program.rho @ program.optimum.V)
        if reuse:
            assert np.asarray(states.own.theta_task).shape == (4, 10, 4)
        else:
            assert np.asarray(states.own.theta_task).shape == (4, 1, 1)
    assert np.median(errors[True]) < 0.5 < np.median(errors[False])


def test_a_bounded_pool_never_exceeds_its_size_and_replaces_the_least_useful():
    """A pool of 3 members: the ensemble has 3 slots, the cover never holds more, steps go
    on replacing members after it fills, and the member replaced is the one with the least
    share of the Visits, sum_s n_j(s) / n(s)."""
    import jax.numpy as jnp

    from pgexplore.methods.explore.cover import victim as _victim

    cfg = RunConfig(mdp="crossroads:depth=8", algorithm="explore", runs=3, episodes=3000,
                    explore_steps=6, estimate_episodes=20, metrics=False, explore_stop=False,
                    ensemble_pool=3, checkpoint_every=500)
    program, states, _ = run(cfg)
    assert np.asarray(states.own.ensemble).shape[1] == 3
    assert np.asarray(states.own.members).tolist() == [3, 3, 3]
    ex = summarize(program, states)["exploration"]
    assert all(np.isfinite(ex["cover_deep_mass"])) and len(ex["cover_min"]) == 3
    counts = jnp.asarray([[5.0, 0.0, 1.0], [1.0, 1.0, 0.0], [4.0, 3.0, 9.0]])
    # shares: member 0: 5/10 + 0 + 1/10 = 0.6; member 1: 0.1 + 0.25 + 0 = 0.35; member 2: 1.8
    assert int(_victim(counts, counts.sum(axis=0), jnp.int32(3))) == 1
    assert int(_victim(counts, counts.sum(axis=0), jnp.int32(1))) == 0  # only slot 0 is filled
    with pytest.raises(InvalidArgumentError, match="ensemble_pool needs explore_counts"):
        RunConfig(algorithm="explore", ensemble_pool=3, explore_counts="step")


def test_records_by_sparse_solves_equal_the_dense_ones():
    """Beyond the dense solver's limit the records solve sparse LUs on the successor lists; on
    DeepSea 9 (82 states) both ways give the same records to rounding."""
    from pgexplore.exact import solver as solver_module
    from pgexplore.methods.explore import exact_records as records

    cfg = RunConfig(mdp="deepsea:size=9,layout_seed=2", algorithm="explore", runs=2, episodes=900,
                    explore_steps=3, estimate_episodes=20, metrics=False, seed=1)
    program, states, _ = run(cfg)
    assert not solver_module.solver(program.mdp).dense
    sparse = program.method.summary(program, states.own)["exploration"]
    saved = records.solver
    try:
        records.solver = solver_module.Dense  # the dense solves, at 82 states
        dense = program.method.summary(program, states.own)["exploration"]
    finally:
        records.solver = saved
    for key in dense:
        np.testing.assert_allclose(np.asarray(sparse[key], float), np.asarray(dense[key], float),
                                   atol=1e-12, err_msg=key)


def test_maxent_inner_reward_is_the_rescaled_entropy_gradient():
    """During MaxEnt's step n the inner reward is log((1 + s)/(d-hat + s)) / log((1 + s)/s),
    s = 1/|S|, on the run's own d-hat (an affine map of -log(d-hat + s) - 1 onto [0, 1]), 0 on
    terminal states; the same run learns crossroads depth 10 from s0."""
    from pgexplore.engine.driver import advance, initial_states, prepare, run_keys
    from pgexplore.methods.pg.schedule import KIND_INNER

    cfg = RunConfig(mdp="crossroads:depth=10,layout_seed=2", algorithm="maxent", runs=2,
                    episodes=4000, seed=3, metrics=False)
    program = prepare(cfg)
    sched = program.schedule.own
    stop = int(np.flatnonzero((sched["kind"] == KIND_INNER) & (sched["phase"] == 1))[5]) + 1
    states, _ = advance(program, initial_states(program, 2), run_keys(3, range(2)), 0, stop)
    S = program.mdp.n_states
    dhat = np.asarray(states.own.dhat_hist, np.float64)[:, 1]
    want = np.log((1 + 1 / S) / (dhat + 1 / S)) / np.log((1 + 1 / S) / (1 / S))
    want[:, np.asarray(program.mdp.terminal)] = 0.0
    np.testing.assert_allclose(np.asarray(states.own.reward)[:, :, 0], want, rtol=1e-5, atol=1e-6)
    assert np.all(np.asarray(states.own.reward)[:, :, 1] == np.asarray(states.own.reward)[:, :, 0])
    program, states, _ = run(cfg.replace(runs=4))
    assert sum(summarize(program, states)["solved"]) >= 3


def _pcpg_chain(path):
    """s0 --a0--> s1 --any--> s2 (terminal), a1 stays at s0; r(s1, .) = 1, gamma = 0.9. Under
    the uniform policy P(s_t = s0) = P(s_t = s1) = 2^-t (t >= 1 for s1), so by hand
    d(s0) = (1 - g)/(1 - g/2) = 2/11, d(s1) = (1 - g)(g/2)/(1 - g/2) = 9/110."""
    spec = {"n_states": 3, "n_actions": 2, "gamma": 0.9,
            "transitions": [[0, 0, 1, 1.0], [0, 1, 0, 1.0], [1, 0, 2, 1.0], [1, 1, 2, 1.0]],
            "rewards": [[1, 0, 1.0], [1, 1, 1.0]], "start": [1, 0, 0], "terminal": [2]}
    path.write_text(json.dumps(spec))
    return str(path), np.array([2 / 11, 9 / 110])


def test_pcpg_first_epoch_against_a_hand_computed_cover(tmp_path):
    """PC-PG's first epoch: D Visits of pi^0 (uniform) estimate rho_cov^0 = d^{pi^0}; the bonus
    set K^0 = {s: d-hat(s) <= beta}; the inner reward r + r_max/(1 - gamma) 1{K^0} = r + 10
    1{K^0}; the inner resets are rho_cov itself (mu^0 = d^{pi^0}). With beta = 0.12 between
    d(s1) = 0.082 and d(s0) = 0.182, K^0 = {s1}; D = 2000 puts d-hat within 4.5 standard
    deviations (0.0061, 0.0086) of the hand values, a miss at a rate below 1e-5 (fixed seed)."""
    from pgexplore.methods.pg.schedule import KIND_ESTIMATE

    path, d = _pcpg_chain(tmp_path / "chain.json")
    cfg = RunConfig(mdp=path, algorithm="pcpg", runs=2, episodes=12_000, explore_steps=2,
                    estimate_episodes=2000, explore_threshold=0.12, metrics=False, seed=5)
    program = prepare(cfg)
    sched = program.schedule.own
    assert (sched["kind"][:2000] == KIND_ESTIMATE).all()
    stop = int(np.flatnonzero((sched["kind"] == KIND_INNER) & (sched["phase"] == 0))[3]) + 1
    states, _ = advance(program, initial_states(program, 2), run_keys(5, range(2)), 0, stop)
    dhat = np.asarray(states.own.dhat_hist, np.float64)[:, 0]
    sd = np.sqrt(d * (1 - d) / 2000)
    assert np.all(np.abs(dhat[:, :2] - d) < 4.5 * sd), dhat
    np.testing.assert_array_equal(np.asarray(states.own.k_hist)[:, 0], [[False, True, False]] * 2)
    r = np.asarray(program.mdp.r)
    want = r + 10.0 * np.array([0.0, 1.0, 0.0])[:, None]
    np.testing.assert_allclose(np.asarray(states.own.reward), np.broadcast_to(want, (2, 3, 2)),
                               rtol=1e-6)
    program, states, _ = run(cfg)
    rec = program.method.summary(program, states.own)["exploration"]
    np.testing.assert_allclose(rec["mu_exact"], rec["d_exact"])  # q = 1: mu^n = rho_cov^n
    assert summarize(program, states)["solved"] == [True, True]


def test_pcpg_learns_crossroads_from_s0_and_keeps_its_policy():
    """PC-PG on crossroads depth 10 from s0 (4 runs, 4000 calls) solves at least 3 of 4; the
    final stage starts from its own last policy (floored), not from uniform, and its episodes
    record the MDP's reward (so a first reward is seen before the final stage)."""
    from pgexplore.engine.driver import advance

    cfg = RunConfig(mdp="crossroads:depth=10,layout_seed=2", algorithm="pcpg", runs=4,
                    episodes=4000, seed=3, metrics=False)
    assert not cfg.resolved().options.explore_reuse
    program, states, curves = run(cfg)
    assert sum(summarize(program, states)["solved"]) >= 3
    first_final = int(np.flatnonzero(program.schedule.own["final_start"])[0])
    assert (np.nan_to_num(curves["ret"][:, :first_final]) > 0).any(axis=1).all()
    keys = run_keys(3, range(4))
    before, _ = advance(program, initial_states(program, 4), keys, 0, first_final)
    after, _ = advance(program, before, keys, first_final, 1)
    assert not np.allclose(np.asarray(after.own.theta), 0.0)


def test_pcpg_rejects_a_visit_prob_it_does_not_use():
    with pytest.raises(InvalidArgumentError, match=r"visit_prob = 0\.3 does not apply to pcpg"):
        RunConfig(algorithm="pcpg", visit_prob=0.3)
