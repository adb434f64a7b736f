"""The exact side's scaling rows: ``pgexplore solve SPEC --json`` in a fresh process (start-up
included, as a user runs it), and each piece in this process: V* and Q*, d* with the mismatch
coefficient, the exploitation coefficient's S control problems, the explorative policy's LP,
from 22 to 100,002 states (the run rows' MDPs)."""

from __future__ import annotations

import subprocess
import sys
import time

from pgexplore.speed.end_to_end import _MEASURED_CLI, _cold_env

EXACT_SCALING = ("crossroads:depth=20", "taxi", "deepsea:size=50", "random-sparse:n_states=10000",
                 "random-sparse:n_states=100000")
# The pieces beyond these sizes are not measured (solve skips the exploitation coefficient
# beyond its COEFFICIENT_MAX_STATES; the LP of a random MDP of 2,000 states takes a minute).
LP_MAX_STATES = 5_000


def _timed(fn, *args) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def exact_row(spec: str) -> dict:
    """One MDP's row: the fresh ``solve`` (wall, peak memory) and the pieces' seconds."""
    from pgexplore.cli.exact import COEFFICIENT_MAX_STATES
    from pgexplore.exact import control, optimal_explorative_policy, optimal_policy_uniform
    from pgexplore.exact.solver import solver
    from pgexplore.mdp.io import load_mdp

    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _MEASURED_CLI, "solve", spec, "--json"],
                          capture_output=True, text=True, env=_cold_env())
    wall = time.perf_counter() - t0
    peak = [float(x.split()[1]) for x in proc.stderr.splitlines() if x.startswith("PEAK_MB")]
    m = load_mdp(spec)
    g = m.resolve_gamma(None)
    S = m.n_states
    v_s, (_, Q) = _timed(solver(m).optimal, g)
    d_s, _ = _timed(solver(m).visitation, optimal_policy_uniform(Q), g, "start")
    parts = [f"V* {v_s:.2f} s", f"d* and mismatch {d_s:.2f} s"]
    if S <= COEFFICIENT_MAX_STATES:
        e_s, _ = _timed(control.max_visitation, m, g, "start")
        parts.append(f"exploitation {e_s:.2f} s")
    else:
        parts.append("exploitation skipped by solve")
    if S <= LP_MAX_STATES:
        lp_s, _ = _timed(optimal_explorative_policy, m, g, "start")
        parts.append(f"LP {lp_s:.2f} s")
    return {"workload": f"solve {spec}", "states": S, "seconds": wall,
            "peak_mb": peak[-1] if peak else float("nan"),
            "note": ("; ".join(parts) if proc.returncode == 0 else f"failed: {proc.stderr[-200:]}")}


def exact_scaling(specs: tuple[str, ...] = EXACT_SCALING) -> list[dict]:
    return [exact_row(spec) for spec in specs]
