"""Sweeps: grid parsing, local backend, summary, and the Ray backend in an isolated cluster
(``helpers.isolated``; a killed worker and driver under a chaos loop: tests/test_faults.py)."""

import json
import os
import shutil

import pytest
from tests.helpers import can_isolate, isolated, ray_prelude

from pgexplore.cli import main
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments.sweep import Cell, cell_dir, load_sweep

SWEEP = """
[run]
runs = 2
episodes = {episodes}
sampling = "uniform"
checkpoint_every = 50
[grid]
mdp = ["crossroads:depth=3", "crossroads:depth=4"]
algorithm = ["pg", "phased"]
"""


def _file(tmp_path, episodes=150):
    p = tmp_path / "sweep.toml"
    p.write_text(SWEEP.format(episodes=episodes))
    return p


def test_grid_is_crossed_and_validated(tmp_path):
    cells = load_sweep(_file(tmp_path))
    assert len(cells) == 4
    assert {(c.config.mdp, c.config.algorithm) for c in cells} == {
        (m, a) for m in ("crossroads:depth=3", "crossroads:depth=4") for a in ("pg", "phased")}
    assert all(c.config.runs == 2 and c.config.episodes == 150 for c in cells)
    bad = tmp_path / "bad.toml"
    for text, message in [('[grid]\nmdpp = ["x"]\n', "unknown key 'mdpp'"),
                          ('[grid]\nmdp = "gridworld"\n', "must be a non-empty list"),
                          ('[run]\nruns = 2\n', "at least one key"),
                          ('[grid]\nruns = [0]\n', "runs = 0"),
                          ('[other]\nx = 1\n[grid]\nruns = [1]\n', "unknown table 'other'")]:
        bad.write_text(text)
        with pytest.raises(InvalidArgumentError, match=message):
            load_sweep(bad)


def test_a_cell_cannot_escape_the_output_directory(tmp_path):
    from pgexplore.algorithms import RunConfig

    with pytest.raises(InvalidArgumentError, match="outside"):
        cell_dir(tmp_path / "out", Cell("..", {}, RunConfig()))


def test_local_sweep_and_summary(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["sweep", str(_file(tmp_path)), "--out", str(out)])
    assert code == 0
    capsys.readouterr()
    assert main(["sweep", "--summary", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 4 and all(r["status"] == "finished" for r in rows)
    assert all(r["sampling_calls_mean"] == 150 for r in rows)
    assert {"final_error_mean", "final_error_std", "regret_mean", "regret_std"} <= set(rows[0])


@pytest.mark.slow  # CI runs Ray through the faults suite's sweep on Ray
def test_a_ray_cluster_started_before_the_ray_tests_still_runs_after_them(tmp_path):
    """A user's Ray head (its own temp dir and port, in this machine's namespaces) is started;
    then the Ray tests' isolated cluster starts, runs and stops with ``ray stop --force``; the
    user's head still answers ``ray status``. Without the PID namespace ``ray stop --force``
    kills every Ray process on the machine, so the test can fail."""
    import contextlib
    import signal
    import subprocess
    import time

    if not can_isolate():
        pytest.skip("needs root, unshare, ip and Ray's CLI to run Ray in an isolated namespace")
    import tempfile

    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}
    # a short temp dir: Ray's socket paths under it must fit AF_UNIX's 107 characters
    ray_tmp = tempfile.mkdtemp(prefix="pgx-user-ray.", dir="/tmp")
    user = subprocess.Popen(["ray", "start", "--head", "--block", "--port=6395",
                             "--node-ip-address=127.0.0.1", "--num-cpus=1",
                             "--include-dashboard=false", "--disable-usage-stats",
                             f"--temp-dir={ray_tmp}"],
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)

    def status():
        return subprocess.run(["ray", "status", "--address", "127.0.0.1:6395"], env=env,
                              capture_output=True, timeout=60).returncode

    try:
        deadline = time.time() + 120
        while status() != 0:
            assert user.poll() is None and time.time() < deadline, "the user's Ray head did not start"
            time.sleep(1)
        proc = subprocess.run(isolated(ray_prelude(6396) + "ray status --address 127.0.0.1:6396"),
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        assert user.poll() is None and status() == 0
    finally:  # the user's head and every process it started share its process group
        with contextlib.suppress(ProcessLookupError):
            os.killpg(user.pid, signal.SIGKILL)
        user.wait(timeout=30)
        shutil.rmtree(ray_tmp, ignore_errors=True)


def test_the_readme_sweep_file_runs_and_its_summary_says_what_was_solved(tmp_path, capsys):
    """examples/sweep.toml, the README's tour, as written: 4 cells, each with its solved share
    (the runs whose final error is at most 0.1 V*, read back from their summaries)."""
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "sweep.toml"
    out = tmp_path / "cr"
    assert main(["sweep", str(example), "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["sweep", "--summary", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"finished"}
    for row in rows:
        solved = json.loads((out / row["cell"] / "summary.json").read_text())["solved"]
        assert row["solved"] == sum(solved) / len(solved)


def test_a_sweep_in_the_finite_setting_runs_its_cells_there(tmp_path, capsys):
    """A sweep's [run] table takes the setting and H like any key: every cell is a finite-
    horizon run (its summary says so, V* the H-step optimum of ``exact.horizon``), and compare
    reads the sweep's cells as that problem."""
    from pgexplore.exact.horizon import optimal_stages
    from pgexplore.mdp.io import load_mdp

    spec = tmp_path / "finite.toml"
    spec.write_text('[run]\nmdp = "riverswim:variant=osband"\nsetting = "finite"\nhorizon = 8\n'
                    'runs = 2\nepisodes = 40\n[grid]\nalgorithm = ["psrl", "ucbvi"]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 0
    capsys.readouterr()
    mdp = load_mdp("riverswim:variant=osband")
    v_star = float(mdp.start @ optimal_stages(mdp, 8)[0][0])
    summaries = [json.loads(p.read_text()) for p in sorted(out.glob("*/summary.json"))]
    assert len(summaries) == 2
    for s in summaries:
        assert s["setting"] == "finite" and s["horizon"] == 8
        assert s["v_star"] == pytest.approx(v_star, rel=1e-9)
    assert main(["compare", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["mdp"] for r in rows} == {"riverswim:variant=osband (finite, H 8)"}
