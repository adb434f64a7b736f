"""The checks of an MDP's parts, shared by the dense ``FiniteMDP`` and the ``SparseMDP``: sizes,
the discount, a distribution, reward noise and numeric arrays, each error naming the offending
entry."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from pgexplore.errors import InvalidArgumentError, InvalidMDPError

# Dense P needs S * A * S float64 entries; above this the MDP is refused before allocating.
MAX_DENSE_BYTES = 4 * 2**30


def row_sum_tolerance(n_states: int, dtype: np.dtype | type = np.float64) -> float:
    """Tolerance for a probability row of ``n_states`` entries of ``dtype`` to sum to 1.

    Summing n numbers in floating point can be off by about n * eps; the factor 16 leaves room
    for rows that were themselves computed (divided, accumulated) before they reached us.
    """
    eps = float(np.finfo(np.dtype(dtype) if np.issubdtype(dtype, np.floating) else np.float64).eps)
    return 16.0 * max(n_states, 1) * eps


def check_dense_size(n_states: int, n_actions: int) -> None:
    """Refuse sizes whose dense transition array would not fit, naming the bytes needed."""
    need = n_states * n_actions * n_states * 8
    if need > MAX_DENSE_BYTES:
        raise InvalidMDPError(
            f"an MDP with n_states={n_states} and n_actions={n_actions} needs a dense P of "
            f"{need / 2**30:.1f} GiB, above the limit of {MAX_DENSE_BYTES / 2**30:.0f} GiB"
        )


def check_gamma(gamma: float, name: str = "gamma") -> float:
    """Return ``gamma`` as a float after checking it lies in [0, 1)."""
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float, np.floating, np.integer)):
        raise InvalidArgumentError(f"{name} must be a number in [0, 1), got {gamma!r}")
    g = float(gamma)
    if not (0.0 <= g < 1.0):  # also catches NaN
        raise InvalidArgumentError(f"{name} = {g!r} is outside [0, 1)")
    return g


def check_distribution(x: object, n: int, name: str) -> np.ndarray:
    """Return ``x`` as a float64 probability vector of length ``n``, or raise naming ``name``."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a vector of numbers: {exc}") from None
    if arr.shape != (n,):
        raise InvalidArgumentError(f"{name} has shape {arr.shape}, expected ({n},)")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise InvalidArgumentError(f"{name}[{bad[0]}] = {arr[bad[0]]} is not finite")
    neg = np.flatnonzero(arr < 0)
    if neg.size:
        raise InvalidArgumentError(f"{name}[{neg[0]}] = {arr[neg[0]]} is negative")
    total = float(arr.sum())
    tol = row_sum_tolerance(n, np.asarray(x).dtype if hasattr(x, "dtype") else np.float64)
    if abs(total - 1.0) > tol:
        raise InvalidArgumentError(
            f"{name} sums to {total:.12g}, expected 1 (tolerance {tol:.1e})"
        )
    return arr / total


def check_reward_noise(noise: object, n_states: int, n_actions: int,
                       terminal: np.ndarray) -> np.ndarray | None:
    """The Gaussian reward noise sigma(s, a) >= 0 of an MDP: a number for every pair or an
    (S, A) array; returned (S, A) float64 read-only with zeros at terminal states, or None
    when it is absent or zero everywhere (the sampler then draws no noise). Errors name the
    offending (state, action)."""
    if noise is None:
        return None
    if isinstance(noise, bool):
        raise InvalidMDPError(f"reward_noise must be a number or an (S, A) array, got {noise!r}")
    arr = as_float_array(noise, "reward_noise").astype(np.float64)
    if arr.ndim == 0:
        arr = np.full((n_states, n_actions), float(arr))
    if arr.shape != (n_states, n_actions):
        raise InvalidMDPError(f"reward_noise has shape {arr.shape}, expected ({n_states}, {n_actions})")
    bad = np.argwhere(~(arr >= 0))  # negative or NaN
    if bad.size:
        s, a = bad[0]
        raise InvalidMDPError(f"reward_noise[{s}, {a}] = {arr[s, a]} must be a number >= 0 "
                              f"(the standard deviation of r({s}, {a}))")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        s, a = bad[0]
        raise InvalidMDPError(f"reward_noise[{s}, {a}] = {arr[s, a]} is not finite")
    check_magnitude(arr, "reward_noise")
    arr = np.where(np.asarray(terminal, bool)[:, None], 0.0, arr)
    if not arr.any():
        return None
    arr.setflags(write=False)
    return arr


# The largest reward or reward-noise magnitude an MDP may hold: the sampler, the learners'
# tables and values run in float32 (largest 3.4e38), and values reach r_max / (1 - gamma)
# with 1 - gamma down to 3e-6 (``engine.schedule.MAX_HORIZON``).
MAX_MAGNITUDE = 1e30


def check_magnitude(arr: np.ndarray, name: str) -> None:
    """Refuse an entry of ``arr`` (S, A) beyond +-MAX_MAGNITUDE, naming it."""
    bad = np.argwhere(np.abs(arr) > MAX_MAGNITUDE)
    if bad.size:
        s, a = bad[0]
        raise InvalidMDPError(f"{name}[{s}, {a}] = {arr[s, a]:g} is beyond +-{MAX_MAGNITUDE:g}: "
                              "runs sample in float32; rescale the rewards")


def as_float_array(x: object, name: str) -> np.ndarray:
    """``x`` as a NumPy array of numbers (ints or floats), or an error naming ``name``."""
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise InvalidMDPError(f"{name} is not a rectangular array of numbers: {exc}") from None
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ) or arr.dtype == np.bool_:
        raise InvalidMDPError(f"{name} must hold numbers, got dtype {arr.dtype}")
    return arr


