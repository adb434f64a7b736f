"""Where a measurement came from: pgexplore's version and commit, the libraries, date, cores.

Every results directory's manifest records ``commit`` and ``cores`` beside the versions
(``experiments.runner``); ``provenance`` turns a manifest into the benchmark's per-cell
record, and ``differing`` names the fields in which records differ.
"""

from __future__ import annotations

import datetime
import functools
import subprocess
from pathlib import Path

# The fields that make two measurements comparable; the date is stated, not compared.
COMPARED = ("pgexplore", "commit", "jax", "jaxlib", "numpy", "cores")


@functools.cache
def source_commit() -> str | None:
    """The git commit of the tree pgexplore is imported from, with "+dirty" when its tracked
    files have uncommitted changes; None for an installed copy (no git checkout) or no git."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def provenance(manifest: dict) -> dict:
    """{"pgexplore", "commit", "jax", "jaxlib", "numpy", "date", "cores"} of a results
    directory's manifest; fields a manifest written before they were recorded lacks are None
    (its date from its start time)."""
    versions = manifest.get("versions", {})
    started = manifest.get("started")
    date = (datetime.datetime.fromtimestamp(started, datetime.UTC).date().isoformat()
            if started is not None else None)
    return {"pgexplore": manifest.get("pgexplore"), "commit": manifest.get("commit"),
            "jax": versions.get("jax"), "jaxlib": versions.get("jaxlib"),
            "numpy": versions.get("numpy"), "date": date, "cores": manifest.get("cores")}


def differing(a: dict, b: dict) -> list[str]:
    """The COMPARED fields in which provenance records ``a`` and ``b`` differ."""
    return [k for k in COMPARED if a.get(k) != b.get(k)]
