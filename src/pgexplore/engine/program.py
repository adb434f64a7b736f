"""A config resolved against its MDP into a ``Program``: exact V*, the mismatch coefficient,
the method's schedule and numbers, and the metric plan. No files, no JAX compilation."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.engine import registry
from pgexplore.engine.config import RunConfig, max_memory_bytes
from pgexplore.engine.levels import acyclic_levels
from pgexplore.engine.protocol import Context, Params, Static
from pgexplore.engine.schedule import Schedule, check_discount
from pgexplore.errors import InvalidArgumentError
from pgexplore.exact import as_distribution, control, optimal_policy_uniform
from pgexplore.exact.solver import solver
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.io import load_mdp
from pgexplore.mdp.sparse import SparseMDP
from pgexplore.sampling.tables import EnvTables, env_tables, exact_cdf, sparse_env_tables

# The default metric grid keeps at most about this many points per run ...
METRIC_POINTS = 500
# ... and the metrics' modelled cost at most this share of the episodes' (20% of the run).
METRIC_SHARE = 0.25
# The cost model, in units of one rollout step of one run (measured on the 2-core machine of
# benchmarks/RESULTS.md, "Scaling"): an episode costs its H steps, this overhead, and
# TABLE_COST per entry of the (S, A) table (the policy table and the update touch every
# entry); a dense metric point about DENSE_COST S^3 (log2 H + 2); a sparse one SWEEP_COST S A K
# per sweep, for H sweeps plus the warm-started ones (assumed a quarter of the cap). With
# ``regret = "full"`` there is no H-step part: DENSE_COST S^3 2 and the warm-started sweeps.
EPISODE_OVERHEAD = 48
TABLE_COST = 0.08
DENSE_COST = 0.005
SWEEP_COST = 0.05


@dataclass(frozen=True)
class MetricPlan:
    """How a program computes its exact metrics: ``mode`` off | dense | sparse | levels | stages (the
    finite setting's H-step values), on every
    ``every``-th episode (and the last), with at most ``sweeps`` warm-started sweeps;
    ``reason`` says why the default turned them off."""

    mode: str
    every: int
    sweeps: int
    reason: str = ""

    @property
    def on(self) -> bool:
        return self.mode != "off"


class Optimum(NamedTuple):
    """The exact optimum a program is measured against, float64: V* (S,), Q* (S, A) and the
    visitation d^{pi*}_rho (S,) of the uniform optimal policy (``optimal_policy_uniform``).
    In the finite setting V* and Q* are the first step's, V*_0 and Q*_0, ``stages`` all of
    them (V* (H + 1, S), Q* (H, S, A); ``exact.horizon.optimal_stages``), and d is None."""

    V: np.ndarray
    Q: np.ndarray
    d: np.ndarray | None
    stages: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class Program:
    """Everything a run needs, resolved: the MDP, schedule, compiled-shape info and numbers.

    ``mdp`` and ``optimum`` are None for a sampling-only program (``prepare_tables``): no
    exact quantities.
    """

    config: RunConfig
    mdp: FiniteMDP | SparseMDP | None
    gamma: float
    schedule: Schedule
    static: Static
    params: Params
    optimum: Optimum | None
    rho: np.ndarray
    mismatch: float
    metrics: MetricPlan

    @property
    def method(self):
        return self.static.method


def metric_sweeps(gamma: float) -> int:
    """Sweeps that bring any start within 1e-7 of V^pi: gamma^n < 1e-7."""
    return 1 if gamma == 0 else math.ceil(math.log(1e-7) / math.log(gamma)) + 1


def metric_plan(config: RunConfig, env: EnvTables, schedule: Schedule, gamma: float,
                exact: bool, dense: bool = True, acyclic: bool = False) -> MetricPlan:
    """The metric way and grid of a program. ``exact``: V* is known (else metrics are off);
    ``dense``: the MDP's solver is dense (``exact.solver``: the engine's dense metrics);
    ``acyclic``: its transition graph has no cycle but self-loops, so the sparse way's
    warm-started sweeps give way to one backward pass over its levels (``engine.levels``).
    The default grid is the coarser of ``METRIC_POINTS`` points and the grid whose modelled
    cost is at most METRIC_SHARE of the episodes' (``EPISODE_OVERHEAD`` and the costs above);
    ``metrics_every`` overrides it."""
    S, A, K = (int(n) for n in env.succ.shape)
    if not (config.metrics and exact):
        return MetricPlan("off", schedule.episodes, 1)
    if config.setting == "finite":  # H sweeps of S A K a point: every episode by default
        return MetricPlan("stages", min(config.metrics_every or 1, schedule.episodes), 1)
    H = schedule.max_horizon
    sweeps = metric_sweeps(gamma)
    truncated = config.regret == "truncated"
    if dense:
        mode, cost = "dense", DENSE_COST * S**3 * ((math.log2(max(H, 1)) if truncated else 0) + 2)
    elif acyclic:
        mode, cost = "levels", SWEEP_COST * S * A * K * ((H if truncated else 0) + 1)
    else:
        mode, cost = "sparse", SWEEP_COST * S * A * K * ((H if truncated else 0) + sweeps / 4)
    every = config.metrics_every
    if every is None:
        episode = H + EPISODE_OVERHEAD + TABLE_COST * S * A
        budget = METRIC_SHARE * episode * schedule.episodes
        if 2 * cost > budget:  # even the first and the last point would cost too much
            return MetricPlan("off", schedule.episodes, 1, reason=(
                f"two {mode} metric points would cost about {2 * cost / budget * METRIC_SHARE:.0%} "
                f"of the episodes' time; --metrics-every K computes them anyway"))
        every = max(math.ceil(schedule.episodes / METRIC_POINTS), 1)
        every = max(every, grid_for_points(schedule.episodes, int(budget // cost)))
    return MetricPlan(mode, min(every, schedule.episodes), sweeps)


def grid_points(episodes: int, every: int) -> int:
    """How many metric points ``Schedule.with_metric_grid(every)`` has: episodes 0, every,
    2 every, ... and the last."""
    return -(-episodes // every) + ((episodes - 1) % every != 0)


def grid_for_points(episodes: int, points: int) -> int:
    """A spacing whose grid has at most ``points`` >= 2 points, the first and last counted
    (episodes / points alone gave 4 points where the cost allowed 2.3: random-sparse 100,000
    states, 2,000 episodes)."""
    if points <= 2:
        return max(episodes, 1)
    # multiples of every up to episodes - 1: at most points - 1 of them, and the last
    return max(-(-(episodes - 1) // (points - 2)), 1)


def _assemble(config: RunConfig, ctx: Context, P, mu_cdf, rho, v_star: float,
              optimum: Optimum | None, exact: bool) -> Program:
    """The method's build, the metric plan on its schedule, and the program."""
    method = registry.get(config.algorithm)
    built = method.build(config.options, config, ctx)
    env, g = ctx.env, ctx.gamma
    dense = ctx.mdp is not None and solver(ctx.mdp).dense
    prob = np.diff(np.asarray(env.succ_cdf), axis=-1, prepend=0.0)
    levels = (acyclic_levels(env.succ, prob)
              if exact and config.metrics and not dense and config.setting != "finite" else None)
    plan = metric_plan(config, env, built.schedule, g, exact=exact, dense=dense,
                       acyclic=levels is not None)
    schedule = built.schedule.with_metric_grid(plan.every)
    static = Static(method=method, own=built.own_static, n_states=ctx.n_states,
                    n_actions=ctx.n_actions, max_horizon=schedule.max_horizon,
                    sampling="generative" if config.sampling == "generative" else "reset",
                    metrics=plan.mode, metric_grid=bool(not schedule.metric.all()),
                    metric_sweeps=plan.sweeps, truncated=config.regret == "truncated",
                    setting=config.setting)
    params = Params(
        env=env, P=jnp.asarray(P if plan.mode == "dense" else np.zeros((1, 1, 1)), jnp.float32),
        prob=(jnp.asarray(prob) if plan.mode in ("sparse", "levels", "stages")
              else jnp.zeros((1, 1, 1), jnp.float32)),
        levels=jnp.asarray(levels if plan.mode == "levels" else np.zeros((0, 1), np.int32)),
        mu_cdf=mu_cdf, rho=jnp.asarray(rho, jnp.float32), v_star=jnp.float32(v_star),
        own=built.own_params)
    check_state_memory(config, static, params)
    return Program(config, ctx.mdp, g, schedule, static, params, optimum, rho, ctx.mismatch, plan)


