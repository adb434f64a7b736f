"""The benchmark harness (speed itself is measured in benchmarks/, never asserted here)."""

import json

from pgexplore import bench
from pgexplore.cli import main


def test_engine_and_reference_rows_count_real_steps():
    row = bench.engine_reinforce(2, 20, horizon=30, depth=5)
    assert 0 < row["env_steps"] <= 2 * 20 * 30 and row["seconds"] > 0
    ref = bench.reference_reinforce(*bench.crossroads_lists(5), runs=2, episodes=20, horizon=30,
                                    workload="ref")
    assert 0 < ref["env_steps"] <= 2 * 20 * 30
    assert ref["steps_per_s"] == ref["env_steps"] / ref["seconds"]


def test_bench_prints_a_saved_run_as_markdown(tmp_path, capsys):
    rows = [{"workload": "reinforce R=1", "env_steps": 10.0, "seconds": 2.0, "steps_per_s": 5.0,
             "compile_s": float("nan")}]
    path = tmp_path / "r.json"
    path.write_text(json.dumps(rows))
    assert main(["bench", "--from-json", str(path), "--markdown"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| workload | env_steps") and "| reinforce R=1 | 10 | 2 | 5 |" in out[2]
    assert main(["bench", "--from-json", str(tmp_path / "missing.json")]) == 2
