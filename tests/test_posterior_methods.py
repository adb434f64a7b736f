"""PSRL and RLSVI (``algorithms.methods.psrl``, ``rlsvi``) against hand computations, the true
model, and a plain-NumPy replay of a small run."""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tests.helpers import q_star

from pgexplore.algorithms import RunConfig, run
from pgexplore.engine.placement import run_keys
from pgexplore.engine.program import prepare
from pgexplore.engine.resets import episode_noises
from pgexplore.envs import from_spec
from pgexplore.errors import InvalidArgumentError
from pgexplore.methods.value.dirichlet import dirichlet, johnk_try, log_gamma
from pgexplore.methods.value.family import PLAN_STREAM
from pgexplore.methods.value.psrl import (
    PsrlParams,
    plan_model,
    posterior,
    real_slots,
    sample_model,
)
from pgexplore.methods.value.rlsvi import RlsviParams, rlsvi_plan
from pgexplore.sampling.tables import env_tables
from pgexplore.speed.reference import rollout as np_rollout

CHAIN3 = "random:n_states=3,n_actions=2,branching=2,seed=5"
DIRICHLET = jax.jit(dirichlet, static_argnums=2)  # compiled once per shape, as in a run


def test_psrl_posterior_is_the_hand_computation_on_a_3_state_mdp():
    """After counts n(s, a, k) and reward sums: Dirichlet(alpha0 + n) on the real slots, 0 on
    padding, (S - K_real) alpha0 elsewhere; the Normal posterior tau_n = tau0 + n tau, mu_n =
    (tau0 mu0 + tau sum)/tau_n, written out by hand."""
    mdp = from_spec("random:n_states=3,n_actions=2,branching=2,seed=5")
    env = env_tables(mdp, mdp.gamma)
    real = np.asarray(real_slots(env))
    trans = np.zeros((3, 2, 2), np.float32)
    trans[0, 1] = [2.0, 1.0]
    trans[2, 0] = [0.0, 4.0]
    visits = trans.sum(-1)
    reward_sum = np.zeros((3, 2), np.float32)
    reward_sum[0, 1] = 1.5
    p = PsrlParams(jnp.float32(0.3), jnp.float32(0.2), jnp.float32(2.0), jnp.float32(0.5))
    post = posterior(trans, visits, reward_sum, real, 3, p)
    for s in range(3):
        for a in range(2):
            k_real = int(real[s, a].sum())
            for k in range(2):
                want = (0.3 + trans[s, a, k]) if real[s, a, k] else 0.0
                assert float(post.slots[s, a, k]) == pytest.approx(want)
            assert float(post.elsewhere[s, a]) == pytest.approx(0.3 * (3 - k_real))
    # (0, 1): n = 3, sum 1.5: tau_n = 2 + 3 * 0.5 = 3.5, mu_n = (2 * 0.2 + 0.5 * 1.5)/3.5.
    assert float(post.precision[0, 1]) == pytest.approx(3.5)
    assert float(post.mean[0, 1]) == pytest.approx((0.4 + 0.75) / 3.5)
    assert float(post.mean[1, 0]) == pytest.approx(0.2) and float(post.precision[1, 0]) == 2.0


@pytest.mark.parametrize("alpha", [0.01, 0.5, 1.0, 7.3])
def test_the_gamma_sampler_is_gamma_distributed(alpha):
    """50,000 draws of ``log_gamma`` against scipy's Gamma(alpha) CDF: a Kolmogorov-Smirnov
    test at the 0.001 level (fixed key), on exp(log G) or, for a small alpha whose draws
    underflow, on log G against the log-Gamma CDF."""
    from scipy import stats

    g = np.asarray(log_gamma(jax.random.key(4), jnp.full((50_000,), alpha, jnp.float32)),
                   np.float64)
    assert np.isfinite(g).all()
    p = stats.kstest(g, lambda y: stats.gamma.cdf(np.exp(y), alpha)).pvalue
    assert p > 1e-3


