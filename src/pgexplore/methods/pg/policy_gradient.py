"""``pg`` and ``phased``: Algorithm 1 (policy gradient from the s0-reset model) and Algorithm 2
(its phased doubling schedule, restarts from the floor-safe point, anytime regret).

One episode: pi_k = softmax(theta) (4.2), one trajectory from the real reset, one estimate of
grad L_lambda (section 4.3, ``estimators``), summed into a minibatch (4.13) and applied by the
row's step rule (``methods.pg.steps``). The schedule (``methods.pg.schedule``) holds alpha_k,
H^k, lambda_k and the restarts. ``make_method`` takes the task reward as a parameter:
``pg_bonus`` is this method with a count bonus added to r.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.engine.metrics import pairwise_sum
from pgexplore.engine.protocol import Built, Context, EpisodeOut, Method
from pgexplore.engine.resets import NOISE_AXES, real_reset
from pgexplore.estimators.estimators import (
    CriticState,
    EstimatorParams,
    EstimatorSpec,
    estimate,
)
from pgexplore.estimators.returns import discounted_returns
from pgexplore.exact.gradients import softmax
from pgexplore.methods.pg.config import PGConfig, PhasedConfig
from pgexplore.methods.pg.schedule import (
    KIND_ESTIMATE,
    PgSchedule,
    algorithm_1,
    algorithm_2,
    step_rule,
)
from pgexplore.methods.pg.steps import (
    Optimizer,
    UpdateRule,
    fresh,
    init_optimizer,
    safe_theta,
    update,
)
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
    the maximum (trajectories are cut to it); update: what its updates compile in (some sums
    several episodes (4.13), some follows the ``rms`` rule)."""

    spec: EstimatorSpec
    restarts: bool
    truncates: bool
    update: UpdateRule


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
    if spec.estimator.return_is_first_target:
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
                   opt=init_optimizer(S, A, own.update), counts=())






def make_method(name: str, schedule: Callable, config: type, task: TaskReward | None = None
                ) -> Method:
    """Policy gradient on the schedule ``schedule(config, episodes, rule)`` learning from the MDP's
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
                            own.update)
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
                  build=lambda config, run, ctx: build(config, run, ctx, schedule),
                  final_policy=softmax, two_copies=lambda static: static.own.update.normalizes)


def true_return(traj: Trajectory, env, eps: jax.Array | None) -> jax.Array:
    """The episode's normalized return under the MDP's reward as drawn (``drawn_rewards``),
    whatever reward the step optimizes (a fixed-order sum: the same bits under either of XLA's
    CPU emitters)."""
    t = jnp.arange(traj.rewards.shape[0], dtype=traj.rewards.dtype)
    r_true = drawn_rewards(env, traj, eps)
    return (1.0 - env.gamma) * pairwise_sum(env.gamma**t * r_true)


# ---- host side: a config into the schedule and the numbers ------------------------------

def estimator_spec(config, schedule: PgSchedule) -> EstimatorSpec:
    """The estimator of a resolved config; the lambda = 0 test is compiled in only where some
    row has lambda = 0."""
    return EstimatorSpec(name=config.estimator, baseline=config.baseline, n=config.nstep,
                         skip_zero_lambda=bool((schedule.lambda_ == 0).any()),
                         barrier_states=config.barrier_states)


def estimator_params(config) -> EstimatorParams:
    """The estimator's numbers of a resolved config."""
    return EstimatorParams(beta=config.beta, td_lambda=config.td_lambda,
                           critic_lr=config.critic_lr,
                           baseline_window=float(config.baseline_window))


def pg_static(config, schedule: PgSchedule) -> PGStatic:
    """pg's static choices for ``schedule`` (a resolved config's): branches the schedule
    never takes are left out of the program (compile time): the restart mixing when only row
    0 (where theta = 0, which the mixing leaves as it is) restarts, the cut to H^k when every
    row samples the full maximum, the minibatch sum and the rms scale where unused."""
    gradient_rows = schedule.kind != KIND_ESTIMATE
    return PGStatic(spec=estimator_spec(config, schedule),
                    restarts=bool(schedule.restart[1:].any()),
                    truncates=bool((schedule.horizon < schedule.horizon.max()).any()),
                    update=UpdateRule(accumulates=bool((~schedule.apply & gradient_rows).any()),
                                      normalizes=bool(schedule.normalize.any())))


def build(config, run, ctx: Context, schedule: Callable, step_size: float | None = None,
          reward_scale: float = 0.0) -> Built:
    res = config.resolved()
    sched = schedule(res, run.episodes, step_rule(res, ctx, step_size))
    return Built(sched.rows(), pg_static(res, sched),
                 PGParams(estimator_params(res), jnp.float32(reward_scale)))


PG = make_method("pg", algorithm_1, PGConfig)
PHASED = make_method("phased", algorithm_2, PhasedConfig)
