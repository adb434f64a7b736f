"""The per-episode records of the loop, declared once (``RECORDS``), packed on the device and
unpacked on the host. The module imports no JAX (the command line reads ``PLOTTED`` before
JAX loads); a record's ``read`` runs inside the loop."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np


class EpisodeView(NamedTuple):
    """What a per-episode record is read from in the loop, each (R,) or with a leading run
    axis: the method's ``EpisodeOut`` (ret, length, pi), the exact metrics V^{pi_k}(rho) and
    the regret term (NaN off the metric grid), the state after the row (``own``, whose
    ``counters`` every method keeps) and the method's table (``Method.table``)."""

    out: Any
    value: Any
    regret_term: Any
    own: Any
    table: Any


class Record(NamedTuple):
    """One per-episode record: its curve's name, how the loop reads it from the episode
    (``read(EpisodeView) -> (R,)``, traced), whether it is a count (int32; else float32), and
    its axis label where ``compare --metric`` may plot it against the calls ("": not offered)."""

    name: str
    read: Callable
    count: bool = False
    label: str = ""


def table_finite(view: EpisodeView):
    """Whether each run's table is finite (R,)."""
    import jax.numpy as jnp

    return jnp.all(jnp.isfinite(view.table), axis=(1, 2))


# The per-episode records, each a curve of (R, K) (``run``'s curves, curves.parquet, the
# runner's checkpoints; the store writes every name). ret: the return (normalized, under the
# MDP's reward, also on the inner problems of Algorithm 5, whose reward differs; NaN on its
# Visit-only estimate episodes); value: V^{pi_k}(rho); regret_term: V*(rho) - V_{H^k}^{pi_k}(rho)
# of (5.12), or the error itself with ``regret = "full"`` (1.30); length, calls and steps so
# far; finite: the table is still finite after the update (a NaN stops the run on the host).
# A new record is one line here (docs/architecture.md, "Adding a metric").
RECORDS = (
    Record("ret", lambda e: e.out.ret),
    Record("value", lambda e: e.value, label="V^{pi_k}(rho)"),
    Record("regret_term", lambda e: e.regret_term),
    Record("length", lambda e: e.out.length, count=True),
    Record("calls", lambda e: e.own.counters.resets, count=True),
    Record("steps", lambda e: e.own.counters.steps, count=True),
    Record("finite", table_finite, count=True),
)


def split() -> tuple[tuple[Record, ...], tuple[Record, ...]]:
    """(the float records, the counts), each in ``RECORDS``' order."""
    return (tuple(r for r in RECORDS if not r.count), tuple(r for r in RECORDS if r.count))


def plotted() -> dict[str, str]:
    """The curves ``compare --metric`` plots, by name, with their axis labels: the two the host
    derives (the error, ``unpack_records``; the regret, ``summary.finish_curves``) and every
    record with a label."""
    return {"error": "err(pi_k) (1.29)", "regret": "regret (the run's)",
            **{r.name: r.label for r in RECORDS if r.label}}


class PackedRecords(NamedTuple):
    """What ``run_chunk`` returns per episode, in two arrays rather than one per record:
    ``floats`` (T, F, R) float32 and ``counts`` (T, C, R) int32, in ``RECORDS``' order. Each
    output array of the episode loop is an update and a transpose to compile;
    ``unpack_records`` makes the curves on the host."""

    floats: Any
    counts: Any


def pack_records(view: EpisodeView) -> PackedRecords:
    """One episode's ``RECORDS`` read from ``view`` and packed."""
    import jax.numpy as jnp

    floats, counts = split()
    return PackedRecords(jnp.stack([r.read(view) for r in floats]),
                         jnp.stack([r.read(view).astype(jnp.int32) for r in counts]))


def unpack_records(packed: PackedRecords, v_star) -> dict[str, np.ndarray]:
    """NumPy (R, T) arrays by name: ``RECORDS`` (``finite`` as bool) and the error err = V*(rho) -
    V in float32 (IEEE subtraction: the bits the program gave when it computed err itself)."""
    floats, counts = split()
    out = {r.name: a for r, a in zip(floats, np.asarray(packed.floats).transpose(1, 2, 0),
                                      strict=True)}
    out.update({r.name: a for r, a in zip(counts, np.asarray(packed.counts).transpose(1, 2, 0),
                                          strict=True)})
    out["finite"] = out["finite"].astype(bool)
    out["error"] = np.float32(v_star) - out["value"]
    return out


def regret_curve(term: np.ndarray) -> np.ndarray:
    """Regret (5.12) per episode from the terms of ``EpisodeRecord`` (R, K), float64: the sum
    of the terms so far, each term off the metric grid taken by linear interpolation between
    the grid points on either side (the grid holds episode 0 and the last; with every episode
    on it this is the plain running sum). NaN where no term was computed (metrics off)."""
    term = np.asarray(term, np.float64)
    out = np.full(term.shape, np.nan)
    k = np.arange(term.shape[1])
    for r in range(term.shape[0]):
        on = np.isfinite(term[r])
        if on.any():
            out[r] = np.cumsum(np.interp(k, k[on], term[r, on]))
    return out