# Concentration rows of the cases PSRL meets: an unvisited pair of a deterministic MDP (the
# successor's alpha0 and the mass elsewhere), a visited one, three slots of a stochastic pair
# and a padding slot, and two heavy slots, which Johnk's try almost never accepts (its rows
# go to the fallback).
DIRICHLET_ROWS = {
    "unvisited": [4e-6, 0.01, 0.0, 0.0],
    "visited": [1000.0, 0.01, 0.0, 0.0],
    "stochastic": [2.5, 0.3, 0.0, 1e-3],
    "two-heavy": [50.0, 30.0, 0.01, 0.0],
}


def test_the_johnk_draw_is_dirichlet_distributed():
    """20,000 ``johnk`` draws of each row (one batch: a 0 is no component) against 20,000 of
    NumPy's float64 Dirichlet (rounded to float32, as the weights are kept) and 20,000 of the
    ``gamma`` draw: two-sample Kolmogorov-Smirnov tests of each component's weight, and a
    two-proportion z-test of P(w_j > 1/2) (the atoms at 0 and 1 that tiny concentrations put
    in float32; below float32's smallest normal number XLA flushes to 0, so the reference does
    too), each at the 0.001 level with Bonferroni over the tests of its row; fixed keys and
    seed."""
    from scipy import stats

    names = sorted(DIRICHLET_ROWS)
    conc = np.array([DIRICHLET_ROWS[name] for name in names])
    n = 20_000
    c32 = jnp.asarray(conc, jnp.float32)
    ours, old = (np.asarray(jax.jit(jax.vmap(lambda k, d=d: dirichlet(k, c32, d)))(
        jax.random.split(jax.random.key(seed), n)), np.float64)
        for d, seed in (("johnk", 11), ("gamma", 12)))
    assert np.allclose(ours.sum(-1), 1.0, atol=1e-5) and np.all(ours[:, conc == 0] == 0)
    rng = np.random.default_rng(13)
    for i, name in enumerate(names):
        live = np.flatnonzero(conc[i] > 0)
        ref = np.zeros((n, conc.shape[1]))
        ref[:, live] = rng.dirichlet(conc[i, live], n)
        ref = ref.astype(np.float32).astype(np.float64)
        ref[ref < np.finfo(np.float32).tiny] = 0.0  # XLA's CPU code flushes float32 denormals
        level = 1e-3 / (2 * 2 * live.size)
        for other in (ref, old[:, i]):
            for j in live:
                a, b = ours[:, i, j], other[:, j]
                assert stats.ks_2samp(a, b).pvalue > level, (name, j)
                p1, p2 = (a > 0.5).mean(), (b > 0.5).mean()
                se = np.sqrt(2 * (p1 + p2) / 2 * (1 - (p1 + p2) / 2) / n)
                if se > 0:
                    assert abs(p1 - p2) / se < stats.norm.ppf(1 - level / 2), (name, j)


def test_johnk_accepts_as_often_as_its_closed_form_and_the_fallback_keeps_each_rows_law():
    """One Johnk try accepts a row with probability prod Gamma(1 + c_j) / Gamma(1 + sum c)
    (a binomial test at the 0.001 level over 40,000 tries); in a batch of 200 rows of
    Beta(50, 50) (every row rejected: the fallback gathers 16 rows a step, 13 steps or more)
    beside 200 of Beta(2, 0.5) (accepted about half the time), each row keeps its own law:
    Kolmogorov-Smirnov against scipy's Beta CDF at the 0.001 level (Bonferroni over the
    two)."""
    from scipy import special, stats

    c = np.array([2.5, 0.3, 1e-3])
    _, ok = jax.vmap(lambda k: johnk_try(k, jnp.asarray(c, jnp.float32)))(
        jax.random.split(jax.random.key(5), 40_000))
    want = np.exp(special.gammaln(1 + c).sum() - special.gammaln(1 + c.sum()))
    assert stats.binomtest(int(np.sum(ok)), 40_000, want).pvalue > 1e-3
    rows = jnp.asarray(np.repeat([[50.0, 50.0], [2.0, 0.5]], 200, axis=0), jnp.float32)
    draws = jax.jit(jax.vmap(lambda k: dirichlet(k, rows, "johnk")))(
        jax.random.split(jax.random.key(6), 50))
    w = np.asarray(draws, np.float64)  # (50 draws, 400 rows, 2)
    assert stats.kstest(w[:, :200, 0].ravel(), stats.beta(50, 50).cdf).pvalue > 5e-4
    assert stats.kstest(w[:, 200:, 0].ravel(), stats.beta(2, 0.5).cdf).pvalue > 5e-4


