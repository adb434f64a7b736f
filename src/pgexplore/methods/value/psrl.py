"""``psrl``: posterior sampling for reinforcement learning (Osband, Russo and Van Roy 2013,
PSRL), tabular, on pgexplore's sampler.

Every K episodes (``resample_every``, default 1: each episode, as the paper) it samples
one MDP from the posterior. ``acts`` says how an episode acts on it:

- ``plan`` (the default; the paper's Algorithm 1): the sampled model's optimal H-step plan by
  backward induction (``backward_plan``; ``exact.horizon``'s recursion, discounted by the
  MDP's gamma, H the episode's horizon), step t acting greedily on Q with H - t steps to go.
  The policy the metrics score, pi_k, is the plan's first step (greedy on Q with H steps to
  go): the thesis' error (1.29) is that of a stationary policy, and this is what the
  reference figures in benchmarks/peers/ score. With K > 1 the episodes between samples act
  on the same model's plan (kept in the run's tables).
- ``stationary`` (pgexplore's earlier variant, not the paper's): value iteration on the
  sample (below) and one greedy policy for the whole episode (ties split evenly, as every
  value-based method's pi_k).

**Transitions.** The prior of each P(.|s, a) is Dirichlet(alpha0 1_S) over the S states with
alpha0 = ``prior_mass``/S (default mass 0.01, measured (benchmarks/exploration/LOG.md) against 0.1
and 1 on RiverSwim, DeepSea 10 and the stochastic chain 10: the smaller the mass, the sooner a
visited pair's model concentrates and the fewer calls to solve; TabulaRL's alpha0 = 1 per
state is mass S). The posterior after n(s, a, s') is Dirichlet(alpha0 + n(s, a, .)), drawn
by ``draw`` (``dirichlet``: ``johnk``, the default, Johnk's rejection method with an exact
fallback, 1/15 of the time of ``gamma`` at DeepSea 50, or ``gamma``, normalized Gamma draws:
the same distribution, other bits). ``elsewhere`` says how the mass of the S - K states no draw
has reached is drawn:

- ``all``: the exact posterior, Dirichlet(alpha0 + n(s, a, .)) over every state (S draws per
  pair; the plan is then a dense (S, A, S) contraction), as the paper and rlberry-research
  draw it;
- ``one``: the run's counts sit in the successor slots of the tables, so the sample is drawn
  in its aggregated form, exact by the Dirichlet's aggregation property: the masses of the K
  successor slots and of "elsewhere" are Dirichlet(alpha0 + n(s, a, k) for each slot, (S - K)
  alpha0); the elsewhere mass is then put on one state drawn uniformly, fresh for each (s, a)
  and sample, where the exact posterior spreads it as Dirichlet(alpha0 1_{S-K}) (the same
  mean, S A (K + 1) draws in place of S^2 A). A measured departure: at rlberry's prior mass 1
  it costs 4.5% (RiverSwim 6) and 20% (RiverSwim 12) regret against ``all``
  (docs/baselines.md); at mass 0.01 the exact draw is itself near one-hot;
- ``auto`` (the default): ``all`` where S^2 A <= ``config.PSRL_EXACT_ENTRIES`` (4,096:
  RiverSwim, the chains to 40 states, the crossroads to depth 20, the lock to horizon 11),
  ``one`` beyond, where the S^2 A draw would dominate the episode (benchmarks/RESULTS.md,
  "PSRL's exact posterior").

So the sampler's successor lists are not a prior the method is told: an unvisited pair's
sample puts almost all its mass on a random state, and the mass elsewhere falls as 1/(n + 1)
with visits.

**Rewards** (``rewards``): ``auto`` (the default) takes the table's r(s, a) on an MDP
without reward noise and, on one with noise, a Normal posterior per pair with known noise
precision tau (``noise_precision``, default 1, TabulaRL's) and prior N(mu0, 1/tau0)
(``reward_prior_mean`` 0, ``reward_prior_precision`` 1, TabulaRL's):
tau_n = tau0 + n tau, mu_n = (tau0 mu0 + tau sum r)/tau_n, and a sample r ~ N(mu_n, 1/tau_n).

**Planning** with ``acts = stationary`` reuses the optimistic backup with no bonus
(``optimism.optimistic_sweeps`` with c = 0 and the sampled probabilities as the model):
``sweeps`` sweeps (default H, the episode's horizon) of V(s) = max_a Q(s, a), warm-started
from the last plan's Q. The model's random numbers come from
the run's episode key (``value_based.PLAN_STREAM``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import PsrlConfig
from pgexplore.methods.value.dirichlet import dirichlet
from pgexplore.methods.value.family import act_greedy
from pgexplore.methods.value.optimism import MODEL, model_counts, optimistic_sweeps


class PsrlStatic(NamedTuple):
    every: int
    sweeps: int | None
    acts: str = "plan"
    elsewhere: str = "one"  # resolved: one or all (PsrlConfig.elsewhere_for)
    draw: str = "johnk"


class SampledModel(NamedTuple):
    """The model drawn at the last resample: weights (S, A, J) on successors succ (S, A, J)
    (``sample_model``'s K slots and the elsewhere state, J = K + 1; with ``elsewhere = all``
    weights (S, A, S) on every state and succ (S, A, 0), unused), mean rewards (S, A); kept
    so that K > 1 episodes act on one model's plan."""

    weights: jax.Array
    succ: jax.Array
    r: jax.Array