def check_state_memory(config: RunConfig, static: Static, params: Params) -> None:
    """Refuse runs whose states would not fit, before any is allocated or written: one run's
    start (``Method.init``: NumPy zeros, whose pages the system commits only when written)
    times ``runs``, against the memory cap (``engine.config.max_memory_bytes``), naming both.
    A start that cannot even be reserved (an address-space limit) is refused the same way."""
    cap = max_memory_bytes()
    try:
        one = static.method.init(static, params)
        need = config.runs * sum(np.asarray(x).nbytes for x in jax.tree.leaves(one))
    except MemoryError:
        need = float("inf")
    if need > cap:
        size = "more than the address space allows" if need == float("inf") else (
            f"about {need / 2**30:,.1f} GiB")
        raise InvalidArgumentError(
            f"{config.algorithm}'s tables for runs = {config.runs:,} on {static.n_states:,} "
            f"states need {size}, over the cap of {cap / 2**30:,.1f} GiB (set "
            "PGEXPLORE_MAX_MEMORY_BYTES to lift it, or run fewer runs)")


def prepare(config: RunConfig, mdp: FiniteMDP | SparseMDP | None = None) -> Program:
    """Resolve a config against its MDP: V*, Q* and d^{pi*}_rho once (``exact.control``: dense
    solves up to its solver's limit, the successor lists beyond, for a ``FiniteMDP`` or a
    ``SparseMDP`` alike), the mismatch coefficient (3.6) from that d, schedule, params."""
    mdp = load_mdp(config.mdp) if mdp is None else mdp
    if config.setting == "finite":
        return _prepare_finite(config, mdp)
    g = mdp.resolve_gamma(config.gamma)
    check_discount(g)
    sol = solver(mdp)
    P, successors = sol.P, sol.successors()
    V, Q = sol.optimal(g)
    rho = as_distribution(mdp, config.rho)
    d_star = sol.visitation(optimal_policy_uniform(Q), g, rho)
    mu = as_distribution(mdp, "uniform" if config.sampling in ("uniform", "generative") else "start")
    mismatch = control.mismatch(d_star, mu)
    env = env_tables(mdp, g, successors=successors)
    ctx = Context(mdp, env, g, mdp.n_states, mdp.n_actions, mismatch, True)
    mu_cdf = jnp.asarray(exact_cdf(mu), jnp.float32)
    return _assemble(config, ctx, P, mu_cdf, rho, rho @ V, Optimum(V, Q, d_star), exact=True)


