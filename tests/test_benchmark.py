"""`pgexplore benchmark`: its formulas against independent computations, and its files."""

import itertools
import json

import numpy as np
import pytest
from tests.helpers import loaded_images

from pgexplore.cli import main
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments import measures
from pgexplore.experiments.jsontext import strict_json
from pgexplore.experiments.matrix import (
    FULL_ROWS,
    QUICK_ROWS,
    cells,
    lower_bound,
    read_table,
    select,
)
from pgexplore.experiments.matrix_table import markdown_table, pivot_markdown


def test_lower_bound_is_the_brute_force_expectation_at_depth_3_with_3_actions():
    """Every layout of good actions (3^3, equally likely); an agent that tries each level's
    untried actions in a fixed order spends one episode per wrong try and one to finish. Its
    mean over layouts is the bound, and no order does better (every order has the same mean)."""
    H, A = 3, 3
    for order in itertools.permutations(range(A)):
        episodes = [1 + sum(order.index(g) for g in layout)
                    for layout in itertools.product(range(A), repeat=H)]
        assert np.mean(episodes) == pytest.approx(lower_bound(H, A))
    assert lower_bound(3, 3) == 4.0


def test_the_grid_shares_layouts_and_seeds_across_algorithms():
    grid = cells(QUICK_ROWS[:1], ("ucb-q", "pg"), runs=5, groups=2)
    assert [c.config.runs for c in grid] == [3, 2, 3, 2]
    assert grid[0].config.mdp == grid[2].config.mdp == "crossroads:depth=5,layout_seed=1"
    assert grid[1].config.seed == grid[3].config.seed == 1
    assert {r.family for r in FULL_ROWS} == {"crossroads", "combination-lock", "deepsea",
                                             "riverswim", "deepsea-stochastic", "stochastic-chain"}
    stochastic = [r.spec for r in FULL_ROWS if r.family == "deepsea-stochastic"]
    assert stochastic == [f"deepsea:size={n},deterministic=false" for n in (10, 20, 30)]
    rows, algs = select(FULL_ROWS, ["deepsea", "ucb-q", "crossroads:depth=20"])
    assert algs == ("ucb-q",) and [r.spec for r in rows] == [
        "crossroads:depth=20", "deepsea:size=10", "deepsea:size=20", "deepsea:size=30",
        "deepsea:size=50"]
    with pytest.raises(InvalidArgumentError, match="'nope'"):
        select(FULL_ROWS, ["nope"])


def test_set_gives_each_cell_its_methods_option():
    from pgexplore.cli.common import parse_settings

    options = parse_settings(["ucbvi.bonus=bernstein", "bonus_scale=1e-4", "step=30"])
    assert options == {"ucbvi.bonus": "bernstein", "bonus_scale": 1e-4, "step": 30}
    grid = cells(QUICK_ROWS[:1], ("ucbvi", "optimistic-npg", "psrl"), runs=2, groups=1,
                 options=options)
    ucbvi, npg, psrl = (c.config.resolved() for c in grid)
    # a flat key goes to every method that takes it, METHOD.key to that method only
    assert (ucbvi.options.bonus, ucbvi.options.bonus_scale) == ("bernstein", 1e-4)
    assert (npg.options.step, npg.options.bonus, npg.options.bonus_scale) == (30, "hoeffding", 1e-4)
    assert not hasattr(psrl.options, "bonus")
    with pytest.raises(InvalidArgumentError, match="'ucbv' is not a method"):
        cells(QUICK_ROWS[:1], ("ucbvi",), runs=1, groups=1, options={"ucbv.bonus": 1})
    with pytest.raises(InvalidArgumentError, match="unknown key 'ucbvi_bonuz'"):
        cells(QUICK_ROWS[:1], ("ucbvi",), runs=1, groups=1, options={"ucbvi_bonuz": 1})


