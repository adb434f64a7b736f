"""The per-episode records of the loop, packed on the device and unpacked on the host."""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np


class EpisodeRecord(NamedTuple):
    """Per-episode outputs: return (normalized, under the MDP's reward, also on the inner
    problems of Algorithm 5, whose reward differs; NaN on its Visit-only estimate episodes),
    length, calls and steps so far, V^{pi_k}(rho), err_rho(pi_k) (1.29), the regret term
    V*(rho) - V_{H^k}^{pi_k}(rho) of (5.12), or the error itself with ``regret = "full"``
    (1.30) (these three NaN off the metric grid), and whether theta is still finite after the
    update (a NaN stops the run on the host). The regret is summed on the host
    (``regret_curve``)."""

    ret: jax.Array
    length: jax.Array
    calls: jax.Array
    steps: jax.Array
    value: jax.Array
    error: jax.Array
    regret_term: jax.Array
    finite: jax.Array


class PackedRecords(NamedTuple):
    """What ``run_chunk`` returns per episode, in two arrays rather than one per field:
    ``floats`` (T, 3, R) = (ret, value, regret term), ``counts`` (T, 4, R) int32 = (length, calls,
    steps, finite). Each output array of the episode loop is an update and a transpose to
    compile; ``unpack_records`` makes the ``EpisodeRecord`` on the host."""

    floats: jax.Array
    counts: jax.Array


def unpack_records(packed: PackedRecords, v_star) -> EpisodeRecord:
    """NumPy ``EpisodeRecord`` of (R, T) arrays; err = V*(rho) - V in float32 (IEEE
    subtraction: the bits the program gave when it computed err itself)."""
    ret, value, term = np.asarray(packed.floats).transpose(1, 2, 0)
    length, calls, steps, finite = np.asarray(packed.counts).transpose(1, 2, 0)
    return EpisodeRecord(ret, length, calls, steps, value, np.float32(v_star) - value, term,
                         finite.astype(bool))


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
