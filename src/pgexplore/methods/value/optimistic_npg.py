"""``optimistic-npg``: tabular optimistic natural policy gradient, i.e. optimistic policy mirror
descent on a softmax table (Shani, Efroni, Rosenberg and Mannor 2020, POMD; Cai, Yang, Jin and
Wang 2020, OPPO; Liu, Weisz, Gyorgy, Jin and Szepesvari 2023), in discounted form.

Every K episodes (``update_every``, default 1), before the episode:

1. **Optimistic evaluation** of the current policy pi_k = softmax(theta_k) on the empirical
   model of the run's counts (``optimism.optimistic_sweeps`` with V(s) = sum_a pi_k(a|s)
   Q(s, a)): Q-hat(s, a) = min(V_max, r + b + gamma sum_s' P-hat(s'|s, a) V(s')), V_max where
   n(s, a) = 0, with the Hoeffding bonus b = c V_max sqrt(L/n) or the Bernstein one
   (``bonus``). ``sweeps`` sweeps (default 20) warm-started from the last update's
   Q-hat, as ``ucbvi`` plans: over updates they track the moving policy's value rather than
   solve each evaluation exactly.
2. **The natural-gradient step.** For a tabular softmax the NPG step is mirror descent with
   the KL divergence (Kakade 2001; Agarwal et al. 2021, Lemma 15):

       pi_{k+1}(a|s) ∝ pi_k(a|s) exp(eta Q-hat_k(s, a)),  i.e.  theta_{k+1} = theta_k + eta Q-hat_k,

   with Q-hat in pgexplore's normalized values (1.11): (1 - gamma) Q-hat, in [0, r_max]. The
   step is per state; theta is re-centred (each row's maximum subtracted) after it, which
   leaves pi unchanged and keeps float32 logits small.

The episode is then sampled with pi_{k+1} from the s0-reset model (each call counted, as for
every method); its pairs' counts n(s, a) and n(s, a, s') enter the next evaluation.
Rewards (``rewards``, as UCBVI's): ``auto`` (the default) takes the table's
r(s, a) on an MDP without reward noise and the mean reward drawn at (s, a) on one with noise
(``reward_noise``), whose noise enters the variance width below through Var_r; ``known`` or
``empirical`` force either.

**eta.** ``step_schedule = "theory"``: the papers' constant eta = sqrt(2 ln A / U)/r_max for
U updates in the budget (POMD's sqrt(2 ln A/(H^2 K)) with Q in [0, H], here Q in [0, r_max]).
``constant`` (the default): ``step`` (default NPG_STEP = 30, measured in
docs/optimistic_npg.md). With a large eta each step is close to a policy-iteration step on the
optimistic model, softened: an action whose normalized Q-hat is 0.1 below its state's best
loses a factor e^-3 of probability in one step, and one 1 below (an unvisited pair's V_max
against a visited one's value near 0) a factor e^-30: a frontier pair is taken at once, small
differences only over several steps.
**Increasing steps** (``step_growth`` g, default 1.02): the k-th update's step is eta_k =
eta g^k, capped at 1e6 (``growing_step``). Policy mirror descent with geometrically increasing
steps (Lan 2022; Xiao 2022, Theorem 10, with g = 1/gamma; Johnson, Pike-Burke and Rebeschini
2023) converges linearly where a constant step converges sublinearly; here the later steps,
taken on a model whose counts have grown, weigh more than the early ones, so the policy commits
to what the optimistic model says once it has explored (at g = 1.02 the step doubles every 35
updates) instead of averaging the early models' Q-hats into its logits. g is one constant
rather than each MDP's 1/gamma (1.02 to 1.2 on the benchmark's rows): docs/optimistic_npg.md
measures both. ``step_growth = 1`` is the constant step; the ``theory`` schedule is the
papers' constant step and does not grow.
Because theta adds up every step, pi_{k+1} is greedy in the weighted *sum* of the optimistic
Q-hats, not the last one; each row's logits are re-centred and clipped from below at -``logit_floor``
(default 30: pi(a|s) >= e^-30 times the row's best), so a once-bad action comes back within a
bounded number of steps when it turns better (a large floor, 1e9, is the papers' plain step;
docs/optimistic_npg.md measures both).

**The target's variance width** (``variance_bonus`` c_v, default 0.3): the evaluation adds
c_v sqrt(2 L (Var_r + gamma^2 Var_{P-hat} V)/n), the leading term of the empirical-Bernstein
bound (Maurer and Pontil 2009) on the one-step target r + gamma V(s')
(``optimism.target_width``). Var_r is the drawn rewards' sample variance with one pseudo-draw of
variance r_max^2 (``reward_variance``; 0 where rewards are known). Where a pair's reward and
successor are deterministic the width is 0, so the tiny Hoeffding scale c keeps the
deterministic rows' fast exploration while a noisy reward or a random successor gets a sound
confidence width: with c alone a few unlucky draws of the stochastic chain's far reward stop
the run going right (docs/optimistic_npg.md).

**Entropy contraction** (``entropy`` tau, default 0: off): theta_{k+1} = (1 - eta tau)
theta_k + eta Q-hat_k, the logit form of entropy-regularized NPG (Cen, Cheng, Chen, Wei and Chi
2021: pi_{k+1} ∝ pi_k^{1 - eta tau} exp(eta Q)), with the unregularized Q-hat in place of the
soft Q_tau (the entropy's own value is left out of the evaluation). Old steps fade at rate
1 - eta tau, so a commitment made on an early, wrong model is forgotten in about 1/(eta tau)
updates; it also leaves every row soft at logit gaps Q-gap/tau, which on long chains costs
more than it saves (benchmarks/exploration/LOG.md: at eta 40, crossroads 50's regret 0.74
without it, 35.8 with tau 2e-4).

**Posterior critic** (``critic = "posterior"``; default ``optimistic``): the step is taken
against Q^{pi_k} evaluated, with no bonus, on one model drawn from PSRL's posterior of the
run's counts (``psrl.posterior``; Dirichlet prior mass ``prior_mass``, PSRL's Normal reward
prior), a fresh draw each update from the plan stream: Thompson-sampled policy optimization.
Measured against the optimistic critic in docs/optimistic_npg.md and not the default.

**Log barrier** (``barrier`` lambda, default 0): the log barrier of (4.1),
lambda/(S A) sum log pi, in each state's step as its gradient in pi, lambda/(A pi_k(a|s)),
added to Q-hat (the barrier linearized at pi_k, as mirror descent linearizes the objective; pi
floored at 1e-6). Dann, Wei and Zimmert (2023) regularize policy optimization with one.

**The finite setting** (``setting = finite``): POMD's and OPPO's own form, a softmax table per
step, theta (H, S, A). Before each K-th episode, the optimistic evaluation of the current
non-stationary policy by backward induction on the empirical model (``ucbvi.stage_plan`` with
the policy's rules: Q_h = min(H r_max, r + b + gamma sum_s' P-hat V_{h+1}), V_h(s) = sum_a
pi_h(a|s) Q_h(s, a), V_H = 0), then the mirror-descent step at every stage, theta_h <- theta_h
+ eta Q_h / H (Q_h / H in [0, r_max], so eta means what it means in the discounted form, and
the ``theory`` step sqrt(2 ln A / U)/r_max is POMD's sqrt(2 ln A/(H^2 K)) on Q in [0, H]),
re-centred and floored per row as above; step h of the episode acts with pi_h. The bonus is
UCBVI's finite one, c H r_max L sqrt(1/n) (``bernstein``: its first two terms), with c =
``stage_bonus_scale`` (default UCBVI_STAGE_SCALE, as ``ucbvi``'s; docs/baselines.md), plus the
target's variance width (c_v, as above). Departures from POMD/OPPO: OPPO's bonus is on rewards
and transitions with its own constants, and both clip Q_h at H - h + 1 rather than H. The
posterior critic and ``sweeps`` are the discounted form's and are refused there.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.exact import softmax
from pgexplore.methods.value import family as value_based
from pgexplore.methods.value.config import (
    BARRIER_FLOOR,
    NPG_DELTA,
    NPG_LOGIT_FLOOR,
    NPG_STEP_CAP,
    UCBVI_STAGE_SCALE,
    OptimisticNpgConfig,
    PsrlConfig,
    check_setting_keys,
)
from pgexplore.methods.value.optimism import (
    count_successor,
    learn_reward,
    model_rewards,
    optimistic_sweeps,
)
from pgexplore.methods.value.psrl import (
    PsrlParams,
    plan_model,
    posterior,
    prior_params,
    real_slots,
    sample_model,
)
from pgexplore.methods.value.ucbvi import stage_plan
from pgexplore.policies import softmax_policy
from pgexplore.sampling.tables import reward_scale


class NpgStatic(NamedTuple):
    critic: str      # optimistic | posterior
    bonus: str
    sweeps: int
    every: int
    barrier: bool
    variance: bool   # the target's variance width in the evaluation (variance_bonus > 0)
    entropy: bool    # the entropy contraction of the logits (entropy > 0)
    growth: bool     # eta_k = eta g^k (step_growth > 1, the constant schedule's eta)


class NpgParams(NamedTuple):
    step: jax.Array      # eta
    bonus: jax.Array     # c
    log_term: jax.Array  # L = ln(5 S A T/delta)
    barrier: jax.Array   # lambda
    floor: jax.Array     # the logit floor
    variance: jax.Array  # c_v of the variance width
    reward_prior: jax.Array  # v0: the rewards' prior variance, one pseudo-draw (r_max^2)
    posterior: PsrlParams    # the posterior critic's priors (psrl's)
    entropy: jax.Array       # tau
    growth: jax.Array        # g


class NpgStageTables(NamedTuple):
    """The finite setting's tables: successor counts (S, A, K), the stage logits theta (H, S,
    A; theta[j] the rule with j + 1 steps to go) and the reward sums as ``NpgTables``'."""

    trans: jax.Array
    theta: jax.Array
    reward_sum: jax.Array
    reward_sq: jax.Array


