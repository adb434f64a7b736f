"""Benchmarks: the JAX engine side by side with the plain-NumPy reference and a careful
plain-Python loop, in one run.

Workloads (issue "Performance"): (a) REINFORCE (4.10) on crossroads depth 20, R = 100, H = 200,
2000 episodes; (b) the same at R = 1, 10, 1000; (c) Algorithm 5 on crossroads depth 20, 10 runs,
the settings ``reproduce`` uses; (d) a random MDP with 10,000 states, 10 actions and 5
successors per pair, R = 10, in its own process (so its peak memory is its own); (e)
``pgexplore reproduce --quick`` end to end; and ``pgexplore run`` end to end on 100 runs x
20,000 episodes of crossroads depth 20 with uniform resets (process start, compilation,
exact per-episode metrics and result files included).

Engine rows (a), (b), (d) time ``pgexplore.algorithms`` with exact per-episode metrics off
(sampling + estimate + update): a first call compiles, a second identical call (same initial
states, built before both) is timed, and compile seconds are the difference. The reference is
``pgexplore.speed.reference`` (scalar loops, each episode's policy table computed once, inverse-CDF
sampling over successor lists) doing the same per-episode work on the same MDP, timed on a
slice of it; ratios compare steps/s.

``plain_python`` is the loop a careful user writes without NumPy: lists of floats,
``random.random``, each visited state's softmax row computed when needed (6-13 times faster
than NumPy on scalars), the same reset, horizon and terminal states; its ratio column is
``ratio_to_plain``. The scaling rows (``scaling``) run ``pgexplore run SPEC --runs 10
--episodes 2000`` (Algorithm 1 from s0, default options) in fresh processes, from 22 to
100,002 states, with and without the exact metrics, next to the plain loop on each MDP.
The at-scale rows (``at_scale.run_rows``) run ``run`` and ``solve`` on DeepSea from 101 to
40,001 states in fresh processes; the planner rows (``at_scale.planner_rows``) time one
episode of each model-based method at 2,501 and 10,001 states. ``run_all(only=...)`` (``bench
--only GROUP``) runs some of the groups of ``GROUPS``; "commands" times the README's
``reproduce --quick`` and ``benchmark --quick`` as fresh cold processes, "errors" five input
errors of ``run`` (each one line, before JAX loads).
"""

from __future__ import annotations

from pgexplore.speed.at_scale import planner_rows, run_rows
from pgexplore.speed.end_to_end import (
    PAIRS,
    SHORT_RUN_S,
    benchmark_quick,
    input_errors,
    reproduce_quick,
    run_end_to_end,
    scaling,
    scaling_plot,
)
from pgexplore.speed.engine import (
    compile_times,
    engine_explore,
    engine_reinforce,
    random_large,
    random_large_subprocess,
)
from pgexplore.speed.exact import exact_scaling
from pgexplore.speed.plain import crossroads_lists, plain_python, reference_reinforce


def _engine(quick: bool) -> list[dict]:
    """Workloads (a), (b), the NumPy reference and (c)."""
    eps = 200 if quick else 2000
    rows = [engine_reinforce(R, eps) for R in ((1, 10, 100) if quick else (1, 10, 100, 1000))]
    ref = reference_reinforce(*crossroads_lists(), runs=2, episodes=20 if quick else 50,
                              horizon=200, workload="reference R=2")
    for row in rows:
        row["ratio_to_reference"] = row["steps_per_s"] / ref["steps_per_s"]
    return [*rows, ref, engine_explore(10, quick)]


def _end_to_end(quick: bool) -> list[dict]:
    """``pgexplore run`` end to end beside the reference and the plain loop at its horizon
    (practical preset: ceil(3 / (1 - gamma)) = 63, uniform resets), and (e)."""
    lists = crossroads_lists()
    e2e = run_end_to_end()
    ref63 = reference_reinforce(*lists, runs=2, episodes=100, horizon=63, workload="reference H=63")
    plain63 = plain_python(*lists, episodes=20_000, horizon=63, start=None,
                           workload="plain Python H=63")
    if "steps_per_s" in e2e:
        e2e["ratio_to_reference"] = e2e["steps_per_s"] / ref63["steps_per_s"]
        e2e["ratio_to_plain"] = e2e["steps_per_s"] / plain63["steps_per_s"]
    return [e2e, ref63, plain63, reproduce_quick()]


# The row groups in the order ``run_all`` runs them; ``--quick`` runs only "engine".
GROUPS = {
    "engine": _engine,
    "compile": lambda quick: compile_times(),
    "random-large": lambda quick: random_large_subprocess(),
    "end-to-end": _end_to_end,
    "scaling": lambda quick: scaling(),
    "exact": lambda quick: exact_scaling(),
    "at-scale": lambda quick: run_rows(),
    "commands": lambda quick: [reproduce_quick(), benchmark_quick()],
    "errors": lambda quick: input_errors(),
    "planners": lambda quick: planner_rows(),
}


def run_all(quick: bool = False, only: tuple[str, ...] = ()) -> list[dict]:
    """The row groups of ``GROUPS`` named in ``only`` (default: all; ``quick``: the engine
    rows, smaller). Every compile here is cold: the on-disk cache that the command line turns
    on is off in this process, and child processes get an empty one (``compile_times`` shows
    both)."""
    import jax

    from pgexplore.errors import InvalidArgumentError

    unknown = [name for name in only if name not in GROUPS]
    if unknown:
        raise InvalidArgumentError(f"no benchmark group {unknown[0]!r}: expected one of "
                                   f"{', '.join(GROUPS)}")
    names = only or (("engine",) if quick else tuple(GROUPS))
    jax.config.update("jax_enable_compilation_cache", False)
    return [row for name in names for row in GROUPS[name](quick)]


__all__ = ["GROUPS", "PAIRS", "SHORT_RUN_S", "benchmark_quick", "compile_times",
           "crossroads_lists", "engine_explore", "engine_reinforce", "exact_scaling",
           "input_errors", "plain_python", "planner_rows", "random_large", "random_large_subprocess",
           "reference_reinforce", "reproduce_quick", "run_all", "run_end_to_end", "run_rows",
           "scaling", "scaling_plot"]
