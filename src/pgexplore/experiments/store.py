"""Atomic files, the results-directory lock, and Parquet curves in long format."""

from __future__ import annotations

import fcntl
import io
import json
import os
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pgexplore.errors import DirectoryBusyError, StorageError
from pgexplore.experiments.jsontext import strict_json


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file, fsync it, rename it over ``path``, fsync the directory. A
    write that fails (a full disk, RLIMIT_FSIZE) removes the temporary file and raises
    ``StorageError`` naming ``path``: no final-named file is ever partial. The temporary name
    is the writer's own (pid and thread), so two processes writing one file (two sweeps of
    one directory, each writing sweep.json) never rename each other's: the last rename wins."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise StorageError(f"cannot write {path}: {exc.strerror or exc} (errno {exc.errno}); "
                           "free space or raise the limit, then --resume") from None
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_json(path: Path, obj: object, strict: bool = True) -> None:
    """``obj`` as JSON (keys sorted), atomically; ``strict``: non-finite numbers as null
    (``strict_json``; benchmark.json's reader, ``benchmark.read_table``, tells a figure no run
    reached, Infinity, from one that does not apply, NaN)."""
    text = json.dumps(strict_json(obj) if strict else obj, indent=2, sort_keys=True,
                      allow_nan=not strict)
    atomic_write_bytes(path, (text + "\n").encode())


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


CURVES_SCHEMA = pa.schema([("run", pa.int32()), ("episode", pa.int32()),
                           ("metric", pa.dictionary(pa.int32(), pa.string())),
                           ("value", pa.float64())])


def curves_tables(curves: dict[str, np.ndarray], every: int = 1):
    """Long format, one table per metric (sorted by name): rows (run, episode, metric, value).

    ``every`` keeps episodes 0, every, 2 every, ... and always the last one. NaN entries (off
    the metric grid, or the return of a Visit-only episode) have no row. The metric column is
    dictionary-encoded over all the names: a per-row string list took GBs at 100 runs x 20,000
    episodes.
    """
    any_curve = next(iter(curves.values()))
    R, K = any_curve.shape
    keep = np.unique(np.concatenate([np.arange(0, K, every), [K - 1]])) if K else np.arange(0)
    names = sorted(curves)
    dictionary = pa.array(names)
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
        metric = pa.DictionaryArray.from_arrays(np.full(value.size, i, np.int32), dictionary)
        yield pa.table({"run": run, "episode": episode, "metric": metric, "value": value},
                       schema=CURVES_SCHEMA)


def write_curves(path: Path, curves: dict[str, np.ndarray], every: int = 1) -> None:
    """curves.parquet, one metric at a time (a metric's table is freed before the next is
    built: 100 runs x 20,000 episodes 0.93 -> 0.71 s and a tenth of the memory); run and
    episode delta-encoded (55 -> 31 MB there, no slower)."""
    sink = pa.BufferOutputStream()
    with pq.ParquetWriter(sink, CURVES_SCHEMA, compression="zstd", use_dictionary=["metric"],
                          column_encoding={"run": "DELTA_BINARY_PACKED",
                                           "episode": "DELTA_BINARY_PACKED"}) as writer:
        for table in curves_tables(curves, every):
            writer.write_table(table)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


def write_parquet(path: Path, table: pa.Table) -> None:
    sink = pa.BufferOutputStream()
    # Dictionary encoding for the metric column only: tried on run and episode as well it cost a
    # quarter of the write (0.63 -> 0.47 s for 10 million rows) for no smaller file.
    pq.write_table(table, sink, compression="zstd", use_dictionary=["metric"])
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


# How long a refused writer waits for the lock's holder to write its pid (it does so at once).
OWNER_WAIT_S = 2.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OverflowError:
        return False
    return True


def storage_error(path: Path, exc: OSError) -> StorageError:
    """One line for an OS error on ``path``: what and where (read-only, not a directory, no
    space), for exit status 3."""
    return StorageError(f"cannot write {path}: {exc.strerror or exc} (errno {exc.errno})")


def make_directory(path: Path) -> None:
    """``mkdir -p path``, an OS error (a read-only parent, a file in the way) as a
    ``StorageError`` naming it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(path, exc) from None


class DirectoryLock:
    """An exclusive lock on a results directory, so two processes never write one: an
    ``flock`` on DIR/.lock, which holds the owner's pid for the message. The kernel drops the
    lock when its process dies, so a stale .lock (a killed run) never blocks a later one. The
    file is written through its raw descriptor: a write that fails (a full disk) raises at
    once, and closing it has nothing buffered left to fail on."""

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory) / ".lock"
        self._fd = -1

    def __enter__(self) -> DirectoryLock:
        try:
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise storage_error(self.path, exc) from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = self._owner()
            os.close(self._fd)
            raise DirectoryBusyError(
                f"{self.path.parent} is in use by another pgexplore process"
                + (f" (pid {owner})" if owner else "")) from None
        try:
            os.ftruncate(self._fd, 0)
            os.pwrite(self._fd, str(os.getpid()).encode(), 0)
        except OSError as exc:  # a full disk: the lock was taken, its pid note not written
            self.__exit__()
            raise storage_error(self.path, exc) from None
        return self

    def _owner(self) -> str:
        """The holder's pid, once it has written it (just after taking the lock, so a writer
        refused at that moment reads an empty file, or a killed run's pid): the file is read
        again for up to OWNER_WAIT_S until it names a live process; "" if it never does."""
        deadline = time.monotonic() + OWNER_WAIT_S
        while True:
            text = os.pread(self._fd, 32, 0).decode(errors="replace").strip()
            if text.isdigit() and _alive(int(text)):
                return text
            if time.monotonic() >= deadline:
                return ""
            time.sleep(0.01)

    def __exit__(self, *exc) -> None:
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
