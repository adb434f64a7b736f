"""Algorithm 5's variants as pieces. Each is a frozen value that ``build`` picks from the config
and ``ExploreStatic`` carries (compiled in; equal pieces share a compile); the episode calls
it and reads no flag. Each variant is its own class beside the plain one:

- counts: ``FreshCounts`` (D fresh Visits of pi~^n per step, the thesis) or
  ``CumulativeCounts`` (the Visits of every member so far, ``explore_counts``);
- pool: ``AllMembers`` (pi~^n keeps every member) or ``Pool(P)`` (at most P, each step's
  member replacing the one with the least share of the Visits, ``ensemble_pool``);
- restarts: ``Restarts`` (Algorithm 2 line 9 on the schedule's restart rows) or
  ``NoRestarts`` (a schedule without them: on a large table the mixing costs several full
  passes, so it is compiled only where a row restarts);
- reuse: ``Reuse`` (the task policy learns from the inner trajectories by truncated importance
  weights and the final stage starts from it, ``explore_reuse``) or ``NoReuse``.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from pgexplore.engine.loop import select
from pgexplore.estimators.reuse import reuse_gradient
from pgexplore.methods.explore.cover import victim
from pgexplore.methods.pg.schedule import KIND_INNER, KIND_PG
from pgexplore.methods.pg.steps import fresh, rms_scale, safe_theta
from pgexplore.policies import softmax_policy
from pgexplore.sampling.rollout import drawn_rewards


@dataclass(frozen=True)
class FreshCounts:
    """d-hat^n from D fresh Visits of pi~^n per step (Alg 5 line 6)."""

    def members(self, st):
        """How many members' D Visits the counts hold."""
        return 1

    def carried(self, d_counts):
        """The counts a new step starts from."""
        return jnp.zeros_like(d_counts)

    def visits_newest(self, estimating):
        """Whether an estimate row Visits the newest member (else a uniform one)."""
        return jnp.zeros_like(estimating)


@dataclass(frozen=True)
class CumulativeCounts:
    """d-hat^n over the Visits of every member so far: each step's D Visits are the newest
    member's, and the counts carry into the next step."""

    def members(self, st):
        return st.members

    def carried(self, d_counts):
        return d_counts

    def visits_newest(self, estimating):
        return estimating


@dataclass(frozen=True)
class AllMembers:
    """pi~^n keeps every member: N + 1 ensemble rows, no per-member counts."""

    def slots(self, steps: int) -> int:
        """Rows of the ensemble."""
        return steps + 1

    def counts_shape(self, n_states: int) -> tuple[int, int]:
        """``member_counts``' shape."""
        return (1, 1)

    def make_room(self, st):
        """A new step's slot (``target``, set when the last step ended)."""
        return st

    def count(self, st, s0):
        """An estimate's Visit ended in s0."""
        return st


@dataclass(frozen=True)
class Pool:
    """At most ``size`` members. ``member_counts`` holds each slot's Visit counts, and a full
    pool's new member replaces the ``victim``, whose counts leave d-hat."""

    size: int

    def slots(self, steps: int) -> int:
        return self.size

    def counts_shape(self, n_states: int) -> tuple[int, int]:
        return (self.size, n_states)

    def make_room(self, st):
        full = st.members >= self.size
        out = victim(st.member_counts, st.d_counts, st.members)
        target = jnp.where(full, out, st.members)
        counts = jnp.where(full, st.member_counts[out], 0.0)
        return st._replace(target=target, exclude=jnp.where(full, out, -1),
                           d_counts=st.d_counts - counts,
                           member_counts=st.member_counts.at[target].set(
                               jnp.where(full, 0.0, st.member_counts[target])))

    def count(self, st, s0):
        return st._replace(member_counts=st.member_counts.at[st.newest, s0].add(1.0))


@dataclass(frozen=True)
class NoRestarts:
    """A schedule without restart rows."""

    def __call__(self, states, row, was_final):
        return states


@dataclass(frozen=True)
class Restarts:
    """Algorithm 2 line 9 on the schedule's restart rows: theta to the floor-safe point of the
    row's floor, a fresh step rule. A run in its final stage ignores the restarts of
    exploration rows, and one that got there early keeps its iterate at the final stage's
    first row (``was_final``: in the final stage before this row)."""

    def __call__(self, states, row, was_final):
        def restart(st, was_final):
            on = jnp.where(row["final_start"], ~was_final, (row["kind"] == KIND_PG) | ~st.final)
            restarted = st._replace(theta=safe_theta(st.theta, row["floor"]))
            return select(on, restarted._replace(opt=fresh(restarted.opt)), st)

        return jax.lax.cond(row["restart"], jax.vmap(restart), lambda st, _: st, states,
                            was_final)


@dataclass(frozen=True)
class NoReuse:
    """No task policy beside the inner ones (``theta_task`` is (1, 1))."""

    def task_shape(self, n_states: int, n_actions: int) -> tuple[int, int]:
        return (1, 1)

    def final_start(self, st, p, inner):
        """theta^0 of the final stage (Alg 5 line 18): the inner policy, floored at epsilon_pp,
        where the inner reward continues it (PC-PG); else 0 (uniform)."""
        if inner.continues:
            return safe_theta(st.theta, p.reuse_floor)
        return jnp.zeros_like(st.theta)

    def learn(self, st, traj, pi, row, env, eps, p):
        """What an inner trajectory (behaviour pi) teaches the task policy."""
        return st

    def shown(self, states, pi):
        """The policies the metrics evaluate."""
        return pi


@dataclass(frozen=True)
class Reuse:
    """The task policy (``theta_task``) learns from the inner trajectories by truncated
    importance weights (``estimators.reuse``), its step by the ``rms`` rule; the final stage
    starts from it, floored at epsilon_pp, and the metrics follow it while exploring."""

    def task_shape(self, n_states: int, n_actions: int) -> tuple[int, int]:
        return (n_states, n_actions)

    def final_start(self, st, p, inner):
        return safe_theta(st.theta_task, p.reuse_floor)

    def learn(self, st, traj, pi, row, env, eps, p):
        target = softmax_policy(st.theta_task)
        g_task = reuse_gradient(traj, target, pi, drawn_rewards(env, traj, eps), env.gamma,
                                p.reuse_truncation)
        learn = ~st.final & (row["kind"] == KIND_INNER)
        step, task_rms = rms_scale(st.task_rms, g_task, p.reuse_alpha, learn, jnp.asarray(True))
        return st._replace(theta_task=jnp.where(learn, st.theta_task + step * g_task,
                                                st.theta_task), task_rms=task_rms)

    def shown(self, states, pi):
        return select(states.final, pi, jax.vmap(softmax_policy)(states.theta_task))
