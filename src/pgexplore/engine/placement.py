"""Where the runs go: the run keys, the split of independent runs over the local devices
(``shard_map``, no communication), and the jitted chunk program of a ``Static``."""

from __future__ import annotations

import os
from functools import lru_cache, partial

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.engine.loop import run_chunk
from pgexplore.engine.protocol import Params, RunState, Static
from pgexplore.runtime import jaxlib_is_tested, program_options


def run_keys(seed: int, runs: range | np.ndarray) -> jax.Array:
    """Run i's key is fold_in(key(seed), i): the same whatever the number of runs."""
    root = jax.random.key(seed)
    idx = np.asarray(runs)
    keys = jax.vmap(lambda i: jax.random.fold_in(root, i))(jnp.asarray(idx, jnp.uint32))
    return place(keys, idx.size)


def device_split(runs: int, n_devices: int) -> tuple[int, int]:
    """(devices d, padded runs) that spread ``runs`` over at most ``n_devices``: each device
    gets ceil(runs / n_devices) runs, the fewest devices that still hold them all are used,
    and the last device's share is topped up with copies (their numbers are dropped).

    E.g. 25 runs on 2 devices: (2, 26); 10 on 8: (5, 10); 100 on 8: (8, 104); 1 run: (1, 1).
    """
    per = -(-runs // max(n_devices, 1))
    d = -(-runs // per)
    return d, d * per


def run_mesh(runs: int):
    """A 1-D mesh over the run axis of the local devices ``device_split`` picks (None: one)."""
    devices = jax.local_devices()
    d, _ = device_split(runs, len(devices))
    if d < 2:
        return None
    from jax.sharding import Mesh

    return Mesh(np.array(devices[:d]), ("runs",))


def run_sharding(runs: int):
    """Shard the run axis over the devices of ``run_mesh`` when they divide it (else None).

    Runs are independent, so each device advances its share; run i's numbers stay the same
    bits (tests check R = 1 against R = 3, 4 and 13). A run count ``device_split`` pads is
    padded per chunk instead (``run_chunk_placed``).
    """
    mesh = run_mesh(runs)
    if mesh is None or runs % mesh.devices.size:
        return None
    return _over_runs(mesh)


def _over_runs(mesh):
    from jax.sharding import NamedSharding, PartitionSpec

    return NamedSharding(mesh, PartitionSpec("runs"))


def compiler_options(static: Static) -> dict | None:
    """XLA options for the program of ``static``: ``runtime.program_options()`` (every
    program) and, on CPU, the method's own (``Method.compiler_options``; Algorithm 5 asks for
    XLA's older emitters), for the jaxlib releases they were measured on and never over an
    ``XLA_FLAGS`` naming the option (None: XLA's defaults)."""
    options = program_options()
    if jaxlib_is_tested() and jax.default_backend() == "cpu":
        for name, value in static.method.compiler_options:
            if name not in os.environ.get("XLA_FLAGS", ""):
                options[name] = value
    return options or None


@lru_cache(maxsize=16)
def chunk_program(static: Static, mesh):
    """``run_chunk`` for ``static`` jitted, on one device (``mesh`` None) or under
    ``shard_map`` over ``mesh``: each device runs its runs with no communication (runs are
    independent, so nothing is left for a partitioner to decide)."""
    from jax.sharding import PartitionSpec as P

    options = compiler_options(static)
    body = partial(run_chunk, static)
    if mesh is None:
        return jax.jit(body, compiler_options=options)
    runs = P("runs")
    records = P(None, None, "runs")  # PackedRecords: (T, fields, R)
    body = jax.shard_map(body, mesh=mesh,
                         in_specs=(P(), runs, runs, P(), P()), out_specs=(runs, records),
                         check_vma=False)
    return jax.jit(body, compiler_options=options)


def run_chunk_placed(static: Static, params: Params, states: RunState, keys: jax.Array,
                     rows: dict, episodes: jax.Array):
    """``run_chunk`` with the runs split over the devices of ``run_mesh`` (``chunk_program``).

    A run count the devices do not divide (25 on 2) is padded with copies of the last run on
    the host, for the call only, and cut back after it: the same compiled program as for the
    padded count, no extra operations to compile, and run i's numbers unchanged.
    """
    runs = keys.shape[0]
    mesh = run_mesh(runs)
    chunk = chunk_program(static, mesh)
    if mesh is None:
        return chunk(params, states, keys, rows, episodes)
    extra = device_split(runs, len(jax.local_devices()))[1] - runs
    if not extra:
        return chunk(params, states, keys, rows, episodes)
    sharding = _over_runs(mesh)

    def grow(x):
        x = np.asarray(x)
        return jax.device_put(np.concatenate([x, np.repeat(x[-1:], extra, axis=0)]), sharding)

    keys = jax.random.wrap_key_data(grow(jax.random.key_data(keys)), impl=jax.random.key_impl(keys))
    states, rec = chunk(params, jax.tree.map(grow, states), keys, rows, episodes)
    cut = lambda x: jnp.asarray(np.asarray(x)[:runs])  # noqa: E731
    return jax.tree.map(cut, states), jax.tree.map(lambda x: np.asarray(x)[..., :runs], rec)


def place(tree, runs: int):
    """Put arrays with a leading run axis on the run sharding (on the default device when
    there is none), one transfer per leaf."""
    sharding = run_sharding(runs)
    if sharding is None:
        return jax.tree.map(jnp.asarray, tree)
    return jax.tree.map(lambda x: jax.device_put(x, sharding), tree)
