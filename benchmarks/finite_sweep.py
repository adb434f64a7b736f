"""The sweep behind the finite setting's defaults (docs/baselines.md, "The finite setting"):
mean H-step regret with its 95% bootstrap interval over 10 runs
(``measures.bootstrap_interval``), runs solved and median calls to solve, seed 0, from s0,
every episode measured exactly (``setting = finite``).

    python benchmarks/finite_sweep.py ALGORITHM ['{"key": value, ...}'] > rows.jsonl

Regret: sum over the budget of V*_0(s0) - V^{pi_k}_0(s0), the executed plan's H-step value
(``engine.metrics.stage_values``). Calls to solve: ``experiments.measures.calls_to_solve``
(the first call after which err <= 0.1 V*_0(s0) in every later episode; inf: not by the end).
"""

import json
import sys
import time

import numpy as np

from pgexplore.runtime import configure

configure()

from pgexplore.algorithms import RunConfig, run, summarize  # noqa: E402
from pgexplore.experiments.measures import bootstrap_interval, calls_to_solve  # noqa: E402

# (spec, H, episodes): Osband et al.'s RiverSwim at H = 20, Strehl and Littman's at H = 20,
# DeepSea at H = N, the stochastic chain at H = N.
ROWS = [("riverswim:variant=osband", 20, 2000), ("riverswim", 20, 2000),
        ("deepsea:size=10", 10, 2000), ("stochastic-chain:n_states=10", 10, 2000)]


def main(algorithm: str, extra: dict) -> None:
    for spec, H, episodes in ROWS:
        t = time.time()
        cfg = RunConfig(mdp=spec, algorithm=algorithm, setting="finite", horizon=H, runs=10,
                        episodes=episodes, seed=0, **extra)
        program, states, curves = run(cfg)
        v = float(program.params.v_star)
        regret = curves["regret"][:, -1].astype(float)
        lo, hi = bootstrap_interval(regret, np.mean)  # percentile, 95%, seeded
        solve = [calls_to_solve(e, c, v) for e, c in zip(curves["error"], curves["calls"], strict=True)]
        print(json.dumps({"algorithm": algorithm, **extra, "mdp": spec, "H": H,
                          "episodes": episodes, "v_star": v, "regret": float(regret.mean()),
                          "regret_95": [float(lo), float(hi)],
                          "solved": sum(summarize(program, states)["solved"]),
                          "median_calls_to_solve": float(np.median(solve)),
                          "seconds": round(time.time() - t, 1)}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], json.loads(sys.argv[2]) if len(sys.argv) > 2 else {})
