"""optimistic-npg's step eta against its regret (1.30) on three benchmark rows, with the papers'
theory step beside the constants: the plot of docs/optimistic_npg.md, "The step".

Every point is a benchmark cell (``experiments.benchmark``: 20 runs in 2 groups, layouts 1 and
2, seeds 0 and 1, from s0, the row's budget, the error of every episode), run with ``--set
step=ETA`` (the first update's step; later ones grow by the default ``step_growth``)
or ``step_schedule=theory`` (the papers' constant step), every other option at its default; the
cells are resumable under OUT/eta-*/cells. Writes OUT/step.json (each row's mean regret and
bootstrap 95% interval per step) and OUT/npg_step.png/.svg (log-log, the interval as a bar, the
theory step as a dashed line).

    python benchmarks/exploration/npg_step.py OUT [--jobs 2] [--constant CONSTANT.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pgexplore.experiments.matrix import run_benchmark
from pgexplore.experiments.store import atomic_write_json
from pgexplore.methods.value.config import NPG_STEP, NPG_STEP_GROWTH

# Rows on either side of the default's trade: crossroads 10 gains from a larger step, the lock
# 20 and RiverSwim 12 lose from one (benchmarks/exploration/LOG.md).
ROWS = ("crossroads:depth=10", "combination-lock:horizon=20", "riverswim:n_states=12")
STEPS = (3.0, 10.0, 20.0, 30.0, 40.0, 100.0, 300.0, 1000.0)


def sweep(out: Path, jobs: int) -> dict:
    """{row: {"steps": [...], "regret": [...], "ci95": [...], "theory": (mean, ci)}}."""
    points: dict[str, dict] = {r: {"steps": [], "regret": [], "ci95": []} for r in ROWS}
    settings = [(f"eta-{eta:g}", {"step": eta}) for eta in STEPS]
    settings.append(("eta-theory", {"step_schedule": "theory"}))
    for name, options in settings:
        table = run_benchmark(out / name, only=["optimistic-npg", *ROWS], jobs=jobs,
                              options=options, log=lambda *_: None)
        for cell in table:
            entry = (cell["regret_mean"], cell["regret_mean_ci95"])
            if name == "eta-theory":
                points[cell["mdp"]]["theory"] = entry
            else:
                p = points[cell["mdp"]]
                p["steps"].append(options["step"])
                p["regret"].append(entry[0])
                p["ci95"].append(entry[1])
    return points


def plot(points: dict, out: Path, constant: dict | None = None) -> None:
    import matplotlib.pyplot as plt

    from pgexplore.plots.figures import save

    fig, axes = plt.subplots(1, len(points), figsize=(4.2 * len(points), 3.4))
    for ax, (row, p) in zip(axes, points.items(), strict=True):
        lo = [m - c[0] for m, c in zip(p["regret"], p["ci95"], strict=True)]
        hi = [c[1] - m for m, c in zip(p["regret"], p["ci95"], strict=True)]
        ax.errorbar(p["steps"], p["regret"], yerr=[lo, hi], marker="o", capsize=3,
                    label=f"eta_0, growing x{NPG_STEP_GROWTH:g} an update (default)")
        if constant is not None and row in constant:
            c = constant[row]
            ax.plot(c["steps"], c["regret"], marker="s", ls="-", color="C1", alpha=0.7,
                    label="constant eta (step_growth = 1)")
        if "theory" in p:
            ax.axhline(p["theory"][0], ls="--", color="gray",
                       label=f"theory step: {p['theory'][0]:.3g}")
        ax.axvline(NPG_STEP, ls=":", color="C2", label=f"default eta {NPG_STEP:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("eta_0 (step)")
        ax.set_title(row, fontsize=9)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.22))
    axes[0].set_ylabel("regret (1.30), mean of 20 runs")
    fig.tight_layout()
    save(fig, out / "step")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--plot-only", action="store_true", help="redraw OUT/step.json")
    parser.add_argument("--constant", type=Path, help="an earlier step.json measured with "
                                                      "step_growth = 1, drawn beside")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.plot_only:
        points = json.loads((args.out / "step.json").read_text())
    else:
        points = sweep(args.out, args.jobs)
        atomic_write_json(args.out / "step.json", points)
    plot(points, args.out, json.loads(args.constant.read_text()) if args.constant else None)
    for row, p in points.items():
        cells = ", ".join(f"{s:g}: {m:.3g}" for s, m in zip(p["steps"], p["regret"], strict=True))
        print(f"{row}: {cells}; theory {p['theory'][0]:.3g}")


if __name__ == "__main__":
    main()
