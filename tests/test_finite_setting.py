"""The finite-horizon episodic setting (``RunConfig.setting = "finite"``): episodes of exactly
H steps, a policy per step, values the H-step sum, measured against ``exact.horizon``."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, prepare, run, summarize
from pgexplore.cli import main
from pgexplore.engine.driver import chunks, initial_states
from pgexplore.engine.metrics import stage_values
from pgexplore.engine.placement import run_keys
from pgexplore.envs import random_mdp
from pgexplore.errors import InvalidArgumentError
from pgexplore.exact.horizon import optimal_stages, policy_stages
from pgexplore.exact.solver import solver
from pgexplore.mdp.io import load_mdp
from pgexplore.mdp.sparse import sparse_from_dense

OSBAND = "riverswim:variant=osband"


@pytest.mark.parametrize("lists", [False, True])
def test_the_metric_is_backward_induction_of_each_plan(lists):
    """``engine.metrics.stage_values`` (float32, JAX) against ``exact.horizon.policy_stages``
    (float64, itself checked against a plain loop) for random non-stationary policies, on a
    dense MDP and on its successor lists, undiscounted and discounted."""
    mdp = random_mdp(n_states=7, n_actions=3, seed=4, gamma=0.9)
    mdp = sparse_from_dense(mdp) if lists else mdp
    succ, prob = solver(mdp).successors()
    rng = np.random.default_rng(0)
    H, R = 6, 3
    pis = rng.dirichlet(np.ones(3), size=(R, H, 7))
    for gamma in (1.0, 0.8):
        got = stage_values(jnp.asarray(succ), jnp.asarray(prob, jnp.float32),
                           jnp.asarray(mdp.r, jnp.float32), jnp.float32(gamma),
                           jnp.asarray(pis, jnp.float32), jnp.asarray(mdp.start, jnp.float32))
        want = [mdp.start @ policy_stages(mdp, pi, H, gamma)[0][0] for pi in pis]
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5)


def test_random_acts_uniformly_and_its_error_is_the_uniform_plans():
    """``random`` in the finite setting: every episode's error is the uniform policy's exact
    H-step error, and the H-step returns average to its value: 20 runs x 300 episodes, the
    mean within 4 standard errors (a two-sided 99.99% bound under the CLT), seed 3."""
    H = 12
    cfg = RunConfig(mdp=OSBAND, algorithm="random", setting="finite", horizon=H, runs=20,
                    episodes=300, seed=3)
    program, states, curves = run(cfg)
    mdp = load_mdp(OSBAND)
    V, _ = optimal_stages(mdp, H)
    Vu, _ = policy_stages(mdp, np.full((mdp.n_states, 2), 0.5), H)
    err = mdp.start @ (V[0] - Vu[0])
    np.testing.assert_allclose(curves["error"], err, rtol=1e-5)
    assert (curves["length"] == H).all() and (curves["calls"][:, -1] == 300).all()
    ret = curves["ret"].ravel()
    assert abs(ret.mean() - mdp.start @ Vu[0]) <= 4 * ret.std(ddof=1) / np.sqrt(ret.size)
    summary = summarize(program, states)
    np.testing.assert_allclose(summary["final_error"], err, rtol=1e-5)


def test_psrl_with_a_prior_on_the_true_model_acts_optimally_in_episode_1():
    """Counts 10^9 P(s'|s, a) in every pair before the first episode (a posterior concentrated
    on the true model): the H-step plan PSRL executes in episode 1 has error 0 (float32)."""
    _first_episode_on_the_true_counts(RunConfig(mdp=OSBAND, algorithm="psrl", setting="finite",
                                                horizon=20, runs=3, episodes=1, seed=0))


def _first_episode_on_the_true_counts(cfg):
    """Episode 1 of ``cfg`` from counts 10^9 P(s'|s, a) in every pair: its plan's value is
    V*_0(s0) (float32)."""
    program = prepare(cfg)
    states = initial_states(program, cfg.runs)
    prob = np.diff(np.asarray(program.params.env.succ_cdf, np.float64), axis=-1, prepend=0.0)
    counts = np.broadcast_to(np.float32(prob * 1e9), (cfg.runs, *prob.shape))
    own = states.own._replace(visits=jnp.asarray(counts.sum(-1)),
                              extra=states.own.extra._replace(trans=jnp.asarray(counts)))
    states = states._replace(own=own)
    (*_, rec), = list(chunks(program, states, run_keys(0, range(cfg.runs)), 0, 1))
    np.testing.assert_allclose(rec["value"][:, 0], float(program.params.v_star), rtol=1e-5)


def test_psrl_learns_osbands_riverswim_and_run_i_does_not_depend_on_r():
    cfg = RunConfig(mdp=OSBAND, algorithm="psrl", setting="finite", horizon=20, runs=3,
                    episodes=200, seed=1)
    program, states, curves = run(cfg)
    assert all(summarize(program, states)["solved"])
    _, _, one = run(cfg.replace(runs=1))
    for key in ("error", "ret", "regret", "calls"):
        np.testing.assert_array_equal(one[key][0], curves[key][0], err_msg=key)


@pytest.mark.parametrize("kw,message", [
    (dict(algorithm="pg", horizon=10), "has no finite-horizon form"),
    (dict(algorithm="psrl", horizon=10, acts="stationary"), "acts on the H-step plan"),
    (dict(algorithm="rlsvi", horizon=10, sweeps=5), "rlsvi sweeps = 5"),
    (dict(algorithm="optimistic-npg", horizon=10, sweeps=5), "optimistic-npg sweeps = 5"),
    (dict(algorithm="optimistic-npg", horizon=10, critic="posterior"), "critic = 'posterior'"),
    (dict(algorithm="qlearning", horizon=10), "runs random, ucb-q, ucbvi, optimistic-npg"),
    # a scale of the other setting is refused naming the one that applies, not ignored
    (dict(algorithm="rlsvi", horizon=10, noise_scale=1.0), "takes stage_noise_scale"),
    *((dict(algorithm=a, horizon=10, bonus_scale=0.1), "takes stage_bonus_scale")
      for a in ("ucb-q", "ucbvi", "optimistic-npg")),
])
def test_a_method_without_a_finite_form_is_refused_naming_it(kw, message):
    with pytest.raises(InvalidArgumentError, match=message):
        prepare(RunConfig(mdp=OSBAND, setting="finite", **kw))


@pytest.mark.parametrize("args,message", [
    (["--setting", "finite"], "needs horizon = H"),
    (["--algorithm", "ucbvi", "--stage-bonus-scale", "0.1"], "applies to setting = finite"),
    (["--gamma", "1"], "gamma = 1.0 is outside [0, 1)"),
])
def test_the_command_line_refuses_a_setting_it_cannot_run(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["run", OSBAND, "--algorithm", "psrl", "--episodes", "5", *args,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not out.exists()


def test_the_command_line_runs_the_finite_setting_and_says_so(tmp_path, capsys):
    import json

    out = tmp_path / "out"
    assert main(["run", OSBAND, "--algorithm", "psrl", "--setting", "finite", "--horizon", "20",
                 "--episodes", "50", "--runs", "2", "--out", str(out), "--json"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["setting"] == "finite" and summary["horizon"] == 20
    V, _ = optimal_stages(load_mdp(OSBAND), 20)
    assert summary["v_star"] == pytest.approx(float(load_mdp(OSBAND).start @ V[0]), rel=1e-12)


def _np_stage_plan(trans, visits, succ, r, terminal, c, r_max, L, H, bonus, gamma=1.0,
                   pis=None, c_v=0.0, stage_visits=None):
    """UCBVI's finite-setting plan in float64 NumPy, loop by loop (``ucbvi.stage_plan``); with
    ``pis`` (H, S, A) the optimistic evaluation of those rules, with c_v the target's variance
    width c_v sqrt(2 L gamma^2 Var_{P-hat} V / n) (known rewards); with ``stage_visits``
    (H, S) UCBVI-BF's third term, from the visits of each successor at the next step h + 1 =
    H - j (none after the last step)."""
    S, A, K = trans.shape
    cap = H * r_max
    V = np.zeros(S)
    stages = np.zeros((H, S, A))
    for j in range(H):
        Q = np.full((S, A), cap)
        for s in range(S):
            for a in range(A):
                n = visits[s, a]
                if n == 0:
                    continue
                p = trans[s, a] / n
                nxt = np.array([V[succ[s, a, k]] for k in range(K)])
                mean = float(p @ nxt)
                if bonus == "hoeffding":
                    b = c * cap * L * np.sqrt(1.0 / n)
                else:
                    var = max(float(p @ (nxt * nxt)) - mean * mean, 0.0)
                    b = np.sqrt(8 * L * var / n) + 14 * cap * L / (3 * n)
                    if stage_visits is not None and j > 0:  # step h = H - 1 - j, next H - j
                        S_, A_ = visits.shape
                        err = 0.0
                        for k in range(K):
                            m = stage_visits[H - j, succ[s, a, k]]
                            bound = 1e4 * H**3 * S_**2 * A_ * L**2 * r_max**2 / m if m else np.inf
                            err += p[k] * min(bound, cap * cap)
                        b += np.sqrt(8 * err / n)
                    b *= c
                spread = float(p @ (nxt - mean) ** 2)
                b += c_v * np.sqrt(2 * L * gamma**2 * spread / n)
                Q[s, a] = min(r[s, a] + b + gamma * mean, cap)
        stages[j] = Q
        V = np.where(terminal, 0.0, Q.max(axis=1) if pis is None else (pis[j] * Q).sum(1))
    return stages


@pytest.mark.parametrize("bonus,rules,third", [
    ("hoeffding", False, False), ("bernstein", False, False), ("bernstein", False, True),
    ("hoeffding", True, False), ("bernstein", True, False)])
def test_ucbvis_stage_plan_is_the_papers_recursion(bonus, rules, third):
    """``ucbvi.stage_plan`` (JAX, float32) against a plain loop in float64 on random counts of
    a random MDP's successor lists, some pairs unvisited; with ``rules`` the optimistic
    evaluation of random non-stationary rules with the variance width (optimistic-npg's); with
    ``third`` UCBVI-BF's third term from random per-step state counts, some 0 (its cap) and
    some large enough that the cap does not bind."""
    from pgexplore.methods.value.ucbvi import stage_plan
    from pgexplore.sampling.tables import env_tables

    mdp = random_mdp(n_states=6, n_actions=2, branching=3, seed=1, gamma=0.9)
    env = env_tables(mdp)
    rng = np.random.default_rng(5)
    real = np.diff(np.asarray(env.succ_cdf, np.float64), axis=-1, prepend=0.0) > 0
    trans = np.where(real, rng.integers(0, 6, size=real.shape), 0).astype(np.float32)
    trans[0, 1] = 0.0  # an unvisited pair
    visits = trans.sum(-1)
    env1 = env._replace(gamma=jnp.float32(1.0))
    pis = rng.dirichlet(np.ones(2), size=(7, 6)).astype(np.float32) if rules else None
    c_v = 0.3 if rules else 0.0
    stage_visits = None
    if third:
        stage_visits = rng.choice([0.0, 3.0, 1e9, 1e12], size=(7, 6)).astype(np.float32)
    got = stage_plan(jnp.asarray(trans), jnp.asarray(visits), env1, jnp.float32(0.05),
                     jnp.float32(1.0), jnp.float32(3.0), 7, bonus,
                     pis=None if pis is None else jnp.asarray(pis),
                     variance=(jnp.float32(c_v), 0.0) if rules else None,
                     stage_visits=None if stage_visits is None else jnp.asarray(stage_visits))
    want = _np_stage_plan(trans, visits, np.asarray(env.succ), mdp.r, mdp.terminal, 0.05, 1.0,
                          3.0, 7, bonus, pis=pis, c_v=c_v, stage_visits=stage_visits)
    np.testing.assert_allclose(np.asarray(got), want, rtol=2e-6, atol=1e-6)


def test_ucbvi_counts_each_states_visits_at_each_step():
    """The per-step state counts N'_h(s) UCBVI-BF's third term reads: over the steps they sum
    to each state's visits, every episode puts one count at step 0 on its start, and H counts
    in all (no terminal state on RiverSwim)."""
    cfg = RunConfig(mdp=OSBAND, algorithm="ucbvi", setting="finite", horizon=12, runs=2,
                    episodes=40, seed=1, bonus="bernstein", metrics=False)
    _, states, _ = run(cfg)
    counts = np.asarray(states.own.extra.stage_visits)
    np.testing.assert_array_equal(counts.sum(1), np.asarray(states.own.visits).sum(-1))
    assert (counts.sum(2) == 40).all()
    start = np.flatnonzero(load_mdp(OSBAND).start)
    assert counts[:, 0, start].sum() == 80


def test_ucbvi_with_the_true_counts_and_no_bonus_acts_optimally_in_episode_1():
    """Counts 10^9 P and c = 0: UCBVI's plan is the true model's backward induction, so the
    first episode's plan has error 0."""
    _first_episode_on_the_true_counts(RunConfig(
        mdp=OSBAND, algorithm="ucbvi", setting="finite", horizon=20, runs=2, episodes=1, seed=0,
        stage_bonus_scale=0.0))


def test_ucbvi_at_the_papers_constant_explores_and_its_default_learns():
    """The finite setting's UCBVI on Osband et al.'s RiverSwim, H = 20, 300 episodes, 3 runs:
    at Azar et al.'s c = 7 (preset theory) the bonus keeps every pair optimistic and no run
    is solved; the measured default solves every run (docs/baselines.md)."""
    base = dict(mdp=OSBAND, algorithm="ucbvi", setting="finite", horizon=20, runs=3,
                episodes=300, seed=0)
    for preset, solved in (("theory", 0), ("practical", 3)):
        program, states, _ = run(RunConfig(**base, preset=preset))
        assert sum(summarize(program, states)["solved"]) == solved, preset


def _np_rlsvi_stages(eps, trans, visits, succ, r, terminal, sigma, lam, mu0, gamma=1.0):
    """RLSVI's finite-setting plan in float64 NumPy, pair by pair (``rlsvi.stage_plan``)."""
    H, (S, A, K) = eps.shape[0], trans.shape
    V = np.zeros(S)
    stages = np.zeros((H, S, A))
    for j in range(H):
        for s in range(S):
            for a in range(A):
                n = visits[s, a]
                p = trans[s, a] / max(n, 1.0)
                target = r[s, a] + gamma * sum(p[k] * V[succ[s, a, k]] for k in range(K))
                stages[j, s, a] = ((n * target + lam * mu0) / (n + lam)
                                   + sigma * eps[j, s, a] / np.sqrt(n + lam))
        V = np.where(terminal, 0.0, stages[j].max(axis=1))
    return stages


@pytest.mark.parametrize("gamma", [1.0, 0.9])
def test_rlsvis_stage_plan_is_the_papers_regression(gamma):
    """``rlsvi.stage_plan`` (JAX, float32) against a plain float64 loop of the Bayesian
    regression's draw, stage by stage, on random counts of a random MDP's successor lists with
    an unvisited pair, a prior mean and fresh noise per stage."""
    from pgexplore.methods.value.rlsvi import RlsviParams, stage_plan
    from pgexplore.sampling.tables import env_tables

    mdp = random_mdp(n_states=6, n_actions=2, branching=3, seed=2, gamma=0.9)
    env = env_tables(mdp)._replace(gamma=jnp.float32(gamma))
    rng = np.random.default_rng(6)
    real = np.diff(np.asarray(env.succ_cdf, np.float64), axis=-1, prepend=0.0) > 0
    trans = np.where(real, rng.integers(0, 6, size=real.shape), 0).astype(np.float32)
    trans[2, 0] = 0.0
    visits = trans.sum(-1)
    eps = rng.standard_normal((7, 6, 2)).astype(np.float32)
    p = RlsviParams(jnp.float32(0.3), jnp.float32(2.0), jnp.float32(0.5))
    got = stage_plan(jnp.asarray(eps), jnp.asarray(trans), jnp.asarray(visits), env,
                     env.r, p)
    want = _np_rlsvi_stages(eps, trans, visits, np.asarray(env.succ), mdp.r, mdp.terminal,
                            0.3, 2.0, 0.5, gamma)
    np.testing.assert_allclose(np.asarray(got), want, rtol=2e-6, atol=2e-6)


def test_rlsvi_with_the_true_counts_and_no_noise_acts_optimally_in_episode_1():
    """Counts 10^9 P and sigma = 0: the regression's mean is the true model's backward
    induction (weight n/(n + lambda) = 1 - 1e-9), so the first episode's plan has error 0."""
    _first_episode_on_the_true_counts(RunConfig(
        mdp=OSBAND, algorithm="rlsvi", setting="finite", horizon=20, runs=2, episodes=1, seed=0,
        stage_noise_scale=0.0))


def _np_finite_replay(cfg):
    """A plain float64 loop of one run of ``cfg`` (rlsvi, ucb-q or optimistic-npg, finite
    setting): the engine's keys and uniforms, the method's formulas by hand, each step's rule
    (greedy, ties split evenly; optimistic-npg's softmax) rolled out by ``reference.rollout``.
    Returns the successor-slot counts (S, A, K) and, for ucb-q, Q_h and N_h (H, S, A); for
    optimistic-npg the stage logits theta (H, S, A) in the second place."""
    from pgexplore.engine.resets import episode_noises
    from pgexplore.methods.value.family import PLAN_STREAM
    from pgexplore.speed.reference import rollout as np_rollout

    program = prepare(cfg)
    static, params = program.static, program.params
    env, S, A, H = params.env, static.n_states, static.n_actions, static.max_horizon
    succ, cdf = np.asarray(env.succ), np.asarray(env.succ_cdf, np.float64)
    r, term = np.asarray(env.r, np.float64), np.asarray(env.terminal)
    own, cap = params.own.extra, float(params.own.start)
    trans = np.zeros(succ.shape)
    q, n_h = np.full((H, S, A), cap), np.zeros((H, S, A))
    key = run_keys(cfg.seed, range(1))[0]
    for n in range(cfg.episodes):
        ek = jax.random.fold_in(key, n)
        noise = episode_noises(static, ek[None], env)
        if cfg.algorithm == "rlsvi":
            eps = np.asarray(jax.random.normal(jax.random.fold_in(ek, PLAN_STREAM), (H, S, A),
                                               jnp.float32), np.float64)
            rule = _np_rlsvi_stages(eps, trans, trans.sum(-1), succ, r, term, float(own.sigma),
                                    float(own.count), float(own.mean))[::-1]
        elif cfg.algorithm == "ucb-q":
            rule = q.copy()
        else:  # POMD/OPPO: evaluate the stage rules optimistically, then step every stage
            theta = q if n else np.zeros((H, S, A))
            logits = np.exp(theta - theta.max(-1, keepdims=True))
            rules = logits / logits.sum(-1, keepdims=True)
            Qh = _np_stage_plan(trans, trans.sum(-1), succ, r, term, float(own.bonus),
                                float(params.own.r_max), float(own.log_term), H, "hoeffding",
                                pis=rules, c_v=float(own.variance))
            new = theta + float(own.step) * float(own.growth) ** n * Qh / cap
            q = np.maximum(new - new.max(-1, keepdims=True), -float(own.floor))
            rule = q[::-1]
        if cfg.algorithm == "optimistic-npg":
            pi = np.exp(rule - rule.max(-1, keepdims=True))
            pi = pi / pi.sum(-1, keepdims=True)
        else:
            best = rule >= rule.max(-1, keepdims=True)
            pi = best / best.sum(-1, keepdims=True)
        s0 = int(np.searchsorted(np.asarray(params.mu_cdf), float(noise.u_reset[0, 0]),
                                 side="right"))
        states, actions, rewards, length, _, last = np_rollout(
            cdf, r, term, np.cumsum(pi, -1), s0, np.asarray(noise.u_action[:H, 0], np.float64),
            np.asarray(noise.u_next[:H, 0], np.float64), succ=succ)
        nexts = [*states[1:length], last]
        for h in range(length):
            s, a, s2 = int(states[h]), int(actions[h]), nexts[h]
            trans[s, a, int(np.flatnonzero(succ[s, a] == s2)[0])] += 1
            if cfg.algorithm == "ucb-q":  # Jin et al. (2018), Algorithm 1
                n_h[h, s, a] += 1
                t = n_h[h, s, a]
                v = 0.0 if term[s2] or h + 1 == H else min(cap, q[h + 1, s2].max())
                b = float(own.bonus) * float(params.own.r_max) * np.sqrt(H**3 * float(own.iota) / t)
                lr = (H + 1) / (H + t)
                q[h, s, a] = (1 - lr) * q[h, s, a] + lr * (rewards[h] + b + v)
    return trans, q, n_h


@pytest.mark.parametrize("algorithm", ["rlsvi", "ucb-q", "optimistic-npg"])
def test_a_numpy_replay_reproduces_a_finite_setting_run(algorithm):
    """30 episodes of one run on Osband et al.'s RiverSwim at H = 12, replayed by a plain
    float64 loop (``_np_finite_replay``): the successor counts equal the run's, ucb-q's
    stage tables N_h equal and Q_h agree to float32, optimistic-npg's stage logits too."""
    cfg = RunConfig(mdp=OSBAND, algorithm=algorithm, setting="finite", horizon=12, runs=1,
                    episodes=30, seed=4, metrics=False)
    trans, q, n_h = _np_finite_replay(cfg)
    _, states, _ = run(cfg)
    extra = states.own.extra
    if algorithm != "ucb-q":
        np.testing.assert_array_equal(np.asarray(extra.trans)[0], trans)
    if algorithm == "optimistic-npg":
        np.testing.assert_allclose(np.asarray(extra.theta)[0], q, rtol=1e-4, atol=1e-3)
    elif algorithm == "ucb-q":
        np.testing.assert_array_equal(np.asarray(states.own.visits)[0], n_h.sum(0))
        np.testing.assert_array_equal(np.asarray(extra.visits)[0], n_h)
        np.testing.assert_allclose(np.asarray(extra.q)[0], q, rtol=1e-5)


def test_ucb_q_at_the_theory_constant_stays_optimistic_and_its_default_learns():
    """Jin et al.'s bonus at c = 1 (preset theory) is c r_max sqrt(H^3 iota/t), far above the
    cap H r_max for the whole budget: no run of Osband et al.'s RiverSwim (H = 20, 2,000
    episodes) is solved; the measured default (docs/baselines.md) solves every run."""
    base = dict(mdp=OSBAND, algorithm="ucb-q", setting="finite", horizon=20, runs=3,
                episodes=2000, seed=0)
    for preset, solved in (("theory", 0), ("practical", 3)):
        program, states, _ = run(RunConfig(**base, preset=preset))
        assert sum(summarize(program, states)["solved"]) == solved, preset
