"""``pg`` and ``phased``: Algorithm 1 (policy gradient from the s0-reset model) and Algorithm 2
(its phased doubling schedule, restarts from the floor-safe point, anytime regret).

One episode: pi_k = softmax(theta) (4.2), one trajectory from the real reset, one estimate of
grad L_lambda (section 4.3, ``estimators``), summed into a minibatch (4.13) and applied by the
row's step rule (``algorithms.steps``). The schedule (``algorithms.schedules``) holds alpha_k,
H^k, lambda_k and the restarts. ``make_method`` takes the task reward as a parameter:
``pg_bonus`` is this method with a count bonus added to r.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.algorithms.metrics import pairwise_sum
from pgexplore.algorithms.options import number, one_of, option, positive_int
from pgexplore.algorithms.protocol import Built, Context, EpisodeOut, Method
from pgexplore.algorithms.resets import NOISE_AXES, real_reset
from pgexplore.algorithms.schedules import (
    KIND_ESTIMATE,
    Schedule,
    StepRule,
    pg_schedule,
    phased_schedule,
)
from pgexplore.algorithms.steps import Optimizer, fresh, init_optimizer, safe_theta, update
from pgexplore.errors import InvalidArgumentError
from pgexplore.estimators.estimators import (
    CriticState,
    EstimatorParams,
    EstimatorSpec,
    estimate,
)
from pgexplore.estimators.returns import discounted_returns
from pgexplore.exact.gradients import softmax
from pgexplore.policies import policy_cdf, softmax_policy
from pgexplore.sampling.models import Counters
from pgexplore.sampling.rollout import Trajectory, drawn_rewards, rollout_from_uniforms, truncate


class TaskReward(NamedTuple):
    """A reward the policy learns from in place of the MDP's r, built from what the run saw:
    init(S) -> counts (NumPy, what it carries), reward(r, counts, terminal, scale) -> (S, A)
    and observe(counts, traj) -> counts after an episode."""

    init: Callable
    reward: Callable
    observe: Callable


@dataclass(frozen=True)
class PGStatic:
    """pg's compiled choices. spec: the estimator (section 4.3). restarts: the schedule has
    restart rows (the epsilon_pp mixing is compiled in); truncates: some row's H^k is below
    the maximum (trajectories are cut to it); accumulates: some update sums several episodes
    (4.13); normalizes: some update follows the ``rms`` rule."""

    spec: EstimatorSpec
    restarts: bool = True
    truncates: bool = True
    accumulates: bool = False
    normalizes: bool = False


class PGParams(NamedTuple):
    """pg's numbers: the estimator's (beta, td_lambda, critic_lr, baseline window; lambda_
    comes per row) and the task reward's scale (pg-bonus's c r_max; 0 for the MDP's r)."""

    estimator: EstimatorParams
    reward_scale: jax.Array


class PGState(NamedTuple):
    """One run of pg: theta (S, A), the critic (the running baseline or TD critic), the
    counters, the step rule's state, and the task reward's counts (none, (), for the MDP's r:
    a zero-size leaf lost its run sharding across chunks and so compiled the chunk twice)."""

    theta: jax.Array
    critic: CriticState
    counters: Counters
    opt: Optimizer
    counts: Any


def discounted_return(traj: Trajectory, gamma: jax.Array, spec: EstimatorSpec) -> jax.Array:
    """(1 - gamma) sum_t gamma^t r_t, the episode's normalized return.

    For the REINFORCE estimators it is Q-hat_0, computed by the same call as theirs, which
    XLA then computes once (measured: the separate sum over t cost about 1.8 ns per step of
    REINFORCE at R = 100); the others sum over t.
    """
    if spec.name in ("reinforce", "reinforce-baseline"):
        return discounted_returns(traj, gamma)[0]
    t = jnp.arange(traj.rewards.shape[0], dtype=traj.rewards.dtype)
    return (1.0 - gamma) * jnp.sum(gamma**t * traj.rewards)


