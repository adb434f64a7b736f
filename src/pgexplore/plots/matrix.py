"""The benchmark's figures: calls to solve against size, and regret against calls, per family.

Both take the benchmark's table rows (``experiments.benchmark.aggregate``) of one MDP family
and write PNG and SVG (``figures.save``). Every number drawn is a cell's exact measure; the
bars and bands are the cells' 95% intervals.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pgexplore.experiments.matrix_table import size_of
from pgexplore.plots.figures import METHOD_COLORS, METHOD_MARKERS, STYLES, plt, save

FAMILY_NAMES = {"crossroads": "Crossroads", "combination-lock": "Combination lock",
                "deepsea": "DeepSea", "riverswim": "RiverSwim",
                "deepsea-stochastic": "DeepSea stochastic", "stochastic-chain": "Stochastic chain"}
SIZE_NAMES = {"crossroads": "depth H", "combination-lock": "horizon", "deepsea": "size N",
              "riverswim": "states", "deepsea-stochastic": "size N", "stochastic-chain": "states"}


def family_name(family: str) -> str:
    return FAMILY_NAMES.get(family, family)


def _style(i: int) -> dict:
    return {"color": METHOD_COLORS[i % len(METHOD_COLORS)], "marker": METHOD_MARKERS[i % len(METHOD_MARKERS)]}


def calls_to_solve_plot(rows: list[dict], family: str, stem: Path) -> list[Path]:
    """Median calls to solve against size, log scale, one line per algorithm with its 95%
    interval as bars; the lower bound dashed where there is one. An algorithm whose median is
    not solved (most runs unsolved) is marked in the band above the axes, labelled "not
    solved", never on the data axis. A family with one size is drawn on a categorical axis."""
    algorithms = list(dict.fromkeys(r["algorithm"] for r in rows))
    sizes = sorted({size_of(r["mdp"]) for r in rows})
    categorical = len(sizes) == 1
    where = (lambda s: 0.0) if categorical else float
    fig, (top, ax) = plt.subplots(2, 1, sharex=True, figsize=(6.8, 3.9),
                                  gridspec_kw={"height_ratios": [1, 4.5], "hspace": 0.06})
    n = len(algorithms)
    for i, algorithm in enumerate(algorithms):
        mine = sorted((r for r in rows if r["algorithm"] == algorithm), key=lambda r: size_of(r["mdp"]))
        # a small offset per method keeps the interval bars apart
        shift = (i - (n - 1) / 2) * (0.06 if categorical else 0.012)
        x = np.array([where(size_of(r["mdp"])) for r in mine])
        x = x + shift if categorical else x * (1 + shift)
        y = np.array([r["median_calls_to_solve"] for r in mine])
        ok = np.isfinite(y)
        ci = np.array([r.get("median_calls_to_solve_ci95") or [np.nan, np.nan] for r in mine], float)
        lo = np.where(np.isfinite(ci[:, 0]), ci[:, 0], y)
        hi = np.where(np.isfinite(ci[:, 1]), ci[:, 1], max(r["budget"] for r in rows))
        st = _style(i)
        ax.plot(x, np.where(ok, y, np.nan), ls=STYLES[i % len(STYLES)], label=algorithm, **st)
        ax.errorbar(x[ok], y[ok], yerr=[y[ok] - lo[ok], hi[ok] - y[ok]], fmt="none",
                    ecolor=st["color"], elinewidth=0.8, capsize=2)
        top.plot(x[~ok], np.full((~ok).sum(), n - 1 - i), ls="none", mfc="none", **st)
    bound = sorted({(size_of(r["mdp"]), r["lower_bound"]) for r in rows if np.isfinite(r["lower_bound"])})
    if bound:
        bx, by = zip(*bound, strict=True)
        ax.plot([where(b) for b in bx], by, color="#000000", ls="--", lw=1,
                label="lower bound 1 + H(A-1)/2")
    ax.set_yscale("log")
    top.set_ylim(-1, n)
    top.set_yticks([])
    top.set_ylabel("not\nsolved", rotation=0, ha="right", va="center", fontsize=8)
    top.grid(False)
    for side in ("top", "right"):
        top.spines[side].set_visible(True)
    top.set_facecolor("#f4f4f4")
    if categorical:
        ax.set_xticks([0.0], [f"{SIZE_NAMES.get(family, 'size')} {sizes[0]}"])
        ax.set_xlim(-0.5, 0.5)
    else:
        ax.set_xlabel(SIZE_NAMES.get(family, "size"))
    ax.set_ylabel("median calls to solve")
    top.set_title(f"{family_name(family)}: calls to solve from s0 (bars: 95% interval)")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.6), fontsize=7)
    return save(fig, stem)


