"""`pgexplore benchmark`: its formulas against independent computations, and its files."""

import itertools
import json

import numpy as np
import pytest
from tests.browser import loaded_images

from pgexplore.cli import main
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments.benchmark import (
    FULL_ROWS,
    QUICK_ROWS,
    calls_to_solve,
    cells,
    first_reward,
    lower_bound,
    markdown_table,
    pivot_markdown,
    select,
)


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


def test_calls_to_solve_and_first_reward_on_hand_made_curves():
    nan, inf = np.nan, np.inf
    calls = np.arange(1, 9)
    # grid every 2 episodes; V* = 1: solved (<= 0.1) from grid index 4 on, after a relapse
    err = np.array([0.5, nan, 0.05, nan, 0.3, nan, 0.0, 0.05])
    assert calls_to_solve(err, calls, 1.0) == 7.0
    assert calls_to_solve(np.array([0.05, nan, 0.0]), calls[:3], 1.0) == 1.0
    assert calls_to_solve(np.array([0.0, nan, 0.5]), calls[:3], 1.0) == inf
    assert first_reward(np.array([0.0, nan, 0.0, 0.2, 1.0]), calls[:5]) == 4.0
    assert first_reward(np.zeros(3), calls[:3]) == inf


def test_the_grid_shares_layouts_and_seeds_across_algorithms():
    grid = cells(QUICK_ROWS[:1], ("ucb-q", "pg"), runs=5, groups=2)
    assert [c.config.runs for c in grid] == [3, 2, 3, 2]
    assert grid[0].config.mdp == grid[2].config.mdp == "crossroads:depth=5,layout_seed=1"
    assert grid[1].config.seed == grid[3].config.seed == 1
    assert {r.family for r in FULL_ROWS} == {"crossroads", "combination-lock", "deepsea",
                                             "riverswim"}
    rows, algs = select(FULL_ROWS, ["deepsea", "ucb-q", "crossroads:depth=20"])
    assert algs == ("ucb-q",) and [r.spec for r in rows] == [
        "crossroads:depth=20", "deepsea:size=10", "deepsea:size=20", "deepsea:size=30",
        "deepsea:size=50"]
    with pytest.raises(InvalidArgumentError, match="'nope'"):
        select(FULL_ROWS, ["nope"])


def test_set_gives_each_cell_its_methods_option():
    from pgexplore.cli.common import parse_settings

    options = parse_settings(["ucbvi_bonus=bernstein", "ucbvi_bonus_scale=1e-4", "npg_step=30"])
    assert options == {"ucbvi_bonus": "bernstein", "ucbvi_bonus_scale": 1e-4, "npg_step": 30}
    grid = cells(QUICK_ROWS[:1], ("ucbvi", "optimistic-npg"), runs=2, groups=1, options=options)
    ucbvi, npg = (c.config.resolved() for c in grid)
    assert (ucbvi.options.ucbvi_bonus, ucbvi.options.ucbvi_bonus_scale) == ("bernstein", 1e-4)
    assert npg.options.npg_step == 30 and not hasattr(npg.options, "ucbvi_bonus")
    with pytest.raises(InvalidArgumentError, match="unknown key 'ucbvi_bonuz'"):
        cells(QUICK_ROWS[:1], ("ucbvi",), runs=1, groups=1, options={"ucbvi_bonuz": 1})


def test_benchmark_writes_its_files_resumes_and_the_page_loads(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["benchmark", "--quick", "--only", "crossroads:depth=5", "--only", "riverswim",
            "--only", "ucb-q", "--only", "random", "--runs", "2", "--out", str(out), "--json"]
    assert main(argv) == 0
    table = json.loads(capsys.readouterr().out)
    by = {(r["algorithm"], r["mdp"]): r for r in table}
    assert set(by) == {(a, m) for a in ("ucb-q", "random") for m in ("crossroads:depth=5", "riverswim")}
    cr = by[("ucb-q", "crossroads:depth=5")]
    assert cr["runs"] == 2 and cr["lower_bound"] == lower_bound(5, 4)
    assert cr["solved_share"] == 1.0 and cr["median_calls_to_solve"] < 2000
    assert by[("random", "crossroads:depth=5")]["solved_share"] == 0.0
    for name in ("benchmark.json", "benchmark.parquet", "benchmark.html",
                 "calls_to_solve_crossroads.png", "calls_to_solve_crossroads.svg",
                 "calls_to_solve_riverswim.png"):
        assert (out / name).stat().st_size > 0, name
    # a second invocation finds every cell finished and gives the same table
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    strip = lambda t: [{k: v for k, v in r.items() if k != "wall_s"} for r in t]  # noqa: E731
    assert strip(again) == strip(table)
    pivot = pivot_markdown(table).splitlines()
    assert pivot[0] == "| MDP | calls | lower bound | random | ucb-q |"
    line = next(x for x in pivot if x.startswith("| crossroads:depth=5 |"))
    assert line.startswith("| crossroads:depth=5 | 2,000 | 8 | 0% | 100% · ")
    assert len(markdown_table(table).splitlines()) == 2 + len(table)
    # the page opens with the matrix (MDP rows, method columns), the per-cell table below it
    page = (out / "benchmark.html").read_text()
    first = page.index("<table>")
    assert page.index("<th>lower bound</th><th>random</th><th>ucb-q</th>") < page.index("<table>", first + 1)
    # the regret on a common scale: over V*(s0) (an independent exact solve) and the K calls
    from pgexplore import exact, load_mdp

    for (_, mdp), r in by.items():
        m = load_mdp(mdp)
        v_star = float(m.start @ exact.solve(m).V)
        assert r["regret_share"] == pytest.approx(r["regret_mean"] / (v_star * r["budget"]), rel=1e-6)
        assert 0.0 <= r["regret_share"] <= 1.0
    sizes = loaded_images(out / "benchmark.html", tmp_path)
    assert len(sizes) == 2
    for name, width, height, complete in sizes:
        assert complete and width > 0 and height > 0, name


def test_ray_backend_gives_the_local_table(tmp_path, capsys):
    import subprocess
    import sys

    from tests.test_sweep import _can_isolate, ray_prelude

    pytest.importorskip("ray")
    if not _can_isolate():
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
    proc = subprocess.run(["unshare", "--net", "bash", "-c", script], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    remote = json.loads(proc.stdout.strip().splitlines()[-1])
    strip = lambda t: [{k: v for k, v in r.items() if k != "wall_s"} for r in t]  # noqa: E731
    assert strip(remote) == strip(local)