def init(static, params) -> PGState:
    """theta = 0 (uniform), a zero critic and counters, a fresh step rule."""
    S, A, own = static.n_states, static.n_actions, static.own
    f32 = np.float32
    return PGState(theta=np.zeros((S, A), f32),
                   critic=CriticState(np.zeros(S, f32), np.zeros(S, f32)),
                   counters=Counters(np.zeros((), np.int32), np.zeros((), np.int32)),
                   opt=init_optimizer(S, A, own.accumulates, False), counts=())


# ---- options ---------------------------------------------------------------------------

# The thesis as written: REINFORCE (4.10), one trajectory per decaying step (Theorem 5.1),
# the barrier (4.1) at every state, the running baseline over every visit.
THESIS = {"estimator": "reinforce", "step_rule": "decay", "minibatch": 1, "barrier_states": "all",
          "baseline_window": 0}


@dataclass(frozen=True)
class PGConfig:
    """Algorithm 1's options: the estimator of section 4.3, the step rule (Theorem 5.1's
    decaying alpha_k or the ``rms`` rule), the minibatch M of (4.13), H, lambda of (4.1) and the
    restart floor epsilon_pp. A None is filled in by the preset (``PRESETS``, ``resolved``) or
    by the formula the thesis gives for it."""

    estimator: str | None = option(None, "reinforce | reinforce-baseline | actor-critic | nstep | "
                                          "td-lambda | npg (default: the preset's)")
    baseline: str = option("running", "reinforce-baseline: constant | running | critic")
    baseline_window: int | None = option(None, "running baseline (4.12): the mean of a state's "
                                               "returns weighs its earlier visits as at most W "
                                               "(0: every visit)")
    nstep: int = option(3, "n of the nstep estimator")
    td_lambda: float = option(0.9, "lambda of TD(lambda)")
    critic_lr: float = option(0.1, "critic step size in [0, 1]")
    beta: float = option(1.0, "truncation beta of (4.10)")
    preset: str = option("practical", "theory | practical schedules")
    step_size: float | None = option(None, "C_alpha (decay), alpha (--constant-step) or the step "
                                           "length (rms)")
    constant_step: bool = option(False, "constant step size (decay rule)")
    step_rule: str | None = option(None, "decay (Thm 5.1) | rms (running-scale step)")
    minibatch: int | None = option(None, "trajectories per update, (4.13)")
    horizon: int | None = option(None, "constant trajectory length H")
    lambda_: float | None = option(None, "regularization lambda of (4.1) (default: Corollary 5.4's "
                                         "formula from the mismatch coefficient)")
    epsilon_pp: float | None = option(None, "restart floor on pi (default 1/(2|A|))")
    barrier_states: str | None = option(None, "where the log barrier (4.1) applies: all | "
                                              "unrewarded (no positive return seen there yet)")

    PRESETS: ClassVar[dict] = {"theory": THESIS, "practical": THESIS}

    def __post_init__(self) -> None:
        from pgexplore.algorithms.schedules import RULES
        from pgexplore.estimators.estimators import BARRIER_STATES, BASELINES, ESTIMATORS

        if self.estimator is not None:
            one_of("estimator", self.estimator, ESTIMATORS)
        one_of("baseline", self.baseline, BASELINES)
        one_of("preset", self.preset, ("theory", "practical"))
        if self.step_rule is not None:
            one_of("step_rule", self.step_rule, RULES)
        if self.barrier_states is not None:
            one_of("barrier_states", self.barrier_states, BARRIER_STATES)
        positive_int("baseline_window", self.baseline_window, 0, optional=True)
        positive_int("nstep", self.nstep)
        positive_int("minibatch", self.minibatch, optional=True)
        positive_int("horizon", self.horizon, optional=True)
        number("td_lambda", self.td_lambda, 0, 1)
        number("critic_lr", self.critic_lr, 0, 1)
        number("beta", self.beta, 0, 1)
        number("step_size", self.step_size, 0, lo_open=True, optional=True)
        number("lambda", self.lambda_, 0, optional=True)
        number("epsilon_pp", self.epsilon_pp, 0, 1, optional=True)
        if self.constant_step and self.step_size is None:
            raise InvalidArgumentError("constant_step = true needs a step_size")

    def preset_values(self) -> dict:
        return self.PRESETS[self.preset]

    def resolved(self):
        """The choices left open (None) filled in by the preset; a given value always wins."""
        fill = self.preset_values()
        return replace(self, **{k: v for k, v in fill.items() if getattr(self, k) is None})