def test_a_sampled_model_follows_its_dirichlet_and_normal_posterior():
    """Monte Carlo over 20,000 keys: the slot weights' means are alpha_k/sum alpha (the
    Dirichlet's), the elsewhere state is uniform, the rewards N(mu_n, 1/tau_n); each within
    5 standard errors (a two-sided 1 - 6e-7 level), fixed keys."""
    mdp = from_spec(CHAIN3)
    env = env_tables(mdp, mdp.gamma)
    real = real_slots(env)
    trans = jnp.zeros(env.succ.shape).at[0, 0].set(jnp.array([3.0, 1.0]))
    post = posterior(trans, trans.sum(-1), jnp.zeros((3, 2)), real, 3,
                     PsrlParams(jnp.float32(1.0), jnp.float32(0.0), jnp.float32(1.0),
                                jnp.float32(1.0)))
    keys = jax.random.split(jax.random.key(0), 20_000)
    w, j, r = jax.jit(jax.vmap(lambda k: sample_model(k, post, 3, "johnk")))(keys)
    conc = np.concatenate([np.asarray(post.slots), np.asarray(post.elsewhere)[..., None]], -1)
    mean = conc / conc.sum(-1, keepdims=True)
    a0 = conc.sum(-1, keepdims=True)
    sd = np.sqrt(mean * (1 - mean) / (a0 + 1) / 20_000)
    assert np.all(np.abs(np.asarray(w).mean(0) - mean) <= 5 * sd + 1e-7)
    counts = np.bincount(np.asarray(j).reshape(-1), minlength=3) / j.size
    assert np.all(np.abs(counts - 1 / 3) <= 5 * np.sqrt(2 / 9 / j.size))
    r_sd = 1 / np.sqrt(np.asarray(post.precision))
    assert np.all(np.abs(np.asarray(r).mean(0) - np.asarray(post.mean)) <= 5 * r_sd / np.sqrt(20_000))


def test_psrl_and_rlsvi_plan_the_optimum_when_the_posterior_is_the_true_model():
    """PSRL with a prior concentrated on the true model (counts 10^6 P, a vanishing prior
    mass) and RLSVI with noise 0 on the true model both plan Q* (a plain value iteration), so
    the first episode's greedy policy is optimal."""
    mdp = from_spec("random:n_states=4,n_actions=2,branching=2,seed=3")
    env = env_tables(mdp, mdp.gamma)
    prob = np.diff(np.asarray(env.succ_cdf, np.float64), axis=-1, prepend=0.0)
    counts = jnp.asarray(prob * 1e6, jnp.float32)
    visits = counts.sum(-1)
    want = q_star(mdp)
    post = posterior(counts, visits, jnp.zeros((4, 2)), real_slots(env), 4,
                     PsrlParams(jnp.float32(1e-9), jnp.float32(0.0), jnp.float32(1.0),
                                jnp.float32(1.0)))
    w, j, _ = jax.jit(lambda k: sample_model(k, post, 4, "johnk"))(jax.random.key(1))
    q0 = jnp.zeros((4, 2), jnp.float32)
    q_psrl = plan_model(q0, w, j, env.r, env, 600)
    q_rlsvi = rlsvi_plan(q0, jnp.zeros((4, 2)), counts, visits, env, env.r,
                         RlsviParams(jnp.float32(0.0), jnp.float32(1e-9), jnp.float32(0.0)), 600)
    for q in (q_psrl, q_rlsvi):
        np.testing.assert_allclose(np.asarray(q), want, rtol=2e-3)
        assert np.array_equal(np.argmax(np.asarray(q), -1), np.argmax(want, -1))
    # The first episode of a run whose counts start there would act optimally: a run from
    # the empty posterior instead plans a random model (not tested: its policy is random).


