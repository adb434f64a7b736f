"""``optimistic-npg`` and ``ucbvi``'s Bernstein bonus against independent computations:
pgexplore.exact's Q^pi and policy iteration, a hand computation on a chain, a plain-NumPy
loop and a statistical test of optimism (resume and R: tests/test_baselines.py)."""

import math

import jax
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, run, summarize
from pgexplore.envs import from_spec
from pgexplore.exact import evaluate_policy, solve
from pgexplore.mdp import FiniteMDP
from pgexplore.methods.value.optimistic_npg import npg_step
from pgexplore.methods.value.optimistic_npg import optimistic_q as _optimistic_q
from pgexplore.methods.value.ucbvi import ucbvi_plan
from pgexplore.sampling.tables import env_tables

RANDOM = "random:n_states=5,n_actions=3,branching=3,seed=8"
# One compilation per shape, not per call (the tests call it hundreds of times).
optimistic_q = jax.jit(_optimistic_q, static_argnames=("sweeps", "bonus"))


def _model(spec):
    mdp = from_spec(spec)
    env = env_tables(mdp, mdp.gamma)
    prob = np.diff(np.asarray(env.succ_cdf, np.float64), axis=-1, prepend=0.0)
    return mdp, env, prob


def _softmax(theta):
    e = np.exp(theta - theta.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def test_one_update_on_the_true_model_is_the_exact_mirror_descent_step():
    """c = 0 and counts proportional to P (P-hat = P): the evaluation is pgexplore.exact's
    normalized Q^pi over (1 - gamma), and the step is pi exp(eta Q^pi) renormalized."""
    mdp, env, prob = _model(RANDOM)
    rng = np.random.default_rng(1)
    theta = rng.normal(size=(5, 3)).astype(np.float32)
    pi = _softmax(theta.astype(np.float64))
    v_max = float(np.abs(mdp.r).max()) / (1 - mdp.gamma)
    q = optimistic_q(np.full((5, 3), v_max, np.float32), pi.astype(np.float32), prob * 1e4,
                     np.full((5, 3), 1e4), env, 0.0, float(np.abs(mdp.r).max()), 1.0, 600)
    want = evaluate_policy(mdp, pi).Q                     # normalized (1.11)
    np.testing.assert_allclose((1 - mdp.gamma) * np.asarray(q), want, atol=2e-5)
    eta = 3.0
    new = np.asarray(npg_step(theta, want.astype(np.float32), eta))
    step = pi * np.exp(eta * want)
    np.testing.assert_allclose(_softmax(new.astype(np.float64)), step / step.sum(-1, keepdims=True),
                               atol=1e-5)
    np.testing.assert_allclose(new.max(-1), 0.0)          # re-centred rows


def test_constant_large_step_converges_to_an_optimal_policy():
    """Exact policy mirror descent (true model, c = 0) with eta = 50 reaches the optimal
    actions of exact policy iteration and V* to 1e-4 on a stochastic MDP and a chain."""
    for spec in (RANDOM, "crossroads:depth=4,layout_seed=2"):
        mdp, env, prob = _model(spec)
        S, A = mdp.n_states, mdp.n_actions
        r_max = float(np.abs(mdp.r).max())
        theta = np.zeros((S, A), np.float32)
        q = np.full((S, A), r_max / (1 - mdp.gamma), np.float32)
        for _ in range(60):
            q = optimistic_q(q, _softmax(theta.astype(np.float64)).astype(np.float32), prob * 1e4,
                             np.full((S, A), 1e4), env, 0.0, r_max, 1.0, 200)
            theta = np.asarray(npg_step(theta, (1 - mdp.gamma) * np.asarray(q), 50.0))
        best = solve(mdp)
        pi = _softmax(theta.astype(np.float64))
        got = evaluate_policy(mdp, pi).V
        reach = np.asarray(mdp.start) > 0
        assert np.all(np.abs(got - best.V)[reach] < 1e-4), spec
        live = ~np.asarray(mdp.terminal)
        greedy = np.argmax(pi, -1)
        np.testing.assert_array_equal(greedy[live & reach], np.asarray(best.policy)[live & reach])


def _chain():
    """3 states: s0 -a0-> s1 (r 0), s0 -a1-> s0 (r 0.5); s1 -a0-> s2 (r 1), s1 -a1-> s0 (r 0);
    s2 terminal. gamma 0.5."""
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[0, 1, 0] = P[1, 0, 2] = P[1, 1, 0] = P[2, :, 2] = 1.0
    r = np.array([[0.0, 0.5], [1.0, 0.0], [0.0, 0.0]])
    return FiniteMDP(P=P, r=r, gamma=0.5, start=np.array([1.0, 0, 0]),
                     terminal=np.array([False, False, True]))


def test_bonus_and_evaluation_match_a_hand_computation_on_a_chain():
    """Counts n(s0, a0) = 4, n(s0, a1) = 1, n(s1, a0) = 16, n(s1, a1) = 0; pi uniform;
    c = 0.1, L = 4, r_max = 1: V_max = 1/(1 - 0.5) = 2, b = 0.1 * 2 * sqrt(4/n) = 0.4/sqrt(n):
    b(s0, a0) = 0.2, b(s0, a1) = 0.4, b(s1, a0) = 0.1; (s1, a1) unvisited: Q = V_max = 2.
    V(s2) = 0 (terminal). The fixed point:
      Q(s1, a0) = 1 + 0.1 + 0.5 * 0 = 1.1;  V(s1) = (1.1 + 2)/2 = 1.55
      Q(s0, a0) = 0 + 0.2 + 0.5 V(s1) = 0.975
      Q(s0, a1) = min(2, 0.5 + 0.4 + 0.5 V(s0)),  V(s0) = (Q(s0, a0) + Q(s0, a1))/2
      => Q(s0, a1) = 0.9 + 0.25 (0.975 + Q(s0, a1))  => Q(s0, a1) = (0.9 + 0.24375)/0.75 = 1.525."""
    mdp = _chain()
    env = env_tables(mdp, mdp.gamma)
    succ = np.asarray(env.succ)
    trans = np.zeros(succ.shape)
    for s, a, n in ((0, 0, 4), (0, 1, 1), (1, 0, 16)):
        trans[s, a, 0] = n                     # one successor: slot 0
    visits = trans.sum(-1)
    pi = np.full((3, 2), 0.5, np.float32)
    q = np.asarray(optimistic_q(np.full((3, 2), 2.0, np.float32), pi, trans, visits, env,
                                0.1, 1.0, 4.0, 200))
    assert q[1, 0] == pytest.approx(1.1, abs=1e-6)
    assert q[1, 1] == pytest.approx(2.0, abs=1e-6)
    assert q[0, 0] == pytest.approx(0.975, abs=1e-6)
    assert q[0, 1] == pytest.approx(1.525, abs=1e-5)


def test_optimism_holds_on_sampled_counts_at_the_stated_confidence():
    """Counts of m = 200 draws per pair from the true model, c = 1 (Hoeffding's constant;
    delta = 0.1 in L): Q-hat^pi >= Q^pi on every pair in at least 95 of 100 draws (the bound
    promises a failure probability below delta = 0.1 per draw; seed 0). With c = 0 it fails
    in most draws, so the test can fail."""
    mdp, env, prob = _model("random:n_states=6,n_actions=2,branching=3,seed=5")
    S, A, _ = env.succ.shape
    rng = np.random.default_rng(0)
    r_max = float(np.abs(mdp.r).max())
    v_max = r_max / (1 - mdp.gamma)
    L = math.log(5 * S * A * 200 * 100 / 0.1)
    pi = _softmax(rng.normal(size=(S, A)))
    exact = evaluate_policy(mdp, pi).Q / (1 - mdp.gamma)   # unnormalized
    held = {1.0: 0, 0.0: 0}
    for _ in range(100):
        trans = np.stack([[rng.multinomial(200, prob[s, a]) for a in range(A)] for s in range(S)])
        for c in held:
            q = np.asarray(optimistic_q(np.full((S, A), v_max, np.float32), pi.astype(np.float32),
                                        trans.astype(np.float32), trans.sum(-1), env, c, r_max,
                                        L, 400), np.float64)
            held[c] += bool(np.all(q >= exact - 1e-3 * v_max))
    assert held[1.0] >= 95
    assert held[0.0] <= 60


def _numpy_backups(env, trans, visits, v_max, value, bonus, sweeps):
    """The optimistic backup as a plain loop: Q = min(V_max, r + bonus + gamma sum P-hat V),
    V = value(Q) zeroed on terminal states, V_max on unvisited pairs; bonus(s, a, n, p, nxt,
    mean) the pair's width."""
    succ, r, g = np.asarray(env.succ), np.asarray(env.r, np.float64), float(env.gamma)
    S, A = visits.shape
    Q = np.full((S, A), v_max)
    for _ in range(sweeps):
        V = np.where(np.asarray(env.terminal), 0.0, value(Q))
        new = np.full_like(Q, v_max)
        for s in range(S):
            for a in range(A):
                n = visits[s, a]
                if n == 0:
                    continue
                p = trans[s, a] / n
                nxt = V[succ[s, a]]
                mean = float(p @ nxt)
                new[s, a] = min(v_max, r[s, a] + bonus(s, a, n, p, nxt, mean) + g * mean)
        Q = new
    return Q


def test_bernstein_plan_matches_a_numpy_loop():
    """UCBVI-BF's plan (bonus = bernstein) against a plain loop of
    Q = min(V_max, r + c (sqrt(8 L Var/n) + 14 V_max L/(3 n)) + gamma sum P-hat V)."""
    mdp, env, _ = _model(RANDOM)
    rng = np.random.default_rng(0)
    trans = rng.integers(0, 4, size=env.succ.shape).astype(np.float64)
    trans[0, 1] = 0
    visits = trans.sum(-1)
    c, r_max, L, g = 0.01, float(np.abs(mdp.r).max()), 7.0, mdp.gamma
    v_max = r_max / (1 - g)

    def bonus(s, a, n, p, nxt, mean):
        var = max(float(p @ nxt ** 2) - mean ** 2, 0.0)
        return c * (math.sqrt(8 * L * var / n) + 14 * v_max * L / (3 * n))

    Q = _numpy_backups(env, trans, visits, v_max, lambda Q: Q.max(-1), bonus, 60)
    got = ucbvi_plan(np.full((5, 3), v_max, np.float32), trans, visits, env, c, r_max, L, 60,
                     "bernstein")
    np.testing.assert_allclose(np.asarray(got), Q, rtol=1e-5)


def test_solves_a_crossroads_that_pg_needs_thousands_of_calls_for():
    """Depth 10 (pg-bonus' median is 1,525 calls): every one of 4 runs solved within 400."""
    cfg = RunConfig(mdp="crossroads:depth=10,layout_seed=3", algorithm="optimistic-npg", runs=4,
                    episodes=400, seed=2, metrics=False)
    program, states, _ = run(cfg)
    assert all(summarize(program, states)["solved"])


def test_update_every_k_holds_the_policy_between_updates():
    """With K = 5 the evaluated policy pi_k changes only at episodes 0, 5, 10, ..."""
    cfg = RunConfig(mdp="crossroads:depth=4,layout_seed=1", algorithm="optimistic-npg", runs=2,
                    episodes=30, seed=1, update_every=5)
    _, _, curves = run(cfg)
    value = np.asarray(curves["value"])
    for k in range(30):
        if k % 5:
            np.testing.assert_array_equal(value[:, k], value[:, k - 1])


def test_the_theory_step_and_bad_options():
    from pgexplore.methods.value.optimistic_npg import OptimisticNpgConfig

    cfg = RunConfig(mdp="crossroads:depth=4", algorithm="optimistic-npg", episodes=800,
                    step_schedule="theory", update_every=2, runs=1)
    program, _, _ = run(cfg.replace(episodes=8))
    # U = 8/2 = 4 updates, A = 4, r_max = 1: eta = sqrt(2 ln 4 / 4)
    assert float(program.params.own.extra.step) == pytest.approx(math.sqrt(2 * math.log(4) / 4),
                                                                 rel=1e-6)
    assert not program.static.own.options.growth   # the papers' step is constant
    assert RunConfig(algorithm="optimistic-npg").options.step_growth > 1
    with pytest.raises(Exception, match="bonus"):
        OptimisticNpgConfig(bonus="bennett")
    with pytest.raises(Exception, match="step"):
        OptimisticNpgConfig(step=0.0)


def test_variance_width_matches_a_numpy_loop():
    """The evaluation with the target's variance width (variance_bonus) against a plain loop
    of Q = min(V_max, r + c V_max sqrt(L/n) + c_v sqrt(2 L (Var_r + gamma^2 Var V)/n)
    + gamma sum P-hat V), V = sum_a pi Q, on a stochastic MDP with random counts."""
    mdp, env, _ = _model(RANDOM)
    rng = np.random.default_rng(3)
    trans = rng.integers(0, 5, size=env.succ.shape).astype(np.float64)
    trans[2, 0] = 0
    visits = trans.sum(-1)
    var_r = rng.uniform(0.0, 0.5, size=(5, 3))
    pi = _softmax(rng.normal(size=(5, 3)))
    c, c_v, r_max, L, g = 0.01, 0.3, float(np.abs(mdp.r).max()), 6.0, mdp.gamma
    v_max = r_max / (1 - g)

    def bonus(s, a, n, p, nxt, mean):
        var_v = float(p @ (nxt - mean) ** 2)
        return (c * v_max * math.sqrt(L / n)
                + c_v * math.sqrt(2 * L * (var_r[s, a] + g * g * var_v) / n))

    Q = _numpy_backups(env, trans, visits, v_max, lambda Q: (pi * Q).sum(-1), bonus, 80)
    got = jax.jit(_optimistic_q, static_argnames=("sweeps", "bonus"))(
        np.full((5, 3), v_max, np.float32), pi.astype(np.float32), trans, visits, env, c, r_max,
        L, 80, variance=(c_v, var_r.astype(np.float32)))
    np.testing.assert_allclose(np.asarray(got), Q, rtol=1e-5)


def test_variance_width_is_zero_on_a_deterministic_mdp():
    """On a deterministic MDP with known rewards every pair has one successor and Var V = 0, so
    the evaluation with the width is the evaluation without it (to float32 rounding: the two
    are compiled as different programs)."""
    mdp, env, prob = _model("deepsea:size=6,layout_seed=1")
    S, A = mdp.n_states, mdp.n_actions
    rng = np.random.default_rng(0)
    trans = (prob > 0) * rng.integers(0, 4, size=(S, A, 1)).astype(np.float32)
    pi = _softmax(rng.normal(size=(S, A))).astype(np.float32)
    r_max = float(np.abs(mdp.r).max())
    q0 = np.full((S, A), r_max / (1 - mdp.gamma), np.float32)
    args = (q0, pi, trans, trans.sum(-1), env, 1e-4, r_max, 9.0)
    plain = optimistic_q(*args, 30)
    wide = jax.jit(_optimistic_q, static_argnames=("sweeps", "bonus"))(*args, 30,
                                                                       variance=(0.3, 0.0))
    np.testing.assert_allclose(np.asarray(wide), np.asarray(plain), rtol=1e-6, atol=0)
    # ... and the width is not 0 where a successor is random (so the test can fail).
    _, env2, prob2 = _model(RANDOM)
    trans2 = (prob2 * 7).round().astype(np.float32)
    pi2 = np.full((5, 3), 1 / 3, np.float32)
    base = (np.zeros((5, 3), np.float32), pi2, trans2, trans2.sum(-1), env2, 0.0, 1.0, 9.0)
    assert np.any(np.asarray(jax.jit(_optimistic_q, static_argnames=("sweeps", "bonus"))(
        *base, 30, variance=(0.3, 0.0))) > np.asarray(optimistic_q(*base, 30)) + 1e-3)


def test_reward_variance_is_the_sample_variance_with_one_pseudo_draw():
    """(sum (x - mean)^2 + v0)/(n + 1) against NumPy on random draws; v0/1 where n = 0."""
    from pgexplore.methods.value.optimistic_npg import reward_variance

    rng = np.random.default_rng(4)
    draws = [rng.normal(0.3, 1.5, size=n) for n in (0, 1, 2, 7, 40)]
    sums = np.array([d.sum() for d in draws], np.float32)
    sq = np.array([(d * d).sum() for d in draws], np.float32)
    n = np.array([len(d) for d in draws], np.float32)
    got = np.asarray(reward_variance(sums, sq, n, 2.0))
    want = [((d - d.mean()) ** 2).sum() / (len(d) + 1) + 2.0 / (len(d) + 1) if len(d) else 2.0
            for d in draws]
    np.testing.assert_allclose(got, want, rtol=1e-4)


def test_posterior_critic_on_a_concentrated_posterior_takes_the_exact_step():
    """With counts 1e6 P (the posterior concentrated on the true model; known rewards) the
    posterior critic's Q is pgexplore.exact's Q^pi and its step the exact mirror-descent step."""
    from pgexplore.methods.value.config import OptimisticNpgConfig
    from pgexplore.methods.value.family import KNOWN, ValueStatic
    from pgexplore.methods.value.optimistic_npg import posterior_q
    from pgexplore.methods.value.psrl import PsrlParams

    mdp, env, prob = _model(RANDOM)
    rng = np.random.default_rng(5)
    theta = rng.normal(size=(5, 3)).astype(np.float32)
    pi = _softmax(theta.astype(np.float64))
    trans = (prob * 1e6).astype(np.float32)

    class St:  # the fields posterior_q reads
        visits = trans.sum(-1)
        extra = type("T", (), {"trans": trans, "reward_sum": np.zeros((5, 3), np.float32)})

    class Static:
        n_states = 5
        own = ValueStatic(int(env.succ.shape[2]), None, KNOWN)

    prior = PsrlParams(*(np.float32(x) for x in (OptimisticNpgConfig().prior_mass / 5, 0, 1, 1)))
    q = posterior_q(jax.random.PRNGKey(0), np.zeros((5, 3), np.float32), pi.astype(np.float32),
                    St, env, Static, prior, 600)
    want = evaluate_policy(mdp, pi).Q
    np.testing.assert_allclose((1 - mdp.gamma) * np.asarray(q), want, atol=2e-3)
    new = np.asarray(npg_step(theta, ((1 - mdp.gamma) * q).astype(np.float32), 3.0))
    step = pi * np.exp(3.0 * want)
    np.testing.assert_allclose(_softmax(new.astype(np.float64)), step / step.sum(-1, keepdims=True),
                               atol=1e-2)


def test_entropy_contraction_is_the_regularized_step_in_logits():
    """entropy tau: pi_{k+1} ∝ pi_k^{1 - eta tau} exp(eta Q) (Cen et al. 2021's update with
    the plain Q), against that formula in NumPy; and a contraction factor >= 1 is refused."""
    from pgexplore.methods.value.config import OptimisticNpgConfig

    rng = np.random.default_rng(6)
    theta = rng.normal(size=(4, 3)).astype(np.float32)
    q = rng.uniform(size=(4, 3)).astype(np.float32)
    eta, tau = 5.0, 0.05
    new = np.asarray(npg_step(theta, q, eta, tau=tau))
    pi = _softmax(theta.astype(np.float64))
    want = pi ** (1 - eta * tau) * np.exp(eta * q)
    np.testing.assert_allclose(_softmax(new.astype(np.float64)), want / want.sum(-1, keepdims=True),
                               atol=1e-5)
    with pytest.raises(Exception, match="entropy"):
        OptimisticNpgConfig(step=40.0, entropy=0.03, step_growth=1.0)
    with pytest.raises(Exception, match=r"step_growth = 1, not 1\.02"):
        OptimisticNpgConfig(entropy=1e-4)


def test_the_variance_width_keeps_the_stochastic_chain_solved():
    """The stochastic chain 10 (drawn rewards, slipping moves), 20 runs, 2,000 calls, seed 0:
    with the width (the default c_v = 0.3) every run ends solved; without it (c_v = 0) a run
    ends stuck going left, so the test can fail."""
    solved = {}
    for c_v in (0.3, 0.0):
        cfg = RunConfig(mdp="stochastic-chain:n_states=10", algorithm="optimistic-npg", runs=20,
                        episodes=2000, seed=0, metrics=False, variance_bonus=c_v)
        program, states, _ = run(cfg)
        solved[c_v] = sum(summarize(program, states)["solved"])
    assert solved == {0.3: 20, 0.0: 19}


def test_growing_step_is_geometric_and_capped():
    from pgexplore.methods.value.config import NPG_STEP_CAP
    from pgexplore.methods.value.optimistic_npg import growing_step

    for k in (0, 1, 10, 200):
        assert float(growing_step(30.0, 1.02, k)) == pytest.approx(30 * 1.02**k, rel=1e-5)
    # past the cap, and past float32's range (1.02^5000 overflows): the cap, finite
    assert float(growing_step(30.0, 1.02, 1000)) == NPG_STEP_CAP
    assert float(growing_step(30.0, 1.02, 5000)) == NPG_STEP_CAP


def test_each_update_takes_the_growing_step(tmp_path):
    """A one-step MDP (s0, two actions to a terminal state; r = 1 and 0.5, gamma = 0.5) with no
    bonus: the normalized Q-hat is r (1 - gamma) on a tried action and 1 on an untried one, so
    the logit gap log(pi(a0)/pi(a1)) moves at update k by eta_k times one of the three gaps
    -0.5, 0.75 (one action tried) or 0.25 (both). pi_k is read back from the exact value curve
    (V(s0) = (1 - gamma)(pi_0 + 0.5 pi_1)); every update's move is eta g^k times one of them,
    and with the constant step's eta the grown moves fit none, so the test can fail."""
    from pgexplore.mdp import io

    P = np.zeros((2, 2, 2))
    P[:, :, 1] = 1.0
    path = io.save(FiniteMDP(P, np.array([[1.0, 0.5], [0.0, 0.0]]), start=[1.0, 0.0],
                             gamma=0.5, terminal=[1]), tmp_path / "bandit.json")
    eta, g = 0.05, 1.3
    cfg = RunConfig(mdp=str(path), algorithm="optimistic-npg", runs=4, episodes=12, seed=3,
                    step=eta, step_growth=g, bonus_scale=0.0, regret="full",
                    logit_floor=1e9)
    _, _, curves = run(cfg)
    pi0 = np.asarray(curves["value"], np.float64) / 0.5 * 2 - 1    # V = 0.5 (0.5 + 0.5 pi_0)
    gap = np.log(pi0 / (1 - pi0))
    moves = np.diff(gap, axis=1)                                   # update k = 1 .. 11
    gaps = np.array([-0.5, 0.75, 0.25, 0.0])
    steps = eta * g ** np.arange(1, 12)
    err_grown = np.abs(moves[..., None] - steps[None, :, None] * gaps).min(-1)
    err_const = np.abs(moves[..., None] - eta * gaps).min(-1)
    assert err_grown.max() < 1e-3 * steps.max()
    assert err_const.max() > 0.1
