"""The benchmark as it stands: each method's latest full set of cells, merged into one table.

Every method's cells come from the last full run that changed them (README.md beside this file
lists the runs; SOURCES below names them). Writes latest/benchmark.json, .parquet, the figures
and benchmark.html, as `pgexplore benchmark` would, and prints the README's matrix; with
`--setting finite`, the finite-horizon matrix's (FINITE_SOURCES) into finite/. Nothing is
re-run: `pgexplore benchmark --out DIR` re-measures.

Cells measured by different pgexplore versions (a cell without provenance, measured before it
was recorded, counts as an unknown version) are refused unless --allow-mixed is given; the page
then marks them.

    python benchmarks/exploration/latest.py [--allow-mixed] [--setting finite]
"""

import sys
from pathlib import Path

from pgexplore.experiments.matrix import read_table, write_outputs
from pgexplore.experiments.matrix_table import pivot_markdown

HERE = Path(__file__).parent
# (file, the methods taken from it; None: every method)
SOURCES = (("2026-12-21-full-every-episode.json", None),
           ("2026-12-21-psrl.json", None),
           ("2026-12-21-stochastic-rows.json", None),
           ("2026-12-21-rlsvi.json", None),
           ("2026-12-22-optimistic-npg-growing-step.json", ("optimistic-npg",)),
           ("2026-12-25-psrl.json", ("psrl",)))
FINITE_SOURCES = (("2026-12-25-finite.json", None),
                  ("2026-12-25-finite-psrl.json", ("psrl",)))


def merge(sources, allow_mixed: bool) -> list[dict]:
    """The cells of ``sources``, later files winning; refuses mixed pgexplore versions unless
    ``allow_mixed`` (SystemExit naming them)."""
    cells: dict[tuple[str, str], dict] = {}
    order: list[str] = []
    for name, methods in sources:
        _, table = read_table(HERE / name)
        for row in table:
            if methods is None or row["algorithm"] in methods:
                cells[(row["algorithm"], row["mdp"])] = row
                if row["algorithm"] not in order:
                    order.append(row["algorithm"])
    versions = {(r.get("provenance") or {}).get("pgexplore") for r in cells.values()}
    if len(versions) > 1 and not allow_mixed:
        named = ", ".join(sorted(str(v) if v else "unknown" for v in versions))
        raise SystemExit(f"the cells were measured by different pgexplore versions ({named}): "
                         "--allow-mixed merges them and the page marks them")
    return sorted(cells.values(), key=lambda r: order.index(r["algorithm"]))


def main(argv: list[str]) -> None:
    args = list(argv)
    finite = args[:2] == ["--setting", "finite"] or args[-2:] == ["--setting", "finite"]
    if finite:
        i = args.index("--setting")
        del args[i:i + 2]
    unknown = [a for a in args if a != "--allow-mixed"]
    if unknown:
        raise SystemExit(f"unknown argument {unknown[0]!r} (the options are --allow-mixed and "
                         "--setting finite)")
    sources = FINITE_SOURCES if finite else SOURCES
    table = merge(sources, "--allow-mixed" in args)
    settings = {"merged_from": [name for name, _ in sources], "runs": 20, "sampling": "start",
                "groups": 2}
    if finite:
        first, _ = read_table(HERE / sources[0][0])
        settings |= {"setting": "finite", "rows": first["rows"]}
    out = HERE / ("finite" if finite else "latest")
    out.mkdir(exist_ok=True)
    write_outputs(out, table, settings)
    print(pivot_markdown(table))


if __name__ == "__main__":
    main(sys.argv[1:])