class NpgTables(NamedTuple):
    """One run's own tables: successor counts n(s, a, k) (S, A, K), the last optimistic
    evaluation Q-hat (S, A, unnormalized; the next one's warm start), the sums of the rewards
    drawn and of their squares (S, A)."""

    trans: jax.Array
    q: jax.Array
    reward_sum: jax.Array
    reward_sq: jax.Array


def optimistic_q(Q0, pi, trans, visits, env, c, r_max, log_term, sweeps: int,
                 bonus: str = "hoeffding", r=None, variance=None) -> jax.Array:
    """Q-hat^{pi} (S, A), unnormalized: ``sweeps`` optimistic policy-evaluation sweeps of pi
    (S, A) from Q0 (module docstring, step 1)."""
    return optimistic_sweeps(Q0, lambda Q: jnp.sum(pi * Q, axis=-1), trans, visits, env, c,
                             r_max, log_term, sweeps, bonus, r, variance)


def reward_variance(reward_sum, reward_sq, visits, prior) -> jax.Array:
    """Var_r (S, A): the drawn rewards' sum of squared deviations plus one pseudo-draw of
    variance ``prior``, over n + 1 (a single draw's variance is then prior/2, not 0)."""
    n = jnp.maximum(visits, 1.0)
    m2 = jnp.maximum(reward_sq - reward_sum * reward_sum / n, 0.0)
    return (m2 + prior) / (visits + 1.0)


