"""Resumable multi-run experiments written to a results directory.

Layout of ``OUT``:
  config.toml      the resolved RunConfig
  manifest.json    version, library versions, git commit, cores, device, status, episodes
                   done, timings
  checkpoint.npz   the runs' state after the last finished chunk (every ``checkpoint_every``
                   episodes), written after that chunk's records
  checkpoint-curves/START.npz  the records of the chunk that starts at episode START
  curves.parquet   long format (run, episode, metric, value) once finished
  final.npz        final theta per run, counters, ensembles and exploration records
  summary.json     per-run final error, regret, greedy optimality, calls and steps
Every file is written atomically (temporary file, fsync, rename). ``resume`` continues from
the last checkpoint and ends with exactly the numbers of an uninterrupted run, because each
episode's randomness is fold_in(run key, episode) and chunks are cut at the same places.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from pgexplore import __version__
from pgexplore.engine.config import RunConfig, build, load_toml, to_toml
from pgexplore.engine.driver import chunks, initial_states
from pgexplore.engine.placement import place, run_keys
from pgexplore.engine.program import prepare
from pgexplore.engine.protocol import RunState
from pgexplore.engine.summary import finish_curves, summarize
from pgexplore.errors import InvalidArgumentError, NumericalError, StorageError
from pgexplore.experiments.jsontext import strict_json
from pgexplore.experiments.provenance import source_commit
from pgexplore.experiments.store import (
    DirectoryLock,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_npz,
    make_directory,
    write_curves,
)

Progress = Callable[[int, int], None]


def library_versions() -> dict[str, str]:
    import gymnasium
    import jaxlib
    import pyarrow
    import scipy

    return {"pgexplore": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "jax": jax.__version__, "jaxlib": jaxlib.__version__,
            "gymnasium": gymnasium.__version__, "pyarrow": pyarrow.__version__}


def _device() -> str:
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '')}".rstrip(":")


def _differences(old: dict, new: RunConfig) -> list[str]:
    """The keys where ``new`` differs from a results directory's config (``load_toml``'s
    layer). Both are read through ``RunConfig``, so a key the directory lacks holds its default
    (a key added after the run was written keeps the old behaviour), and a flat file written
    before the per-method split compares the same as its tables."""
    try:
        there = build(old).to_dict()
    except InvalidArgumentError as exc:
        return [f"the config there no longer reads ({exc})"]
    here = new.to_dict()
    return [f"{key}: {there.get(key)!r} there, {here.get(key)!r} now"
            for key in sorted(set(there) | set(here)) if there.get(key) != here.get(key)]


CHUNKS = "checkpoint-curves"


def _save_checkpoint(out: Path, states: RunState, records: dict, start: int, done: int) -> None:
    """The chunk's records [start, done) to their own file, then the states: a checkpoint
    costs its chunk, not the run so far (rewriting every curve each time grew as the square of
    the run: 1.4 s of a 100 x 20,000-episode run). The states name the chunks they follow."""
    (out / CHUNKS).mkdir(exist_ok=True)
    atomic_write_npz(out / CHUNKS / f"{start:012d}.npz", records)
    leaves = jax.tree.leaves(states)
    arrays = {f"state_{i}": np.asarray(x) for i, x in enumerate(leaves)}
    arrays["episodes_done"] = np.asarray(done)
    arrays["layout"] = np.asarray(_layout(states))
    atomic_write_npz(out / "checkpoint.npz", arrays)


def _layout(states) -> str:
    """The states' tree (field names) and leaf shapes: what a checkpoint must match to resume."""
    leaves = ", ".join(f"{x.dtype}{list(np.shape(x))}" for x in jax.tree.leaves(states))
    return f"{jax.tree.structure(states)} [{leaves}]"


# What a damaged results file raises when it is read (truncated, not a zip, a member cut).
DAMAGE = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)


def damaged(path: Path, exc: Exception, out: Path) -> InvalidArgumentError:
    """The error that names a damaged results file and the command that starts over."""
    return InvalidArgumentError(
        f"{path} is damaged ({type(exc).__name__}: {exc}); the run cannot resume from it: "
        f"remove {out} (or pass another --out) and run the same command without --resume")


