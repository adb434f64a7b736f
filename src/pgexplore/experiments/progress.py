"""Progress of the long commands: item k of N, the time so far, and the time left.

``Eta`` is the estimate, pure but for the clock. The time left is fitted to the items done
so far as t = a + b w: a fixed cost per item (JAX compiles each new program shape: a few
seconds a cell, most of a quick cell's time) and a cost per unit of work w (runs x calls),
by least squares with both coefficients at least 0. With one item done it is that item's
rate. Items of a ``kind`` (the benchmark's: the method, whose cost per call differs by 100x
between PSRL and the random policy) are fitted on the items of that kind done so far; a kind
not seen yet on every item done. The rate alone, ``a = 0`` and one kind, was optimistic by
3-6x on the quick benchmark (``about 3 s left``, then 17 s more): its first cells compile,
its later ones are larger and slower.

Every estimate is kept (``history``: elapsed, items done, seconds left), so that a run can be
checked against its own end (``benchmark`` writes them to OUT/progress.json;
benchmarks/README.md, "Progress estimates").
"""

from __future__ import annotations

import time

import numpy as np


def duration(seconds: float) -> str:
    """'45 s', '3 min 20 s', '1 h 05 min'."""
    s = round(seconds)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def fit_left(done_work: list[float], done_seconds: list[float], left_work: list[float]) -> float:
    """Seconds for the items of ``left_work``, from t = a + b w fitted to the items done
    (module docstring); NaN before any is done."""
    w, t = np.asarray(done_work, float), np.asarray(done_seconds, float)
    if w.size == 0:
        return float("nan")
    left = np.asarray(left_work, float)
    if w.size == 1 or np.ptp(w) == 0:  # one size: its rate per unit of work (per item if none)
        return float(t.sum() / w.sum() * left.sum() if w.sum() > 0 else t.mean() * left.size)
    (a, b), *_ = np.linalg.lstsq(np.stack([np.ones_like(w), w], axis=1), t, rcond=None)
    if a < 0:  # no fixed cost: the rate through the origin
        a, b = 0.0, float(t @ w / (w @ w))
    elif b < 0:  # no cost per unit: the mean time per item
        a, b = float(t.mean()), 0.0
    return float(a * left.size + b * left.sum())


class Eta:
    """Items of known ``work`` (e.g. runs x calls each), done in order. ``line(k, label)``
    before item k says k of N, the elapsed time and the time left (none before the first item
    is done); ``status()`` says it again at the current time; ``finish()`` after the last."""

    def __init__(self, work: list[float], kinds: list | None = None):
        self.work, self.t0 = [float(w) for w in work], time.perf_counter()
        self.kinds = list(kinds) if kinds is not None else [None] * len(self.work)
        self.ends: list[float] = []  # elapsed time at the end of each item done
        self.k, self.label, self.finished = 0, "", False
        self.history: list[tuple[float, int, float]] = []

    def _left(self) -> float:
        n = len(self.ends)
        if n == 0:
            return float("nan")
        seconds = np.diff([0.0, *self.ends]).tolist()
        done, kinds = self.work[:n], self.kinds[:n]
        left = 0.0
        for kind in dict.fromkeys(self.kinds[n:]):
            todo = [w for w, q in zip(self.work[n:], self.kinds[n:], strict=True) if q == kind]
            mine = [i for i, q in enumerate(kinds) if q == kind]
            if mine:
                left += fit_left([done[i] for i in mine], [seconds[i] for i in mine], todo)
            else:
                left += fit_left(done, seconds, todo)
        return left

    def line(self, k: int, label: str) -> str:
        elapsed = time.perf_counter() - self.t0
        while len(self.ends) < k:  # the items before k are done
            self.ends.append(elapsed)
        self.k, self.label = k, label
        left = self._left()
        self.history.append((elapsed, k, left))
        return self._text(elapsed, left)

    def remaining(self) -> float:
        """Seconds left now: the estimate less the time spent on the current item so far (at
        least 0; NaN before the first item is done)."""
        since = time.perf_counter() - self.t0 - (self.ends[-1] if self.ends else 0.0)
        return max(0.0, self._left() - since) if self.ends else float("nan")

    def status(self) -> str:
        """The current item's line at the current time (``remaining``)."""
        return self._text(time.perf_counter() - self.t0, self.remaining())

    def _text(self, elapsed: float, left: float) -> str:
        text = f"[{self.k + 1}/{len(self.work)}] {self.label}; {duration(elapsed)} elapsed"
        if left == left:
            text += f", about {duration(left)} left"
        return text

    def finish(self) -> float:
        """Mark every item done; returns the total seconds."""
        self.finished = True
        total = time.perf_counter() - self.t0
        while len(self.ends) < len(self.work):
            self.ends.append(total)
        return total

    def record(self) -> dict:
        """The estimates against the end: each estimate's elapsed time, items done and seconds
        left, and the total (after ``finish``)."""
        return {"total_s": self.ends[-1] if self.finished and self.ends else None,
                "items": len(self.work), "work": self.work,
                "estimates": [{"elapsed_s": e, "done": k, "left_s": (None if x != x else x)}
                              for e, k, x in self.history]}


def follow(log, eta: Eta) -> None:
    """Hand ``eta`` to ``log`` where it follows one (the command line's printer: periodic lines
    off a terminal, a bar on one); any other log just gets the lines."""
    hook = getattr(log, "follow", None)
    if hook is not None:
        hook(eta)
