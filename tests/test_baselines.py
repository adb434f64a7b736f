"""The baselines (``algorithms.methods``) against independent computations, and RiverSwim
against its source's table."""

import json
import math

import numpy as np
import pytest
from tests.helpers import q_star

from pgexplore.algorithms import RunConfig, run, summarize
from pgexplore.envs import from_spec
from pgexplore.exact import policy_value
from pgexplore.experiments.runner import run_experiment
from pgexplore.methods.value.family import greedy_policy
from pgexplore.methods.value.ucb_q import ucb_bonus, ucb_horizon
from pgexplore.methods.value.ucbvi import ucbvi_plan

# A deterministic random MDP (one successor per pair): 3 states, 2 actions.
DET3 = "random:n_states=3,n_actions=2,branching=1,seed=4"


def test_qlearning_reaches_the_fixed_point_on_a_deterministic_mdp():
    """Uniform behaviour (epsilon 1) from the generative model visits every pair; on a
    deterministic MDP Q-learning's constant-step iteration contracts to Q* (no noise)."""
    cfg = RunConfig(mdp=DET3, algorithm="qlearning", sampling="generative", runs=2,
                    episodes=3000, epsilon_greedy=1.0, learning_rate=0.5, metrics=False, seed=3)
    program, states, _ = run(cfg)
    q = np.asarray(states.own.table, np.float64)
    want = q_star(from_spec(DET3))
    np.testing.assert_allclose(q, np.broadcast_to(want, q.shape), rtol=1e-4, atol=1e-4)
    assert all(summarize(program, states)["greedy_optimal"])


def test_ucb_constants_match_the_papers_formulas_by_hand():
    # H = ln(1/((1 - 0.9) 0.1)) / ln(1/0.9) = ln 100 / 0.1053605 = 43.7086
    assert ucb_horizon(0.9) == pytest.approx(43.7086, abs=1e-4)
    # k = 4, S = 3, A = 2, delta = 0.1: iota = ln(6 * 5 * 6 / 0.1) = ln 1800 = 7.495542;
    # b = 2 * 1/(1 - 0.9) * sqrt(43.7086 * 7.495542 / 4) = 20 * sqrt(81.90491) = 181.00266
    b = float(ucb_bonus(4.0, 3, 2, 0.9, 43.7086, 2.0))
    assert b == pytest.approx(181.00266, rel=1e-5)
    assert float(ucb_bonus(4.0, 3, 2, 0.9, 43.7086, 2.0, r_max=5.0)) == pytest.approx(5 * b, rel=1e-6)


def test_ucb_q_stays_optimistic_and_learns_without_a_bonus():
    """On a deterministic MDP the optimistic iterates stay above Q* for any c >= 0 (each target
    r + b + gamma V-hat(s') is >= r + gamma V*(s') by induction) and Q-hat never rises above
    its start r_max/(1 - gamma); with c = 0 optimism alone finds the optimal actions here."""
    mdp = from_spec(DET3)
    cap = np.abs(mdp.r).max() / (1 - mdp.gamma)
    want = q_star(mdp)
    for c in (0.0, 0.05):
        cfg = RunConfig(mdp=DET3, algorithm="ucb-q", runs=2, episodes=1500, bonus_scale=c,
                        sampling="uniform", metrics=False, seed=1)
        program, states, _ = run(cfg)
        q_hat = np.asarray(states.own.table, np.float64)
        assert np.all(q_hat >= want - 1e-3) and np.all(q_hat <= cap + 1e-4)
        assert all(summarize(program, states)["greedy_optimal"]) or c > 0


def test_random_is_the_uniform_policy_and_greedy_splits_ties():
    cfg = RunConfig(mdp="crossroads:depth=4", algorithm="random", runs=2, episodes=50, seed=0)
    program, states, curves = run(cfg)
    mdp = from_spec("crossroads:depth=4")
    uniform = np.full((mdp.n_states, mdp.n_actions), 1 / mdp.n_actions)
    err = program.rho @ program.optimum.V - policy_value(mdp, uniform, program.gamma, program.rho)
    grid = ~np.isnan(curves["error"])
    np.testing.assert_allclose(curves["error"][grid], err, rtol=1e-5)
    np.testing.assert_allclose(summarize(program, states)["final_error"], err, rtol=1e-9)
    pi = np.asarray(greedy_policy(np.array([[1.0, 3.0, 3.0], [0.0, 0.0, 0.0]])))
    np.testing.assert_allclose(pi, [[0, 0.5, 0.5], [1 / 3, 1 / 3, 1 / 3]])