def test_psrls_h_step_plan_on_the_true_model_is_backward_induction_and_acts_optimally():
    """The plan PSRL acts on (``backward_plan``) from a posterior concentrated on the true
    model (counts 10^9 P) is the exact H-step plan of ``exact.horizon`` (float64 backward
    induction, itself checked against a plain loop), stage by stage, and its greedy rule at
    every step is optimal, the first episode's included; dense kernel and lists alike."""
    from pgexplore.exact.horizon import optimal_stages
    from pgexplore.methods.value.psrl import backward_plan, sample_spread

    mdp = from_spec("riverswim:variant=osband")
    env = env_tables(mdp, mdp.gamma)
    prob = np.diff(np.asarray(env.succ_cdf, np.float64), axis=-1, prepend=0.0)
    counts = jnp.asarray(prob * 1e9, jnp.float32)
    S, A = mdp.n_states, mdp.n_actions
    post = posterior(counts, counts.sum(-1), jnp.zeros((S, A)), real_slots(env), S,
                     PsrlParams(jnp.float32(1e-9), jnp.float32(0.0), jnp.float32(1.0),
                                jnp.float32(1.0)))
    w, j, _ = jax.jit(lambda k: sample_model(k, post, S, "johnk"))(jax.random.key(2))
    H = 20
    succ = jnp.concatenate([env.succ, j[..., None]], axis=-1)
    stages = np.asarray(backward_plan(w, succ, env.r, env, H), np.float64)  # k + 1 steps to go
    _, Q = optimal_stages(mdp, H, mdp.gamma)  # Q[h]: step h of H, H - h steps to go
    np.testing.assert_allclose(stages[::-1], Q, rtol=1e-3, atol=1e-6)
    gap = np.sort(Q, axis=-1)
    clear = gap[..., -1] - gap[..., -2] > 1e-3 * np.abs(Q).max()
    assert np.array_equal(np.argmax(stages[::-1], -1)[clear], np.argmax(Q, -1)[clear])
    # elsewhere = all: the exact Dirichlet over every state, from the same counts
    st = SimpleNamespace(extra=SimpleNamespace(trans=counts, reward_sum=jnp.zeros((S, A))),
                         visits=counts.sum(-1))
    params = PsrlParams(jnp.float32(1e-9), jnp.float32(0.0), jnp.float32(1.0), jnp.float32(1.0))
    w_all, _ = jax.jit(lambda k: sample_spread(k, st, env, real_slots(env), S, params,
                                               "johnk"))(jax.random.key(3))
    np.testing.assert_allclose(np.asarray(w_all).sum(-1), 1.0, rtol=1e-5)
    spread = np.asarray(backward_plan(w_all, None, env.r, env, H), np.float64)
    np.testing.assert_allclose(spread[::-1], Q, rtol=1e-3, atol=1e-6)


def _np_psrl_plan(key, trans, visits, env, S, A, sweeps, alpha0, draw, elsewhere):
    """PSRL's plan in NumPy: the posterior and model by hand, the draws from the same JAX
    calls (their bits are JAX's: the Dirichlet weights by ``dirichlet``, tested on its own
    above), value iteration and the greedy policy in float64. ``elsewhere`` one: the K slots
    and one random state; all: Dirichlet(alpha0 + n(s, a, .)) over every state."""
    real = np.diff(np.asarray(env.succ_cdf, np.float64), axis=-1, prepend=0.0) > 0
    slots = np.where(real, alpha0 + trans, 0.0)
    k_p, k_j, _ = jax.random.split(key, 3)
    if elsewhere == "all":
        conc = np.full((S, A, S), alpha0)
        for s, a, k in zip(*np.nonzero(real), strict=True):
            conc[s, a, int(env.succ[s, a, k])] = slots[s, a, k]
        succ = np.broadcast_to(np.arange(S), (S, A, S))
    else:
        conc = np.concatenate([slots, (alpha0 * (S - real.sum(-1)))[..., None]], -1)
        j = np.asarray(jax.random.randint(k_j, (S, A), 0, S))
        succ = np.concatenate([np.asarray(env.succ), j[..., None]], -1)
    w = np.asarray(DIRICHLET(k_p, jnp.asarray(conc, jnp.float32), draw), np.float64)
    r, g, term = np.asarray(env.r, np.float64), float(env.gamma), np.asarray(env.terminal)
    return w, succ, r, g, term


