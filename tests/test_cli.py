"""The command line: output against the library, and exit code 2 for every input error."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from pgexplore.cli import main
from pgexplore.envs import crossroads
from pgexplore.exact import policy_iteration, state_visitation


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_json_keys_and_values(capsys):
    code, out, _ = run(capsys, "solve", "crossroads:depth=4", "--json")
    assert code == 0
    data = json.loads(out)
    m = crossroads(depth=4)
    g = 4 / 5
    assert data["gamma"] == pytest.approx(g)
    assert data["states"] == list(m.state_names) and data["actions"] == list(m.action_names)
    np.testing.assert_allclose(data["V_star"], policy_iteration(m).V, atol=1e-12)
    np.testing.assert_allclose(np.array(data["V_star"])[:5], (1 - g) * g ** (4 - np.arange(5)))
    assert np.array(data["Q_star"]).shape == (6, 4)
    assert data["optimal_actions"][:5] == [[0]] * 5 and data["optimal_actions"][5] == [0, 1, 2, 3]
    d = state_visitation(m, np.zeros(6, dtype=int), g)
    np.testing.assert_allclose(data["d_star"][:5], d[:5], atol=1e-12)  # a0 is the only choice
    assert data["mismatch_coefficient_uniform"] == pytest.approx(6 * max(data["d_star"]))
    assert data["exploitation_coefficient"] > 1.0


def test_solve_table_and_list(capsys):
    code, out, _ = run(capsys, "solve", "gridworld")
    assert code == 0 and "r0c1" in out and "24.4194" in out
    code, out, _ = run(capsys, "list")
    assert code == 0 and "crossroads" in out and "depth" in out


def test_graph_dot_and_svg(tmp_path, capsys):
    code, _, _ = run(capsys, "graph", "crossroads:depth=2", "-o", str(tmp_path / "g.dot"))
    dot = (tmp_path / "g.dot").read_text()
    assert code == 0 and dot.startswith("digraph") and 'label="p=1, r=1"' in dot
    # 3 live states x 4 actions = 12 action nodes
    assert dot.count("shape=point") == 12 and "doublecircle" in dot
    if shutil.which("dot") is None:
        pytest.skip("Graphviz 'dot' not installed: SVG rendering not checked")
    code, _, _ = run(capsys, "graph", "crossroads:depth=2", "-o", str(tmp_path / "g.svg"))
    assert code == 0 and "<svg" in (tmp_path / "g.svg").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["solve", "nosuch"], "unknown MDP"),
        (["solve", "crossroads:depth=-1"], "depth = -1"),
        (["solve", "crossroads:foo=1"], "unknown parameter 'foo'"),
        (["solve", "gridworld", "--gamma", "1.0"], "outside [0, 1)"),
        (["solve", "gridworld", "--gamma", "nan"], "outside [0, 1)"),
        (["solve", "missing.json"], "no such file"),
        (["graph", "gridworld", "-o", "x.txt"], "use .dot, .svg"),
    ],
)
def test_bad_input_exits_2_with_a_message(capsys, argv, message):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert message in err and "Traceback" not in err


def test_bad_file_and_usage_errors_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"P": [[[0.5]]], "r": [[0]]}')
    code, _, err = run(capsys, "solve", str(bad))
    assert code == 2 and "P[0, 0, :] sums to 0.5" in err
    code, _, _ = run(capsys, "solve")
    assert code == 2
    code, _, _ = run(capsys, "solve", "gridworld", "--gamma", "abc")
    assert code == 2


def test_console_script_in_a_fresh_process():
    proc = subprocess.run([sys.executable, "-m", "pgexplore", "solve", "crossroads:depth=0"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "depth = 0" in proc.stderr and "Traceback" not in proc.stderr


def test_gradcheck_json_report(capsys):
    code, out, _ = run(capsys, "gradcheck", "crossroads:depth=2", "--sampling", "uniform",
                       "--episodes", "4000", "--lambda", "0.01", "--json")
    assert code == 0
    rep = json.loads(out)
    for key in ("exact", "mean", "stderr", "bias_norm", "max_abs_z", "C1_observed",
                "C2_observed", "second_moment", "episodes", "steps"):
        assert key in rep
    assert np.array(rep["exact"]).shape == (4, 4) and rep["episodes"] == 4000
    assert rep["max_abs_z"] < 4.5  # REINFORCE is unbiased (level ~1e-4 per entry, 16 entries)
    # exact: uniform theta, mu uniform: the log-barrier term vanishes at the uniform policy
    from pgexplore.exact import objective_gradient

    np.testing.assert_allclose(rep["exact"], objective_gradient(crossroads(depth=2), np.zeros((4, 4)),
                                                                0.01, mu="uniform"), atol=1e-12)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--estimator", "ppo"], "unknown estimator 'ppo'"),
        (["--sampling", "everywhere"], "--sampling 'everywhere'"),
        (["--episodes", "1"], "--episodes 1"),
        (["--beta", "1.5"], "--beta 1.5"),
        (["--lambda", "-1"], "--lambda -1"),
        (["--seed", "-3"], "--seed -3"),
    ],
)
def test_gradcheck_bad_options_exit_2(capsys, argv, message):
    code, _, err = run(capsys, "gradcheck", "crossroads:depth=2", *argv)
    assert code == 2 and message in err


@pytest.mark.parametrize(("command", "good", "extra"), [
    ("solve", 'mdp = "crossroads:depth=3"\ngamma = 0.9\n', ["--json"]),
    ("gradcheck", 'mdp = "crossroads:depth=2"\nepisodes = 50\nlambda = 0.01\n', ["--json"]),
])
def test_config_file_for_other_commands(tmp_path, capsys, command, good, extra):
    """``--config`` takes the command's option names; the command line wins; an unknown key
    or a wrong type is one error line naming it (exit 2), as for ``run --config``."""
    path = tmp_path / "c.toml"
    path.write_text(good)
    code, out, err = run(capsys, command, "--config", str(path), *extra)
    assert code == 0, err
    data = json.loads(out)
    if command == "solve":
        assert data["gamma"] == 0.9 and len(data["states"]) == 5
    else:
        assert data["episodes"] == 50
        code, out, _ = run(capsys, command, "--config", str(path), "--episodes", "40", *extra)
        assert json.loads(out)["episodes"] == 40
    path.write_text(good + "bogus = 1\n")
    code, _, err = run(capsys, command, "--config", str(path), *extra)
    assert code == 2 and "unknown key 'bogus'" in err and "Traceback" not in err
    path.write_text(good.replace("0.9", '"high"') if command == "solve" else good.replace("50", '"many"'))
    code, _, err = run(capsys, command, "--config", str(path), *extra)
    assert code == 2 and "must be" in err and "Traceback" not in err


def test_reproduce_config_file(tmp_path, capsys):
    path = tmp_path / "r.toml"
    path.write_text(f'only = ["6.2"]\nquick = true\nout = "{tmp_path / "rq"}"\n')
    code, _, err = run(capsys, "reproduce", "--config", str(path))
    assert code == 0, err
    assert (tmp_path / "rq" / "report.html").exists()
    path.write_text('jobs = "two"\n')
    code, _, err = run(capsys, "reproduce", "--config", str(path))
    assert code == 2 and "config key 'jobs' must be int" in err


def test_benchmark_config_file(tmp_path, capsys):
    path = tmp_path / "b.toml"
    path.write_text(f'quick = true\nonly = ["crossroads:depth=5", "random"]\nruns = 2\n'
                    f'out = "{tmp_path / "bq"}"\n')
    code, out, err = run(capsys, "benchmark", "--config", str(path), "--json")
    assert code == 0, err
    assert [(r["algorithm"], r["mdp"], r["runs"]) for r in json.loads(out)] == [
        ("random", "crossroads:depth=5", 2)]
    path.write_text('runs = "many"\n')
    code, _, err = run(capsys, "benchmark", "--config", str(path))
    assert code == 2 and "config key 'runs' must be" in err and "Traceback" not in err
    path.write_text("bogus = 1\n")
    code, _, err = run(capsys, "benchmark", "--config", str(path))
    assert code == 2 and "unknown key 'bogus'" in err


@pytest.mark.parametrize("argv", [
    ("run", "deepsea:size=abc"),
    ("run", "nosuch:x=1"),
    ("run", "crossroads:depth=4", "--runs", "0"),
    ("run", "crossroads:depth=4", "--algorithm", "ucbvi", "--bonus-scale", "-1"),
    ("reproduce", "--only", "9.9"),
    ("benchmark", "--quick", "--only", "nosuchalg"),
    ("benchmark", "--quick", "--only", "ucbvi", "--set", "bonus_scale=-1"),
    ("graph", "nosuch", "--out", "{dir}/g.dot"),
])
def test_a_command_that_fails_on_its_input_writes_nothing(argv, tmp_path, capsys, monkeypatch):
    """One line, exit 2, and no directory, lock or file: neither --out nor the default
    results/<name> (the working directory is empty before and after)."""
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "out"
    argv = [a.format(dir=target) for a in argv]
    if argv[0] in ("run", "reproduce", "benchmark"):
        argv += ["--out", str(target)]
    code, _, err = run(capsys, *argv)
    assert code == 2 and err.startswith("pgexplore: error: ") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_with_a_bad_mdp_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = tmp_path.parent / f"{tmp_path.name}-sweep.toml"
    spec.write_text('[run]\nmdp = "nosuch"\nepisodes = 10\n[grid]\nseed = [0, 1]\n')
    code, _, err = run(capsys, "sweep", str(spec), "--out", str(tmp_path / "s"))
    assert code == 2 and "unknown MDP 'nosuch'" in err
    assert list(tmp_path.iterdir()) == []


def test_resume_needs_only_the_directory(tmp_path, capsys):
    out = tmp_path / "r"
    argv = ("run", "crossroads:depth=4", "--algorithm", "ucbvi", "--runs", "2", "--episodes", "60",
            "--checkpoint-every", "20", "--out", str(out), "--json")
    code, first, _ = run(capsys, *argv)
    assert code == 0
    # a finished run keeps its results, not its checkpoint
    assert sorted(p.name for p in out.iterdir() if p.name != ".lock") == [
        "config.toml", "curves.parquet", "final.npz", "manifest.json", "summary.json"]
    (out / "summary.json").unlink()  # as if killed before its summary: it runs again
    code, again, err = run(capsys, "run", "--resume", "--out", str(out), "--json")
    assert code == 0, err
    assert json.loads(again)["final_error"] == json.loads(first)["final_error"]


def test_progress_lines_count_items_and_estimate_the_time_left(monkeypatch):
    from pgexplore.experiments import progress

    clock = iter([0.0, 0.0, 30.0, 90.0])
    monkeypatch.setattr(progress.time, "perf_counter", lambda: next(clock))
    eta = progress.Eta([100, 200, 300])  # units of work: runs x calls
    assert eta.line(0, "cell a") == "[1/3] cell a; 0 s elapsed"  # no rate yet
    # 100 units in 30 s: 500 units left take 150 s
    assert eta.line(1, "cell b") == "[2/3] cell b; 30 s elapsed, about 2 min 30 s left"
    assert eta.line(2, "cell c") == "[3/3] cell c; 1 min 30 s elapsed, about 1 min 30 s left"
    assert progress.duration(3725) == "1 h 02 min"


def test_the_time_left_is_fitted_per_kind_with_a_fixed_cost_per_item(monkeypatch):
    """Items of kind "a" cost 2 s + 0.01 s a unit, of kind "b" 0.1 s a unit: once each kind has
    two items of two sizes done, the estimate is the truth."""
    from pgexplore.experiments import progress

    work, kinds = [100, 200, 100, 200, 300, 300], ["a", "a", "b", "b", "a", "b"]
    cost = {"a": lambda w: 2 + 0.01 * w, "b": lambda w: 0.1 * w}
    ends = np.cumsum([cost[k](w) for w, k in zip(work, kinds, strict=True)])
    clock = iter([0.0, 0.0, *ends])  # the start, then item 0 at once
    monkeypatch.setattr(progress.time, "perf_counter", lambda: next(clock))
    eta = progress.Eta(work, kinds)
    for k in range(5):
        eta.line(k, f"item {k}")
    elapsed, done, left = eta.history[-1]
    assert done == 4 and left == pytest.approx(ends[-1] - elapsed)  # (2 + 3) + 30 s
    assert progress.fit_left([100, 200], [3.0, 4.0], [300, 300]) == pytest.approx(10.0)  # 2 + 0.01 w


def test_off_a_terminal_progress_prints_a_line_every_period_and_quiet_prints_none():
    """Under nohup, in CI or piped to a log a long item still prints a status line every
    period (on main 95cbd6e nothing came for 100-224 s); item lines come at most once a period;
    --quiet prints nothing."""
    import io
    import time as clock

    from pgexplore.cli.common import ProgressLog
    from pgexplore.experiments.progress import Eta, follow

    for quiet in (False, True):
        stream = io.StringIO()
        log = ProgressLog(quiet=quiet, every=0.15, stream=stream)
        eta = Eta([10, 10])
        follow(log, eta)
        log(eta.line(0, "cell a"))
        log(eta.line(1, "cell b"))  # within the period: held back
        clock.sleep(0.8)  # cell b runs long
        eta.finish()
        log.close()
        lines = stream.getvalue().splitlines()
        if quiet:
            assert lines == []
            continue
        assert lines[0] == "[1/2] cell a; 0 s elapsed"
        assert len(lines) >= 3 and all(x.startswith("[2/2] cell b; ") for x in lines[1:]), lines
        assert all("elapsed, about" in x for x in lines[1:])  # the time left, from cell a's rate


def test_run_progress_says_compiling_then_episodes_per_second(monkeypatch):
    import sys

    from pgexplore.cli import run as run_cli

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    clock = iter([10.0, 12.0, 13.0])
    monkeypatch.setattr("time.perf_counter", lambda: next(clock))
    bar, update = run_cli.progress_bar(300)
    fields = bar.tasks[0].fields
    assert fields["phase"] == "compiling" and bar.tasks[0].total == 300
    update(100, 300)  # the first chunk, its compile included: no rate from it
    assert bar.tasks[0].fields == {"phase": "running", "rate": "measuring"}
    update(200, 300)
    update(300, 300)  # 200 episodes in 3 s after the first chunk
    assert bar.tasks[0].fields["rate"] == "67 ep/s"


@pytest.mark.parametrize("argv", [["run", "nosuch:x=1"], ["run", "crossroads", "--runs", "0"],
                                  ["run", "crossroads", "--episodez", "3"],
                                  ["run", "crossroads", "--algorithm", "ucbvi",
                                   "--bonus-scale", "-1"],
                                  ["run", "{dir}/none.json"], ["run", "--config", "{dir}/bad.toml"]])
def test_run_input_errors_answer_before_jax_loads(argv, tmp_path):
    """The options (every method's, from ``methods.configs``), the config file and the MDP are
    checked before the engine is imported: JAX is not loaded when the error line comes (the
    error's time is a benchmark row, ``bench --only errors``)."""
    (tmp_path / "bad.toml").write_text('mdp = "crossroads"\nepisodez = 3\n')
    code = ("import sys\nfrom pgexplore.cli import main\n"
            f"rc = main({[a.format(dir=tmp_path) for a in argv]!r})\n"
            "print(rc, 'jax' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.stdout.split() == ["2", "False"], proc.stdout + proc.stderr
    assert proc.stderr.startswith("pgexplore: error: ") and proc.stderr.count("\n") == 1


def test_a_finished_run_resumed_says_it_cannot_be_extended(tmp_path, capsys):
    out = tmp_path / "r"
    argv = ["run", "crossroads:depth=3", "--runs", "1", "--episodes", "20", "--out", str(out), "--json"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(["run", "--resume", "--out", str(out), "--json"]) == 0
    err = " ".join(capsys.readouterr().err.split())  # rich wraps the note at the console's width
    assert "holds a finished run of 1 runs x 20 calls" in err and "cannot be extended" in err
    assert main(["run", "--resume", "--out", str(out), "--episodes", "40"]) == 2
    err = capsys.readouterr().err
    assert "finished run (episodes: 20 there, 40 now)" in err and err.count("\n") == 1


def test_the_quick_grid_has_a_stochastic_row():
    from pgexplore.experiments.matrix import QUICK_ROWS
    from pgexplore.report.matrix_page import random_rewards

    assert [r.spec for r in QUICK_ROWS if random_rewards(r.spec)] == ["stochastic-chain:n_states=10"]


def test_resume_of_a_missing_directory_is_refused_naming_it(tmp_path, capsys):
    missing = tmp_path / "typo"
    code, _, err = run(capsys, "run", "riverswim", "--resume", "--out", str(missing))
    assert code == 2 and str(missing) in err and "without --resume" in err
    assert not missing.exists()


def test_a_config_files_type_error_names_the_file(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('runs = "3"\n')
    code, _, err = run(capsys, "run", "riverswim", "--config", str(path))
    assert code == 2 and f"{path}: config key 'runs' must be int" in err


def test_an_old_prefixed_key_is_read_with_a_note(tmp_path, capsys):
    """``--ucbvi-bonus-scale`` (before options lived in their method's table) is read as
    UCBVI's ``bonus_scale``, with one note, and written under its new name."""
    out = tmp_path / "r"
    code, _, err = run(capsys, "run", "riverswim", "--algorithm", "ucbvi", "--runs", "1",
                       "--episodes", "5", "--ucbvi-bonus-scale", "0.01", "--out", str(out),
                       "--json")
    assert code == 0, err
    assert "note: command line: ucbvi_bonus_scale is now bonus_scale in [ucbvi]" in err
    assert "bonus_scale = 0.01" in (out / "config.toml").read_text()
    config = tmp_path / "old.toml"
    config.write_text('[psrl]\nucbvi_bonus_scale = 0.01\n')
    code, _, err = run(capsys, "run", "riverswim", "--algorithm", "psrl", "--config", str(config))
    assert code == 2 and "an option of 'ucbvi', not of 'psrl'" in err