class PsrlTables(NamedTuple):
    """A PSRL run's own tables: the model's counts (``optimism.ModelCounts``' fields) and the
    last sampled model."""

    trans: jax.Array
    reward_sum: jax.Array
    model: SampledModel


def _tables(static, start=None) -> PsrlTables:
    counts = model_counts(static)
    S, A, K = counts.trans.shape
    spread = static.own.options.elsewhere == "all"
    model = SampledModel(np.zeros((S, A, S if spread else K + 1), np.float32),
                         np.zeros((S, A, 0 if spread else K + 1), np.int32),
                         np.zeros((S, A), np.float32))
    return PsrlTables(counts.trans, counts.reward_sum, model)


class PsrlParams(NamedTuple):
    alpha0: jax.Array  # prior mass / S
    mu0: jax.Array
    tau0: jax.Array
    tau: jax.Array


class Posterior(NamedTuple):
    """One run's posterior: Dirichlet concentrations of the K slots (S, A, K; 0 on padding)
    and of elsewhere (S, A); the mean rewards' Normal means and precisions (S, A)."""

    slots: jax.Array
    elsewhere: jax.Array
    mean: jax.Array
    precision: jax.Array


def real_slots(env) -> jax.Array:
    """(S, A, K) bool: the slots that hold a successor (padding repeats the last one with
    probability 0)."""
    return jnp.diff(env.succ_cdf, axis=-1, prepend=0.0) > 0


def posterior(trans, visits, reward_sum, real, n_states: int, p: PsrlParams) -> Posterior:
    """The posterior of the module docstring from the counts n(s, a, k) (S, A, K), n(s, a) and
    the reward sums."""
    slots = jnp.where(real, p.alpha0 + trans, 0.0)
    elsewhere = p.alpha0 * (n_states - real.sum(axis=-1))
    precision = p.tau0 + visits * p.tau
    return Posterior(slots, elsewhere, (p.tau0 * p.mu0 + p.tau * reward_sum) / precision, precision)


def sample_model(key, post: Posterior, n_states: int, draw: str):
    """One MDP from the posterior: weights (S, A, K + 1) of the slots and of elsewhere (a
    Dirichlet draw by the sampler ``draw``, ``dirichlet.DRAWS``), the elsewhere state (S, A),
    and mean rewards (S, A)."""
    k_p, k_j, k_r = jax.random.split(key, 3)
    conc = jnp.concatenate([post.slots, post.elsewhere[..., None]], axis=-1)
    weights = dirichlet(k_p, conc, draw)
    elsewhere = jax.random.randint(k_j, post.elsewhere.shape, 0, n_states)
    r = post.mean + jax.random.normal(k_r, post.mean.shape) / jnp.sqrt(post.precision)
    return weights, elsewhere, r


def sample_spread(key, st, env, real, n_states: int, p: PsrlParams, draw: str):
    """One MDP from the exact posterior, Dirichlet(alpha0 + n(s, a, .)) over all S states
    (``elsewhere = all``): weights (S, A, S) on every state (``backward_plan``'s succ None),
    and the rewards as ``sample_model`` draws them. S draws per pair: for small MDPs."""
    S = n_states
    post = posterior(st.extra.trans, st.visits, st.extra.reward_sum, real, S, p)
    k_p, _, k_r = jax.random.split(key, 3)
    A = post.mean.shape[1]
    s_i = jnp.arange(S)[:, None, None]
    a_i = jnp.arange(A)[None, :, None]
    conc = jnp.full((S, A, S), p.alpha0).at[s_i, a_i, env.succ].max(
        jnp.where(real, post.slots, p.alpha0))  # a padding slot repeats a real one: max keeps it
    weights = dirichlet(k_p, conc, draw)
    r = post.mean + jax.random.normal(k_r, post.mean.shape) / jnp.sqrt(post.precision)
    return weights, r


