"""The file side of the input boundary (``pgexplore.inputs``): the fuzzer's findings on MDP
files, configs and sweep files, each refused with one line naming the path, before anything
is opened that could block or anything is written."""

import json
import os
import threading

import numpy as np
import pytest

from pgexplore.cli import main
from pgexplore.engine.options import read_toml
from pgexplore.envs import crossroads
from pgexplore.errors import InvalidArgumentError, MDPFileError, SpecError
from pgexplore.experiments.sweep import load_sweep
from pgexplore.mdp.io import load_mdp, save


def _within(seconds, fn, *args):
    """fn(*args) in a thread: its exception (or None), failing the test if it blocks."""
    out = {}

    def target():
        try:
            fn(*args)
            out["exc"] = None
        except Exception as exc:
            out["exc"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{fn.__name__} blocked on {args}"
    return out["exc"]


def test_a_spec_longer_than_a_file_name_is_parsed_as_a_spec():
    spec = "crossroads:depth=3," + ",".join(f"k{i}=1" for i in range(60))  # > 255 bytes
    assert len(spec) > 255
    with pytest.raises(SpecError, match="k0"):
        load_mdp(spec)
    lengths = [1 + i % 3 for i in range(70)]
    long_ok = "multipath:lengths=" + "/".join(map(str, lengths)) + ",rewards=" + "/".join(
        "0.5" for _ in lengths)
    assert len(long_ok) > 255 and load_mdp(long_ok).n_actions == len(lengths)


@pytest.mark.parametrize("reader,error,suffix", [
    (load_mdp, MDPFileError, ".json"), (load_mdp, MDPFileError, ".npz"),
    (read_toml, InvalidArgumentError, ".toml"), (load_sweep, InvalidArgumentError, ".toml")])
def test_a_fifo_is_refused_before_it_is_opened(tmp_path, reader, error, suffix):
    fifo = tmp_path / f"pipe{suffix}"
    os.mkfifo(fifo)
    exc = _within(20, reader, fifo)
    assert isinstance(exc, error) and "a FIFO" in str(exc) and str(fifo) in str(exc)


def test_a_directory_named_like_a_file_is_refused(tmp_path):
    (tmp_path / "d.json").mkdir()
    with pytest.raises(MDPFileError, match="a directory"):
        load_mdp(tmp_path / "d.json")


def test_a_file_over_the_input_cap_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = save(crossroads(depth=3), tmp_path / "m.json")
    monkeypatch.setenv("PGEXPLORE_MAX_INPUT_BYTES", "100")
    with pytest.raises(MDPFileError, match="over the input cap of 100"):
        load_mdp(path)
    monkeypatch.setenv("PGEXPLORE_MAX_INPUT_BYTES", str(10**9))
    assert load_mdp(path).n_states == crossroads(depth=3).n_states


def test_deep_nesting_is_refused_naming_the_file(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(MDPFileError, match="nests too deep"):
        load_mdp(deep)
    toml = tmp_path / "deep.toml"
    toml.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(InvalidArgumentError, match=r"deep\.toml"):
        read_toml(toml)


def test_npz_scalars_of_another_size_and_a_bare_npy_are_refused(tmp_path):
    m = crossroads(depth=2)
    good = save(m, tmp_path / "m.npz")
    with np.load(good) as z:
        data = {k: z[k] for k in z.files}
    data["gamma"] = np.array([0.9, 0.8])
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(MDPFileError, match="'gamma' must hold one value"):
        load_mdp(tmp_path / "bad.npz")
    with open(tmp_path / "bare.npz", "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(MDPFileError, match="bare array"):
        load_mdp(tmp_path / "bare.npz")


@pytest.mark.parametrize("make", ["fifo", "dir", "nested"])
def test_the_command_line_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, make):
    path = tmp_path / "m.json"
    if make == "fifo":
        os.mkfifo(path)
    elif make == "dir":
        path.mkdir()
    else:
        path.write_text(json.dumps({"P": 0}).replace("0", "[" * 5000 + "]" * 5000))
    out = tmp_path / "out"
    assert main(["run", str(path), "--episodes", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) <= 3 and str(path) in err[-1] and "Traceback" not in "\n".join(err)
    assert not out.exists()


@pytest.mark.parametrize("kw,message", [
    (dict(runs=10**9, episodes=20), "GiB, over the cap"),
    (dict(episodes=10**12), "GiB, over the cap"),
    (dict(seed=2**40), "seed = 1099511627776 is over its cap"),
    (dict(horizon=10**9), "horizon = 1000000000 is over its cap"),
    (dict(nstep=10**9), "nstep = 1000000000 is over its cap"),
    (dict(minibatch=10**9, episodes=20), "no update would ever happen"),
])
def test_resources_are_bounded_before_anything_is_allocated(kw, message):
    from pgexplore.algorithms import RunConfig

    with pytest.raises(InvalidArgumentError, match=message):
        RunConfig(**kw)


@pytest.mark.parametrize("gamma", [0.9999999, 0.999999999])
def test_a_discount_with_an_unbounded_horizon_is_refused_before_the_solve(gamma, tmp_path,
                                                                         capsys):
    out = tmp_path / "out"
    assert main(["run", "crossroads:depth=3", "--gamma", str(gamma), "--episodes", "20",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "effective horizon" in err and f"gamma = {gamma}" in err and not out.exists()


def test_user_text_with_markup_is_printed_as_text(tmp_path, capsys):
    """A "[/]" in a path or a state name is text, not a rich closing tag (it raised after the
    results were written, exit 1)."""
    from pgexplore.mdp.finite import FiniteMDP

    m = crossroads(depth=2)
    names = [f"s[/]{i}" for i in range(m.n_states)]
    path = save(FiniteMDP(m.P, m.r, start=m.start, gamma=m.gamma, terminal=m.terminal,
                          state_names=names), tmp_path / "odd[bold]name.json")
    out = tmp_path / "out[/]dir"
    assert main(["run", str(path), "--episodes", "20", "--runs", "2", "--out", str(out)]) == 0
    assert "[/]" in capsys.readouterr().out
    assert main(["solve", str(path)]) == 0
    assert "s[/]0" in capsys.readouterr().out


RUN = ["run", "crossroads:depth=3", "--episodes", "40", "--runs", "2", "--checkpoint-every",
       "20"]


@pytest.mark.parametrize("name", ["final.npz", "curves.parquet"])
def test_resume_over_a_damaged_finished_run_names_the_file(tmp_path, capsys, name):
    out = tmp_path / "out"
    assert main([*RUN, "--out", str(out)]) == 0
    path = out / name
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])  # truncated
    capsys.readouterr()
    assert main([*RUN, "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) <= 3 and name in err[-1] and "damaged" in err[-1]
    assert "without --resume" in err[-1]


def test_resume_over_a_truncated_checkpoint_names_it_and_stale_temporaries_go(tmp_path,
                                                                               capsys):
    from pgexplore.algorithms import RunConfig
    from pgexplore.experiments.runner import run_experiment

    out = tmp_path / "out"
    cfg = RunConfig(mdp="crossroads:depth=3", episodes=40, runs=2, checkpoint_every=20)

    class StopError(Exception):
        pass

    def stop_after_first_chunk(done, total):
        if done >= 20:
            raise StopError

    with pytest.raises(StopError):
        run_experiment(cfg, out, progress=stop_after_first_chunk)
    assert (out / "checkpoint.npz").exists()
    stale = out / ".summary.json.4242.1.tmp"
    stale.write_text("left by a killed writer")
    ck = out / "checkpoint.npz"
    ck.write_bytes(ck.read_bytes()[:100])
    with pytest.raises(InvalidArgumentError, match=r"checkpoint\.npz is damaged"):
        run_experiment(cfg, out, resume=True)
    assert not stale.exists()


@pytest.mark.parametrize("text,message", [
    ('[pg]\nbonus_scale = 0.1\n', r"'bonus_scale' is not an option of pg"),
    ('[run]\n[run.run]\nruns = 2\n', "a table inside a table"),
    ('[ucbvi]\n[ucbvi.pg]\nruns = 2\n', "a table inside a table"),
])
def test_configs_are_strict_about_tables(tmp_path, text, message):
    from pgexplore.engine.config import load_toml

    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(InvalidArgumentError, match=message):
        load_toml(path)


def test_a_sweep_with_no_mdp_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[run]\nruns = 2\n[grid]\nseed = [0, 1]\n')
    with pytest.raises(InvalidArgumentError, match="no mdp"):
        load_sweep(path)


def test_rewards_and_noise_beyond_float32_range_are_refused_naming_the_pair():
    from pgexplore.errors import InvalidMDPError
    from pgexplore.mdp.finite import FiniteMDP

    m = crossroads(depth=2)
    r = m.r.copy()
    r[1, 0] = 1e308
    with pytest.raises(InvalidMDPError, match=r"r\[1, 0\] = 1e\+308 is beyond"):
        FiniteMDP(m.P, r, start=m.start, gamma=m.gamma)
    with pytest.raises(InvalidMDPError, match=r"reward_noise\[0, 0\]"):
        FiniteMDP(m.P, m.r, start=m.start, gamma=m.gamma, reward_noise=1e31)


def test_an_out_below_a_file_is_exit_3_with_one_line(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", "crossroads:depth=3", "--episodes", "20", "--out",
                 str(blocker / "sub")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Not a directory" in err[0] and str(blocker / "sub") in err[0]


def test_a_read_only_out_is_exit_3_with_one_line_and_writes_nothing(tmp_path, capsys,
                                                                    monkeypatch):
    """Root ignores file modes here, so the read-only file system is the kernel's answer to
    mkdir, raised as it would be (EROFS)."""
    import errno
    import pathlib

    ro = tmp_path / "ro"
    real = pathlib.Path.mkdir

    def mkdir(self, *args, **kwargs):
        if self == ro or ro in self.parents:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    out = ro / "out"
    assert main(["run", "crossroads:depth=3", "--episodes", "20", "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Read-only file system" in err[0] and str(out) in err[0], err
    assert not ro.exists()


def test_a_disk_full_before_the_lock_is_written_is_exit_3_and_leaves_nothing(tmp_path):
    """A file-size limit of 0 (RLIMIT_FSIZE, as a full disk) fails the lock's first write: one
    line naming DIR/.lock, exit 3, and the new DIR goes again. Before, closing the lock's
    buffered file raised the error a second time, as a traceback, and DIR/.lock stayed."""
    import shlex
    import subprocess
    import sys

    out = tmp_path / "out"
    command = shlex.join([sys.executable, "-m", "pgexplore", "run", "crossroads:depth=3",
                          "--episodes", "20", "--out", str(out)])
    # stderr is a pipe: a file would itself be over the limit
    proc = subprocess.run(["bash", "-c", f"ulimit -f 0 && exec {command}"], capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PGEXPLORE_CACHE_DIR": "off"})
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 3 and len(lines) == 1, proc.stderr[-2000:]
    assert f"cannot write {out / '.lock'}" in lines[0] and "errno 27" in lines[0]
    assert not out.exists()


def test_an_integer_beyond_float_range_in_a_file_is_refused(tmp_path):
    """Found by tests/test_fuzz.py: np.asarray raised OverflowError."""
    path = tmp_path / "m.json"
    path.write_text('{"P": [[[1%s]]], "r": [[0]], "gamma": 0.5}' % ("0" * 400))
    with pytest.raises(MDPFileError, match=r"P\[0\]\[0\]\[0\] = 1000.*401 digits"):
        load_mdp(path)


@pytest.mark.parametrize("field,expected", [('"states": ["ok", "a\\ud800"]', 'states[1] "a\\ud800"'),
                                            ('"name": "x\\udfffy"', 'name "x\\udfffy"')])
def test_a_lone_surrogate_in_a_name_is_refused_naming_it(tmp_path, capsys, field, expected):
    """JSON's escapes allow a lone surrogate, which no UTF-8 file or console holds (on main
    95cbd6e: a traceback after the results were written)."""
    from pgexplore.cli import main

    path = tmp_path / "m.json"
    path.write_text('{"P": [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]], "r": [[0, 1], [0, 0]], '
                    + field + "}")
    out = tmp_path / "out"
    assert main(["run", str(path), "--episodes", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert expected in err and "not valid Unicode" in err and err.count("\n") == 1
    assert not out.exists()


def test_a_number_beyond_float32_is_refused_naming_its_key(tmp_path, capsys):
    """The engine computes in float32: a step size of 1e308 became inf in the first step and
    stopped the run inside the engine, leaving .lock, config.toml and manifest.json."""
    from pgexplore.cli import main

    out = tmp_path / "out"
    argv = ["run", "crossroads:depth=3", "--step-size", "1e308", "--episodes", "5", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "step_size = 1e+308 is beyond float32's range" in err and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize("given", [False, True])
def test_a_run_stopped_by_a_nan_in_its_first_chunk_leaves_nothing(tmp_path, monkeypatch, given):
    """A new directory goes again; an empty one the user gave stays, empty."""
    from pgexplore.algorithms import RunConfig
    from pgexplore.errors import NumericalError
    from pgexplore.experiments import runner

    def stopped(*args, **kwargs):
        raise NumericalError("run 0: the method's table became NaN or infinite at episode 0")
        yield

    monkeypatch.setattr(runner, "chunks", stopped)
    out = tmp_path / "out"
    if given:
        out.mkdir()
    with pytest.raises(NumericalError):
        runner.run_experiment(RunConfig(mdp="crossroads:depth=3", runs=1, episodes=20), out)
    assert (out.exists() and not any(out.iterdir())) if given else not out.exists()


def test_a_methods_tables_beyond_memory_are_refused_before_the_directory(tmp_path, capsys,
                                                                         monkeypatch):
    """Found this stop: PSRL's exact posterior (``elsewhere = all``) holds (S, A, S) per run,
    and on DeepSea 200 (40,001 states) 10 runs need 238 GiB; NumPy's MemoryError came as a
    traceback after DIR and its lock were made. One run's start times the runs is now checked
    against the memory cap in ``prepare`` (here lowered to 1 MB: 401 states need 2.6 MB a run)."""
    monkeypatch.setenv("PGEXPLORE_MAX_MEMORY_BYTES", str(10**6))
    out = tmp_path / "out"
    assert main(["run", "deepsea:size=20", "--algorithm", "psrl", "--elsewhere", "all",
                 "--episodes", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "psrl's tables for runs = 10 on 401 states need about" in err[0]
    assert "PGEXPLORE_MAX_MEMORY_BYTES" in err[0] and not out.exists()
