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
    assert "data:image/png;base64," in text
    assert "<title>pgexplore compare: 2 entries on crossroads:depth=5</title>" in text
    assert "inf (inf" not in text and "inf" not in out.replace("info", "")
    assert "Each column, as it is read." in text and "truncated (5.2)" in text
    assert "<h2>Each entry's settings</h2>" in text and "algorithm = ucbvi" in text
    assert "No aggregates" in text  # one MDP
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


def test_a_run_never_solved_reads_not_solved_and_its_band_stays_in_range(tmp_path, capsys):
    """The tour's runs almost never solve: the page says "not solved" (on main 95cbd6e every
    median read "inf (inf-inf)"), the error band stays at or above 0 (its t interval went
    below), and the page loads in headless Chromium."""
    from tests.helpers import loaded_images

    from pgexplore.experiments.compare import band, load

    a = _made(tmp_path, capsys, "a", "--algorithm", "random")
    page = tmp_path / "c.html"
    code, out, err = _run(capsys, "compare", str(a), "--out", str(page))
    assert code == 0, err
    assert "not solved (0 of 4 runs end solved)" in page.read_text()
    assert "not solved" in out
    (entry,) = entries(a)
    curves, summaries = load(entry)
    _, mean, lo, hi = band(curves, summaries, "error")
    raw = measures.mean_band(curves["error"])
    assert (raw[1] < 0).any() or (lo >= 0).all()  # the clip is what keeps it in range
    assert (lo >= 0).all() and (hi >= lo).all() and np.array_equal(mean, raw[0])
    vhi = band(curves, summaries, "value")[3]
    assert (vhi <= summaries[0]["v_star"]).all()
    sizes = loaded_images(page, tmp_path)
    assert len(sizes) == 1 and sizes[0][1] > 0


def test_compare_aggregates_methods_across_mdps(tmp_path, capsys):
    dirs = [_made(tmp_path, capsys, f"{a}-5", "--algorithm", a, "--regret", "full")
            for a in ("ucbvi", "random")]
    for a in ("ucbvi", "random"):
        out = tmp_path / f"{a}-4"
        assert _run(capsys, "run", "crossroads:depth=4", "--algorithm", a, "--runs", "4", "--episodes",
                    "200", "--regret", "full", "--out", str(out), "--json")[0] == 0
        dirs.append(out)
    page = tmp_path / "c.html"
    code, _, err = _run(capsys, "compare", *map(str, dirs), "--allow-different-mdps", "--out", str(page))
    assert code == 0, err
    text = page.read_text()
    assert "Across rows: how often each method is near the best" in text
    # ucbvi has the lower regret on both MDPs: rho(1) = 1 for it, 0 for random
    assert "<tr><td>ucbvi</td><td>1.00 " in text and "<tr><td>random</td><td>0.00 " in text


def test_compare_reads_finite_setting_runs_and_keeps_them_apart_from_discounted_ones(tmp_path,
                                                                                     capsys):
    """Two finite-horizon runs side by side: the problem names its H and the table's figures
    are the runs' own (the regret the sum of their H-step errors); a discounted run of the same
    MDP is another problem, refused unless --allow-different-mdps."""
    spec = "riverswim:variant=osband"
    made = {}
    for name, options in (("psrl", ["--algorithm", "psrl", "--setting", "finite"]),
                          ("ucbvi", ["--algorithm", "ucbvi", "--setting", "finite"]),
                          ("discounted", ["--algorithm", "ucbvi"])):
        made[name] = tmp_path / name
        code, _, err = _run(capsys, "run", spec, "--runs", "3", "--episodes", "100", "--horizon",
                            "10", "--metrics-every", "1", "--out", str(made[name]), "--json",
                            *options)
        assert code == 0, err
    code, out, err = _run(capsys, "compare", str(made["psrl"]), str(made["ucbvi"]), "--json")
    assert code == 0, err
    rows = json.loads(out)
    assert {r["mdp"] for r in rows} == {f"{spec} (finite, H 10)"}
    from pgexplore.exact.horizon import optimal_stages
    from pgexplore.mdp.io import load_mdp
    from pgexplore.report.reproduce import load_curves

    mdp = load_mdp(spec)
    v_star = float(mdp.start @ optimal_stages(mdp, 10)[0][0])
    for row, name in zip(rows, ("psrl", "ucbvi"), strict=True):
        assert row["algorithm"] == name and row["v_star"] == pytest.approx(v_star, rel=1e-9)
        errors = np.asarray(load_curves(made[name])["error"], float)
        np.testing.assert_allclose(row["regret_runs"], errors.sum(-1), rtol=1e-5)
    code, _, err = _run(capsys, "compare", str(made["psrl"]), str(made["discounted"]))
    assert code == 2 and "different MDPs" in err and "(finite, H 10)" in err