def learn_reward_moments(static, params, st, s, a, r, nxt, alive, t):
    """The value-based ``learn``: ``optimism.learn_reward`` (the sum of the drawn rewards), and
    where rewards are learned the sum of their squares."""
    st = learn_reward(static, params, st, s, a, r, nxt, alive, t)
    if not static.own.rewards.learns:
        return st
    t = st.extra
    return st._replace(extra=t._replace(
        reward_sq=t.reward_sq.at[s, a].add(jnp.where(alive, r * r, 0.0))))


def npg_step(theta, q_norm, eta, barrier=None, floor=NPG_LOGIT_FLOOR, tau=None) -> jax.Array:
    """(1 - eta tau) theta + eta (Q-hat_norm + lambda/(A pi_theta)), re-centred per row and
    clipped at -floor (module docstring, step 2); barrier None: no barrier term; tau None: no
    entropy contraction; (S, A)."""
    step = q_norm
    if barrier is not None:
        pi = softmax_policy(theta)
        step = step + barrier / (theta.shape[-1] * jnp.maximum(pi, BARRIER_FLOOR))
    new = (theta if tau is None else (1.0 - eta * tau) * theta) + eta * step
    return jnp.maximum(new - jnp.max(new, axis=-1, keepdims=True), -floor)


def growing_step(eta, growth, k) -> jax.Array:
    """eta_k = min(eta g^k, NPG_STEP_CAP) at the k-th update (module docstring, **eta**)."""
    return jnp.minimum(eta * growth ** jnp.asarray(k, jnp.float32), NPG_STEP_CAP)


