"""The contract between the shared loop (``engine.loop``), the driver and a method.

A method is a ``Method``: a few pure functions over its own small state (docs/architecture.md
writes one out in full). The loop passes every function a ``Static`` (hashable: it fixes the
compiled program) and ``Params`` (traced numbers), each holding the method's own part in
``own`` beside what every run shares.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax

from pgexplore.engine.schedule import Schedule
from pgexplore.sampling.tables import EnvTables


class EpisodeOut(NamedTuple):
    """What a method's episode gives the loop, each with the run axis first: the episode's
    normalized return under the MDP's reward (NaN where no trajectory was sampled; in the
    finite setting the H-step sum), its length, and pi_k (R, S, A), the policy the metrics
    evaluate for this episode ((R, H, S, A) in the finite setting, pi_k[:, t] the rule of
    step t)."""

    ret: jax.Array
    length: jax.Array
    pi: jax.Array


class Method(NamedTuple):
    """A method, as the loop and the driver call it (one module under ``pgexplore.methods``
    builds one). ``config``: the frozen dataclass of its options (``RunConfig.options``). Its
    state is a NamedTuple of arrays, one run's leaves without the run axis, naming its own
    tables, with at least ``counters`` (``sampling.models.Counters``: calls and steps so far).

    init(static, params) -> state: one run's start, as NumPy arrays.
    episode(static, params, states, row, noise, n) -> (states, EpisodeOut): one schedule row
      for R runs (leading axis of states; ``noise`` runs-minor, ``resets.episode_noises``);
      ``n`` is the episode index, ``row`` the row's schedule entries plus ``active``.
    policy(static, params, states) -> pi_k or None: pi_k when it is known before the step
      (the metrics then run before it, on the carried state; None: after it, on its pi).
    two_copies(static) -> bool: a batch of one run is computed as two copies and cut back
      (XLA compiles a batch of one differently, and some reductions then round otherwise).
    hold(static, keep, new, old) -> states: the states after a row, ``old`` on padding rows
      (``keep`` false); ``select`` leaf by leaf unless the method guards its own writes.
    build(config, run, context) -> Built: the host side, the method's own options ``config``
      (an instance of ``Method.config``) and the run's shared keys ``run`` (the ``RunConfig``:
      episodes, sampling, ...; the options are not read through it) into schedule, static and
      params (``engine.program``).
    final_policy(table) -> pi: the policy a summary evaluates (float64, NumPy) from the table.
    table(state) -> (..., S, A): the table the final policy is read from, whose finiteness the
      loop checks after every row and which final.npz keeps as ``theta`` (default
      ``state.theta``, the policy-gradient methods' logits; the value methods' ``table``).
    summary(program, states) -> dict: entries the method adds to a run's summary.
    results(program, states, curves, summary) -> (summary entries, final.npz arrays): what a
      results directory adds (``experiments.runner``).
    compiler_options: XLA options of this method's program on CPU (``placement``).
    settings: the settings it runs in (``RunConfig.setting``): ``discounted``, and ``finite``
      where its episode acts on an H-step plan and gives pi_k (R, H, S, A), a rule per step.
    """

    name: str
    config: type
    init: Callable
    episode: Callable
    build: Callable
    final_policy: Callable
    policy: Callable = lambda static, params, states: None
    two_copies: Callable = lambda static: False
    hold: Callable | None = None
    summary: Callable = lambda program, states: {}
    results: Callable = lambda program, states, curves, summary: ({}, {})
    compiler_options: tuple = ()
    table: Callable = lambda state: state.theta
    settings: tuple = ("discounted",)


@dataclass(frozen=True)
class Static:
    """What fixes the compiled program: the method, its own static choices (``own``) and the
    sizes and metric plan every method shares. sampling: "reset" (mu-reset, mu = start or
    uniform) or "generative" (reset to state n mod S, round robin). metrics: off | dense |
    sparse | levels (``engine.metrics``); metric_grid: some row skips the metrics (a real branch
    on the row's flag); metric_sweeps: the sparse way's cap on warm-started sweeps;
    truncated: the regret term is V* - V_H (5.2), else V* - V (1.30) (no H-step evaluation).
    setting: discounted | finite (``RunConfig.setting``; metrics ``stages`` there: the H-step
    value of pi_k (R, H, S, A) by backward induction, ``engine.metrics.stage_values``)."""

    method: Method
    own: Any
    n_states: int
    n_actions: int
    max_horizon: int
    sampling: str = "reset"
    metrics: str = "dense"
    metric_grid: bool = False
    metric_sweeps: int = 1
    truncated: bool = True
    setting: str = "discounted"


class Params(NamedTuple):
    """Numbers of a run (traced): the MDP's tables, P the dense (S, A, S) kernel of the dense
    metrics, prob the (S, A, K) successor probabilities of the sparse ones ((1, 1, 1)
    placeholders when unused), the reset CDF, rho (the error distribution), v_star = V*(rho),
    the method's own numbers ``own``, and the (L, W) levels of the ``levels`` metrics
    (``engine.levels.acyclic_levels``; (0, 1) when unused)."""

    env: EnvTables
    P: jax.Array
    prob: jax.Array
    mu_cdf: jax.Array
    rho: jax.Array
    v_star: jax.Array
    own: Any
    levels: jax.Array


class RunState(NamedTuple):
    """What a run carries from episode to episode (checkpointed as is): the method's state
    ``own`` and metric_v, V^{pi_k} at the last metric row (the sparse metrics' warm start;
    (1,) otherwise)."""

    own: Any
    metric_v: jax.Array


class Context(NamedTuple):
    """What a method's ``build`` gets besides the config: the MDP (None for a sampling-only
    program), its tables ``env`` (with gamma), gamma, the sizes, the mismatch coefficient
    (3.6) of rho and mu (NaN when unknown) and whether V* is known (``exact``); ``horizon``:
    the finite setting's H (None in the discounted one)."""

    mdp: Any
    env: EnvTables
    gamma: float
    n_states: int
    n_actions: int
    mismatch: float
    exact: bool
    horizon: int | None = None


class Built(NamedTuple):
    """A method's ``build``: its schedule (one row per call to the real sampling model), its
    own static choices and its own traced numbers."""

    schedule: Schedule
    own_static: Any
    own_params: Any
