"""The sweep behind the baselines' defaults (docs/baselines.md): runs solved and median calls
to solve on the exploration targets, 10 runs, seed 7, from s0.

    python benchmarks/baseline_sweep.py ALGORITHM ['{"key": value, ...}']

(the UCBVI rows of docs/baselines.md: '{"bonus_scale": c}'; they were measured with the
same constant under the key bonus_scale, before ucbvi got its own key)

Calls to solve: ``pgexplore.experiments.measures.calls_to_solve`` (the first call after which
err <= 0.1 V*(s0) in every later episode until the end; inf: not by the end), read at every
episode (``metrics_every = 1``). The rows of docs/baselines.md were measured on the metric grid
before 2026-12-21 (benchmarks/exploration/LOG.md).
"""

import json
import sys
import time

import numpy as np

from pgexplore.runtime import configure

configure()

from pgexplore.algorithms import RunConfig, run, summarize  # noqa: E402
from pgexplore.experiments.measures import calls_to_solve  # noqa: E402

ROWS = [("crossroads:depth=10,layout_seed=1", 4000), ("crossroads:depth=20,layout_seed=1", 20000),
        ("crossroads:depth=50,layout_seed=1", 100000),
        ("combination-lock:horizon=8,layout_seed=1", 20000),
        ("deepsea:size=10,layout_seed=1", 6000), ("riverswim", 4000)]


def main(algorithm: str, extra: dict) -> None:
    for spec, episodes in ROWS:
        t = time.time()
        cfg = RunConfig(mdp=spec, algorithm=algorithm, runs=10, episodes=episodes, seed=7,
                        checkpoint_every=min(episodes, 20000), metrics_every=1, **extra)
        program, states, curves = run(cfg)
        v = float(program.rho @ program.optimum.V)
        solve = [calls_to_solve(e, c, v) for e, c in zip(curves["error"], curves["calls"], strict=True)]
        print(json.dumps({"algorithm": algorithm, **extra, "mdp": spec, "calls": episodes,
                          "solved": sum(summarize(program, states)["solved"]),
                          "median_calls_to_solve": float(np.median(solve)),
                          "seconds": round(time.time() - t, 1)}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], json.loads(sys.argv[2]) if len(sys.argv) > 2 else {})
