"""Reliability: NaN guard, determinism across processes, SIGKILL + resume, stability, -O."""

import dataclasses
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pgexplore.algorithms import RunConfig, prepare
from pgexplore.engine.driver import advance, initial_states, run_keys
from pgexplore.errors import InvalidMDPError, NumericalError, PgexploreError
from pgexplore.exact import evaluate_policy
from pgexplore.mdp import FiniteMDP

RUN = ["run", "crossroads:depth=4", "--algorithm", "phased", "--sampling", "uniform", "--runs", "3",
       "--episodes", "600", "--checkpoint-every", "50", "--seed", "5", "--step-size", "1000"]


@pytest.mark.parametrize("how", ["nan reward", "infinite theta"])
def test_a_nan_stops_the_run_naming_run_and_episode(how):
    program = prepare(RunConfig(mdp="crossroads:depth=3", sampling="uniform", runs=2, episodes=100))
    env = program.params.env
    if how == "nan reward":
        env = env._replace(r=env.r.at[1, 2].set(jnp.nan))
    bad = dataclasses.replace(program, params=program.params._replace(env=env))
    states = initial_states(bad, 2)
    if how == "infinite theta":
        states = states._replace(own=states.own._replace(theta=states.own.theta.at[1, 0, 0].set(jnp.inf)))
    with pytest.raises(NumericalError,
                       match=r"run \d: the method's table became NaN or infinite at episode \d+ \(step"):
        advance(bad, states, run_keys(0, range(2)), 0, 100)


def _cli(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "pgexplore", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _hashes(out: Path) -> dict:
    return {n: hashlib.sha256((out / n).read_bytes()).hexdigest()
            for n in ("curves.parquet", "final.npz")}


def test_same_command_twice_gives_byte_identical_results(tmp_path):
    outs = []
    for i in range(2):
        out = tmp_path / f"r{i}"
        p = _cli([*RUN, "--out", str(out)])
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        outs.append(_hashes(out))
    assert outs[0] == outs[1]


def test_sigkill_at_random_moments_then_resume_is_byte_identical(tmp_path):
    args = [a if a != "600" else "1500" for a in RUN]
    ref = tmp_path / "ref"
    assert _cli([*args, "--out", str(ref)]).wait(timeout=300) == 0
    expected = _hashes(ref)
    rng = np.random.default_rng(0)
    out = tmp_path / "cut"
    ckpt = out / "checkpoint.npz"
    killed = 0
    for _ in range(3):
        before = ckpt.stat().st_mtime_ns if ckpt.exists() else 0
        # the first start makes the directory (--resume on a missing one is refused)
        p = _cli([*args, "--out", str(out), *(["--resume"] if out.exists() else [])])
        deadline = time.time() + 120
        # Kill shortly after a new checkpoint lands: mid-run, sometimes between two writes.
        while p.poll() is None and time.time() < deadline:
            if ckpt.exists() and ckpt.stat().st_mtime_ns != before:
                time.sleep(rng.uniform(0.0, 0.3))
                break
            time.sleep(0.01)
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
            killed += 1
        p.wait(timeout=60)
    assert killed >= 1
    p = _cli([*args, "--out", str(out), "--resume"])
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert _hashes(out) == expected


def test_policy_evaluation_at_gamma_0_9999_matches_the_closed_form():
    # Two-state chain: state 0 pays 1 and moves to the absorbing state 1 w.p. q, else stays.
    q, g = 0.3, 0.9999
    P = np.zeros((2, 1, 2))
    P[0, 0] = [1 - q, q]
    P[1, 0, 1] = 1.0
    m = FiniteMDP(P, np.array([[1.0], [0.0]]), gamma=g)
    V = evaluate_policy(m, np.zeros(2, dtype=int)).V
    closed = (1 - g) / (1 - g * (1 - q))
    assert V[0] == pytest.approx(closed, rel=1e-9) and V[1] == 0.0


@st.composite
def malformed_mdps(draw):
    S = draw(st.integers(1, 4))
    A = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 10_000)))
    P = rng.dirichlet(np.ones(S), size=(S, A))
    r = rng.uniform(size=(S, A))
    s, a, s2 = draw(st.integers(0, S - 1)), draw(st.integers(0, A - 1)), draw(st.integers(0, S - 1))
    kind = draw(st.sampled_from(["nan_p", "neg_p", "inf_r", "nan_r", "rowsum", "shape", "start"]))
    start = None
    if kind == "nan_p":
        P[s, a, s2] = np.nan
    elif kind == "neg_p":
        P[s, a, s2] = -draw(st.floats(1e-6, 10))
    elif kind == "inf_r":
        r[s, a] = draw(st.sampled_from([np.inf, -np.inf]))
    elif kind == "nan_r":
        r[s, a] = np.nan
    elif kind == "rowsum":
        P[s, a] *= draw(st.floats(1.001, 5) | st.floats(0.0, 0.999))
    elif kind == "shape":
        P = P[..., : max(S - 1, 0)] if S > 1 else P.reshape(S, A)
    else:
        start = np.full(S, draw(st.floats(0.0, 0.9)) / S)
    return P, r, start


