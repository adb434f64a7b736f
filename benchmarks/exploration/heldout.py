"""Held-out rows: the benchmark's measurement on layouts and seeds no default was chosen on.

The benchmark's cells use layout_seed 1 and 2 and seeds 0 and 1, and the defaults of the
methods were measured there. This script runs one row per family on layout_seed 7 and 8 and
seeds 100 and 101 (2 groups of 10 runs, the benchmark's budgets, from s0; the stochastic chain
has no layouts, so only its seeds are new), for the methods named (``LEFT_OUT`` skips a costly
cell), and prints the matrix (the cells are resumable under OUT/cells), every measure read
at every episode as in the benchmark.

    python benchmarks/exploration/heldout.py OUT [ALGORITHM ...] [--jobs N]
    # default algorithms: optimistic-npg ucbvi psrl; --jobs: cells run in N processes
"""

import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from pgexplore.experiments.matrix import FULL_ROWS, Cell, aggregate, cell_config, write_outputs
from pgexplore.experiments.matrix_table import pivot_markdown
from pgexplore.experiments.sweep import run_cell

SPECS = ("crossroads:depth=20", "combination-lock:horizon=16", "deepsea:size=30",
         "riverswim:n_states=12", "deepsea:size=20,deterministic=false",
         "stochastic-chain:n_states=20")
# Cells left out for their cost: PSRL's DeepSea 30 took 618 s of the benchmark's 20 runs.
LEFT_OUT = {("psrl", "deepsea:size=30")}
LAYOUTS, SEEDS, RUNS = (7, 8), (100, 101), 10


def main(out: str, algorithms: list[str], jobs: int = 1) -> None:
    out = Path(out)
    rows = [r for r in FULL_ROWS if r.spec in SPECS]
    grid = []
    for algorithm in algorithms:
        for row in rows:
            if (algorithm, row.spec) in LEFT_OUT:
                continue
            for g, (layout, seed) in enumerate(zip(LAYOUTS, SEEDS, strict=True)):
                grid.append(Cell(algorithm, row, g, cell_config(row, algorithm, RUNS, layout, seed)))
    todo = [(c.config, str(out / "cells" / c.name)) for c in grid]
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        for c, _ in zip(grid, pool.map(run_cell, *zip(*todo, strict=True)), strict=True):
            print(f"ran {c.name}", file=sys.stderr)
    table = aggregate(grid, out)
    write_outputs(out, table, {"held_out": True, "layouts": LAYOUTS, "seeds": SEEDS,
                               "runs": RUNS * len(LAYOUTS), "sampling": "start"})
    print(pivot_markdown(table))


if __name__ == "__main__":
    args = sys.argv[1:]
    jobs = 1
    if "--jobs" in args:
        k = args.index("--jobs")
        jobs = int(args[k + 1])
        del args[k:k + 2]
    main(args[0], args[1:] or ["optimistic-npg", "ucbvi", "psrl"], jobs)
