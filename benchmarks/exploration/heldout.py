"""Held-out rows: the benchmark's measurement on layouts and seeds no default was chosen on.

The benchmark's cells use layout_seed 1 and 2 and seeds 0 and 1, and the defaults of the
methods were measured there. This script runs one row per family on layout_seed 7 and 8 and
seeds 100 and 101 (2 groups of 10 runs, the benchmark's budgets, from s0), for the methods
named, and prints the matrix (the cells are resumable under OUT/cells), every measure read
at every episode as in the benchmark.

    python benchmarks/exploration/heldout.py OUT [ALGORITHM ...]   # default: optimistic-npg ucbvi
"""

import sys
from pathlib import Path

from pgexplore.experiments.benchmark import FULL_ROWS, Cell, aggregate, cell_config, write_outputs
from pgexplore.experiments.benchmark_table import pivot_markdown
from pgexplore.experiments.sweep import run_cell

SPECS = ("crossroads:depth=20", "combination-lock:horizon=16", "deepsea:size=30",
         "riverswim:n_states=12")
LAYOUTS, SEEDS, RUNS = (7, 8), (100, 101), 10


def main(out: str, algorithms: list[str]) -> None:
    out = Path(out)
    rows = [r for r in FULL_ROWS if r.spec in SPECS]
    grid = []
    for algorithm in algorithms:
        for row in rows:
            for g, (layout, seed) in enumerate(zip(LAYOUTS, SEEDS, strict=True)):
                grid.append(Cell(algorithm, row, g, cell_config(row, algorithm, RUNS, layout, seed)))
    for c in grid:
        print(f"cell {c.name}", file=sys.stderr)
        run_cell(c.config, str(out / "cells" / c.name))
    table = aggregate(grid, out)
    write_outputs(out, table, {"held_out": True, "layouts": LAYOUTS, "seeds": SEEDS,
                               "runs": RUNS * len(LAYOUTS), "sampling": "start"})
    print(pivot_markdown(table))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:] or ["optimistic-npg", "ucbvi"])
