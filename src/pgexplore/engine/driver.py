"""Run a program in memory: initial states, chunks of schedule rows, records, and ``run``.

No files here: ``pgexplore.experiments.runner`` adds the results directory, checkpoints and
resume on top of ``prepare`` and ``advance``. The pieces live in ``program`` (a config into a
``Program``), ``placement`` (devices and the jitted chunk), ``loop`` (the scan) and
``summary`` (host-side results).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.engine.config import RunConfig
from pgexplore.engine.placement import place, run_chunk_placed, run_keys
from pgexplore.engine.program import Program, prepare
from pgexplore.engine.protocol import RunState
from pgexplore.engine.records import unpack_records
from pgexplore.engine.summary import finish_curves
from pgexplore.errors import NumericalError
from pgexplore.mdp.finite import FiniteMDP


def initial_states(program: Program, runs: int) -> RunState:
    """``runs`` copies of the method's start (``Method.init``) and the metrics' warm start,
    placed on the run sharding (built as NumPy arrays: with jnp each leaf compiled a small
    program, about 1 s of a run's start-up)."""
    static = program.static
    one = RunState(static.method.init(static, program.params),
                   np.zeros(static.n_states if static.metrics in ("sparse", "levels") else 1, np.float32))
    return place(jax.tree.map(lambda x: np.repeat(np.asarray(x)[None], runs, axis=0), one), runs)


def chunk_rows(program: Program, start: int, size: int) -> tuple[dict, jax.Array]:
    """Schedule rows [start, start + size), padded with inactive rows to ``size``. A padding
    row repeats the last row but is no metric row: the last row always is, and every padding
    row computed the metrics for nothing (random-sparse 2,000 states, 10 runs x 20 episodes in
    chunks of 1,000: 19.6 s, of which 17 s were the 980 padding rows' metric points)."""
    arrays = program.schedule.as_arrays()
    n = program.schedule.episodes
    stop = min(start + size, n)
    pad = size - (stop - start)
    rows = {k: np.concatenate([v[start:stop], np.repeat(v[-1:], pad)]) for k, v in arrays.items()}
    rows["active"] = np.concatenate([np.ones(stop - start, bool), np.zeros(pad, bool)])
    rows["metric"] = rows["metric"] & rows["active"]
    episodes = np.concatenate([np.arange(start, stop), np.full(pad, n - 1)]).astype(np.int32)
    return {k: jnp.asarray(v) for k, v in rows.items()}, jnp.asarray(episodes)


def advance(program: Program, states: RunState, keys: jax.Array, start: int, size: int):
    """Run rows [start, start + size) for all runs; returns (states, records as NumPy (R, n))."""
    rows, episodes = chunk_rows(program, start, size)
    states, rec = run_chunk_placed(program.static, program.params, states, keys, rows, episodes)
    n = min(size, program.schedule.episodes - start)
    out = {k: v[:, :n] for k, v in unpack_records(rec, program.params.v_star).items()}
    finite = out.pop("finite")
    if not finite.all():
        run, k = np.argwhere(~finite)[0]
        k = start + int(k)
        raise NumericalError(f"run {int(run)}: the method's table became NaN or infinite at "
                             f"episode {k}{program.schedule.hint(k)}")
    return states, out


def chunks(program: Program, states: RunState, keys: jax.Array, done: int, every: int):
    """The one chunk loop: from episode ``done``, run ``every`` rows at a time to the end of
    the schedule, yielding (start, stop, states, records) after each chunk (``run`` collects
    the records; the runner writes a checkpoint after each)."""
    total = program.schedule.episodes
    while done < total:
        states, rec = advance(program, states, keys, done, every)
        start, done = done, min(done + every, total)
        yield start, done, states, rec


def run(config: RunConfig, mdp: FiniteMDP | None = None) -> tuple[Program, RunState, dict]:
    """Run ``config`` start to finish in memory: (program, final states, curves (R, K)).
    ``value`` and ``error`` are NaN off the metric grid; ``regret`` is every episode's."""
    program = prepare(config, mdp)
    states = initial_states(program, config.runs)
    keys = run_keys(config.seed, range(config.runs))
    curves: dict[str, list] = {}
    for _, _, chunk_states, rec in chunks(program, states, keys, 0, config.checkpoint_every):
        states_out = chunk_states
        for k, v in rec.items():
            curves.setdefault(k, []).append(v)
    return program, states_out, finish_curves({k: np.concatenate(v, axis=1) for k, v in curves.items()})