def _prepare_finite(config: RunConfig, mdp: FiniteMDP | SparseMDP) -> Program:
    """``prepare`` in the finite setting: H = the method's ``horizon``, gamma the config's or
    1, V*_h and Q*_h by backward induction (``exact.horizon``), no mismatch coefficient."""
    from pgexplore.exact.horizon import optimal_stages

    method = registry.get(config.algorithm)
    if "finite" not in method.settings:
        able = [n for n in registry.names() if "finite" in registry.get(n).settings]
        raise InvalidArgumentError(f"algorithm {config.algorithm!r} has no finite-horizon form "
                                   f"(setting = finite runs {', '.join(able)})")
    H = int(config.options.horizon)
    g = 1.0 if config.gamma is None else float(config.gamma)
    sol = solver(mdp)
    succ, prob = sol.successors()
    V, Q = optimal_stages(mdp, H, g)
    rho = as_distribution(mdp, config.rho)
    mu = as_distribution(mdp, "uniform" if config.sampling in ("uniform", "generative") else "start")
    env = sparse_env_tables(succ, prob, mdp.r, mdp.terminal, mdp.start, g,
                            reward_noise=mdp.reward_noise)
    ctx = Context(mdp, env, g, mdp.n_states, mdp.n_actions, float("nan"), True, horizon=H)
    mu_cdf = jnp.asarray(exact_cdf(mu), jnp.float32)
    return _assemble(config, ctx, None, mu_cdf, rho, rho @ V[0],
                     Optimum(V[0], Q[0], None, stages=(V, Q)), exact=True)


def prepare_tables(config: RunConfig, env: EnvTables, gamma: float | None = None) -> Program:
    """A sampling-only program for an MDP given as tables, too large for a dense kernel.

    Algorithms 1 and 2 with mu uniform (``sampling = "uniform"``) or the tables' start
    distribution; nothing exact is computed (no V*, no err/regret curves, no ``summarize``),
    so lambda defaults to 0 instead of the mismatch-based formula. The discount is
    ``config.gamma``, else ``gamma``, else the tables' (float32, which can move the practical
    horizon ceil(3 / (1 - gamma)) by one).
    """
    S, A = int(env.succ.shape[0]), int(env.succ.shape[1])
    g = float(next(x for x in (config.gamma, gamma, env.gamma) if x is not None))
    check_discount(g)
    uniform = np.full(S, 1.0 / S)
    mu_cdf = (jnp.asarray(exact_cdf(uniform), jnp.float32)
              if config.sampling in ("uniform", "generative") else env.start_cdf)
    ctx = Context(None, env._replace(gamma=jnp.float32(g)), g, S, A, float("nan"), False)
    return _assemble(config, ctx, None, mu_cdf, uniform, float("nan"), None, exact=False)