def _np_value_iteration(Q, w, succ, r, g, term, sweeps, fixed=None, weight=None):
    for _ in range(sweeps):
        V = np.where(term, 0.0, Q.max(-1))
        target = r + g * (w * V[succ]).sum(-1)
        Q = target if fixed is None else weight * target + fixed
    return Q


@pytest.mark.parametrize("algorithm,acts,elsewhere", [
    ("psrl", "plan", "all"), ("psrl", "plan", "one"), ("psrl", "stationary", "one"),
    ("rlsvi", None, None)])
def test_a_numpy_replay_reproduces_a_small_run(algorithm, acts, elsewhere):
    """A plain loop over 25 episodes of one run on RiverSwim: keys fold_in(run key, n) and the
    engine's uniforms, the plan in NumPy float64 (``_np_*``; PSRL's H-step plan by backward
    induction from 0, its stationary variant by warm-started sweeps), the greedy policy's
    rollout by ``reference.rollout`` (the plan's rule of each step), the successor slots
    counted by hand; its visit counts n(s, a, s') equal the run's. PSRL's plan with the exact
    posterior (``elsewhere`` all, the default on RiverSwim's 6 states) and the one-state
    stand-in."""
    cfg = RunConfig(mdp="riverswim", algorithm=algorithm, runs=1, episodes=25, seed=3,
                    metrics=False, **({"acts": acts} if acts else {}),
                    **({"elsewhere": elsewhere} if acts == "plan" else {}))
    program = prepare(cfg)
    static, params = program.static, program.params
    env, S, A = params.env, static.n_states, static.n_actions
    H = int(program.schedule.horizon[0])
    sweeps = static.max_horizon
    key = run_keys(cfg.seed, range(1))[0]
    trans = np.zeros(np.asarray(env.succ).shape)
    Q = np.zeros((S, A))
    succ_np = np.asarray(env.succ)
    cdf = np.asarray(env.succ_cdf)
    for n in range(cfg.episodes):
        ek = jax.random.fold_in(key, n)
        noise = episode_noises(static, ek[None], env)
        plan_key = jax.random.fold_in(ek, PLAN_STREAM)
        visits = trans.sum(-1)
        if algorithm == "psrl":
            w, succ, r, g, term = _np_psrl_plan(plan_key, trans, visits, env, S, A, sweeps,
                                                float(params.own.extra.alpha0),
                                                static.own.options.draw,
                                                static.own.options.elsewhere)
            if acts == "plan":  # Q_k, k + 1 steps to go, k = 0..H-1; step t acts on Q_{H-t-1}
                stages = [_np_value_iteration(np.zeros((S, A)), w, succ, r, g, term, k + 1)
                          for k in range(H)]
            else:
                Q = _np_value_iteration(Q, w, succ, r, g, term, sweeps)
        else:
            eps = np.asarray(jax.random.normal(plan_key, (S, A), jnp.float32), np.float64)
            own = params.own.extra  # sigma r_max and lambda, as the config resolved them
            sigma, lam = float(own.sigma), float(own.count)
            w = trans / np.maximum(visits, 1.0)[..., None]
            weight = visits / (visits + lam)
            fixed = sigma * eps / np.sqrt(visits + lam)
            Q = _np_value_iteration(Q, w, succ_np, np.asarray(env.r, np.float64),
                                    float(env.gamma), np.asarray(env.terminal), sweeps, fixed,
                                    weight)
        tables = ([stages[H - t - 1] for t in range(H)] if acts == "plan" else Q)
        best = np.max(tables, -1, keepdims=True) <= tables
        pi = best / best.sum(-1, keepdims=True)
        s0 = int(np.searchsorted(np.asarray(params.mu_cdf), float(noise.u_reset[0, 0]),
                                 side="right"))
        u_a = np.asarray(noise.u_action[:H, 0], np.float64)
        u_s = np.asarray(noise.u_next[:H, 0], np.float64)
        states, actions, _, length, _, last = np_rollout(
            cdf.astype(np.float64), np.asarray(env.r), np.asarray(env.terminal),
            np.cumsum(pi, -1), s0, u_a, u_s, succ=succ_np)
        nexts = [*states[1:length], last]
        for t in range(length):
            s, a = int(states[t]), int(actions[t])
            trans[s, a, int(np.flatnonzero(succ_np[s, a] == nexts[t])[0])] += 1
    _, states, _ = run(cfg)
    np.testing.assert_array_equal(np.asarray(states.own.extra.trans)[0], trans)