@settings(max_examples=150, deadline=None)
@given(malformed_mdps())
def test_malformed_mdps_are_refused_never_producing_a_number(case):
    P, r, start = case
    with pytest.raises(InvalidMDPError):
        FiniteMDP(P, r, start=start, gamma=0.9)


def test_errors_do_not_rely_on_assert_under_optimize_flag():
    code = ("from pgexplore.mdp import FiniteMDP\nimport numpy as np\n"
            "try:\n    FiniteMDP(np.full((2, 1, 2), 0.4), np.zeros((2, 1)))\n"
            "except ValueError as e:\n    print('refused:', e)\n")
    proc = subprocess.run([sys.executable, "-O", "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert "refused: P[0, 0, :] sums to 0.8" in proc.stdout, proc.stderr
    assert issubclass(InvalidMDPError, PgexploreError)


def test_a_full_disk_stops_the_run_with_one_line_and_resume_gives_the_same_bytes(tmp_path):
    """A file-size limit (RLIMIT_FSIZE, as a full disk) stops ``run`` with one stderr line that
    names the path and the cause and exit status 3; no final-named file is partial, and once the
    limit is gone ``--resume`` ends with the bytes of an uninterrupted run."""
    import shlex

    from pgexplore.cli import main

    args = ["run", "crossroads:depth=10", "--runs", "20", "--episodes", "3000", "--sampling",
            "uniform", "--checkpoint-every", "150", "--seed", "3"]
    assert main([*args, "--out", str(tmp_path / "ref")]) == 0
    cut = tmp_path / "cut"
    limit = 300 * 1024  # the chunks fit, curves.parquet does not
    assert (tmp_path / "ref" / "curves.parquet").stat().st_size > limit

    command = shlex.join([sys.executable, "-m", "pgexplore", *args, "--out", str(cut)])
    proc = subprocess.run(["bash", "-c", f"ulimit -f {limit // 1024} && exec {command}"],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PGEXPLORE_CACHE_DIR": "off"})
    assert proc.returncode == 3, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert f"cannot write {cut / 'curves.parquet'}" in lines[0] and "errno 27" in lines[0]
    assert not (cut / "curves.parquet").exists() and not list(cut.glob(".*.tmp"))
    assert not (cut / "summary.json").exists()
    assert main([*args, "--out", str(cut), "--resume"]) == 0
    for name in ("curves.parquet", "final.npz"):
        assert (cut / name).read_bytes() == (tmp_path / "ref" / name).read_bytes(), name


def test_two_writers_of_one_file_never_rename_each_others_temporary(tmp_path):
    # Two sweeps of one directory both write sweep.json: with one temporary name for every
    # writer, one's rename took the other's file (ENOENT, "cannot write ... sweep.json").
    import threading

    from pgexplore.experiments.store import atomic_write_bytes

    path, errors = tmp_path / "sweep.json", []

    def write(tag: bytes):
        try:
            for _ in range(300):
                atomic_write_bytes(path, tag * 1000)
        except Exception as exc:
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(t,)) for t in (b"a", b"b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[:1]
    assert path.read_bytes() in (b"a" * 1000, b"b" * 1000)
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_refused_writer_names_the_holder_once_it_has_written_its_pid(tmp_path):
    # The holder writes its pid just after taking the lock: a writer refused in between read
    # an empty file (CI: "... in use by another pgexplore process", no pid) or, after a killed
    # run, that run's dead pid.
    import fcntl
    import threading

    from pgexplore.errors import DirectoryBusyError
    from pgexplore.experiments.store import DirectoryLock

    lock = tmp_path / ".lock"
    lock.write_text("999999999")  # a killed run's pid (no such process)
    with open(lock, "a+") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)

        def write_pid():
            time.sleep(0.3)
            held.seek(0)
            held.truncate()
            held.write(str(os.getpid()))
            held.flush()

        writer = threading.Thread(target=write_pid)
        writer.start()
        with (pytest.raises(DirectoryBusyError,
                            match=rf"in use by another pgexplore process \(pid {os.getpid()}\)$"),
              DirectoryLock(tmp_path)):
            pass
        writer.join()
