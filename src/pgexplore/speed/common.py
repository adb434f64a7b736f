"""What the benchmark rows share: peak memory, the row format, the timed engine call."""

from __future__ import annotations

import resource
import time

import numpy as np

RANDOM_LARGE = {"n_states": 10_000, "n_actions": 10, "branching": 5, "seed": 0}


RANDOM_GAMMA = 0.9


def _peak_mb() -> float:
    """Peak resident memory of this process in MB: Linux's VmHWM, which (unlike ru_maxrss)
    starts afresh at exec, so a child process reports its own peak, not its parent's."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _row(workload: str, runs: int, episodes: int, steps: float, wall: float, **extra) -> dict:
    return {"workload": workload, "runs": runs, "episodes": episodes, "env_steps": float(steps),
            "seconds": wall, "steps_per_s": steps / wall, "episodes_per_s": runs * episodes / wall,
            **extra}


TIMED_CALLS = 3


def _timed_engine(program, runs: int, episodes: int) -> tuple[float, float, float, float]:
    """(compile seconds, run seconds, median run seconds, env steps) of ``episodes`` episodes
    in one chunk: the best of TIMED_CALLS identical calls after the compiling one (a single
    call varied by up to 8% between invocations at R = 100)."""
    import jax

    from pgexplore.engine.driver import advance, initial_states, run_keys

    keys = run_keys(0, range(runs))
    # Built once, outside both calls (the engine does not consume its input states), so that
    # the first call's extra time is the chunk's compilation, as in ``compile_times``.
    start = initial_states(program, runs)
    jax.block_until_ready(start)

    def once() -> tuple[float, object]:
        t0 = time.perf_counter()
        states, _ = advance(program, start, keys, 0, episodes)
        jax.block_until_ready(states.own)
        return time.perf_counter() - t0, states

    first, _ = once()       # compiles the chunk (same shapes as the timed calls)
    calls = [once() for _ in range(TIMED_CALLS)]
    walls = sorted(c[0] for c in calls)
    steps = float(np.asarray(calls[0][1].own.counters.steps).sum())
    return max(first - walls[0], 0.0), walls[0], walls[len(walls) // 2], steps


def _spread_note(steps: float, median: float) -> str:
    return f"best of {TIMED_CALLS} calls; median {steps / median:.3g} steps/s"