@dataclass(frozen=True)
class PhasedConfig(PGConfig):
    """Algorithm 2's options: Algorithm 1's and the first phase's length T_0."""

    t0: int = option(1, "Algorithm 2's first phase length T_0")

    def __post_init__(self) -> None:
        super().__post_init__()
        positive_int("t0", self.t0)


def make_method(name: str, schedule: Callable, config: type, task: TaskReward | None = None
                ) -> Method:
    """Policy gradient on the schedule ``schedule(config, rule)`` learning from the MDP's
    reward, or from ``task``'s (its return is still recorded under the MDP's reward)."""

    def start(static, params) -> PGState:
        state = init(static, params)
        return state if task is None else state._replace(counts=task.init(static.n_states))

    def one_run(static, params, st: PGState, noise, pi, s0, row):
        own, env = static.own, params.env
        task_env = env if task is None else env._replace(
            r=task.reward(env.r, st.counts, env.terminal, params.own.reward_scale))
        traj = rollout_from_uniforms(task_env, policy_cdf(pi), s0, noise.u_action, noise.u_next,
                                     noise.eps)
        if own.truncates:
            traj = truncate(traj, row["horizon"])
        est_params = params.own.estimator._replace(lambda_=row["lambda_"])
        grad, critic = estimate(traj, st.theta, st.critic, env.terminal, env.gamma,
                                static.max_horizon, own.spec, est_params)
        theta, opt = update(st.theta, st.opt, grad, row["alpha"], row["apply"], row["normalize"],
                            accumulates=own.accumulates, normalizes=own.normalizes)
        counters = Counters(st.counters.resets + 1, st.counters.steps + traj.length)
        st = PGState(theta, critic, counters, opt, st.counts)
        if task is None:
            return st, discounted_return(traj, env.gamma, own.spec), traj.length
        return (st._replace(counts=task.observe(st.counts, traj)),
                true_return(traj, env, noise.eps), traj.length)

    def episode(static, params, states: PGState, row, noise, n):
        if static.own.restarts:  # Algorithm 2 line 9: theta to the floor-safe point
            restart = lambda st: st._replace(theta=safe_theta(st.theta, row["floor"]),  # noqa: E731
                                             opt=fresh(st.opt))
            states = jax.lax.cond(row["restart"], jax.vmap(restart), lambda st: st, states)
        pi = jax.vmap(softmax_policy)(states.theta)
        s0 = real_reset(static, params, noise, n)
        run = lambda st, nz, p, s: one_run(static, params, st, nz, p, s, row)  # noqa: E731
        states, ret, length = jax.vmap(run, in_axes=(0, NOISE_AXES, 0, 0))(states, noise, pi, s0)
        return states, EpisodeOut(ret, length, pi)

    def policy(static, params, states):
        # pi_k is softmax(theta) of the carried state unless a restart row changes theta first.
        return None if static.own.restarts else jax.vmap(softmax_policy)(states.theta)

    return Method(name=name, config=config, init=start, episode=episode, policy=policy,
                  build=lambda config, ctx: build(config, ctx, schedule),
                  final_policy=softmax, two_copies=lambda static: static.own.normalizes)


