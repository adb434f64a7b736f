"""Re-check a benchmark directory: each cell's config.toml re-run in memory, its calls to solve
read with a plain loop over every episode's error, the median compared with benchmark.json.

    python benchmarks/exploration/recheck.py OUT [ALGORITHM|SPEC ...]   # default: every cell

Prints one line per (algorithm, MDP) and exits 1 if any median differs.
"""

import json
import sys
from pathlib import Path

import numpy as np

from pgexplore.runtime import configure

configure()

from pgexplore.algorithms import run  # noqa: E402
from pgexplore.engine.config import build, load_toml  # noqa: E402


def median_calls(directories: list[Path]) -> float:
    solve = []
    for d in directories:
        config = build(load_toml(d / "config.toml"))
        program, _, curves = run(config)
        v = float(program.rho @ program.optimum.V)
        for err, calls in zip(curves["error"], curves["calls"], strict=True):
            bad = [k for k, e in enumerate(err) if not e <= 0.1 * v]  # NaN counts as not solved
            solve.append(np.inf if bad and bad[-1] == len(err) - 1
                         else float(calls[bad[-1] + 1]) if bad else float(calls[0]))
    return float(np.median(solve))


def main(out: str, only: list[str]) -> int:
    out = Path(out)
    table = json.loads((out / "benchmark.json").read_text())["table"]
    failed = 0
    for r in table:
        if only and r["algorithm"] not in only and r["mdp"] not in only:
            continue
        stem = f"{r['algorithm']}__{r['mdp'].replace(':', '_').replace('=', '-')}__g"
        dirs = sorted(p for p in (out / "cells").iterdir() if p.name.startswith(stem))
        again = median_calls(dirs)
        same = again == r["median_calls_to_solve"]
        failed += not same
        print(f"{r['algorithm']:>15} {r['mdp']:<28} benchmark {r['median_calls_to_solve']:>10,.1f}  "
              f"re-run {again:>10,.1f}  {'same' if same else 'DIFFERENT'}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2:]))
