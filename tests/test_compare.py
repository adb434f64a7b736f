"""``pgexplore compare``: runs, sweep cells and benchmark cells side by side."""

import json

import numpy as np
import pytest

from pgexplore.cli import main
from pgexplore.experiments import measures
from pgexplore.experiments.compare import compare, entries, measure
from pgexplore.experiments.matrix import read_table


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _made(tmp_path, capsys, name, *options):
    out = tmp_path / name
    code, _, err = _run(capsys, "run", "crossroads:depth=5", "--runs", "4", "--episodes", "200",
                        "--out", str(out), "--json", *options)
    assert code == 0, err
    return out


def test_compare_reads_each_run_exactly_or_on_its_grid(tmp_path, capsys):
    """Calls to solve from the error of every episode equal ``measures.calls_to_solve`` on the
    curves; on a grid of 10 episodes they are the first grid point after the exact value
    (never earlier, within one spacing), and the row says the spacing."""
    from pgexplore.report.reproduce import load_curves

    exact = _made(tmp_path, capsys, "exact", "--algorithm", "ucbvi", "--metrics-every", "1")
    grid = _made(tmp_path, capsys, "grid", "--algorithm", "ucbvi", "--metrics-every", "10")
    rows = [measure(e) for e in compare([exact, grid])]
    curves = load_curves(exact)
    v = json.loads((exact / "summary.json").read_text())["v_star"]
    solve = [measures.calls_to_solve(e, c, v) for e, c in zip(curves["error"], curves["calls"],
                                                              strict=True)]
    assert rows[0]["median_calls_to_solve"] == np.median(solve)
    assert rows[0]["calls_to_solve_resolution"] == 0.0
    assert rows[1]["calls_to_solve_resolution"] == 10.0
    assert 0 <= rows[1]["median_calls_to_solve"] - rows[0]["median_calls_to_solve"] <= 10
    summary = json.loads((exact / "summary.json").read_text())
    assert rows[0]["solved_share"] == np.mean(summary["solved"])
    assert rows[0]["regret_mean"] == pytest.approx(np.mean(summary["regret"]))
    assert rows[0]["solved_share_ci95"] == measures.wilson_interval(sum(summary["solved"]), 4)


def test_compare_writes_its_table_and_plot_and_refuses_different_mdps(tmp_path, capsys):
    a = _made(tmp_path, capsys, "a", "--algorithm", "ucbvi")
    b = _made(tmp_path, capsys, "b", "--algorithm", "optimistic-npg")
    html, png = tmp_path / "c.html", tmp_path / "c.png"
    code, out, err = _run(capsys, "compare", str(a), str(b), "--out", str(html))
    assert code == 0, err
    assert "ucbvi on crossroads:depth=5" in out and "optimistic-npg" in out
    text = html.read_text()
    assert text.count("<tr>") == 3 and "data:image/png;base64," in text
    assert _run(capsys, "compare", str(a), "--metric", "regret", "--out", str(png))[0] == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    other = tmp_path / "other"
    assert _run(capsys, "run", "crossroads:depth=4", "--runs", "2", "--episodes", "50", "--out",
                str(other), "--json")[0] == 0
    code, _, err = _run(capsys, "compare", str(a), str(other))
    assert code == 2 and "different MDPs" in err and err.count("\n") == 1
    code, out, _ = _run(capsys, "compare", str(a), str(other), "--allow-different-mdps", "--json")
    assert code == 0 and len(json.loads(out)) == 2
    assert _run(capsys, "compare", str(tmp_path / "nothing"))[0] == 2


def test_compare_pools_a_benchmarks_groups_as_its_table_does(tmp_path, capsys):
    out = tmp_path / "bench"
    code, _, err = _run(capsys, "benchmark", "--quick", "--only", "ucbvi", "--only",
                        "crossroads:depth=5", "--out", str(out))
    assert code == 0, err
    _, table = read_table(out / "benchmark.json")
    (entry,) = entries(out)
    row = measure(entry)
    assert row["runs"] == table[0]["runs"]
    for key in ("solved_share", "solved_share_ci95", "median_calls_to_solve",
                "median_calls_to_solve_ci95"):
        assert row[key] == table[0][key], key