def read_npz(path: Path, out: Path) -> dict[str, np.ndarray]:
    """Every array of the .npz at ``path``, read whole; a damaged file is named (``damaged``)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    except DAMAGE as exc:
        raise damaged(path, exc, out) from None


def _load_checkpoint(out: Path, template: RunState, every: int) -> tuple[RunState, dict, int]:
    path = out / "checkpoint.npz"
    z = read_npz(path, out)
    if "layout" not in z or str(z["layout"]) != _layout(template):
        raise InvalidArgumentError(
            f"{out}/checkpoint.npz holds run states of another layout (written by another "
            "pgexplore version, before the per-method states): finish it with that version, "
            "or start afresh in another --out")
    treedef = jax.tree.structure(template)
    try:
        leaves = [z[f"state_{i}"] for i in range(treedef.num_leaves)]
        done = int(z["episodes_done"])
    except KeyError as exc:
        raise damaged(path, exc, out) from None
    states = jax.tree.unflatten(treedef, leaves)
    states = place(states, jax.tree.leaves(states)[0].shape[0])
    parts: dict[str, list] = {}
    for start in range(0, done, every):
        for k, v in read_npz(out / CHUNKS / f"{start:012d}.npz", out).items():
            parts.setdefault(k, []).append(v)
    return states, {k: np.concatenate(v, axis=1) for k, v in parts.items()}, done


# The versions a resumed run must share with the one that wrote its checkpoint: another
# pgexplore, JAX or jaxlib can compile other kernels, so the resumed numbers could differ.
PINNED = ("pgexplore", "jax", "jaxlib")


def _version_change(manifest: dict) -> list[str]:
    """'jaxlib 0.10.2 there, 0.10.3 here' for each of PINNED that differs."""
    there, here = manifest.get("versions", {}), library_versions()
    return [f"{k} {there.get(k, 'unknown')} there, {here[k]} here" for k in PINNED
            if there.get(k) != here[k]]


# Why ``--resume`` with more episodes (or runs) cannot extend a finished run bit for bit.
NOT_EXTENDED = ("a finished run keeps its final policy, not the state a continuation needs "
                "(optimizer, counts, keys), and the budget can set the schedule from the first "
                "episode (optimistic NPG's number of updates), so a longer run's first episodes "
                "can differ from this one's")


def run_experiment(config: RunConfig, out: str | Path, resume: bool = False,
                   progress: Progress | None = None, allow_version_change: bool = False,
                   mdp=None) -> dict:
    """Run ``config`` into directory ``out`` (resuming when asked) and return the summary.
    Resuming a run another pgexplore, JAX or jaxlib wrote is refused, naming both versions,
    unless ``allow_version_change`` (the manifest then records the versions it was written with).
    ``mdp``: the MDP ``config.mdp`` names, when the caller has loaded it already."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"--out {out} exists and is not a directory")
    # A new run resolves its config (the MDP, the options against it) before anything is
    # written: an input error leaves no directory and no lock.
    program = None if (out / "manifest.json").exists() else prepare(config, mdp)
    existed = out.exists()
    fresh = not existed or not any(out.iterdir())
    make_directory(out)
    try:
        return _locked(config, out, resume, progress, allow_version_change, mdp, program)
    except (NumericalError, StorageError) as exc:
        # A new directory that holds nothing worth keeping goes again: the engine stopped in
        # its first chunk on a finite but huge input (a step size, a bonus of 1e308), or the
        # disk was full before anything but the lock was written. A checkpoint is kept: its
        # earlier chunks are sound.
        written = {p.name for p in out.iterdir()} - {".lock"}
        if fresh and "checkpoint.npz" not in written and (
                isinstance(exc, NumericalError) or not written):
            for child in (out.iterdir() if existed else ()):  # an empty directory given: kept
                shutil.rmtree(child) if child.is_dir() else child.unlink(missing_ok=True)
            if not existed:
                shutil.rmtree(out, ignore_errors=True)
        raise


def _locked(config: RunConfig, out: Path, resume: bool, progress, allow_version_change: bool, mdp,
            program) -> dict:
    """``run_experiment`` under the directory's lock."""
    with DirectoryLock(out):
        manifest_path = out / "manifest.json"
        if manifest_path.exists():
            old = load_toml(out / "config.toml") if (out / "config.toml").exists() else {}
            diffs = _differences(old, config)
            if not resume:
                raise InvalidArgumentError(
                    f"{out} already holds a run: pass --resume to continue it, or another --out")
            finished = (out / "summary.json").exists()
            if diffs and finished and all(d.split(":")[0] in ("episodes", "runs") for d in diffs):
                raise InvalidArgumentError(
                    f"{out} holds a finished run ({'; '.join(diffs)}), and a finished run cannot "
                    f"be extended: {NOT_EXTENDED}; start a new run with another --out")
            if diffs:
                raise InvalidArgumentError(f"{out} holds a run with a different config ("
                                           + "; ".join(diffs[:3]) + ")")
            remove_stale_temporaries(out)
            if finished:
                check_finished(out)
                # where the run is now (a copied or moved directory), not where it was written
                return {**json.loads((out / "summary.json").read_text()), "out": str(out)}
            manifest = json.loads(manifest_path.read_text())
            changed = _version_change(manifest)
            if changed and not allow_version_change:
                raise InvalidArgumentError(f"{out} was written by another install ("
                                           + "; ".join(changed) + "): --allow-version-change "
                                           "continues it (its numbers may differ)")
            earlier = [*manifest.get("written_with", []),
                       *([manifest.get("versions", {})] if changed else [])]
            return _run(config, out, progress, written_with=earlier, program=prepare(config, mdp))
        return _run(config, out, progress, program=program)