def _act(params, logits):
    return softmax_policy(logits)


def _variance(static, params, st):
    """The ``variance`` argument of the evaluation: (c_v, Var_r), or None when c_v = 0."""
    if not static.own.options.variance:
        return None
    own = params.own.extra
    var_r = (reward_variance(st.extra.reward_sum, st.extra.reward_sq, st.visits,
                             own.reward_prior) if static.own.rewards.learns else 0.0)
    return own.variance, var_r


def _eta(opts, own, n) -> jax.Array:
    """The step of the update at episode n: eta g^k at the k-th update (k = n // K) under
    ``step_growth``, else eta."""
    if opts.growth:
        return growing_step(own.extra.step, own.extra.growth, n // opts.every)
    return own.extra.step


def _step(theta, q_norm, eta, opts, own) -> jax.Array:
    """``npg_step`` with the method's barrier, logit floor and entropy contraction."""
    return npg_step(theta, q_norm, eta, own.extra.barrier if opts.barrier else None,
                    own.extra.floor, own.extra.entropy if opts.entropy else None)


def _every(opts, n, update, *operands):
    """update(*operands) every K-th episode (K = ``update_every``), else the first operand."""
    if opts.every == 1:
        return update(*operands)
    return jax.lax.cond(n % opts.every == 0, update, lambda *ops: ops[0], *operands)


def _stage_plan(static, params, states, n, keys):
    """The finite setting (module docstring): every K-th episode the stage evaluation and the
    step of every stage; the plan's stages are the logits."""
    opts, own, env = static.own.options, params.own, params.env
    eta = _eta(opts, own, n)

    def one(st):
        theta = st.extra.theta
        q = stage_plan(st.extra.trans, st.visits, env, own.extra.bonus, own.r_max,
                       own.extra.log_term, static.max_horizon, opts.bonus,
                       model_rewards(static, st), softmax_policy(theta),
                       _variance(static, params, st))
        theta = _step(theta, q * (own.r_max / own.start), eta, opts, own)  # Q_h / H
        return st._replace(extra=st.extra._replace(theta=theta))

    states = _every(opts, n, jax.vmap(one), states)
    return states, states.extra.theta


def _plan(static, params, states, n, keys):
    """Every K-th episode: optimistic evaluation of pi_k, then the NPG step, for the R runs."""
    if static.setting == "finite":
        return _stage_plan(static, params, states, n, keys)
    opts, own, env = static.own.options, params.own, params.env
    eta = _eta(opts, own, n)

    def one(st, key):
        pi = softmax_policy(st.table)
        if opts.critic == "posterior":
            q = posterior_q(key, st.extra.q, pi, st, env, static, own.extra.posterior,
                            opts.sweeps)
        else:
            q = optimistic_q(st.extra.q, pi, st.extra.trans, st.visits, env, own.extra.bonus,
                             own.r_max, own.extra.log_term, opts.sweeps, opts.bonus,
                             model_rewards(static, st), _variance(static, params, st))
        logits = _step(st.table, (1.0 - env.gamma) * q, eta, opts, own)
        return st._replace(table=logits, extra=st.extra._replace(q=q))

    return _every(opts, n, jax.vmap(one), states, keys), None


def posterior_q(key, Q0, pi, st, env, static, prior: PsrlParams, sweeps: int) -> jax.Array:
    """Q^{pi} (S, A), unnormalized, on one model drawn from PSRL's posterior of the run's counts
    (``psrl.posterior``, ``psrl.sample_model`` with the ``gamma`` draw; the table's r where
    rewards are known):
    ``sweeps`` policy-evaluation sweeps from Q0, no bonus."""
    post = posterior(st.extra.trans, st.visits, st.extra.reward_sum, real_slots(env),
                     static.n_states, prior)
    weights, elsewhere, r = sample_model(key, post, static.n_states, "gamma")
    r = static.own.rewards.of_sample(env.r, r)
    return plan_model(Q0, weights, elsewhere, r, env, sweeps,
                      lambda Q: jnp.sum(pi * Q, axis=-1))


def _step_size(config, ctx, schedule) -> float:
    if config.step_schedule == "constant":
        return config.step
    updates = math.ceil(schedule.episodes / config.update_every)
    return math.sqrt(2.0 * math.log(ctx.n_actions) / updates) / reward_scale(ctx.env)


def _params(config, ctx, schedule) -> NpgParams:
    S, A = ctx.n_states, ctx.n_actions
    steps = schedule.episodes * schedule.max_horizon
    c = config.bonus_scale
    if ctx.horizon is not None:
        c = UCBVI_STAGE_SCALE if config.stage_bonus_scale is None else config.stage_bonus_scale
    return NpgParams(jnp.float32(_step_size(config, ctx, schedule)),
                     jnp.float32(c),
                     jnp.float32(math.log(5 * S * A * steps / NPG_DELTA)),
                     jnp.float32(config.barrier), jnp.float32(config.logit_floor),
                     jnp.float32(config.variance_bonus),
                     jnp.float32(reward_scale(ctx.env) ** 2),
                     prior_params(PsrlConfig(prior_mass=config.prior_mass), S),
                     jnp.float32(config.entropy), jnp.float32(config.step_growth))


def _tables(static, start) -> NpgTables | NpgStageTables:
    S, A = static.n_states, static.n_actions
    if static.setting == "finite":  # every stage's logits at 0, the uniform rule
        return NpgStageTables(np.zeros((S, A, static.own.successors), np.float32),
                              np.zeros((static.max_horizon, S, A), np.float32),
                              np.zeros((S, A), np.float32), np.zeros((S, A), np.float32))
    return NpgTables(np.zeros((S, A, static.own.successors), np.float32),
                     np.full((S, A), start, np.float32), np.zeros((S, A), np.float32),
                     np.zeros((S, A), np.float32))


def _static(config) -> NpgStatic:
    return NpgStatic(config.critic, config.bonus, config.sweeps,
                     config.update_every, config.barrier > 0, config.variance_bonus > 0,
                     config.entropy > 0,
                     config.step_growth > 1 and config.step_schedule == "constant")


def _host(config, ctx, schedule) -> value_based.Host:
    check_setting_keys("optimistic-npg", config, ctx.horizon is not None,
                       (("bonus_scale", "stage_bonus_scale"),), ("sweeps", "critic"))
    return value_based.Host(_params(config, ctx, schedule), _static(config), config.rewards)


# The logits (the state's ``table``) start at 0, the uniform policy; its Q-hat table (in
# ``_tables``) starts at V_max.
METHOD = value_based.make_method(
    "optimistic-npg", OptimisticNpgConfig, _act,
    value_based.Learner(learn_reward_moments, _tables, count_successor), host=_host, plan=_plan,
    policy=value_based.Policy(softmax_policy, softmax), settings=("discounted", "finite"))
