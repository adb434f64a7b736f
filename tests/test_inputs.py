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