def true_return(traj: Trajectory, env, eps: jax.Array | None) -> jax.Array:
    """The episode's normalized return under the MDP's reward as drawn (``drawn_rewards``),
    whatever reward the step optimizes (a fixed-order sum: the same bits under either of XLA's
    CPU emitters)."""
    t = jnp.arange(traj.rewards.shape[0], dtype=traj.rewards.dtype)
    r_true = drawn_rewards(env, traj, eps)
    return (1.0 - env.gamma) * pairwise_sum(env.gamma**t * r_true)


# ---- host side: a config into the schedule and the numbers ------------------------------

def epsilon_pp(config, n_actions: int) -> float:
    """The restart floor epsilon_pp: the config's, or 1/(2|A|) (Corollary 5.4)."""
    return config.epsilon_pp if config.epsilon_pp is not None else 1.0 / (2 * n_actions)


def lambda_(config, ctx: Context) -> float | None:
    """The config's lambda; else None (the formula) where V* is known, 0 where it is not."""
    return config.lambda_ if config.lambda_ is not None or ctx.exact else 0.0


def step_rule(config, ctx: Context, step_size: float | None = None) -> StepRule:
    """The rule of Algorithms 1 and 2, and of Algorithm 5's final stage; ``step_size`` is the
    method's default for the config's step_size."""
    res = config.resolved()
    size = config.step_size if config.step_size is not None else (
        step_size if res.step_rule == "rms" else None)
    return StepRule(preset=config.preset, gamma=ctx.gamma, n_states=ctx.n_states,
                    mismatch=ctx.mismatch, step_size=size, constant_step=config.constant_step,
                    horizon=config.horizon, lambda_=lambda_(config, ctx), rule=res.step_rule,
                    batch=res.minibatch, floor=epsilon_pp(config, ctx.n_actions))


def estimator_spec(config, schedule: Schedule) -> EstimatorSpec:
    """The estimator of the config; the lambda = 0 test is compiled in only where some row
    has lambda = 0."""
    res = config.resolved()
    return EstimatorSpec(name=res.estimator, baseline=config.baseline, n=config.nstep,
                         skip_zero_lambda=bool((schedule.lambda_ == 0).any()),
                         barrier_states=res.barrier_states)


def estimator_params(config) -> EstimatorParams:
    return EstimatorParams(beta=config.beta, td_lambda=config.td_lambda,
                           critic_lr=config.critic_lr,
                           baseline_window=float(config.resolved().baseline_window))


def pg_static(config, schedule: Schedule, **extra: Any) -> PGStatic:
    """pg's static choices for ``schedule``: branches the schedule never takes are left out of
    the program (compile time): the restart mixing when only row 0 (where theta = 0, which
    the mixing leaves as it is) restarts, the cut to H^k when every row samples the full
    maximum, the minibatch sum and the rms scale where unused."""
    gradient_rows = schedule.kind != KIND_ESTIMATE
    return PGStatic(spec=estimator_spec(config, schedule),
                    restarts=bool(schedule.restart[1:].any()),
                    truncates=bool((schedule.horizon < schedule.max_horizon).any()),
                    accumulates=bool((~schedule.apply & gradient_rows).any()),
                    normalizes=bool(schedule.normalize.any()), **extra)


def algorithm_1(config, rule: StepRule) -> Schedule:
    return pg_schedule(config.episodes, rule)


def algorithm_2(config, rule: StepRule) -> Schedule:
    return phased_schedule(config.episodes, rule, config.t0)


def build(config, ctx: Context, schedule: Callable, step_size: float | None = None,
          reward_scale: float = 0.0) -> Built:
    sched = schedule(config, step_rule(config, ctx, step_size))
    return Built(sched, pg_static(config, sched),
                 PGParams(estimator_params(config), jnp.float32(reward_scale)))


PG = make_method("pg", algorithm_1, PGConfig)
PHASED = make_method("phased", algorithm_2, PhasedConfig)