def test_qlearning_learns_a_shallow_chain_from_s0():
    cfg = RunConfig(mdp="crossroads:depth=5", algorithm="qlearning", runs=4, episodes=2000, seed=1)
    program, states, _ = run(cfg)
    s = summarize(program, states)
    assert sum(s["solved"]) >= 3
    assert s["sampling_calls"] == [2000] * 4


def test_optimism_with_its_default_bonus_explores_a_deep_chain_from_s0():
    """UCB-Q and UCBVI try every action of the chain (docs/baselines.md: median 105 calls for
    UCB-Q to solve crossroads depth 10 over 10 runs); epsilon-greedy Q-learning solves none."""
    solved = {}
    for algorithm in ("ucb-q", "ucbvi", "qlearning"):
        cfg = RunConfig(mdp="crossroads:depth=10,layout_seed=3", algorithm=algorithm, runs=4,
                        episodes=1000, seed=2, metrics=False)
        program, states, _ = run(cfg)
        solved[algorithm] = sum(summarize(program, states)["solved"])
    assert solved == {"ucb-q": 4, "ucbvi": 4, "qlearning": 0}


@pytest.mark.parametrize("algorithm,options", [
    *((a, {}) for a in ("qlearning", "ucb-q", "ucbvi", "pcpg", "pg-bonus", "optimistic-npg")),
    pytest.param("ucbvi", {"bonus": "bernstein"}, marks=pytest.mark.slow),
    ("optimistic-npg", {"update_every": 3, "bonus": "bernstein", "rewards": "empirical",
                        "barrier": 0.01}),
    ("psrl", {}), ("rlsvi", {}), ("psrl", {"resample_every": 3}), ("psrl", {"elsewhere": "all"}),
    pytest.param("psrl", {"acts": "stationary"}, marks=pytest.mark.slow),
    # reward noise: the learned rewards and the Normal posterior (CI: PSRL's and RLSVI's)
    *((a, {"mdp": "stochastic-chain:n_states=6"}) for a in ("psrl", "rlsvi")),
    *(pytest.param(a, {"mdp": "stochastic-chain:n_states=6"}, marks=pytest.mark.slow)
      for a in ("ucbvi", "optimistic-npg")),
    # optimistic-npg's posterior critic (its model drawn from the plan stream) and entropy step
    ("optimistic-npg", {"critic": "posterior", "entropy": 1e-3, "step_growth": 1.0}),
    # the finite-horizon setting: PSRL's H-step plans, random's uniform rule at every step
    ("psrl", {"setting": "finite", "horizon": 20, "mdp": "riverswim:variant=osband"}),
    ("random", {"setting": "finite", "horizon": 10}),
    ("ucbvi", {"setting": "finite", "horizon": 20, "mdp": "riverswim:variant=osband"}),
    # ... RLSVI's fresh noise per stage, UCB-Q's tables per step, optimistic NPG's stage logits
    *((a, {"setting": "finite", "horizon": 10, "mdp": "riverswim:variant=osband"})
      for a in ("rlsvi", "ucb-q", "optimistic-npg"))])
def test_baselines_resume_and_split_runs_bit_for_bit(tmp_path, algorithm, options):
    options = {"mdp": "riverswim", **options}
    cfg = RunConfig(algorithm=algorithm, runs=3, episodes=300,
                    checkpoint_every=100, seed=2, explore_steps=3, estimate_episodes=10, **options)
    whole = run_experiment(cfg, tmp_path / "a")

    class StopError(Exception):
        pass

    def progress(done, total):
        if done == 200:
            raise StopError

    with pytest.raises(StopError):
        run_experiment(cfg, tmp_path / "b", progress=progress)
    resumed = run_experiment(cfg, tmp_path / "b", resume=True)
    whole.pop("out"), resumed.pop("out")
    assert json.dumps(whole) == json.dumps(resumed)
    # run 0 alone learns the table it learned beside runs 1 and 2 (final.npz: the three runs')
    program, one, _ = run(cfg.replace(runs=1))
    with np.load(tmp_path / "a" / "final.npz") as three:
        np.testing.assert_array_equal(np.asarray(program.method.table(one.own))[0], three["theta"][0])