def regret_plot(rows: list[dict], family: str, stem: Path) -> list[Path]:
    """Cumulative regret (1.30) against calls, log-log, one panel per size: each algorithm's
    mean over runs with its pointwise 95% band (``regret_curve``), and a sqrt(K) line through
    the largest final mean for reference."""
    algorithms = list(dict.fromkeys(r["algorithm"] for r in rows))
    specs = sorted(dict.fromkeys(r["mdp"] for r in rows), key=size_of)
    fig, axes = plt.subplots(1, len(specs), figsize=(3.2 * len(specs) + 1.6, 3.0), squeeze=False)
    for ax, spec in zip(axes[0], specs, strict=True):
        finals = []
        for i, algorithm in enumerate(algorithms):
            r = next((r for r in rows if r["mdp"] == spec and r["algorithm"] == algorithm), None)
            if r is None or "regret_curve" not in r:
                continue
            c = r["regret_curve"]
            x, m = np.asarray(c["calls"]), np.asarray(c["mean"])
            color = _style(i)["color"]
            ax.plot(x, np.where(m > 0, m, np.nan), color=color, ls=STYLES[i % len(STYLES)], lw=1.3,
                    label=algorithm)
            lo, hi = np.asarray(c["lo"], float), np.asarray(c["hi"], float)
            if np.isfinite(lo).all():
                ax.fill_between(x, np.maximum(lo, m * 1e-3), hi, color=color, alpha=0.15, lw=0)
            finals.append((x[-1], m[-1]))
        if finals:
            xk, mk = max(finals, key=lambda t: t[1])
            xs = np.geomspace(1, xk, 32)
            ax.plot(xs, mk * np.sqrt(xs / xk), color="#000000", ls=":", lw=1, label="∝ sqrt(K)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("calls K")
        ax.set_title(spec, fontsize=8)
    axes[0][0].set_ylabel("regret (1.30)")
    axes[0][-1].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7)
    fig.suptitle(f"{family_name(family)}: cumulative regret against calls (mean, 95% band)",
                 fontsize=9)
    fig.tight_layout()
    return save(fig, stem)


def profile_plot(agg: dict, stem: Path) -> list[Path]:
    """The performance profile (``experiments.aggregates``): rho(tau) against tau on a log axis
    from 1 to 10, one step line per method with its 95% band."""
    fig, ax = plt.subplots(figsize=(6.8, 3.9))
    tau = np.asarray(agg["tau"])
    for i, (method, p) in enumerate(agg["profile"].items()):
        st = _style(i)
        # a marker each (every tenth of the line) tells apart colours that look alike
        ax.step(tau, p["value"], where="post", color=st["color"], ls=STYLES[i % len(STYLES)],
                marker=st["marker"], markersize=3.5, markevery=0.1, label=method)
        ax.fill_between(tau, p["lo"], p["hi"], step="post", color=st["color"], alpha=0.12, lw=0)
    ax.set_xscale("log")
    ax.set_xlim(1, tau.max())
    ax.set_xticks([1, 2, 5, 10], ["1", "2", "5", "10"])
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("tau: mean regret within tau times the row's best")
    ax.set_ylabel(f"share of the {len(agg['rows'])} rows")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    return save(fig, stem)
