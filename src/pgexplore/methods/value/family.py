"""The pieces the field's tabular value-based baselines share (``random``, ``qlearning``,
``ucb-q``, ``ucbvi``): an online episode on pgexplore's sampler, acting on a table of action
values and learning step by step, and the greedy policy the metrics evaluate.

Each runs on the same sampling models, schedule rows (one row = one call to the real reset;
the horizon H its preset gives, as Algorithm 1's rows have), per-episode keys, exact metrics
and results files as the policy-gradient methods, so that their curves compare call for call. The evaluated
policy pi_k of episode k is the greedy policy of the action values at the start of the
episode, ties split evenly (``greedy_policy``); ``random``'s is the uniform policy.
A method gives ``make_method`` how it acts (a probability row from the values of s), how it
learns (a ``Learner``: its step update, its own tables, how it moves; the model-based methods
share ``optimism.MODEL``), what its build reads from its config (a ``Host``), and optionally
how it plans at an episode's start and the policy it is evaluated by.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.engine.protocol import Built, Context, EpisodeOut, Method
from pgexplore.engine.resets import NOISE_AXES, real_reset
from pgexplore.engine.schedule import Schedule, episode_horizons
from pgexplore.policies import sample_from_cdf
from pgexplore.sampling.models import Counters
from pgexplore.sampling.tables import has_reward_noise, next_state, reward_scale


class ValueStatic(NamedTuple):
    """A value-based method's compiled choices: K, the successor slots of the tables, the
    method's own (``Host.options``: ucbvi's bonus, optimistic-npg's NpgStatic), and
    where a model-based method takes r(s, a): ``KNOWN`` (the table) or ``EMPIRICAL`` (learned
    from the rewards it draws; ``resolve_rewards``)."""

    successors: int = 1
    options: Any = None
    rewards: Any = None  # KnownRewards | EmpiricalRewards; set by the build


@dataclass(frozen=True)
class KnownRewards:
    """The table's r(s, a): a plan takes env.r, and nothing is learned from the draws."""

    learns = False

    def model(self, st) -> jax.Array | None:
        """The rewards a plan uses: None, the table's r."""
        return None

    def of_sample(self, known: jax.Array, sampled: jax.Array) -> jax.Array:
        """The rewards of a model drawn from a posterior: the table's."""
        return known


@dataclass(frozen=True)
class EmpiricalRewards:
    """Rewards learned from the draws: r-hat(s, a) = (sum of the drawn r) / max(n(s, a), 1)."""

    learns = True

    def model(self, st) -> jax.Array:
        return st.extra.reward_sum / jnp.maximum(st.visits, 1.0)

    def of_sample(self, known: jax.Array, sampled: jax.Array) -> jax.Array:
        """The rewards of a model drawn from a posterior: the drawn ones."""
        return sampled


KNOWN, EMPIRICAL = KnownRewards(), EmpiricalRewards()


def resolve_rewards(choice: str, env) -> KnownRewards | EmpiricalRewards:
    """A model-based method's ``rewards`` option as its piece: ``auto`` is ``EMPIRICAL`` on an
    MDP with reward noise (its rewards must be learned from draws) and ``KNOWN`` otherwise."""
    if choice == "auto":
        choice = "empirical" if has_reward_noise(env) else "known"
    return KNOWN if choice == "known" else EMPIRICAL


class ValueParams(NamedTuple):
    """start: the values' first entry (0, or V_max = r_max/(1 - gamma) for optimism); r_max =
    max |r|; the method's own numbers in ``extra``."""

    start: jax.Array
    r_max: jax.Array
    extra: Any


class ValueState(NamedTuple):
    """One run: ``table`` (S, A), what the policy is read from and evaluated (the action values;
    optimistic-npg's logits), visits n(s, a), the counters, and the method's own tables
    ``extra`` (ucb-q's Q, ucbvi's successor counts)."""

    table: jax.Array
    visits: jax.Array
    counters: Counters
    extra: Any


# A plan's random numbers (PSRL's model, RLSVI's noise) come from fold_in(episode key, this):
# a key that no other draw of the episode uses.
PLAN_STREAM = 0x504C414E