def plan_model(Q0, weights, elsewhere, r, env, sweeps: int, value=lambda Q: jnp.max(Q, axis=-1)):
    """The sampled model's optimal Q (S, A), unnormalized, by ``sweeps`` sweeps from Q0 (the
    optimistic backup with no bonus over the K slots plus the elsewhere state); ``value(Q)``
    -> V (S,) (default the greedy max; a policy's sum_a pi Q evaluates that policy)."""
    model_env = env._replace(succ=jnp.concatenate([env.succ, elsewhere[..., None]], axis=-1))
    ones = jnp.ones(r.shape, r.dtype)
    r_max = jnp.maximum(jnp.max(jnp.abs(r)), 1e-30)
    return optimistic_sweeps(Q0, value, weights, ones, model_env, 0.0, r_max, 0.0, sweeps,
                             "hoeffding", r)


def backward_plan(weights, succ, r, env, H: int) -> jax.Array:
    """The sampled model's H-step plan by backward induction (``exact.horizon``'s recursion on
    a sampled model, weights (S, A, J) on successors succ (S, A, J), or with succ None on every
    state, J = S, a dense contraction): (H, S, A), stages[k] the Q values, unnormalized and
    discounted by env.gamma, with k + 1 steps to go (Q_1 = r, Q_{k+1} = r + gamma sum_j w_j
    V_k(succ_j), V_k = max_a Q_k, terminal states worth 0)."""

    def back(V, _):
        ahead = weights @ V if succ is None else jnp.sum(weights * V[succ], axis=-1)
        Q = r + env.gamma * ahead
        return jnp.where(env.terminal, 0.0, jnp.max(Q, axis=-1)), Q

    return jax.lax.scan(back, jnp.zeros(r.shape[0], r.dtype), None, length=H)[1]


def _plan(static, params, states, n, keys):
    env, own, opts = params.env, params.own.extra, static.own.options
    real = real_slots(env)

    def draw(st, key):
        post = posterior(st.extra.trans, st.visits, st.extra.reward_sum, real, static.n_states,
                         own)
        weights, elsewhere, r = sample_model(key, post, static.n_states, opts.draw)
        return weights, elsewhere, static.own.rewards.of_sample(env.r, r)

    if opts.acts == "stationary":
        sweeps = opts.sweeps or static.max_horizon

        def one(st, key):
            return st._replace(table=plan_model(st.table, *draw(st, key), env, sweeps))

        plan_all = jax.vmap(one)
        if opts.every == 1:
            return plan_all(states, keys), None
        return jax.lax.cond(n % opts.every == 0, plan_all, lambda s, k: s, states, keys), None

    def resample(st, key):
        if opts.elsewhere == "all":
            weights, r = sample_spread(key, st, env, real, static.n_states, own, opts.draw)
            model = SampledModel(weights, st.extra.model.succ,
                                 static.own.rewards.of_sample(env.r, r))
        else:
            weights, elsewhere, r = draw(st, key)
            model = SampledModel(weights, jnp.concatenate([env.succ, elsewhere[..., None]],
                                                          axis=-1), r)
        return st._replace(extra=st.extra._replace(model=model))

    if opts.every == 1:
        states = jax.vmap(resample)(states, keys)
    else:
        states = jax.lax.cond(n % opts.every == 0, jax.vmap(resample), lambda s, k: s, states,
                              keys)
    m = states.extra.model
    spread = opts.elsewhere == "all"
    stages = jax.vmap(lambda w, j, r: backward_plan(w, None if spread else j, r, env,
                                                    static.max_horizon))(m.weights, m.succ, m.r)
    return states, stages


def prior_params(config: PsrlConfig, n_states: int) -> PsrlParams:
    """The priors of ``config`` (a PsrlConfig) as the posterior's numbers."""
    return PsrlParams(jnp.float32(config.prior_mass / n_states),
                      jnp.float32(config.reward_prior_mean),
                      jnp.float32(config.reward_prior_precision),
                      jnp.float32(config.noise_precision))


def _host(config, ctx, schedule) -> value_based.Host:
    if ctx.horizon is not None and config.acts != "plan":
        raise InvalidArgumentError(f"psrl acts = {config.acts!r} plans a discounted model; the "
                                   "finite setting acts on the H-step plan (acts = plan)")
    return value_based.Host(prior_params(config, ctx.n_states),
                            PsrlStatic(config.resample_every, config.sweeps, config.acts,
                                       config.elsewhere_for(ctx.n_states, ctx.n_actions), config.draw),
                            config.rewards)


METHOD = value_based.make_method("psrl", PsrlConfig, act_greedy,
                                value_based.Learner(MODEL.learn, _tables, MODEL.moves),
                                host=_host, plan=_plan, settings=("discounted", "finite"))
