"""An MDP as JAX arrays for sampling: sparse successor tables with inverse-CDF rows.

The sampler never needs the dense S x A x S kernel: each (s, a) keeps its K successors (K =
the largest branching of the MDP) and their cumulative probabilities. A step then reads K
numbers instead of S, and an MDP with 10,000 states and a few successors per pair fits in a
few MB (``sparse_env_tables``), where the dense kernel would need GBs.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.errors import InvalidMDPError
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP
from pgexplore.policies import sample_from_cdf


class EnvTables(NamedTuple):
    """Arrays the sampler reads. A pytree: pass it to jitted functions as an argument.

    succ: (S, A, K) int32 successor states of (s, a) in increasing order, padded by repeating
        the last one.  succ_cdf: (S, A, K) their cumulative probabilities, exactly 1 from the
        last positive entry on (padding included), so a draw never picks a zero-mass entry.
    r: (S, A) rewards.  terminal: (S,) bool, the original terminal states (episodes end there).
    start_cdf: (S,) cumulative start distribution.  gamma: scalar discount.
    r_noise: (S, A) standard deviations sigma(s, a) of Gaussian reward noise, or None (no
        noise: the MDP's rewards are r itself, and no normal draw is made).
    """

    succ: jax.Array
    succ_cdf: jax.Array
    r: jax.Array
    terminal: jax.Array
    start_cdf: jax.Array
    gamma: jax.Array
    r_noise: jax.Array | None = None


def exact_cdf(p: np.ndarray) -> np.ndarray:
    """Cumulative sums over the last axis in float64, set to exactly 1 past the last mass."""
    p = np.asarray(p, dtype=np.float64)
    cdf = np.cumsum(p, axis=-1)
    last = p.shape[-1] - 1 - np.argmax((p > 0)[..., ::-1], axis=-1)
    idx = np.arange(p.shape[-1])
    return np.where(idx >= last[..., None], 1.0, np.minimum(cdf, 1.0))


def sparse_env_tables(
    succ: np.ndarray, prob: np.ndarray, r: np.ndarray, terminal: np.ndarray, start: np.ndarray,
    gamma: float, dtype: object = jnp.float32, reward_noise: np.ndarray | None = None,
) -> EnvTables:
    """Tables straight from successor lists: succ (S, A, K) int, prob (S, A, K) >= 0 summing
    to 1 per (s, a); terminal states are made absorbing; reward_noise (S, A) sigma or None.
    For MDPs too large for a dense kernel (no exact solver runs on them)."""
    succ = np.asarray(succ)
    prob = np.asarray(prob, dtype=np.float64)
    if succ.ndim != 3 or not np.issubdtype(succ.dtype, np.integer):
        raise InvalidMDPError(f"succ must be an (S, A, K) integer array, got {succ.dtype} {succ.shape}")
    S, A = succ.shape[:2]
    if prob.shape != succ.shape:
        raise InvalidMDPError(f"prob has shape {prob.shape}, succ has {succ.shape}")
    for name, x, shape in (("r", r, (S, A)), ("terminal", terminal, (S,)), ("start", start, (S,))):
        if np.shape(x) != shape:
            raise InvalidMDPError(f"{name} has shape {np.shape(x)}, expected {shape}")
    start = np.asarray(start, dtype=np.float64)
    if (start < 0).any() or abs(start.sum() - 1.0) > 1e-6:
        raise InvalidMDPError(f"start is not a distribution (sum {start.sum():.6g})")
    if succ.min() < 0 or succ.max() >= S:
        s, a, _ = np.argwhere((succ < 0) | (succ >= S))[0]
        raise InvalidMDPError(f"succ[{s}, {a}] names a state outside 0..{S - 1}")
    bad = np.abs(prob.sum(axis=-1) - 1.0) > 1e-6
    if bad.any() or (prob < 0).any():
        s, a = np.argwhere(bad | (prob < 0).any(axis=-1))[0]
        raise InvalidMDPError(f"prob[{s}, {a}] is not a distribution: {prob[s, a].tolist()}")
    terminal = np.asarray(terminal, bool)
    # Episodes end at terminal states; making them absorbing lets the sampler skip the check.
    succ = np.where(terminal[:, None, None], np.arange(S)[:, None, None], succ)
    prob = np.where(terminal[:, None, None], np.eye(succ.shape[2])[0], prob)
    order = np.argsort(succ, axis=-1, kind="stable")
    succ = np.take_along_axis(succ, order, axis=-1)
    prob = np.take_along_axis(prob, order, axis=-1)
    # Converted on the host: a conversion on the device compiles a small program per array.
    np_dtype = np.dtype(dtype)
    return EnvTables(
        succ=jnp.asarray(succ.astype(np.int32)), succ_cdf=jnp.asarray(exact_cdf(prob).astype(np_dtype)),
        r=jnp.asarray(np.asarray(r, np_dtype)), terminal=jnp.asarray(terminal),
        start_cdf=jnp.asarray(exact_cdf(start).astype(np_dtype)),
        gamma=jnp.asarray(np.asarray(gamma, np_dtype)),
        r_noise=None if reward_noise is None else jnp.asarray(
            np.where(terminal[:, None], 0.0, np.asarray(reward_noise)).astype(np_dtype)),
    )


def env_tables(mdp: FiniteMDP | SparseMDP, gamma: float | None = None,
               dtype: object = jnp.float32, successors: tuple | None = None) -> EnvTables:
    """Build the sampler's tables of ``mdp``, a dense MDP (its successor lists, in state order)
    or a ``SparseMDP`` (its own lists); float32 by default, float64 needs jax x64.
    ``successors``: (succ, prob) as ``exact.solver``'s ``successors()`` gives them, where the
    caller holds the MDP's solver already (else asked here)."""
    if successors is None:
        from pgexplore.exact.solver import solver

        successors = solver(mdp).successors()
    succ, prob = successors
    return sparse_env_tables(succ, prob, mdp.r, mdp.terminal, mdp.start, mdp.resolve_gamma(gamma),
                             dtype, mdp.reward_noise)


def is_deterministic(env: EnvTables) -> bool:
    """Whether every (s, a) has one successor (K = 1): static, read off the table's shape."""
    return env.succ.shape[-1] == 1


def next_state(env: EnvTables, s: jax.Array, a: jax.Array, u: jax.Array | None) -> jax.Array:
    """s' ~ P(.|s, a) by inverse CDF over the successor list, with the uniform ``u``
    (unused, and may be None, when the MDP is deterministic)."""
    if is_deterministic(env):
        return env.succ[s, a, 0]
    return env.succ[s, a, sample_from_cdf(env.succ_cdf[s, a], u)]


def has_reward_noise(env: EnvTables) -> bool:
    """Whether the MDP's rewards are noisy (static: the table is present or None)."""
    return env.r_noise is not None


def dense_kernel(env: EnvTables) -> jax.Array:
    """The (S, A, S) kernel the tables encode (for exact quantities on small MDPs)."""
    S = env.succ.shape[0]
    p = jnp.diff(env.succ_cdf, axis=-1, prepend=0.0)
    return (jax.nn.one_hot(env.succ, S, dtype=p.dtype) * p[..., None]).sum(axis=2)


def reward_scale(env: EnvTables) -> float:
    """r_max = max |r(s, a)|, the scale of the bonuses (1e-30 for a reward-free MDP)."""
    return max(float(jnp.max(jnp.abs(env.r))), 1e-30)
