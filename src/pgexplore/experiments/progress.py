"""Progress lines of the long commands: item k of N, the time so far, and the time left from
the measured rate (seconds per unit of work, e.g. calls to the sampling model)."""

from __future__ import annotations

import time


def duration(seconds: float) -> str:
    """'45 s', '3 min 20 s', '1 h 05 min'."""
    s = round(seconds)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class Eta:
    """Items of known ``work`` (e.g. runs x calls each), done in order: ``line(k, label)``
    before item k says k of N, the elapsed time, and the time left at the rate measured over
    the items done so far (none before the first is done)."""

    def __init__(self, work: list[float]):
        self.work, self.t0 = [float(w) for w in work], time.perf_counter()

    def line(self, k: int, label: str) -> str:
        elapsed = time.perf_counter() - self.t0
        done, left = sum(self.work[:k]), sum(self.work[k:])
        text = f"[{k + 1}/{len(self.work)}] {label}; {duration(elapsed)} elapsed"
        if done > 0 and elapsed > 0:
            text += f", about {duration(elapsed / done * left)} left"
        return text
