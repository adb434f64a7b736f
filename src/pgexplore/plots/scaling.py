"""DeepSea's scaling figure (``experiments.scaling``): each measure's median calls against the
size N on log-log axes, one line per method with its 95% bars, beside the 2^N line of
dithering and the N(N + 1) line of pair-by-pair optimism. A median not reached within the
budget is drawn as a hollow marker at the panel's top, never on the data axis."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pgexplore.experiments.scaling import MEASURES
from pgexplore.plots.figures import STYLES, plt, save
from pgexplore.plots.matrix import _style, family_name


def scaling_plot(entries: list[dict], family: str, setting: str, stem: Path) -> list[Path]:
    """One panel per measure the family's entries hold (``scaling.scaling_table``); writes PNG
    and SVG at ``stem``."""
    entries = [e for e in entries if e["family"] == family and e["setting"] == setting]
    names = [m for m in MEASURES if any(m in e["measures"] for e in entries)]
    sizes = sorted({n for e in entries for n in e["sizes"]})
    top = 1.6 * max(b for e in entries for b in e["budget"])
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names) + 1.8, 3.3), squeeze=False,
                             layout="constrained")
    grid = np.geomspace(min(sizes), max(sizes), 64)
    for ax, name in zip(axes[0], names, strict=True):
        for i, e in enumerate(entries):
            m = e["measures"].get(name)
            if m is None:
                continue
            x, y = np.asarray(e["sizes"], float), np.asarray(m["median"])
            ci = np.asarray(m["ci95"], float)
            ok = np.isfinite(y)
            hi = np.where(np.isfinite(ci[:, 1]), ci[:, 1], top)
            shift = 1 + 0.012 * (i - (len(entries) - 1) / 2)  # keeps the bars apart
            st = _style(i)
            ax.plot(x * shift, np.where(ok, y, np.nan), ls=STYLES[i % len(STYLES)], ms=4,
                    label=e["algorithm"], **st)
            ax.errorbar(x[ok] * shift, y[ok], yerr=[y[ok] - ci[ok, 0], hi[ok] - y[ok]], fmt="none",
                        ecolor=st["color"], elinewidth=0.8, capsize=2)
            ax.plot(x[~ok] * shift, np.full((~ok).sum(), top), ls="none", mfc="none", ms=5, **st)
        ax.plot(grid, np.minimum(2.0 ** grid, 10 * top), color="#000000", ls="--", lw=1,
                label="2^N (dithering)")
        ax.plot(grid, grid * (grid + 1), color="#777777", ls=":", lw=1.2,
                label="N(N + 1) (pair by pair)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(1, 1.3 * top)
        ax.set_xticks(sizes, [str(n) for n in sizes])
        ax.minorticks_off()
        ax.set_xlabel("size N")
        ax.set_title(MEASURES[name][1], fontsize=8)
    axes[0][0].set_ylabel("median calls")
    fig.legend(*axes[0][-1].get_legend_handles_labels(), loc="outside right center", fontsize=7)
    fig.suptitle(f"{family_name(family)}, {setting} setting: cost of exploration against N "
                 "(median over runs, 95% bars; hollow on top: not reached)", fontsize=9)
    return save(fig, stem)
