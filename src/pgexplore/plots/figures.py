"""Chapter-6 figures in one matplotlib style that survives grey print.

Every function takes arrays (no files) and returns a Figure; ``save`` writes PNG and SVG.
Runs' curves are (R, K) arrays; "mean +- 1 std" bands are pointwise over runs, as in 6.1.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

# Okabe-Ito colours with distinct line styles: readable in colour and in grey.
COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
STYLES = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1)), "-")
# The benchmark's methods (up to 11 lines on one plot): a colour and a marker each.
METHOD_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
                 "#882255", "#999999", "#44AA99", "#F0E442", "#661100", "#332288", "#AA4499")
METHOD_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "h", "<", ">", "p", "d", "8")
OPTIMUM = dict(color="#009E73", lw=1.2, ls=(0, (4, 2)), label="optimum")

plt.rcParams.update({"figure.dpi": 110, "savefig.dpi": 110, "font.size": 9, "axes.grid": True,
                     "grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False,
                     "legend.fontsize": 8, "legend.frameon": False})


def moving_average(x: np.ndarray, n: int = 10) -> np.ndarray:
    """Trailing moving average of length n along the last axis (shorter at the start)."""
    x = np.asarray(x, dtype=np.float64)
    c = np.cumsum(np.nan_to_num(x), axis=-1)
    out = np.empty_like(c)
    out[..., :n] = c[..., :n] / np.arange(1, min(n, x.shape[-1]) + 1)
    out[..., n:] = (c[..., n:] - c[..., :-n]) / n
    return out


def band(ax, x, runs: np.ndarray, i: int = 0, label: str | None = None) -> None:
    """Pointwise mean over runs with a one-standard-deviation band, at the episodes that
    have a value (the exact metrics are on a grid of episodes)."""
    keep = np.isfinite(runs).any(axis=0)
    x, runs = np.asarray(x)[keep], runs[:, keep]
    m, s = np.nanmean(runs, axis=0), np.nanstd(runs, axis=0)
    ax.plot(x, m, color=COLORS[i % 7], ls=STYLES[i % 7], lw=1.5, label=label)
    ax.fill_between(x, m - s, m + s, color=COLORS[i % 7], alpha=0.18, lw=0)


def value_figure(ret: np.ndarray, v_star: float, title: str) -> plt.Figure:
    """Figure 6.1: (a-c) three runs' episode values and moving averages, (e) all runs'
    moving averages overlaid, (f) their mean with a one-std band. ``ret``: (R, K)."""
    R, K = ret.shape
    x = np.arange(1, K + 1)
    ma = moving_average(ret, 10)
    fig, axes = plt.subplots(1, 5, figsize=(15, 2.8), sharey=True)
    for j in range(3):
        ax = axes[j]
        r = min(j, R - 1)
        ax.scatter(x, ret[r], s=3, color=COLORS[5], alpha=0.5, label="episode")
        ax.plot(x, ma[r], color=COLORS[0], lw=1.2, label="moving average (10)")
        ax.axhline(v_star, **OPTIMUM)
        ax.set_title(f"({'abc'[j]}) run {r + 1}")
        ax.set_xlabel("episode")
    axes[0].set_ylabel("value of the start state")
    axes[0].legend(loc="lower right")
    for r in range(R):
        axes[3].plot(x, ma[r], color=COLORS[0], lw=0.5, alpha=max(0.05, min(0.6, 8 / R)))
    axes[3].axhline(v_star, **OPTIMUM)
    axes[3].set_title(f"(e) {R} runs, moving averages")
    band(axes[4], x, ma, 0, "mean +- 1 std")
    axes[4].axhline(v_star, **OPTIMUM)
    axes[4].set_title("(f) pointwise mean")
    axes[4].legend(loc="lower right")
    for ax in axes[3:]:
        ax.set_xlabel("episode")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def regret_figure(regret: np.ndarray, title: str) -> plt.Figure:
    """Figure 6.2: (a) every run's regret, (b) mean with a one-std band."""
    R, K = regret.shape
    x = np.arange(1, K + 1)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3), sharey=True)
    for r in range(R):
        axes[0].plot(x, regret[r], color=COLORS[0], lw=0.5, alpha=max(0.05, min(0.6, 8 / R)))
    axes[0].set_title(f"(a) {R} runs")
    band(axes[1], x, regret, 0, "mean +- 1 std")
    axes[1].set_title("(b) pointwise mean")
    axes[1].legend(loc="upper left")
    for ax in axes:
        ax.set_xlabel("episode")
    axes[0].set_ylabel("regret (5.2)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def error_regret_figure(panels: list[dict], title: str, zoom: bool = False) -> plt.Figure:
    """Figures 6.3-6.5, 6.8, 6.11, 6.12: per panel, V^{pi_k}(rho) with V*(rho) (top) and the
    regret (bottom); ``zoom`` adds a row with the value's y-axis fitted to the mean curve."""
    n = len(panels)
    rows = 3 if zoom else 2
    fig, axes = plt.subplots(rows, n, figsize=(4.2 * n, 2.6 * rows), squeeze=False)
    for j, p in enumerate(panels):
        value, regret = p["value"], p["regret"]
        x = np.arange(1, value.shape[1] + 1)
        ax = axes[0, j]
        band(ax, x, value, j, "V(rho), mean +- 1 std")
        ax.axhline(p["v_star"], **OPTIMUM)
        ax.set_title(p["label"])
        ax.set_ylabel("value V^pi(rho)")
        ax.legend(loc="lower right")
        band(axes[1, j], x, regret, j, "regret, mean +- 1 std")
        axes[1, j].set_ylabel("regret (5.12)")
        axes[1, j].legend(loc="upper left")
        if zoom:
            m = np.nanmean(value[:, np.isfinite(value).any(axis=0)], axis=0)  # off-grid: all NaN
            lo, hi = np.nanmin(m), np.nanmax(m)
            # A flat curve (the runs that never leave s0: V = 0 to float round-off) keeps the
            # top row's scale: a zoom would draw the 1e-14 noise on a 1e-12 axis.
            flat = hi - lo <= 1e-6 * max(abs(p["v_star"]), 1e-12)
            pad = max((hi - lo) * 0.2, 1e-12)
            band(axes[2, j], x, value, j, "V(rho), flat: not zoomed" if flat else "V(rho), zoomed")
            axes[2, j].set_ylim(*((min(lo, 0.0) - 0.05 * p["v_star"], 1.05 * p["v_star"]) if flat
                                  else (lo - pad, hi + pad)))
            axes[2, j].set_ylabel("value (zoom)")
            axes[2, j].legend(loc="lower right")
        for i in range(rows):
            axes[i, j].set_xlabel("episode")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def mu_figure(d_exact: np.ndarray, dhat: np.ndarray, steps: tuple[int, ...], ideal: np.ndarray,
              uniform: np.ndarray, title: str, inner_ratio: np.ndarray | None = None,
              extra: tuple[tuple[str, np.ndarray], ...] = ()) -> plt.Figure:
    """Figures 6.6, 6.9: d^{pi~^n} per exploration step n (mean +- std over runs, exact; the
    D_n-sample estimate as markers) against the ideal gamma^n (green) and the uniform
    policy's (1/4)^n (red); wide view (linear) and detail (log scale); with ``inner_ratio``
    (runs, N) a third panel: V^{pi^{n+1}}_{M^n}(mu^n) / V*_{M^n}(mu^n) per step n (1: the
    inner problem solved; steps a run did not take are NaN and left out). ``extra``: (label,
    (runs, S) final covers) of other runs (another budget), drawn as black dashed lines."""
    S = d_exact.shape[-1]
    x = np.arange(S)
    if inner_ratio is not None:  # two rows: each panel near the page's width (was 16 x 3.4)
        fig = plt.figure(figsize=(11, 7.4))
        grid = fig.add_gridspec(2, 2)
        axes = [fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1]),
                fig.add_subplot(grid[1, :])]
    else:
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    if inner_ratio is not None:
        ax = axes[2]
        n = np.arange(inner_ratio.shape[1])
        band(ax, n, inner_ratio, 0, "mean +- 1 std over runs")
        ax.set_ylim(0, 1.05)
        ax.set_xlabel("exploration step n")
        ax.set_ylabel("inner ratio")
        ax.set_title("inner problems: V^{pi^{n+1}}(mu^n) / V*(mu^n)")
        ax.legend(loc="lower right")
    for ax, log in zip(axes[:2], (False, True), strict=True):
        ax.plot(x, ideal, color="#009E73", lw=2, ls="--", marker="s", ms=3, label="ideal: gamma^n")
        ax.plot(x, uniform, color="#D55E00", lw=2, ls=":", marker="v", ms=3, label="uniform policy: (1/4)^n")
        for i, n in enumerate(steps):
            runs = d_exact[:, n]
            m, s = runs.mean(axis=0), runs.std(axis=0)
            c = ("#0072B2", "#CC79A7", "#56B4E9", "#000000", "#E69F00")[i % 5]
            ax.plot(x, m, color=c, ls=STYLES[i % 7], lw=1.4, marker="o", ms=3, label=f"n = {n}")
            ax.fill_between(x, np.maximum(m - s, 1e-12 if log else 0), m + s, color=c, alpha=0.15, lw=0)
            ax.scatter(x, dhat[:, n].mean(axis=0), color=c, marker="x", s=14)
        for j, (label, cover) in enumerate(extra):
            ax.plot(x, cover.mean(axis=0), color="#000000", ls=STYLES[(j + 1) % 7], lw=1.2, label=label)
        ax.set_xlabel("state (depth)")
        ax.set_ylabel("visitation probability")
        if log:
            ax.set_yscale("log")
            ax.set_ylim(1e-7, 1.5)
            ax.set_title("detail (log scale); x = estimated from D_n Visits")
        else:
            ax.set_title("wide view")
    axes[0].legend(loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def compare_figure(panels: list[dict], title: str) -> plt.Figure:
    """Figures 6.7, 6.10: error and regret of two algorithms on the same budget."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    for j, p in enumerate(panels):
        x = np.arange(1, p["error"].shape[1] + 1)
        band(axes[0], x, p["error"], j, p["label"])
        band(axes[1], x, p["regret"], j, p["label"])
    axes[0].set_ylabel("error err_rho (1.29)")
    axes[1].set_ylabel("regret (5.12)")
    for ax in axes:
        ax.set_xlabel("calls to the real sampling model")
    # one legend below both panels: inside, it covered the bands (B.1)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=len(panels),
               bbox_to_anchor=(0.5, -0.02))
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def cartpole_curve(lengths: np.ndarray, title: str) -> plt.Figure:
    """Figure 6.14: balanced timesteps per episode, moving average, mean +- 1 std over runs."""
    x = np.arange(1, lengths.shape[1] + 1)
    fig, ax = plt.subplots(figsize=(6, 3))
    band(ax, x, moving_average(lengths, 10), 0, f"{lengths.shape[0]} runs, mean +- 1 std (MA 10)")
    ax.axhline(200, **{**OPTIMUM, "label": "200-step limit"})
    ax.set_xlabel("episode")
    ax.set_ylabel("balanced timesteps")
    ax.legend(loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def draw_cartpole(ax, state: np.ndarray, x_limit: float = 2.4) -> None:
    """A stylized cart and pole (Figure 6.13a) at ``state`` = (x, x_dot, theta, theta_dot)."""
    x, _, theta, _ = state
    ax.set_xlim(-x_limit - 0.5, x_limit + 0.5)
    ax.set_ylim(-0.4, 1.4)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.plot([-x_limit - 0.5, x_limit + 0.5], [0, 0], color="#000000", lw=1)
    ax.add_patch(plt.Rectangle((x - 0.25, 0.0), 0.5, 0.25, color="#0072B2"))
    ax.plot([x, x + np.sin(theta)], [0.25, 0.25 + np.cos(theta)], color="#D55E00", lw=4)
    ax.plot([x], [0.25], "o", color="#000000", ms=4)


def cartpole_frames(states: np.ndarray, title: str, n_frames: int = 5) -> plt.Figure:
    idx = np.linspace(0, len(states) - 1, n_frames).round().astype(int)
    fig, axes = plt.subplots(1, n_frames, figsize=(2.6 * n_frames, 1.9))
    for ax, i in zip(axes, idx, strict=True):
        draw_cartpole(ax, states[i])
        ax.set_title(f"t = {i}")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def save_gif(states: np.ndarray, path: Path, every: int = 4) -> None:
    """An animated GIF of the cart-pole trajectory (Pillow, which matplotlib brings)."""
    from PIL import Image

    frames = []
    for i in range(0, len(states), every):
        fig, ax = plt.subplots(figsize=(3.2, 1.6))
        draw_cartpole(ax, states[i])
        fig.canvas.draw()
        frames.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3]))
        plt.close(fig)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=80, loop=0)


def save(fig: plt.Figure, stem: Path) -> list[Path]:
    """Write ``stem``.png and ``stem``.svg; return both paths. The same figure gives the same
    bytes: no date in the metadata, and the SVG's element ids from a fixed salt (matplotlib
    draws them at random otherwise, so committed SVGs changed at every rebuild)."""
    out = []
    for ext in ("png", "svg"):
        p = stem.with_suffix(f".{ext}")
        with plt.rc_context({"svg.hashsalt": "pgexplore"}):
            fig.savefig(p, bbox_inches="tight", metadata={"Date": None} if ext == "svg" else None)
        out.append(p)
    plt.close(fig)
    return out
