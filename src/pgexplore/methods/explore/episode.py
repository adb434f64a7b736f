"""One schedule row of Algorithm 5 for R runs: a new exploration step, the final stage's
start, the restarts, one call to the simulated reset, then an estimate (Visit-only) or a
policy-gradient episode, and the cover's update. The variants (restarts, counts, pool, reuse)
are the pieces of ``ExploreStatic`` (``pieces``); the inner reward is the method's.

The row is shared by all runs, so its branches are real branches, taken here, outside the
vmap over runs, and each branch vmaps a one-run function: JAX then traces each function
once, batched, rather than once per run and again under the cond's batching rule (tracing
0.48 -> 0.44 s; the same program). Where runs differ (a run that ended its exploration
early), selects per run decide.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pgexplore.engine.loop import select
from pgexplore.engine.protocol import EpisodeOut
from pgexplore.engine.resets import NOISE_AXES
from pgexplore.estimators.estimators import estimate, init_critic
from pgexplore.methods.explore.cover import start_states
from pgexplore.methods.explore.state import ExploreState, InnerReward
from pgexplore.methods.pg.policy_gradient import true_return
from pgexplore.methods.pg.schedule import KIND_ESTIMATE, KIND_INNER, KIND_PG
from pgexplore.methods.pg.steps import fresh, update
from pgexplore.policies import policy_cdf, softmax_policy
from pgexplore.sampling.models import Counters
from pgexplore.sampling.rollout import rollout_from_uniforms, truncate


def make_episode(inner: InnerReward):
    """The ``Method.episode`` of Algorithm 5 with the inner reward ``inner``."""

    def episode(static, params, states: ExploreState, row, noise, n):
        own, p, env = static.own, params.own, params.env
        S = static.n_states
        # The ensemble (N + 1, E, S, A) stays out of every branch below (a branch copies what
        # passes through it); it is read for the reset and written at the end.
        ensemble = states.ensemble
        states = states._replace(ensemble=None)

        # Alg 5 lines 6-8: a new exploration step n. K^n = {s: d-hat(s) <= beta_n}, beta_n =
        # beta / |pi~^n| (the thesis' beta/n, counted from |pi~^0| = 1), r^n from the inner
        # reward; theta^{n,0} is 0 or (warm start) the last iterate, floored by the restart
        # below. A run the inner reward stops ends its exploration.
        def begin_step(st):
            k = jnp.minimum(row["phase"], max(own.steps - 1, 0))
            dhat = st.d_counts / (jnp.maximum(p.estimate_episodes, 1.0) * own.counts.members(st))
            K = (dhat <= p.explore_beta / st.members) & ~env.terminal
            st = st._replace(dhat_hist=st.dhat_hist.at[k].set(dhat), k_hist=st.k_hist.at[k].set(K))
            st = st._replace(critic=init_critic(S), opt=fresh(st.opt))
            task, stop = inner.task(dhat, K, env.terminal, p)
            reward = jnp.broadcast_to(task[:, None].astype(env.r.dtype), env.r.shape)
            inner_st = st._replace(
                theta=jnp.where(p.warm_start, st.theta, 0.0), step_on=jnp.asarray(True),
                reward=reward + env.r if inner.adds_reward else reward,
                d_counts=own.counts.carried(st.d_counts))
            inner_st = own.pool.make_room(inner_st)
            final = st._replace(theta=own.reuse.final_start(st, p, inner), reward=env.r,
                                final=jnp.asarray(True))
            return select(stop, final, inner_st)

        # Alg 5 line 18, theta^0 from the reuse piece (runs that ended their exploration early
        # are there already).
        def begin_final(st):
            started = st._replace(theta=own.reuse.final_start(st, p, inner), critic=init_critic(S),
                                  reward=env.r, final=jnp.asarray(True))
            return select(st.final, st, started._replace(opt=fresh(started.opt)))

        unchanged = lambda st: st  # noqa: E731
        was_final = states.final
        states = jax.lax.cond(row["step_start"],
                              jax.vmap(lambda st: select(st.final, st, begin_step(st))),
                              unchanged, states)
        states = jax.lax.cond(row["final_start"], jax.vmap(begin_final), unchanged, states)
        states = own.restarts(states, row, was_final)
        pi = jax.vmap(softmax_policy)(states.theta)

        # One reset per row, outside the estimate/gradient branch, so that Visit (a loop) is
        # compiled once.
        s0, vsteps = start_states(static, params, noise, row, ensemble, n, states)

        def estimate_episode(st, s0, vsteps):
            counters = Counters(st.counters.resets + 1, st.counters.steps + vsteps)
            st = st._replace(d_counts=st.d_counts.at[s0].add(1.0), counters=counters)
            return own.pool.count(st, s0), (jnp.float32(jnp.nan), jnp.int32(0))

        def gradient_episode(st, noise, pi, s0, vsteps):
            # The inner problems reward per run (r^n); the final stage the MDP's r. The MDP's
            # reward noise enters where its reward does (the final stage, an inner reward that
            # adds it); an inner bonus alone is computed, not drawn.
            eps = noise.eps
            if eps is not None and not inner.adds_reward:
                eps = jnp.where(st.final, eps, 0.0)
            traj = rollout_from_uniforms(env._replace(r=st.reward), policy_cdf(pi), s0,
                                         noise.u_action, noise.u_next, eps)
            if own.truncates:
                traj = truncate(traj, row["horizon"])
            est_params = p.estimator._replace(lambda_=row["lambda_"])
            grad, critic = estimate(traj, st.theta, st.critic, env.terminal, env.gamma,
                                    static.max_horizon, own.spec, est_params)
            # A run already in its final stage, on an exploration row: the final stage's step.
            early = st.final & (row["kind"] != KIND_PG)
            alpha = jnp.where(early, p.final_alpha, row["alpha"])
            apply = jnp.where(early, st.opt.grad_n + 1 >= p.final_batch, row["apply"])
            normalize = jnp.where(early, p.final_normalize, row["normalize"])
            counters = Counters(st.counters.resets + 1, st.counters.steps + vsteps + traj.length)
            st = own.reuse.learn(st, traj, pi, row, env, noise.eps, p)
            theta, opt = update(st.theta, st.opt, grad, alpha, apply, normalize, own.update,
                                st.final)
            st = st._replace(theta=theta, opt=opt, critic=critic, counters=counters)
            return st, (true_return(traj, env, noise.eps), traj.length)

        gradient_runs = jax.vmap(gradient_episode, in_axes=(0, NOISE_AXES, 0, 0, 0))

        def mixed(st, nz):
            # Every run samples a trajectory; on an estimate row the runs still exploring keep
            # their Visit-only estimate instead.
            grad_st, out = gradient_runs(st, nz, pi, s0, vsteps)
            est_st, est_out = jax.vmap(estimate_episode)(st, s0, vsteps)
            take = (row["kind"] == KIND_ESTIMATE) & ~st.final
            return select(take, est_st, grad_st), select(take, est_out, out)

        all_estimate = (row["kind"] == KIND_ESTIMATE) & ~jnp.any(states.final)
        states, (ret, length) = jax.lax.cond(
            all_estimate, lambda st, nz: jax.vmap(estimate_episode)(st, s0, vsteps), mixed,
            states, noise)

        # Alg 5 line 15: pi_k joins the ensemble, one (S, A) table written in place; the
        # padding rows of a chunk (not active) leave it as it was (the loop does not).
        slot = jnp.maximum(row["slot"], 0)

        def store(ens, pi, s0, st):
            # ``s0 >= 0`` (always true) makes the write depend on Visit, hence on the member's
            # read of the ensemble: without that order XLA copied the whole ensemble twice per
            # episode to keep the read safe from the in-place write (an explore chunk 3.7 ->
            # 1.4 s; a test checks).
            keep = ((row["kind"] == KIND_INNER) & (row["slot"] >= 0) & row["active"]
                    & st.step_on & (s0 >= 0))
            step = jnp.minimum(st.target, ens.shape[0] - 1)
            return ens.at[step, slot].set(jnp.where(keep, pi, ens[step, slot]))

        ensemble = jax.vmap(store)(ensemble, pi, s0, states)
        # The step's last iterate is stored: pi^{n+1} joins pi~ (in a new slot, or in place of
        # the member it replaced).
        done = row["step_end"] & states.step_on & row["active"]
        grew = done & (states.target == states.members)
        states = states._replace(members=states.members + grew.astype(jnp.int32),
                                 step_on=states.step_on & ~done,
                                 newest=jnp.where(done, states.target, states.newest),
                                 target=jnp.where(done, states.members + grew.astype(jnp.int32),
                                                  states.target),
                                 exclude=jnp.where(done, -1, states.exclude))
        pi = own.reuse.shown(states, pi)  # with reuse, the task policy while exploring
        return states._replace(ensemble=ensemble), EpisodeOut(ret, length, pi)

    return episode