ROWS = [pytest.param(algorithm, spec, marks=[pytest.mark.slow] if spec != "riverswim" else [])
        for algorithm in ("psrl", "rlsvi")
        for spec in ("riverswim", "deepsea:size=10", "stochastic-chain:n_states=10")]


@pytest.mark.parametrize("algorithm,spec", ROWS)
def test_the_issues_rows_are_solved_within_4000_calls(algorithm, spec):
    """The acceptance rows: 10 runs from s0 with 4,000 calls, at least 9 solved (calls to
    solve, read at every episode, within the budget: the episodes from then on all have
    err <= 0.1 V*(s0)), with the defaults; fixed seed 0. CI runs RiverSwim; ``-m slow`` the
    DeepSea and stochastic-chain rows too."""
    from pgexplore.experiments import measures

    cfg = RunConfig(mdp=spec, algorithm=algorithm, runs=10, episodes=4000, sampling="start",
                    metrics=True, metrics_every=1, record_every=1, regret="full")
    program = prepare(cfg)
    v_star = float(program.rho @ program.optimum.V)
    _, _, curves = run(cfg)
    err, calls = np.asarray(curves["error"]), np.asarray(curves["calls"])
    solve = [measures.calls_to_solve(e, c, v_star) for e, c in zip(err, calls, strict=True)]
    assert sum(s <= 4000 for s in solve) >= 9, (spec, solve)


def test_psrl_draws_the_exact_posterior_where_s2a_is_small_and_the_stand_in_beyond():
    """``elsewhere = auto`` (the default) resolves to all where S^2 A <= 4,096 (the chain 40:
    3,200; the crossroads 20: 1,936) and to one beyond (the crossroads 50: 10,816; DeepSea 10:
    20,402) and under acts = stationary; a given value is kept; the exact posterior's tables
    hold (S, A, S) weights and no successor indices."""
    def resolved(mdp, **options):
        program = prepare(RunConfig(mdp=mdp, algorithm="psrl", runs=1, episodes=1,
                                    metrics=False, **options))
        return program.static.own.options.elsewhere

    assert resolved("stochastic-chain:n_states=40") == "all"
    assert resolved("crossroads:depth=20") == "all"
    assert resolved("crossroads:depth=50") == "one"
    assert resolved("deepsea:size=10") == "one"
    assert resolved("riverswim", acts="stationary") == "one"
    assert resolved("riverswim", elsewhere="one") == "one"
    assert resolved("deepsea:size=10", elsewhere="all") == "all"
    with pytest.raises(InvalidArgumentError, match="elsewhere = 'all' applies to acts"):
        RunConfig(mdp="riverswim", algorithm="psrl", acts="stationary", elsewhere="all")
    _, states, _ = run(RunConfig(mdp="riverswim", algorithm="psrl", runs=2, episodes=3,
                                 metrics=False))
    model = states.own.extra.model
    assert model.weights.shape == (2, 6, 2, 6) and model.succ.shape == (2, 6, 2, 0)
    np.testing.assert_allclose(np.asarray(model.weights).sum(-1), 1.0, rtol=1e-5)
