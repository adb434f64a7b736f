"""The benchmark harness (speed itself is measured in benchmarks/, never asserted here)."""

import json

from pgexplore import speed as bench
from pgexplore.cli import main
from pgexplore.speed import end_to_end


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


def test_short_scaling_rows_take_the_median_of_alternating_pairs(monkeypatch):
    calls = []
    walls = iter([5.0, 4.0, 9.0, 3.0, 6.0, 8.0])  # on, off, on, off, on, off

    def fake(spec, *options):
        calls.append(options)
        wall = next(walls)
        return {"wall": wall, "loop": wall - 1.0, "peak_mb": 10 * wall, "steps": 7.0,
                "metrics": {"mode": "sparse", "every": 3}}

    monkeypatch.setattr(end_to_end, "_cli_run", fake)
    on, off = end_to_end._paired_runs("taxi")
    assert calls == [(), ("--no-metrics",)] * end_to_end.PAIRS
    assert (on["wall"], on["loop"], on["peak_mb"], on["pairs"]) == (6.0, 5.0, 60.0, 3)
    assert (off["wall"], off["loop"]) == (4.0, 3.0)


def test_a_long_scaling_row_runs_once(monkeypatch):
    calls = []

    def fake(spec, *options):
        calls.append(options)
        return {"wall": end_to_end.SHORT_RUN_S + 1.0, "loop": 1.0, "peak_mb": 1.0, "steps": 1.0}

    monkeypatch.setattr(end_to_end, "_cli_run", fake)
    on, _ = end_to_end._paired_runs("random-sparse:n_states=100000")
    assert calls == [(), ("--no-metrics",)] and on["pairs"] == 1
