"""How pgexplore's programs are compiled, and the process-wide set-up a user opts into.

Importing pgexplore changes nothing global: no environment variable, no JAX configuration.

Per program (``program_options``, passed as ``jax.jit(..., compiler_options=...)`` by the
engine's driver, so only pgexplore's own programs get them):
- ``xla_backend_optimization_level`` 1 (XLA's default is 3): the engine compiled 1.4-1.8x
  faster with the same run time on this project's CPU workloads (benchmarks/README.md). Not
  set when a GPU plugin is installed.
- ``xla_cpu_experimental_ynn_fusion_type`` empty (no reduction handed to YNNPACK): keeps the
  exact per-episode metrics the same bits for any number of runs per device (YNNPACK picks its
  kernels by shape; run i's err/regret changed in the last bits between R = 4 and R = 13 on
  the gridworld) and ran them 14-17% faster. XLA marks it experimental, so it is set only on
  the jaxlib releases it was tested on (``TESTED_JAXLIB``).
An ``XLA_FLAGS`` that names an option keeps the user's value.

Process-wide (``configure``, which the ``pgexplore`` command line calls first; Python users
call it themselves, before JAX starts its backends, i.e. before the first ``jax.devices()``
or computation):
- one XLA host device per CPU core (at most 8), so that the driver splits independent runs
  across the cores (measured 1.6x on 2 cores, benchmarks/RESULTS.md);
  ``PGEXPLORE_HOST_DEVICES`` sets the count (1: off);
- ``xla_cpu_small_while_loop_byte_threshold`` = ``SMALL_LOOP_BYTES`` (a backend option,
  XLA's default 1 kB, which ``compiler_options`` cannot set): XLA's CPU backend compiles a
  while loop touching up to that many bytes as one kernel, so the rollout's and the returns'
  loops over t cost no dispatch per step (REINFORCE on crossroads depth 20 at R = 100: 78 ->
  about 96 million steps/s; R = 10 27 -> 53 million; the same bits). Tested jaxlib releases
  only; added to an ``--xla_backend_extra_options`` the user already gives.
Both go into ``XLA_FLAGS``, and so apply to every JAX program of the process: that is why they
are the user's choice, not an import's side effect.
"""

from __future__ import annotations

import os
import sys

from pgexplore.errors import PgexploreError

DEVICE_FLAG = "--xla_force_host_platform_device_count"
EXTRA_FLAG = "--xla_backend_extra_options"
OPT_OPTION = "xla_backend_optimization_level"
YNN_OPTION = "xla_cpu_experimental_ynn_fusion_type"
SMALL_LOOP_OPTION = "xla_cpu_small_while_loop_byte_threshold"
SMALL_LOOP_BYTES = 300_000
TESTED_JAXLIB = ("0.10.",)  # jaxlib versions (prefixes) where these options were tested


class ConfigureError(PgexploreError):
    """``configure`` was called after JAX had started its backends."""


def _has_gpu_plugin() -> bool:
    """Whether a CUDA/ROCm JAX plugin is installed (the opt-level option was measured on CPU)."""
    from importlib.util import find_spec

    return any(find_spec(name) is not None for name in
               ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm60_plugin", "jax_rocm7_plugin"))


def jaxlib_is_tested() -> bool:
    """Whether the installed jaxlib is one the options above (and the driver's emitter
    option) were tested on (read without importing it)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        installed = version("jaxlib")
    except PackageNotFoundError:
        return False
    return installed.startswith(TESTED_JAXLIB)


def _user_flags() -> str:
    return os.environ.get("XLA_FLAGS", "")


def program_options() -> dict:
    """The XLA compile options of pgexplore's programs (see the module docstring)."""
    options = {}
    if OPT_OPTION not in _user_flags() and not _has_gpu_plugin():
        options[OPT_OPTION] = 1
    if YNN_OPTION not in _user_flags() and jaxlib_is_tested():
        options[YNN_OPTION] = ""
    return options


def backends_started() -> bool:
    """Whether JAX has started its backends (after which XLA_FLAGS is read no more)."""
    if "jax" not in sys.modules:
        return False
    from jax._src import xla_bridge

    return xla_bridge.backends_are_initialized()


def _add_flag(flag: str) -> None:
    os.environ["XLA_FLAGS"] = (_user_flags() + f" {flag}").strip()


def _add_backend_option(option: str) -> None:
    """Append ``option`` (key=value) to ``--xla_backend_extra_options``, a comma-separated list."""
    tokens = _user_flags().split()
    for i, token in enumerate(tokens):
        if token.startswith(f"{EXTRA_FLAG}="):
            tokens[i] = token + ("," if token != f"{EXTRA_FLAG}=" else "") + option
            break
    else:
        tokens.append(f"{EXTRA_FLAG}={option}")
    os.environ["XLA_FLAGS"] = " ".join(tokens)


def host_device_count() -> int:
    """``PGEXPLORE_HOST_DEVICES``, else one per CPU core (at most 8)."""
    wanted = os.environ.get("PGEXPLORE_HOST_DEVICES")
    try:
        return int(wanted) if wanted else min(os.cpu_count() or 1, 8)
    except ValueError:
        return 1


def configure(host_devices: int | None = None) -> str | None:
    """Set the process-wide options of the module docstring in ``XLA_FLAGS``: ``host_devices``
    XLA host devices (default ``host_device_count()``) and the small-loop threshold; a flag
    the user's ``XLA_FLAGS`` already gives is left as it is. Call it before JAX starts its
    backends; after, it raises ``ConfigureError`` (XLA would ignore the flags). Returns the
    resulting ``XLA_FLAGS`` (None when there was nothing to set)."""
    if backends_started():
        raise ConfigureError(
            "pgexplore.runtime.configure() must come before JAX starts its backends (before the "
            "first jax.devices() or JAX computation of the process); call it at the top of the "
            "program, or set PGEXPLORE_HOST_DEVICES and XLA_FLAGS before starting Python")
    if SMALL_LOOP_OPTION not in _user_flags() and jaxlib_is_tested():
        _add_backend_option(f"{SMALL_LOOP_OPTION}={SMALL_LOOP_BYTES}")
    count = host_device_count() if host_devices is None else int(host_devices)
    if DEVICE_FLAG not in _user_flags() and count > 1:
        _add_flag(f"{DEVICE_FLAG}={count}")
    return os.environ.get("XLA_FLAGS")


def enable_compilation_cache() -> str | None:
    """Keep compiled XLA programs on disk, so a repeated command skips compilation.

    The directory is ``PGEXPLORE_CACHE_DIR`` (default ``$XDG_CACHE_HOME/pgexplore/xla`` or
    ``~/.cache/pgexplore/xla``); ``PGEXPLORE_CACHE_DIR=off`` turns it off. JAX keys entries on
    the program, the devices and its own version, so a stale entry is never reused. Called by
    the command line; library users opt in with ``jax.config.update``. Returns the directory.
    """
    path = os.environ.get("PGEXPLORE_CACHE_DIR")
    if path is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = os.path.join(base, "pgexplore", "xla")
    if path.lower() in ("off", "0", "none", ""):
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    return path
