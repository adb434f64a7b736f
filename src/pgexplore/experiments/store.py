"""Atomic files, the results-directory lock, and Parquet curves in long format."""

from __future__ import annotations

import fcntl
import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pgexplore.errors import InvalidArgumentError


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file, fsync it, rename it over ``path``, fsync the directory."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_json(path: Path, obj: object) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An .npz archive whose bytes depend only on the arrays (np.savez stamps the clock time)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            with zf.open(info, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asarray(arrays[name]), allow_pickle=False)
    return buf.getvalue()


def atomic_write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    atomic_write_bytes(path, npz_bytes(arrays))


def curves_table(curves: dict[str, np.ndarray], every: int = 1) -> pa.Table:
    """Long format: one row per (run, episode, metric) with columns run, episode, metric, value.

    ``every`` keeps episodes 0, every, 2 every, ... and always the last one. NaN entries (off
    the metric grid, or the return of a Visit-only episode) have no row.
    """
    any_curve = next(iter(curves.values()))
    R, K = any_curve.shape
    keep = np.unique(np.concatenate([np.arange(0, K, every), [K - 1]])) if K else np.arange(0)
    names = sorted(curves)
    dictionary = pa.array(names)
    tables = []
    for i, name in enumerate(names):
        v = np.asarray(curves[name], dtype=np.float64)[:, keep]
        finite = np.isfinite(v)
        if finite.all():  # the common case, without index arrays as large as the curve
            run = np.repeat(np.arange(R, dtype=np.int32), keep.size)
            episode = np.tile(keep.astype(np.int32), R)
            value = v.reshape(-1)
        else:
            r, k = np.nonzero(finite)
            run, episode, value = r.astype(np.int32), keep[k].astype(np.int32), v[r, k]
        # The metric column is dictionary-encoded: a per-row string list took GBs at 100 runs x
        # 20,000 episodes. One table per metric, joined without copying the columns.
        metric = pa.DictionaryArray.from_arrays(np.full(value.size, i, np.int32), dictionary)
        tables.append(pa.table({"run": run, "episode": episode, "metric": metric, "value": value}))
    return pa.concat_tables(tables)


def write_parquet(path: Path, table: pa.Table) -> None:
    sink = pa.BufferOutputStream()
    # Dictionary encoding for the metric column only: tried on run and episode as well it cost a
    # quarter of the write (0.63 -> 0.47 s for 10 million rows) for no smaller file.
    pq.write_table(table, sink, compression="zstd", use_dictionary=["metric"])
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


class DirectoryLock:
    """An exclusive lock on a results directory, so two processes never write one."""

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory) / ".lock"
        self._f = None

    def __enter__(self) -> DirectoryLock:
        self._f = open(self.path, "a+")
        try:
            fcntl.flock(self._f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._f.close()
            raise InvalidArgumentError(
                f"{self.path.parent} is in use by another pgexplore process") from None
        return self

    def __exit__(self, *exc) -> None:
        fcntl.flock(self._f.fileno(), fcntl.LOCK_UN)
        self._f.close()