def _recomputed_median_calls(cell_dir):
    """A cell's median calls to solve from its own config.toml, re-run in memory, read with a
    plain loop over every episode's exact error (an independent exact evaluation: the
    float64 V^pi of each episode's policy is not what the loop records)."""
    from pgexplore.algorithms import run
    from pgexplore.engine.config import build, load_toml

    config = build(load_toml(cell_dir / "config.toml"))
    assert config.metrics_every == 1
    program, _, curves = run(config)
    v = float(program.rho @ program.optimum.V)
    solve = []
    for err, calls in zip(curves["error"], curves["calls"], strict=True):
        assert np.isfinite(err).all()
        last_bad = max((k for k, e in enumerate(err) if e > 0.1 * v), default=-1)
        solve.append(np.inf if last_bad == len(err) - 1 else float(calls[last_bad + 1]))
    return solve


def _matrix_part(page: str) -> str:
    start = page.index("<table class='matrix'>")
    return page[start:page.index("</table>", start)]


def test_benchmark_writes_its_files_resumes_and_the_page_loads(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["benchmark", "--quick", "--only", "crossroads:depth=5", "--only", "riverswim",
            "--only", "ucb-q", "--only", "random", "--runs", "4", "--out", str(out), "--json"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    # benchmark.json and --json are strict JSON (Infinity, never solved, and NaN, does not
    # apply, as null); read_table gives the numbers back
    text = (out / "benchmark.json").read_text()
    json.loads(text, parse_constant=pytest.fail)
    _, table = read_table(out / "benchmark.json")
    assert json.loads(printed, parse_constant=pytest.fail) == strict_json(table)
    assert strict_json(table) == json.loads(text)["table"]
    by = {(r["algorithm"], r["mdp"]): r for r in table}
    assert set(by) == {(a, m) for a in ("ucb-q", "random") for m in ("crossroads:depth=5", "riverswim")}
    cr = by[("ucb-q", "crossroads:depth=5")]
    assert cr["runs"] == 4 and cr["lower_bound"] == lower_bound(5, 4)
    assert cr["solved_share"] == 1.0 and cr["median_calls_to_solve"] < 2000
    assert by[("random", "crossroads:depth=5")]["solved_share"] == 0.0
    assert by[("random", "crossroads:depth=5")]["median_calls_to_solve"] == float("inf")  # revived
    # the median calls to solve is the one recomputed from the cells' own configs
    solve = [*_recomputed_median_calls(out / "cells" / "ucb-q__crossroads_depth-5__g0"),
             *_recomputed_median_calls(out / "cells" / "ucb-q__crossroads_depth-5__g1")]
    assert cr["median_calls_to_solve"] == float(np.median(solve))
    for r in table:
        # each interval holds its point estimate; Wilson against its own function
        lo, hi = r["solved_share_ci95"]
        assert lo <= r["solved_share"] <= hi
        assert [lo, hi] == measures.wilson_interval(round(r["solved_share"] * r["runs"]), r["runs"])
        lo, hi = r["median_calls_to_solve_ci95"]
        assert lo <= r["median_calls_to_solve"] <= hi
        lo, hi = r["regret_mean_ci95"]
        assert lo <= r["regret_mean"] <= hi
        assert r["median_calls_to_first_solve"] <= r["median_calls_to_solve"]
        assert r["measured"] == "every episode"
        assert set(r["provenance"]) == {"pgexplore", "commit", "jax", "jaxlib", "numpy", "date", "cores"}
        curve = r["regret_curve"]
        assert curve["calls"][-1] == r["budget"] and curve["mean"][-1] == pytest.approx(r["regret_mean"])
        assert all(lo <= m <= hi for lo, m, hi in zip(curve["lo"], curve["mean"], curve["hi"], strict=True))
    for name in ("benchmark.json", "benchmark.parquet", "benchmark.html",
                 "calls_to_solve_crossroads.png", "calls_to_solve_crossroads.svg",
                 "calls_to_solve_riverswim.png", "regret_crossroads.png", "regret_crossroads.svg",
                 "regret_riverswim.png"):
        assert (out / name).stat().st_size > 0, name
    # a second invocation finds every cell finished and gives the same table
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    strip = lambda t: [{k: v for k, v in r.items() if k != "wall_s"} for r in t]  # noqa: E731
    assert strip(again) == strip(strict_json(table))
    pivot = pivot_markdown(table).splitlines()
    assert pivot[0] == "| MDP | calls | lower bound | random | ucb-q |"
    line = next(x for x in pivot if x.startswith("| crossroads:depth=5 |"))
    assert line.startswith("| crossroads:depth=5 | 2,000 | 8.5 | 0% | **100% · ")  # tied for best
    assert len(markdown_table(table).splitlines()) == 2 + len(table)
    # the page: a quick title, the matrix first, word headings, the per-cell table below
    page = (out / "benchmark.html").read_text()
    assert "<title>pgexplore benchmark (quick grid)</title>" in page
    first = page.index("<table class='matrix'>")
    assert page.index("<th>lower bound</th><th>random</th><th>ucb-q</th>") < page.index("<table", first + 1)
    assert "<h2>Crossroads: calls to solve</h2>" in page and "<h2>RiverSwim: regret</h2>" in page
    assert "Every cell has this provenance." in page
    assert "<code>+dirty</code> after it" in page  # what a provenance field means
    assert "&Dagger;" not in _matrix_part(page)  # no row of this grid has random rewards
    assert "<h2>Each method's settings</h2>" in page and "bonus_scale = 0.0001" in page
    # the regret on a common scale: over V*(s0) (an independent exact solve) and the K calls
    from pgexplore import exact, load_mdp

    for (_, mdp), r in by.items():
        m = load_mdp(mdp)
        v_star = float(m.start @ exact.solve(m).V)
        assert r["regret_share"] == pytest.approx(r["regret_mean"] / (v_star * r["budget"]), rel=1e-6)
        assert 0.0 <= r["regret_share"] <= 1.0
    # the aggregates: rho(1) is the share of rows where the method has the lowest mean regret
    agg = json.loads((out / "aggregates.json").read_text())
    rows = ("crossroads:depth=5", "riverswim")
    for a in ("ucb-q", "random"):
        best = [by[(a, m)]["regret_mean"] <= min(by[(b, m)]["regret_mean"] for b in ("ucb-q", "random"))
                for m in rows]
        assert agg["profile"][a]["value"][agg["tau"].index(1.0)] == np.mean(best), a
        assert len(by[(a, rows[0])]["regret_runs"]) == 4
    assert agg["per_run"] and "<h2>Across rows: how often each method is near the best</h2>" in page
    # every time-left estimate, kept with the actual end (benchmarks/progress_check.py)
    record = json.loads((out / "progress.json").read_text())
    assert record["items"] == 8 and record["total_s"] > 0 and len(record["estimates"]) == 8
    sizes, layout = loaded_images(out / "benchmark.html", tmp_path, probe="data-layout")
    assert len(sizes) == 5
    for name, width, height, complete in sizes:
        assert complete and width > 0 and height > 0, name
    assert layout["matrix"] <= layout["page"] and layout["lines"] <= 2, layout


def test_a_benchmark_measured_on_the_old_grid_is_refused_then_remeasured(tmp_path, capsys):
    from pgexplore.engine.config import build, load_toml, to_toml

    out = tmp_path / "b"
    argv = ["benchmark", "--quick", "--only", "crossroads:depth=5", "--only", "random", "--runs", "2",
            "--out", str(out), "--json"]
    assert main(argv) == 0
    capsys.readouterr()
    # a cell as the benchmark wrote it before it read every episode: the default grid
    path = out / "cells" / "random__crossroads_depth-5__g0" / "config.toml"
    path.write_text(to_toml(build(load_toml(path)).replace(metrics_every=None)))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "old metric grid" in err and "--remeasure" in err and len(err.strip().splitlines()) == 1
    assert main([*argv, "--remeasure"]) == 0
    assert build(load_toml(path)).metrics_every == 1
    with pytest.raises(InvalidArgumentError, match="--set metrics_every is fixed"):
        cells(QUICK_ROWS[:1], ("ucbvi",), runs=1, groups=1, options={"metrics_every": 5})


def test_latest_refuses_mixed_versions_and_the_page_marks_them(tmp_path, monkeypatch):
    import importlib.util
    from pathlib import Path

    from pgexplore.experiments.matrix import write_outputs

    spec = importlib.util.spec_from_file_location(
        "latest", Path(__file__).parents[1] / "benchmarks" / "exploration" / "latest.py")
    latest = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(latest)
    here = json.loads((latest.HERE / latest.SOURCES[0][0]).read_text())
    old = dict(here["table"][0])
    old["provenance"] = {**old["provenance"], "pgexplore": "0.1.0"}
    (tmp_path / "old.json").write_text(json.dumps({"table": [old]}))
    monkeypatch.setattr(latest, "HERE", tmp_path)
    (tmp_path / "new.json").write_text(json.dumps({"table": here["table"][1:3]}))
    with pytest.raises(SystemExit, match=r"different pgexplore versions \(0\.1\.0, "):
        latest.merge((("old.json", None), ("new.json", None)), allow_mixed=False)
    table = latest.merge((("old.json", None), ("new.json", None)), allow_mixed=True)
    write_outputs(tmp_path, table, {"runs": 20})
    page = (tmp_path / "benchmark.html").read_text()
    assert "measured otherwise" in page and "pgexplore 0.1.0" in page and page.count("&dagger;") >= 2
    # one line per provenance, its cells folded: "pgexplore 0.1.0: 1 cell"
    assert page.count("<li>pgexplore 0.1.0") == 1 and "pgexplore 0.1.0: 1 cell " in page


def test_latest_merges_the_finite_matrix_with_its_re_measured_column(tmp_path, monkeypatch,
                                                                     capsys):
    """``latest.py --setting finite``: the finite page from FINITE_SOURCES, the later file's
    method winning, the setting and rows kept (the page's H column reads them)."""
    import importlib.util
    import shutil
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "latest", Path(__file__).parents[1] / "benchmarks" / "exploration" / "latest.py")
    latest = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(latest)
    for name, _ in latest.FINITE_SOURCES:
        shutil.copy(latest.HERE / name, tmp_path / name)
    monkeypatch.setattr(latest, "HERE", tmp_path)
    latest.main(["--setting", "finite"])
    settings, table = read_table(tmp_path / "finite" / "benchmark.json")
    assert settings["setting"] == "finite" and {r["horizon"] for r in settings["rows"]} == {10, 20, 30}
    _, column = read_table(tmp_path / latest.FINITE_SOURCES[-1][0])
    want = {r["mdp"]: r["regret_mean"] for r in column}
    got = {r["mdp"]: r["regret_mean"] for r in table if r["algorithm"] == "psrl"}
    assert got == want and "psrl" in capsys.readouterr().out.splitlines()[0]
    with pytest.raises(SystemExit, match="--setting finite"):
        latest.main(["--setting", "nope"])


def test_the_page_marks_the_rows_with_random_rewards():
    """The stochastic families' rows, and only they, carry the random-rewards mark; their
    MDPs draw Gaussian reward noise and the others none."""
    from pathlib import Path

    from pgexplore.report.matrix_page import _matrix_html, random_rewards

    _, table = read_table(Path(__file__).parents[1] / "benchmarks/exploration/latest/benchmark.json")
    mdps = ("stochastic-chain:n_states=10", "deepsea:size=10,deterministic=false", "deepsea:size=10",
            "riverswim:n_states=6")
    table = [r for r in table if r["mdp"] in mdps and r["algorithm"] in ("ucbvi", "random")]
    assert [random_rewards(m) for m in mdps] == [True, True, False, False]
    matrix_part = _matrix_part(_matrix_html(table, set()))
    for mdp in mdps:
        marked = f"<td>{mdp}<span class='noise'" in matrix_part
        assert marked == random_rewards(mdp), mdp


@pytest.mark.slow  # CI runs Ray through the faults suite's sweep on Ray
def test_ray_backend_gives_the_local_table(tmp_path, capsys):
    import subprocess
    import sys

    from tests.helpers import can_isolate, isolated, ray_prelude

    pytest.importorskip("ray")
    if not can_isolate():
        pytest.skip("needs root, unshare, ip and Ray's CLI to run Ray in a loopback-only namespace")
    only = ["--quick", "--only", "crossroads:depth=5", "--only", "random", "--only", "ucb-q",
            "--runs", "2", "--json"]
    assert main(["benchmark", *only, "--out", str(tmp_path / "local")]) == 0
    local = json.loads(capsys.readouterr().out)
    out = tmp_path / "ray"
    script = ray_prelude(6392) + f"""
{sys.executable} -m pgexplore benchmark {' '.join(only)} --backend ray --address 127.0.0.1:6392 \\
    --out {out} 2>/dev/null
"""
    proc = subprocess.run(isolated(script), capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    remote = json.loads(proc.stdout.strip().splitlines()[-1])
    strip = lambda t: [{k: v for k, v in r.items() if k != "wall_s"} for r in t]  # noqa: E731
    assert strip(remote) == strip(local)


def test_the_finite_matrix_runs_the_finite_forms_and_says_so(tmp_path, capsys):
    """``benchmark --setting finite``: the rows at their H, each cell in the finite setting;
    random's regret is K times the uniform rule's exact H-step error (``exact.horizon``, an
    independent backward induction); the table, the pivot and the page name the setting."""
    from pgexplore.exact.horizon import optimal_stages, policy_stages
    from pgexplore.mdp.io import load_mdp

    out = tmp_path / "f"
    argv = ["benchmark", "--setting", "finite", "--quick", "--only", "riverswim-osband",
            "--only", "random", "--only", "ucbvi", "--runs", "2", "--out", str(out), "--json"]
    assert main(argv) == 0
    table = json.loads(capsys.readouterr().out)
    assert {(r["algorithm"], r["setting"], r["horizon"]) for r in table} == {
        ("random", "finite", 20), ("ucbvi", "finite", 20)}
    mdp = load_mdp("riverswim:variant=osband")
    V, _ = optimal_stages(mdp, 20)
    Vu, _ = policy_stages(mdp, np.full((mdp.n_states, 2), 0.5), 20)
    by = {r["algorithm"]: r for r in table}
    assert by["random"]["v_star"] == pytest.approx(mdp.start @ V[0], rel=1e-6)
    assert by["random"]["regret_mean"] == pytest.approx(1000 * mdp.start @ (V[0] - Vu[0]), rel=1e-4)
    assert by["ucbvi"]["solved_share"] == 1.0
    config = (out / "cells" / "ucbvi__riverswim_variant-osband__g0" / "config.toml").read_text()
    assert 'setting = "finite"' in config and "horizon = 20" in config
    assert "| riverswim:variant=osband (H 20) | 1,000 |" in pivot_markdown(read_table(
        out / "benchmark.json")[1])
    page = (out / "benchmark.html").read_text()
    assert "finite-horizon setting" in page and "riverswim:variant=osband (H 20)" in page
    assert json.loads((out / "benchmark.json").read_text())["settings"]["setting"] == "finite"


def test_the_finite_matrix_refuses_a_method_without_a_finite_form(tmp_path, capsys):
    out = tmp_path / "f"
    assert main(["benchmark", "--setting", "finite", "--quick", "--only", "pg", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'pg' has no finite-horizon form" in err[0] and "ucbvi" in err[0]
    assert not out.exists()