def _run(config: RunConfig, out: Path, progress: Progress | None,
         written_with: list[dict] | None = None, program=None) -> dict:
    program = prepare(config) if program is None else program
    total = program.schedule.episodes
    states = initial_states(program, config.runs)
    keys = run_keys(config.seed, range(config.runs))
    curves: dict[str, np.ndarray] = {}
    done = 0
    if (out / "checkpoint.npz").exists():
        states, curves, done = _load_checkpoint(out, states, config.checkpoint_every)
    manifest = {"pgexplore": __version__, "versions": library_versions(), "device": _device(),
                "commit": source_commit(), "cores": os.cpu_count(), "machine": platform.machine(),
                "argv": sys.argv, "status": "running",
                "episodes_total": total, "episodes_done": done, "seed": config.seed,
                "runs": config.runs, "started": time.time(),
                **({"written_with": written_with} if written_with else {})}
    atomic_write_bytes(out / "config.toml", to_toml(config).encode())
    atomic_write_json(out / "manifest.json", manifest)
    t0 = time.time()
    parts = [curves] if curves else []
    last = states
    for start, stop, last, rec in chunks(program, states, keys, done, config.checkpoint_every):
        parts.append(rec)
        _save_checkpoint(out, last, rec, start, stop)
        atomic_write_json(out / "manifest.json", {**manifest, "episodes_done": stop})
        if progress is not None:
            progress(stop, total)
    states = last
    curves = finish_curves({k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]})
    summary = summarize(program, states)
    more, arrays = program.method.results(program, states.own, curves, summary)
    summary.update(more)
    regret = curves["regret"][:, -1].astype(float)
    summary.update({"runs": config.runs, "out": str(out),
                    "metrics": {"mode": program.metrics.mode, "every": program.metrics.every,
                                **({"reason": program.metrics.reason} if program.metrics.reason else {})},
                    "regret": [float(x) if np.isfinite(x) else None for x in regret],
                    "v_star": float(program.rho @ program.optimum.V),
                    **({"setting": "finite", "horizon": program.schedule.max_horizon}
                       if config.setting == "finite" else {}),
                    "mismatch_coefficient": program.mismatch
                    if np.isfinite(program.mismatch) else None})
    write_curves(out / "curves.parquet", curves, config.record_every)
    own = states.own
    # "theta" for every method: the table its final policy is read from (``Method.table``)
    final = {"theta": np.asarray(program.method.table(own)), "resets": np.asarray(own.counters.resets),
             "steps": np.asarray(own.counters.steps), **arrays}
    atomic_write_npz(out / "final.npz", final)
    summary = strict_json(summary)  # what summary.json holds, NaN as None: a resume returns it
    atomic_write_json(out / "summary.json", summary)
    atomic_write_json(out / "manifest.json", {**manifest, "episodes_done": total,
                                              "status": "finished", "seconds": time.time() - t0})
    _drop_checkpoint(out)
    return summary


def remove_stale_temporaries(out: Path) -> None:
    """Remove the temporary files of writers that died (``store.atomic_write_bytes``'s
    ``.NAME.PID.THREAD.tmp``); called on resume, while this process holds the lock."""
    for tmp in [*out.glob(".*.tmp"), *out.glob(f"{CHUNKS}/.*.tmp")]:
        tmp.unlink(missing_ok=True)


def check_finished(out: Path) -> None:
    """A finished run's results must read back whole: final.npz and curves.parquet (when
    written) are opened and read; a damaged one is named (``damaged``), never passed over."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    for name in ("final.npz", "curves.parquet", "summary.json"):
        path = out / name
        if not path.exists():
            continue
        if name == "final.npz":
            read_npz(path, out)
            continue
        try:
            if name == "curves.parquet":
                pq.read_table(path)
            else:
                json.loads(path.read_text())
        except (*DAMAGE, pa.ArrowException) as exc:
            raise damaged(path, exc, out) from None


def _drop_checkpoint(out: Path) -> None:
    """Remove a finished run's checkpoint (its states and chunks: two thirds of a results
    directory): summary.json, written first, is what a resume of a finished run reads."""
    (out / "checkpoint.npz").unlink(missing_ok=True)
    folder = out / CHUNKS
    if folder.is_dir():
        for part in folder.iterdir():
            part.unlink()
        folder.rmdir()


def read_results(out: str | Path, as_pandas: bool = False):
    """A results directory's curves in long format (run, episode, metric, value).

    Returns a pyarrow Table, or a pandas DataFrame with ``as_pandas=True`` (pandas is not a
    dependency: install it to use that).
    """
    import pyarrow.parquet as pq

    path = Path(out) / "curves.parquet"
    if not path.exists():
        raise InvalidArgumentError(f"{out} holds no finished run (no curves.parquet)")
    table = pq.read_table(path)
    if as_pandas:
        try:
            return table.to_pandas()
        except ImportError:
            raise InvalidArgumentError("as_pandas=True needs pandas: pip install pandas") from None
    return table
