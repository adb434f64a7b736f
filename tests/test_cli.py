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
