"""The benchmark as it stands: each method's latest full set of cells, merged into one table.

Every method's cells come from the last full run that changed them (README.md beside this file
lists the runs): the 2026-12-15 grid for every method, then `explore`'s cells of 2026-12-19
(its running baseline's window), `pcpg`'s of the same day, and `optimistic-npg`'s and
`ucbvi`'s of 2026-12-20 (the new method, and UCBVI re-measured beside it). Writes latest/benchmark.json,
.parquet, the calls-to-solve plots and benchmark.html, as `pgexplore benchmark` would, and
prints the README's matrix. Nothing is re-run: `pgexplore benchmark --out DIR` re-measures.

    python benchmarks/exploration/latest.py
"""

import json
from pathlib import Path

from pgexplore.experiments.benchmark import pivot_markdown, write_outputs

HERE = Path(__file__).parent
SOURCES = (("2026-12-15-full-pg-bonus.json", None),
           ("2026-12-19-baseline-window-5.json", {"explore"}),
           ("2026-12-19-others-baseline-window-5.json", {"pcpg"}),
           ("2026-12-20-optimistic-npg.json", {"optimistic-npg", "ucbvi"}))


def main() -> None:
    cells: dict[tuple[str, str], dict] = {}
    order: list[str] = []
    for name, methods in SOURCES:
        data = json.loads((HERE / name).read_text())
        for row in data["table"]:
            if methods is None or row["algorithm"] in methods:
                cells[(row["algorithm"], row["mdp"])] = row
                if row["algorithm"] not in order:
                    order.append(row["algorithm"])
    table = sorted(cells.values(), key=lambda r: order.index(r["algorithm"]))
    settings = {"merged_from": [name for name, _ in SOURCES], "runs": 20, "sampling": "start",
                "groups": 2}
    out = HERE / "latest"
    out.mkdir(exist_ok=True)
    write_outputs(out, table, settings)
    print(pivot_markdown(table))


if __name__ == "__main__":
    main()