def greedy_policy(values: jax.Array) -> jax.Array:
    """The greedy policy of ``values`` (..., S, A): mass split evenly over the argmax ties."""
    best = values >= jnp.max(values, axis=-1, keepdims=True)
    return best / best.sum(axis=-1, keepdims=True)


def act_greedy(params, values: jax.Array) -> jax.Array:
    """The ``act`` of a method that acts greedily on its values (``greedy_policy`` of one row)."""
    return greedy_policy(values)


def greedy_np(theta: np.ndarray) -> np.ndarray:
    """``greedy_policy`` in float64 NumPy (a summary's final policy)."""
    best = theta >= theta.max(axis=-1, keepdims=True)
    return best / best.sum(axis=-1, keepdims=True)


def move(static, params, st: ValueState, s, a, u_s, alive):
    """The next state by the MDP's kernel (the successor slots' CDF)."""
    return next_state(params.env, s, a, u_s), st


def no_tables(static, start):
    """A method with no tables of its own beyond the values and visits."""
    return ()


class Learner(NamedTuple):
    """How a value method learns from its steps. learn(static, params, st, s, a, r, nxt, alive,
    t) -> st, before visits count the step (r as drawn, t the step's index in the episode, the
    finite setting's stage h = t); tables(static, start) -> its own tables
    ``ValueState.extra`` as NumPy (start: V_max = r_max/(1 - gamma)); moves(static, params, st,
    s, a, u_s, alive) -> (next state, st) (``move``: the kernel's draw; the model-based methods
    count the successor slot, ``optimism.MODEL``)."""

    learn: Callable
    tables: Callable = no_tables
    moves: Callable = move


class Host(NamedTuple):
    """What a value method's build reads from its config: ``extra``, its numbers
    (``ValueParams.extra``); ``options``, its compiled choices (``ValueStatic.options``);
    ``rewards``, its ``rewards`` option (``resolve_rewards``)."""

    extra: Any = ()
    options: Any = None
    rewards: str = "known"


class Policy(NamedTuple):
    """pi_k from the table: ``jax`` on (..., S, A) in the loop, ``numpy`` in float64 for the
    summary."""

    jax: Callable
    numpy: Callable


def uniform_policy(table):
    """pi(a|s) = 1/|A| whatever the table."""
    return jnp.full(table.shape, 1.0 / table.shape[-1], table.dtype)


def uniform_np(table: np.ndarray) -> np.ndarray:
    return np.full(table.shape, 1.0 / table.shape[-1])


GREEDY = Policy(greedy_policy, greedy_np)
UNIFORM = Policy(uniform_policy, uniform_np)


def value_steps(ctx: Context) -> float:
    """The discounted steps a value sums, so that V_max = r_max value_steps: 1/(1 - gamma), or
    in the finite setting sum_{t < H} gamma^t (H at gamma = 1)."""
    if ctx.horizon is None:
        return 1.0 / (1.0 - ctx.gamma)
    H, g = ctx.horizon, ctx.gamma
    return float(H if g == 1 else (1.0 - g**H) / (1.0 - g))


