"""The powered sweep behind Algorithm 5's inner step (docs/exploration.md, "80 runs a row"):
runs solved and the mean inner ratio over the steps, 4 layouts (11-14) x 20 runs each, seed
100 + layout, from s0, at the target budgets, exact metrics off (the solved test uses the
final policy, computed on the host).

    python benchmarks/inner_step_sweep.py ROW ['{"key": value, ...}' [LAYOUT ...]]

ROW: cr10 | cr20 | lock8 | ds10. Prints one JSON line: solved per layout, their total of 80,
the inner ratio, the wall.
"""

import json
import sys
import time

import numpy as np

from pgexplore.runtime import configure

configure()

from pgexplore.algorithms import RunConfig, run, summarize  # noqa: E402

ROWS = {"cr10": ("crossroads:depth=10,layout_seed={L}", 4000),
        "cr20": ("crossroads:depth=20,layout_seed={L}", 20000),
        "lock8": ("combination-lock:horizon=8,layout_seed={L}", 20000),
        "ds10": ("deepsea:size=10,layout_seed={L}", 6000)}
LAYOUTS = (11, 12, 13, 14)
RUNS = 20


def main(row: str, options: dict, layouts=LAYOUTS) -> dict:
    spec, budget = ROWS[row]
    solved, inner = [], []
    start = time.perf_counter()
    for layout in layouts:
        cfg = RunConfig(mdp=spec.format(L=layout), algorithm="explore", sampling="start",
                        runs=RUNS, episodes=budget, seed=100 + layout, metrics=False, **options)
        program, states, _ = run(cfg)
        summary = summarize(program, states)
        solved.append(int(sum(summary["solved"])))
        inner.append(float(np.nanmean(np.asarray(summary["exploration"]["inner_ratio"], float))))
    return {"row": row, "options": options, "solved": solved, "total": sum(solved),
            "of": RUNS * len(layouts), "inner_ratio": round(float(np.mean(inner)), 3),
            "wall_s": round(time.perf_counter() - start, 1)}


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1], json.loads(sys.argv[2]) if len(sys.argv) > 2 else {},
                          [int(x) for x in sys.argv[3:]] or LAYOUTS)))