def test_riverswim_is_the_sources_table():
    """Strehl and Littman (2008), Figure 3, six states: left moves down (5 in s0), right
    against the current (0.3 up / 0.6 stay / 0.1 down; 0.3 / 0.7 in s0; s5 stays with 0.3
    paying 10,000, else down)."""
    mdp = from_spec("riverswim")
    right = np.array([
        [0.7, 0.3, 0, 0, 0, 0],
        [0.1, 0.6, 0.3, 0, 0, 0],
        [0, 0.1, 0.6, 0.3, 0, 0],
        [0, 0, 0.1, 0.6, 0.3, 0],
        [0, 0, 0, 0.1, 0.6, 0.3],
        [0, 0, 0, 0, 0.7, 0.3],
    ])
    left = np.eye(6, k=-1)
    left[0, 0] = 1
    np.testing.assert_allclose(mdp.P[:, 1], right)
    np.testing.assert_allclose(mdp.P[:, 0], left)
    want_r = np.zeros((6, 2))
    want_r[0, 0], want_r[5, 1] = 5, 3000
    np.testing.assert_allclose(mdp.r, want_r)
    np.testing.assert_allclose(mdp.start, [0, 0.5, 0.5, 0, 0, 0])
    assert mdp.gamma == 0.95 and not np.any(mdp.terminal)
    # Swimming upstream everywhere is optimal (the MDP's point): Q* from plain iteration.
    assert np.all(np.argmax(q_star(mdp), axis=1) == 1)
    assert from_spec("riverswim:n_states=12,start=bank").start[0] == 1
    with pytest.raises(Exception, match="start"):
        from_spec("riverswim:start=middle")
    assert math.isclose(from_spec("riverswim:n_states=12").P[11, 1, 11], 0.3)


def _tables(spec):
    from pgexplore.sampling.tables import env_tables

    mdp = from_spec(spec)
    return mdp, env_tables(mdp, mdp.gamma)


def test_ucbvi_plans_q_star_on_the_true_model_without_a_bonus():
    """Counts proportional to the true successor probabilities make P-hat = P; with c = 0 the
    plan is then Q* (plain value iteration over Python floats)."""
    mdp, env = _tables("random:n_states=4,n_actions=2,branching=2,seed=3")
    prob = np.diff(np.asarray(env.succ_cdf, np.float64), axis=-1, prepend=0.0)
    visits = np.full((4, 2), 1000.0)
    Q = ucbvi_plan(np.full((4, 2), 1.0 / (1 - mdp.gamma), np.float32), prob * 1000.0, visits, env,
                   0.0, 1.0, 1.0, 400)
    np.testing.assert_allclose(np.asarray(Q), q_star(mdp), rtol=1e-4)


def test_ucbvi_plan_matches_a_numpy_loop_of_its_formula():
    """Random counts (some pairs unvisited) on a stochastic MDP: the plan equals a plain loop
    of Q = min(V_max, r + c V_max sqrt(L/n) + gamma sum P-hat V), Q = V_max where n = 0."""
    mdp, env = _tables("random:n_states=5,n_actions=3,branching=3,seed=8")
    rng = np.random.default_rng(0)
    trans = rng.integers(0, 4, size=env.succ.shape).astype(np.float64)
    trans[0, 1] = 0
    visits = trans.sum(-1)
    c, r_max, L, g = 0.05, float(np.abs(mdp.r).max()), 7.0, mdp.gamma
    v_max = r_max / (1 - g)
    succ, r = np.asarray(env.succ), np.asarray(env.r, np.float64)
    Q = np.full((5, 3), v_max)
    for _ in range(60):
        V = [0.0 if mdp.terminal[s] else max(Q[s]) for s in range(5)]
        new = np.empty_like(Q)
        for s in range(5):
            for a in range(3):
                n = visits[s, a]
                if n == 0:
                    new[s, a] = v_max
                    continue
                back = sum(trans[s, a, k] / n * V[succ[s, a, k]] for k in range(succ.shape[-1]))
                new[s, a] = min(v_max, r[s, a] + c * v_max * np.sqrt(L / n) + g * back)
        Q = new
    got = ucbvi_plan(np.full((5, 3), v_max, np.float32), trans, visits, env, c, r_max, L, 60)
    np.testing.assert_allclose(np.asarray(got), Q, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(got)[0, 1], v_max, rtol=1e-6)  # unvisited: V_max