def make_method(name: str, config: type, act: Callable, learner: Learner, *,
                host: Callable = lambda config, ctx, schedule: Host(),
                plan: Callable | None = None, optimistic: bool = False,
                policy: Policy = GREEDY, settings: tuple = ("discounted",)) -> Method:
    """A value-based method: act(params, values_s) -> action probabilities (A,); how it learns
    (``Learner``); host(config, ctx, schedule) -> ``Host``, what its build reads from its
    config; plan(static, params, states, n, keys) -> (states, stages) for the R runs at episode
    n's start (keys (R,) the runs' own, fresh for the plan): ``stages`` None, and the episode
    acts on the table, or (R, H, S, A) with stages[:, k] the values with k + 1 steps to go
    (H = the schedule's longest episode), and step t of an episode of horizon h acts on
    stages[h - t - 1] (a non-stationary plan) and the table becomes stages[h - 1], the first
    step's; ``optimistic``: the table starts at V_max (else 0); pi_k = policy.jax(table)
    (``Policy``; default the greedy policy); ``settings``: ``Method.settings`` (in the finite
    setting pi_k is the plan's rule at each step, or the table's repeated H times)."""

    def init(static, params) -> ValueState:
        S, A = static.n_states, static.n_actions
        start = float(params.own.start) if optimistic else 0.0
        return ValueState(table=np.full((S, A), start, np.float32),
                          visits=np.zeros((S, A), np.float32),
                          counters=Counters(np.zeros((), np.int32), np.zeros((), np.int32)),
                          extra=learner.tables(static, float(params.own.start)))

    def one_run(static, params, st: ValueState, s0, u_action, u_next, eps, horizon, stages):
        env = params.env
        gamma = env.gamma
        noisy = has_reward_noise(env)

        def step(carry, x):
            st, s, alive, ret, discount, length = carry
            t, u_a, u_s, e = x
            alive = alive & ~env.terminal[s] & (t < horizon)
            values = st.table[s] if stages is None else stages[jnp.clip(horizon - t - 1, 0), s]
            a = sample_from_cdf(jnp.cumsum(act(params, values)), u_a)
            nxt, st = learner.moves(static, params, st, s, a, u_s, alive)
            r = env.r[s, a] + env.r_noise[s, a] * e if noisy else env.r[s, a]
            st = learner.learn(static, params, st, s, a, r, nxt, alive, t)
            st = st._replace(visits=st.visits.at[s, a].add(alive.astype(st.visits.dtype)))
            ret = ret + jnp.where(alive, discount * r, 0.0)
            discount = jnp.where(alive, discount * gamma, discount)
            length = length + alive.astype(jnp.int32)
            return (st, jnp.where(alive, nxt, s), alive, ret, discount, length), None

        H = static.max_horizon
        u_next = jnp.zeros(H, u_action.dtype) if u_next is None else u_next
        eps = jnp.zeros(H, u_action.dtype) if eps is None else eps
        carry = (st, s0, jnp.asarray(True), jnp.float32(0.0), jnp.float32(1.0), jnp.int32(0))
        (st, _, _, ret, _, length), _ = jax.lax.scan(step, carry,
                                                     (jnp.arange(H), u_action, u_next, eps))
        counters = Counters(st.counters.resets + 1, st.counters.steps + length)
        # the discounted setting's normalized return (1.11); the finite one's H-step sum
        scale = 1.0 if static.setting == "finite" else 1.0 - gamma
        return st._replace(counters=counters), scale * ret, length

    def episode(static, params, states: ValueState, row, noise, n):
        s0 = real_reset(static, params, noise, n)
        stages = None
        if plan is not None:  # plan at the episode's start; pi_k acts on the plan
            keys = jax.vmap(jax.random.fold_in, in_axes=(0, None))(noise.key, PLAN_STREAM)
            states, stages = plan(static, params, states, n, keys)
        if stages is not None:  # pi_k: the plan's first step
            states = states._replace(table=stages[:, row["horizon"] - 1])
        pis = jax.vmap(policy.jax)(states.table)
        if static.setting == "finite":  # pi_k (R, H, S, A): step t's rule, t = 0, ..., H - 1
            pis = (policy.jax(jnp.flip(stages, axis=1)) if stages is not None else
                   jnp.broadcast_to(pis[:, None], (pis.shape[0], static.max_horizon, *pis.shape[1:])))
        run = lambda st, nz, s, sg: one_run(static, params, st, s, nz.u_action,  # noqa: E731
                                            nz.u_next, nz.eps, row["horizon"], sg)
        states, ret, length = jax.vmap(run, in_axes=(0, NOISE_AXES, 0, 0))(states, noise, s0,
                                                                           stages)
        return states, EpisodeOut(ret, length, pis)

    def build(config, run, ctx: Context) -> Built:
        schedule = Schedule(episode_horizons(config.preset, ctx.gamma, np.arange(run.episodes),
                                             config.horizon))
        rm = reward_scale(ctx.env)
        start = float(np.float32(rm)) * value_steps(ctx)
        own = host(config, ctx, schedule)
        static = ValueStatic(int(ctx.env.succ.shape[2]), own.options,
                             resolve_rewards(own.rewards, ctx.env))
        return Built(schedule, static, ValueParams(jnp.float32(start), jnp.float32(rm), own.extra))

    return Method(name=name, config=config, init=init, episode=episode, build=build,
                  final_policy=policy.numpy, table=lambda state: state.table,
                  two_copies=lambda static: True, settings=settings)
