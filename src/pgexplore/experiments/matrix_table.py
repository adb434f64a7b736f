"""The benchmark's table as text: the matrix (MDP rows, method columns), the per-cell table,
Markdown for the README, and which methods tie for best in each row.

Tied for best: in each row the best method is the one with the fewest median calls to solve;
every method whose bootstrap 95% interval of that median overlaps the best one's is tied
with it (a method whose median is not solved, most of its runs unsolved, never is). A row
where no method's median is solved has no best.
"""

from __future__ import annotations

import math

COLUMNS = ("MDP", "algorithm", "budget", "runs", "solved [95% CI]", "median calls to solve [95% CI]",
           "first solve", "lower bound", "first reward", "final err / V*", "regret (1.30) [95% CI]",
           "regret / (V* K)", "DeepSea score", "wall (s)")


def num(x: float) -> str:
    """A count as text: '-' for NaN, 'inf' for a measure never reached, a half (the median
    of an even number of runs) with its .5."""
    if x != x:
        return "-"
    if x == math.inf:
        return "inf"
    return f"{x:,.0f}" if x == int(x) else f"{x:,.1f}"


def outward(ci) -> list[float]:
    """A calls interval rounded outward to whole calls (its bounds are medians of resamples)."""
    return [math.floor(ci[0]) if math.isfinite(ci[0]) else ci[0],
            math.ceil(ci[1]) if math.isfinite(ci[1]) else ci[1]]


def interval(ci, fmt=None) -> str:
    """[lo, hi] as 'lo-hi' ('-' when unknown: fewer than two runs, or a cell measured before
    intervals were); ``fmt`` None: calls, rounded outward."""
    if not ci or any(v != v for v in ci):
        return "-"
    lo, hi = outward(ci) if fmt is None else ci
    fmt = fmt or num
    return f"{fmt(lo)}–{fmt(hi)}"


def share(r: dict) -> str:
    """The regret over the budget's K calls as a share of V*(s0): the mean shortfall of an
    episode, comparable across MDPs (RiverSwim's rewards make its plain regret 1e5-1e6)."""
    value = r.get("regret_share")
    return "-" if value is None or value != value else f"{value:.3f}"


def display_row(r: dict) -> tuple[str, ...]:
    """A table row as text, in COLUMNS order (the README's full table and benchmark.html)."""
    score = r["bsuite_deepsea_score"]
    pct = lambda x: f"{x:.0%}"  # noqa: E731
    g3 = lambda x: f"{x:.3g}"  # noqa: E731
    return (r["mdp"], r["algorithm"], f"{r['budget']:,}", str(r["runs"]),
            f"{r['solved_share']:.0%} [{interval(r.get('solved_share_ci95'), pct)}]",
            f"{num(r['median_calls_to_solve'])} [{interval(r.get('median_calls_to_solve_ci95'))}]",
            num(r.get("median_calls_to_first_solve", float("nan"))), num(r["lower_bound"]),
            num(r["median_calls_to_first_reward"]), f"{r['final_error_over_v_star']:.2f}",
            f"{r['regret_mean']:.3g} [{interval(r.get('regret_mean_ci95'), g3)}]", share(r),
            "-" if score != score else f"{score:.0%}", f"{r['wall_s']:.1f}")


def size_of(spec: str) -> int:
    """The size parameter of a row's spec (depth, horizon, size or n_states; 6 if none)."""
    params = dict(kv.split("=") for kv in spec.partition(":")[2].split(",") if "=" in kv)
    return next((int(params[k]) for k in ("depth", "horizon", "size", "n_states") if k in params), 6)


def sorted_rows(table: list[dict]) -> list[dict]:
    return sorted(table, key=lambda r: (r["family"], size_of(r["mdp"]), r["algorithm"]))


def _median_ci(r: dict) -> tuple[float, float]:
    """A cell's median-calls interval; an unknown bound (one run) is the median itself."""
    m = r["median_calls_to_solve"]
    lo, hi = r.get("median_calls_to_solve_ci95") or (m, m)
    return (m if lo != lo else lo), (m if hi != hi else hi)


def tied_for_best(cells: list[dict]) -> set[str]:
    """The algorithms of one MDP's cells tied for best (the module's rule)."""
    solved = [r for r in cells if math.isfinite(r["median_calls_to_solve"])]
    if not solved:
        return set()
    lo_b, hi_b = _median_ci(min(solved, key=lambda r: r["median_calls_to_solve"]))
    intervals = {r["algorithm"]: _median_ci(r) for r in solved}
    return {a for a, (lo, hi) in intervals.items() if max(lo, lo_b) <= min(hi, hi_b)}


def markdown_table(table: list[dict]) -> str:
    """The full table: one line per (algorithm, MDP)."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    lines += ["| " + " | ".join(display_row(r)) + " |" for r in sorted_rows(table)]
    return "\n".join(lines) + "\n"


def row_label(table: list[dict], mdp: str) -> str:
    """A matrix row's name: its spec, and its H where the row is in the finite setting."""
    H = next((r.get("horizon") for r in table if r["mdp"] == mdp), None)
    return mdp + (f" (H {H})" if H else "")


def matrix(table: list[dict]) -> tuple[tuple[str, ...], list[tuple[str, str, str, list]]]:
    """(header, rows): one row per MDP (spec, budget, lower bound, cells), one cell per
    algorithm as (share solved, median calls to solve or '', its interval or '', tied for
    best), or None where the algorithm has no cell."""
    algorithms = list(dict.fromkeys(r["algorithm"] for r in table))
    by = {(r["mdp"], r["algorithm"]): r for r in table}
    rows = []
    for mdp in dict.fromkeys(r["mdp"] for r in sorted_rows(table)):
        mine = [by[(mdp, a)] for a in algorithms if (mdp, a) in by]
        best = tied_for_best(mine)
        cells = []
        for a in algorithms:
            r = by.get((mdp, a))
            if r is None:
                cells.append(None)
                continue
            solve = r["median_calls_to_solve"]
            finite = math.isfinite(solve)
            cells.append((f"{r['solved_share']:.0%}", num(solve) if finite else "",
                          interval(r.get("median_calls_to_solve_ci95")) if finite else "",
                          a in best))
        bound = mine[0]["lower_bound"]
        rows.append((mdp, f"{mine[0]['budget']:,}", num(bound), cells))
    return ("MDP", "calls", "lower bound", *algorithms), rows


def pivot_markdown(table: list[dict]) -> str:
    """``matrix`` as Markdown (the README's): each cell 'runs solved · median calls to solve
    (95% interval)', bold where tied for best."""
    header, rows = matrix(table)
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for mdp, budget, bound, cells in rows:
        texts = []
        for cell in cells:
            if cell is None:
                texts.append("-")
                continue
            solved, median, ci, best = cell
            text = solved + (f" · {median}" if median else "")
            text = f"**{text}**" if best else text
            texts.append(text + (f" ({ci})" if ci and ci != "-" else ""))
        lines.append("| " + " | ".join((row_label(table, mdp), budget, bound, *texts)) + " |")
    return "\n".join(lines) + "\n"
