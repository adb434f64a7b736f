"""Process set-up done before JAX is imported: one XLA host device per CPU core.

XLA runs a vmapped scan on one core; exposing the cores as host devices lets the driver
shard independent runs across them (measured 1.6x on 2 cores, benchmarks/RESULTS.md).
Set ``PGEXPLORE_HOST_DEVICES`` to a number to choose the count (1 turns it off); an
``XLA_FLAGS`` that already sets the count, or JAX imported earlier, is left alone.
"""

from __future__ import annotations

import os
import sys

FLAG = "--xla_force_host_platform_device_count"


def configure_host_devices() -> None:
    if "jax" in sys.modules or FLAG in os.environ.get("XLA_FLAGS", ""):
        return
    wanted = os.environ.get("PGEXPLORE_HOST_DEVICES")
    try:
        count = int(wanted) if wanted else min(os.cpu_count() or 1, 8)
    except ValueError:
        count = 1
    if count > 1:
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + f" {FLAG}={count}").strip()