class DenseParts(NamedTuple):
    """A ``FiniteMDP``'s fields, checked and normalized (``dense_parts``)."""

    P: np.ndarray
    r: np.ndarray
    start: np.ndarray
    gamma: float | None
    terminal: np.ndarray
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    reward_noise: np.ndarray | None


def dense_parts(P: object, r: object, start: object, gamma: object, terminal: object,
                state_names: Sequence[str] | None, action_names: Sequence[str] | None,
                reward_noise: object) -> DenseParts:
    """``FiniteMDP``'s fields validated, upcast to float64 and stored read-only: rows
    renormalized to sum exactly to 1, terminal rows replaced by self-loops with zero reward,
    names ``s0..`` and ``a0..`` by default. Errors name the offending entry."""
    P = as_float_array(P, "P")
    if P.ndim != 3:
        raise InvalidMDPError(f"P must have rank 3 (S x A x S), got shape {P.shape}")
    S, A, S2 = P.shape
    if S == 0:
        raise InvalidMDPError("P has zero states")
    if A == 0:
        raise InvalidMDPError("P has zero actions")
    if S2 != S:
        raise InvalidMDPError(f"P has shape {P.shape}: its last axis must equal S = {S}")
    check_dense_size(S, A)
    r = as_float_array(r, "r")
    if r.shape != (S, A):
        raise InvalidMDPError(f"r has shape {r.shape}, expected ({S}, {A})")
    tol = row_sum_tolerance(S, P.dtype)
    P = P.astype(np.float64)
    r = r.astype(np.float64)

    term = _terminal_mask(terminal, S)
    live = ~term
    bad = np.argwhere(~np.isfinite(P) & live[:, None, None])
    if bad.size:
        s, a, s2 = bad[0]
        raise InvalidMDPError(f"P[{s}, {a}, {s2}] = {P[s, a, s2]} is not finite")
    bad = np.argwhere((P < 0) & live[:, None, None])
    if bad.size:
        s, a, s2 = bad[0]
        raise InvalidMDPError(f"P[{s}, {a}, {s2}] = {P[s, a, s2]} is negative")
    sums = P.sum(axis=2)
    bad = np.argwhere((np.abs(sums - 1.0) > tol) & live[:, None])
    if bad.size:
        s, a = bad[0]
        raise InvalidMDPError(
            f"P[{s}, {a}, :] sums to {float(sums[s, a]):.12g}, expected 1 (tolerance {tol:.1e})"
        )
    bad = np.argwhere(~np.isfinite(r) & live[:, None])
    if bad.size:
        s, a = bad[0]
        raise InvalidMDPError(f"r[{s}, {a}] = {r[s, a]} is not finite")
    check_magnitude(np.where(live[:, None], r, 0.0), "r")

    # Rows within tolerance are renormalized so that exact solvers see sums of exactly 1.
    P[live] /= sums[live][..., None]
    for s in np.flatnonzero(term):
        P[s] = 0.0
        P[s, :, s] = 1.0
        r[s] = 0.0

    if start is None:
        start = np.zeros(S)
        start[0] = 1.0
    else:
        try:
            start = check_distribution(start, S, "start")
        except InvalidArgumentError as exc:
            raise InvalidMDPError(str(exc)) from None
    if gamma is not None:
        try:
            gamma = check_gamma(gamma)  # type: ignore[arg-type]
        except InvalidArgumentError as exc:
            raise InvalidMDPError(str(exc)) from None
    states = _check_names(state_names, S, "state", "states")
    actions = _check_names(action_names, A, "action", "actions")
    noise = check_reward_noise(reward_noise, S, A, term)
    for arr in (P, r, start, term):
        arr.setflags(write=False)
    return DenseParts(P, r, start, gamma, term, states, actions, noise)


def _check_names(names: Sequence[str] | None, n: int, what: str, key: str) -> tuple[str, ...]:
    if names is None:
        prefix = "s" if what == "state" else "a"
        return tuple(f"{prefix}{i}" for i in range(n))
    names = tuple(names)
    if len(names) != n:
        raise InvalidMDPError(f"{key} has {len(names)} entries, expected {n} ({what}s)")
    seen: dict[str, int] = {}
    for i, nm in enumerate(names):
        if not isinstance(nm, str) or not nm:
            raise InvalidMDPError(f"{key}[{i}] = {nm!r} is not a non-empty string")
        if nm in seen:
            raise InvalidMDPError(f"{key} repeats {nm!r} ({what}s {seen[nm]} and {i})")
        seen[nm] = i
    return names


def _terminal_mask(terminal: object, S: int) -> np.ndarray:
    arr = np.asarray(terminal)
    if arr.dtype == np.bool_ and arr.shape == (S,):
        return arr.copy()
    if arr.size == 0:
        return np.zeros(S, dtype=bool)
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        if arr.ndim == 1 and np.issubdtype(arr.dtype, np.floating) and np.all(
            np.isfinite(arr) & (arr == np.round(arr))
        ):
            arr = arr.astype(np.int64)
        else:
            raise InvalidMDPError(
                f"terminal must be a list of state indices or an (S,) bool mask, got {terminal!r}"
            )
    mask = np.zeros(S, dtype=bool)
    for s in arr.tolist():
        if not 0 <= s < S:
            raise InvalidMDPError(f"terminal state {s} is out of range [0, {S})")
        mask[s] = True
    return mask
