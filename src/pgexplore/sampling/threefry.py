"""Uniform draws for rollouts and Visit: Threefry-2x32 (20 rounds) unrolled, two per block.

``uniform(key, n)`` returns the same bits as ``jax.random.uniform(key, (n,))`` under JAX's
original counter layout (``jax_threefry_partitionable=False``: counters 0..n-1 split into
two halves, each Threefry block giving two words), tested bit for bit. JAX's default
("partitionable") layout spends one block per number, and its CPU lowering runs the rounds
as a rolled loop; written out as plain jnp integer ops the block fuses and vectorizes
(measured 12.9 -> about 5 ns per number on this project's CPU, benchmarks/README.md).
Keys are ordinary JAX keys; split and fold_in stay ``jax.random``'s (a few blocks per
episode; written out the same way they compiled no faster), only bulk draws come here.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.errors import InvalidArgumentError

# Threefry-2x32 rotation constants and key-schedule parity (Salmon et al. 2011, Random123).
_ROTATIONS = (13, 15, 26, 6, 17, 29, 16, 24)
_PARITY = np.uint32(0x1BD11BDA)


def threefry2x32(k0: jax.Array, k1: jax.Array, x0: jax.Array, x1: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Threefry-2x32 with 20 rounds of (k0, k1) on the counter words (x0, x1), uint32.

    A key injection follows every 4 rounds, as in Random123's reference and JAX's
    ``threefry_2x32``; the arguments broadcast against each other.
    """
    ks = (k0, k1, k0 ^ k1 ^ _PARITY)
    x0, x1 = x0 + ks[0], x1 + ks[1]
    for i in range(20):
        x0 = x0 + x1
        d = _ROTATIONS[i % 8]
        x1 = ((x1 << np.uint32(d)) | (x1 >> np.uint32(32 - d))) ^ x0
        if i % 4 == 3:
            j = i // 4 + 1
            x0 = x0 + ks[j % 3]
            x1 = x1 + ks[(j + 1) % 3] + np.uint32(j)
    return x0, x1


def _is_threefry(key: jax.Array) -> bool:
    return str(jax.random.key_impl(key)) == "threefry2x32"


def random_bits(key: jax.Array, n: int) -> jax.Array:
    """n uint32 words: Threefry of a threefry ``key`` on the counters 0..n-1 (JAX's original
    layout). ``key`` is a typed key or a raw (2,) uint32 key."""
    if not _is_threefry(key):
        raise InvalidArgumentError(f"random_bits needs a threefry2x32 key, got {jax.random.key_impl(key)}")
    k = jax.random.key_data(key)
    half = -(-n // 2)
    # Odd n: a zero padding word ends the second half (its output is dropped), as in JAX.
    counters = jnp.concatenate([jnp.arange(n, dtype=jnp.uint32), jnp.zeros(2 * half - n, jnp.uint32)])
    y0, y1 = threefry2x32(k[0], k[1], counters[:half], counters[half:])
    return jnp.concatenate([y0, y1])[:n]


def uniform(key: jax.Array, n: int) -> jax.Array:
    """n float32 uniforms in [0, 1): the 23 high bits as a mantissa in [1, 2), minus 1.

    A key of another implementation (e.g. ``jax_default_prng_impl=rbg``) is passed on to
    ``jax.random.uniform``.
    """
    if not _is_threefry(key):
        return jax.random.uniform(key, (n,))
    bits = random_bits(key, n)
    return jax.lax.bitcast_convert_type((bits >> np.uint32(9)) | np.uint32(0x3F800000),
                                        jnp.float32) - 1.0


__all__ = ["random_bits", "threefry2x32", "uniform"]
