"""Faults under load (docs/experiments.md, "Reliability"): two writers, a stale lock, an
interrupted and a killed benchmark, a full disk under a sweep cell and a benchmark, bad input
to the many-cell commands, and (slow) a sweep on Ray under a chaos loop of SIGKILLs."""

import hashlib
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pgexplore.cli import main

# Long enough (about 10 s here) that a second process starts while the first still runs.
RUN = ["run", "crossroads:depth=6", "--algorithm", "phased", "--sampling", "uniform", "--runs", "4",
       "--episodes", "60000", "--checkpoint-every", "500", "--seed", "7", "--step-size", "1000"]
BENCH = ["benchmark", "--quick", "--only", "ucbvi", "--only", "crossroads", "--runs", "2"]
TIMINGS = ("wall_s", "seconds")


# ``python -m pgexplore`` with Ctrl-C's KeyboardInterrupt restored: a shell's background job
# (CI's, this suite's runner) starts with SIGINT ignored, and Python keeps an ignored SIGINT.
PGEXPLORE = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
             "sys.argv[0] = 'pgexplore'; runpy.run_module('pgexplore', run_name='__main__')")


def _cli(args, **kw):
    return subprocess.Popen([sys.executable, "-c", PGEXPLORE, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _wait_until(done, proc, timeout=180.0) -> bool:
    """Whether ``done()`` became true while ``proc`` ran."""
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if done():
            return True
        time.sleep(0.02)
    return done()


def _wait_for(path: Path, proc, timeout=180.0) -> bool:
    return _wait_until(path.exists, proc, timeout)


def _holds(proc, directory: Path) -> bool:
    """Whether ``proc`` holds the results directory's lock (it writes its pid there)."""
    try:
        return (directory / ".lock").read_text() == str(proc.pid)
    except FileNotFoundError:
        return False


def _results(out: Path) -> dict:
    """sha256 of every result file under ``out``: curves, final arrays, summaries (without
    the directory's own path); timings are not results."""
    def digest(p: Path) -> str:
        data = p.read_bytes()
        if p.name == "summary.json":
            data = json.dumps({k: v for k, v in json.loads(data).items() if k != "out"}).encode()
        return hashlib.sha256(data).hexdigest()

    names = ("curves.parquet", "final.npz", "summary.json")
    return {str(p.relative_to(out)): digest(p) for p in sorted(out.rglob("*")) if p.name in names}


def _table(out: Path) -> list[dict]:
    """benchmark.json's table without its timings."""
    table = json.loads((out / "benchmark.json").read_text())["table"]
    return [{k: v for k, v in row.items() if k not in TIMINGS} for row in table]


def test_a_second_writer_is_refused_and_a_stale_lock_does_not_block_resume(tmp_path):
    ref = tmp_path / "ref"
    assert main([*RUN, "--out", str(ref)]) == 0
    out = tmp_path / "cut"
    both = [_cli([*RUN, "--out", str(out)]) for _ in range(2)]   # started at once
    deadline = time.time() + 180
    while all(p.poll() is None for p in both) and time.time() < deadline:
        time.sleep(0.02)
    loser = next(p for p in both if p.poll() is not None)
    winner = next(p for p in both if p is not loser)
    _, err = loser.communicate(timeout=60)
    assert loser.returncode == 2, err
    assert err.strip().splitlines() == [f"pgexplore: error: {out} is in use by another "
                                        f"pgexplore process (pid {winner.pid})"], err
    assert winner.poll() is None, "the first writer ended before the test could kill it"
    os.kill(winner.pid, signal.SIGKILL)   # leaves .lock behind, naming a dead process
    winner.wait(timeout=60)
    assert (out / ".lock").read_text() == str(winner.pid)
    assert main([*RUN, "--out", str(out), "--resume"]) == 0
    assert _results(out) == _results(ref)


SWEEP = """
[run]
runs = 2
episodes = {episodes}
sampling = "uniform"
checkpoint_every = 50
[grid]
mdp = {mdps}
seed = {seeds}
"""


def _sweep_file(tmp_path, episodes=300, mdps=("crossroads:depth=3", "crossroads:depth=4"),
                seeds=(0, 1, 2)) -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(SWEEP.format(episodes=episodes, mdps=json.dumps(list(mdps)),
                              seeds=json.dumps(list(seeds))))
    return p


def test_two_sweeps_of_one_directory_share_its_cells(tmp_path):
    toml = _sweep_file(tmp_path)
    ref = tmp_path / "ref"
    assert main(["sweep", str(toml), "--out", str(ref)]) == 0
    out = tmp_path / "both"
    procs = [_cli(["sweep", str(toml), "--out", str(out)]) for _ in range(2)]
    errs = [p.communicate(timeout=600)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    assert _results(out) == _results(ref)
    assert len(_results(out)) == 3 * 6
    # Another sweep's cells in the same OUT are refused; --resume needs a sweep there.
    (tmp_path / "other").mkdir()
    other = _sweep_file(tmp_path / "other", seeds=(5,))
    assert main(["sweep", str(other), "--out", str(out)]) == 2
    assert main(["sweep", str(toml), "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert not (tmp_path / "none").exists()


def test_a_benchmark_stopped_by_sigint_and_sigkill_resumes_to_the_same_table(tmp_path):
    ref = tmp_path / "ref"
    assert main([*BENCH, "--out", str(ref)]) == 0
    out = tmp_path / "cut"
    # the cells in the order the benchmark runs them (its own fixed shuffle), read from when
    # each of the reference's started
    cells = sorted((p.name for p in (ref / "cells").iterdir()),
                   key=lambda n: json.loads((ref / "cells" / n / "manifest.json").read_text())["started"])
    p = _cli([*BENCH, "--out", str(out)])
    assert _wait_for(out / "cells" / cells[0] / "summary.json", p)
    p.send_signal(signal.SIGINT)         # Ctrl-C
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("pgexplore: interrupted; what was written")
    assert "Traceback" not in err
    p = _cli([*BENCH, "--out", str(out)])
    done = [c for c in cells if (out / "cells" / c / "summary.json").exists()]
    nxt = next(c for c in cells if c not in done)
    # Killed inside that cell, while this process holds its lock. (A quick cell is one chunk,
    # so its checkpoint lives only for the few ms between the chunk and the cell's summary,
    # which a loaded machine's poll missed; nxt may be the last cell to run.)
    assert _wait_until(lambda: _holds(p, out / "cells" / nxt), p)
    p.kill()
    p.wait(timeout=60)
    assert not (out / "cells" / nxt / "summary.json").exists()
    assert not (out / "benchmark.json").exists()
    assert main([*BENCH, "--out", str(out)]) == 0
    assert _table(out) == _table(ref)
    assert _results(out) == _results(ref)


def _limited(args, limit_kb: int):
    command = shlex.join([sys.executable, "-m", "pgexplore", *args])
    return subprocess.run(["bash", "-c", f"ulimit -f {limit_kb} && exec {command}"],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PGEXPLORE_CACHE_DIR": "off"})


def _one_storage_line(proc, out: Path) -> str:
    assert proc.returncode == 3, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()   # the progress lines ("cell ..."), then the error
    errors = [line for line in lines if line.startswith("pgexplore: error")]
    assert errors == lines[-1:] and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert "cannot write " + str(out) in errors[0] and "errno 27" in errors[0], errors[0]
    assert not list(out.rglob(".*.tmp"))
    return errors[0]


# CI runs the run's own full-disk check (tests/test_reliability.py); the sweep's and the
# benchmark's, 40 s, are here
@pytest.mark.slow
def test_a_full_disk_stops_a_sweep_cell_and_a_benchmark_then_resume_gives_the_same_bytes(tmp_path):
    toml = _sweep_file(tmp_path, episodes=3000, mdps=("crossroads:depth=10",), seeds=(0, 1))
    ref, out = tmp_path / "sweep-ref", tmp_path / "sweep-cut"
    assert main(["sweep", str(toml), "--out", str(ref)]) == 0
    _one_storage_line(_limited(["sweep", str(toml), "--out", str(out)], 40), out)
    assert not all((out / c).joinpath("summary.json").exists() for c in os.listdir(ref)
                   if (ref / c).is_dir())
    assert main(["sweep", str(toml), "--out", str(out), "--resume"]) == 0
    assert _results(out) == _results(ref)

    bref, bout = tmp_path / "bench-ref", tmp_path / "bench-cut"
    assert main([*BENCH, "--out", str(bref)]) == 0
    _one_storage_line(_limited([*BENCH, "--out", str(bout)], 40), bout)
    assert not (bout / "benchmark.json").exists()
    assert main([*BENCH, "--out", str(bout)]) == 0
    assert _table(bout) == _table(bref) and _results(bout) == _results(bref)


BAD_SWEEPS = [
    ('[grid]\nruns = ["two"]\n', "runs"),                      # a grid value of the wrong type
    ('[grid]\nmdp = []\n', "non-empty list"),                  # an empty list
    ('[grid]\nmdpp = ["crossroads"]\n', "unknown key 'mdpp'"),  # an unknown key
    ('[run]\nepisodez = 3\n[grid]\nseed = [1]\n', "unknown key 'episodez'"),
    ('[grid]\nseed = [1]\n[extra]\nx = 1\n', "unknown table 'extra'"),
    ('[grid]\nmdp = ["../../escape"]\n', "unknown MDP '../../escape'"),  # a path as a name
    ('[grid\nmdp = [1]\n', "not valid TOML"),
    ('[run]\nruns = 2\n', "at least one key"),
    ('[grid]\nsampling = ["start", 3]\n', "sampling"),
]


@pytest.mark.parametrize("text,message", BAD_SWEEPS)
def test_bad_sweep_files_get_one_line_and_exit_2_writing_nothing(tmp_path, capsys, text, message):
    toml = tmp_path / "bad.toml"
    toml.write_text(text)
    before = sorted(tmp_path.rglob("*"))
    assert main(["sweep", str(toml), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert sorted(tmp_path.rglob("*")) == before


def test_a_cell_whose_name_would_escape_out_is_refused(tmp_path, capsys):
    from pgexplore.algorithms import RunConfig
    from pgexplore.errors import InvalidArgumentError
    from pgexplore.experiments.sweep import Cell, cell_dir

    for name in ("..", "../x", "/etc"):
        with pytest.raises(InvalidArgumentError, match="outside"):
            cell_dir(tmp_path / "out", Cell(name, {}, RunConfig()))


@pytest.mark.parametrize("only", ["ucbvj", "deepsea:size=7", "--only"])
def test_benchmark_only_unknown_names_get_one_line_and_exit_2(tmp_path, capsys, only):
    assert main(["benchmark", "--quick", "--only", only, "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and only in err[0], err
    assert not (tmp_path / "b").exists()


# Chaos on Ray ------------------------------------------------------------------------------

def _chaos(tmp_path, cells_mdps, seeds, episodes, kill_every, max_kills, driver_kill_after):
    """A sweep on a loopback-only local Ray cluster; a chaos loop polling every 0.2 s SIGKILLs a
    random worker running a cell, the first as soon as one runs and then at most every
    ``kill_every`` seconds (at most ``max_kills``, so that the sweep progresses; a cell of CI's
    size can start and end between two ticks of a plain ``kill_every`` sleep, and then no worker
    is killed), and the driver once after ``driver_kill_after`` finished cells; then
    ``sweep --resume``. Returns (ref dir, ray dir, kills, driver kills)."""
    from tests.helpers import can_isolate, isolated, ray_prelude

    pytest.importorskip("ray")
    if not can_isolate():
        pytest.skip("needs root, unshare, ip and Ray's CLI to run Ray in a loopback-only namespace")
    toml = _sweep_file(tmp_path, episodes=episodes, mdps=cells_mdps, seeds=seeds)
    ref, out = tmp_path / "local", tmp_path / "ray"
    assert main(["sweep", str(toml), "--out", str(ref)]) == 0
    sweep = f"{sys.executable} -m pgexplore sweep {toml} --backend ray --address 127.0.0.1:6393 --out {out}"
    script = ray_prelude(6393) + f"""
{sweep} >/dev/null 2>&1 &
DRIVER=$!
KILLS=0; DRIVER_KILLS=0; RANDOM=7; TICK=0; LAST=-100000
while kill -0 $DRIVER 2>/dev/null; do
  sleep 0.2; TICK=$((TICK+1))   # poll often; kill at most every kill_every s
  if [ $KILLS -lt {max_kills} ] && [ $((TICK - LAST)) -ge $(({kill_every} * 5)) ]; then
    alive=""
    for d in {out}/*/; do   # the workers running a cell now
      if [ -f "$d/.worker_pid" ] && [ ! -f "$d/summary.json" ]; then
        pid=$(cat "$d/.worker_pid"); kill -0 "$pid" 2>/dev/null && alive="$alive $pid"
      fi
    done
    set -- $alive
    if [ $# -gt 0 ]; then
      eval victim=\\${{$(( RANDOM % $# + 1 ))}}
      kill -9 "$victim" 2>/dev/null && KILLS=$((KILLS+1)) && LAST=$TICK
    fi
  fi
  done_cells=$(ls {out}/*/summary.json 2>/dev/null | wc -l)
  if [ $DRIVER_KILLS -eq 0 ] && [ "$done_cells" -ge {driver_kill_after} ]; then
    kill -9 $DRIVER; DRIVER_KILLS=1
  fi
done
wait $DRIVER || true
{sweep} --resume >/dev/null 2>&1
echo "kills=$KILLS driver_kills=$DRIVER_KILLS"
"""
    proc = subprocess.run(isolated(script), capture_output=True,
                          text=True, timeout=3000)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = proc.stdout.strip().splitlines()[-1]
    counts = dict(kv.split("=") for kv in line.split())
    return ref, out, int(counts["kills"]), int(counts["driver_kills"])


def test_a_sweep_on_ray_survives_killed_workers_and_a_killed_driver(tmp_path):
    """CI's reduced chaos: 4 cells, a worker killed every 2 s (at most 2), the driver once."""
    ref, out, kills, driver = _chaos(tmp_path, ("crossroads:depth=3", "crossroads:depth=4"),
                                     (0, 1), 1500, 2, 2, 2)
    assert driver == 1 and kills >= 1
    assert _results(out) == _results(ref) and len(_results(ref)) == 12
    print(f"chaos: 4 cells, {kills} workers killed, 1 driver kill, 4 cells byte-equal")


@pytest.mark.slow
def test_a_50_cell_sweep_on_ray_survives_a_chaos_loop(tmp_path):
    mdps = tuple(f"crossroads:depth={d}" for d in (3, 4, 5, 6, 7))
    ref, out, kills, driver = _chaos(tmp_path, mdps, tuple(range(10)), 1500, 3, 15, 20)
    assert driver == 1 and kills >= 5
    assert _results(out) == _results(ref) and len(_results(ref)) == 150
    print(f"chaos: 50 cells, {kills} workers killed, 1 driver kill, 50 cells byte-equal")
