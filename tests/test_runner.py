"""Results directories: files, atomic resume with identical numbers, locks, CLI `run`."""

import hashlib
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from pgexplore.algorithms import RunConfig
from pgexplore.cli import main
from pgexplore.errors import InvalidArgumentError
from pgexplore.experiments.runner import run_experiment
from pgexplore.experiments.store import DirectoryLock

CFG = RunConfig(mdp="crossroads:depth=3", algorithm="explore", explore_steps=2, estimate_episodes=10,
                runs=3, episodes=400, checkpoint_every=50, seed=7)


def _same(a: dict, b: dict) -> bool:
    """Summaries equal value for value, NaN included (a step a run did not take is NaN, and
    NaN != NaN once one side was read back from summary.json)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


class InterruptError(Exception):
    pass


def _interrupt_after_first_chunk(cfg: RunConfig, out) -> None:
    """Start ``cfg`` into ``out`` and stop it once its first chunk is checkpointed."""
    def stop(done, total):
        raise InterruptError

    with pytest.raises(InterruptError):
        run_experiment(cfg, out, progress=stop)


def test_results_directory_layout_and_contents(tmp_path):
    summary = run_experiment(CFG, tmp_path / "r")
    out = tmp_path / "r"
    for name in ("config.toml", "manifest.json", "curves.parquet", "final.npz", "summary.json"):
        assert (out / name).exists(), name
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["episodes_done"] == 400
    assert {"numpy", "jax", "scipy", "pgexplore"} <= set(manifest["versions"])
    table = pq.read_table(out / "curves.parquet")
    assert table.column_names == ["run", "episode", "metric", "value"]
    assert set(table.column("metric").to_pylist()) >= {"error", "regret", "ret", "calls"}
    with np.load(out / "final.npz") as z:
        assert z["theta"].shape == (3, 5, 4) and z["mu_exact"].shape == (3, 2, 5)
    assert summary["sampling_calls"] == [400, 400, 400]
    ex = summary["exploration"]
    per_step = np.array(ex["calls_per_step"])
    assert per_step.shape == (3, 2) and np.all(per_step.sum(1) + ex["final_calls"] == 400)
    assert np.all(np.array(ex["steps_per_step"]) > 0)


@pytest.mark.parametrize("stop_after", [1, 4, 7])
def test_interrupted_then_resumed_equals_uninterrupted(tmp_path, stop_after):
    ref = tmp_path / "ref"
    run_experiment(CFG, ref)
    out = tmp_path / "cut"
    calls = []

    def progress(done, total):
        calls.append(done)
        if len(calls) == stop_after:
            raise InterruptError

    with pytest.raises(InterruptError):
        run_experiment(CFG, out, progress=progress)
    assert not (out / "summary.json").exists()
    run_experiment(CFG, out, resume=True)
    for name in ("curves.parquet", "final.npz", "summary.json"):
        if name == "summary.json":
            a = json.loads((ref / name).read_text())
            b = json.loads((out / name).read_text())
            a.pop("out"), b.pop("out")
            assert a == b
        else:
            assert digest(ref / name) == digest(out / name), name


def test_resume_refuses_a_changed_config_and_reprints_a_finished_run(tmp_path):
    out = tmp_path / "r"
    first = run_experiment(CFG, out)
    assert _same(run_experiment(CFG, out, resume=True), first)
    with pytest.raises(InvalidArgumentError, match="already holds a run"):
        run_experiment(CFG, out)
    with pytest.raises(InvalidArgumentError, match=r"finished run \(episodes: 400 there, 500 now\).*"
                       "cannot be extended"):
        run_experiment(CFG.replace(episodes=500), out, resume=True)
    with pytest.raises(InvalidArgumentError, match=r"different config .*seed: 7 there, 1 now"):
        run_experiment(CFG.replace(seed=1), out, resume=True)


def test_a_moved_run_resumes_under_its_new_path(tmp_path):
    import shutil

    out = tmp_path / "r"
    run_experiment(CFG.replace(runs=1, episodes=100), out)
    moved = tmp_path / "moved"
    shutil.move(out, moved)
    assert run_experiment(CFG.replace(runs=1, episodes=100), moved, resume=True)["out"] == str(moved)


def test_a_longer_budget_changes_the_first_episodes_so_a_run_is_not_extended(tmp_path):
    """Why a finished run cannot be extended bit for bit (runner.NOT_EXTENDED): optimistic NPG's
    schedule is set from its number of updates, so its first 100 episodes under a budget of 200
    are not those under a budget of 100."""
    from pgexplore.report.reproduce import load_curves

    cfg = RunConfig(mdp="crossroads:depth=5", algorithm="optimistic-npg", runs=2, episodes=100,
                    metrics_every=1)
    run_experiment(cfg, tmp_path / "a")
    run_experiment(cfg.replace(episodes=200), tmp_path / "b")
    a, b = load_curves(tmp_path / "a")["error"], load_curves(tmp_path / "b")["error"][:, :100]
    assert not np.array_equal(a, b)


def test_resume_on_an_empty_directory_starts_the_run(tmp_path):
    summary = run_experiment(CFG.replace(runs=1, episodes=100), tmp_path / "new", resume=True)
    assert summary["sampling_calls"] == [100]


def test_a_lock_keeps_two_writers_apart(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    with DirectoryLock(out), pytest.raises(InvalidArgumentError, match="in use by another"):
        run_experiment(CFG, out)


def test_cli_run_json_and_toml_config(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('mdp = "crossroads:depth=3"\nalgorithm = "phased"\nruns = 2\nepisodes = 120\n'
                   'sampling = "uniform"\nlambda = 0.01\n')
    code = main(["run", "--config", str(cfg), "--seed", "3", "--out", str(tmp_path / "o"), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    data = json.loads(out)
    assert set(data) == {"runs", "sampling_calls", "decision_epochs", "final_error", "regret",
                         "greedy_optimal", "solved", "out"}
    assert data["runs"] == 2 and data["sampling_calls"] == [120, 120]
    toml = (tmp_path / "o" / "config.toml").read_text()
    assert "seed = 3" in toml and "lambda = 0.01" in toml and 'algorithm = "phased"' in toml


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["crossroads:depth=3", "--runs", "0"], "runs = 0"),
        (["crossroads:depth=3", "--episodes", "-5"], "episodes = -5"),
        (["crossroads:depth=3", "--seed", "-1"], "seed = -1"),
        (["crossroads:depth=3", "--gamma", "1.2"], "gamma = 1.2"),
        (["crossroads:depth=3", "--algorithm", "dqn"], "algorithm = 'dqn'"),
        (["--runs", "2"], "no MDP"),
        (["crossroads:depth=3", "--config", "missing.toml"], "no such config file"),
    ],
)
def test_cli_run_bad_input_exits_2(tmp_path, capsys, argv, message):
    code = main(["run", *argv, "--out", str(tmp_path / "o")])
    _, err = capsys.readouterr()
    assert code == 2 and message in err and "Traceback" not in err


def test_a_run_written_before_a_key_existed_still_resumes(tmp_path):
    """A results directory whose config.toml lacks a key added since (here the line is
    removed) resumes while the key keeps its default, and refuses when it is changed."""
    out = tmp_path / "old"
    _interrupt_after_first_chunk(CFG, out)
    toml = out / "config.toml"
    toml.write_text("".join(line for line in toml.read_text().splitlines(keepends=True)
                            if not line.startswith("reuse_truncation")))
    ref = run_experiment(CFG, tmp_path / "ref")
    resumed = run_experiment(CFG, out, resume=True)
    ref.pop("out"), resumed.pop("out")
    assert _same(ref, resumed)
    with pytest.raises(InvalidArgumentError, match="reuse_truncation"):
        run_experiment(CFG.replace(reuse_truncation=0.5), out, resume=True)
    # a key of another method is no difference (it does not apply to this run's method)
    run_experiment(CFG.replace(bonus_scale=0.5), out, resume=True)


def test_a_checkpoint_of_another_state_layout_is_refused(tmp_path):
    """A checkpoint written before the per-method states (positional leaves, no layout) would
    unflatten into the wrong fields: resuming it is refused with a message."""
    cfg = CFG.replace(algorithm="pg")
    out = tmp_path / "old"
    _interrupt_after_first_chunk(cfg, out)
    with np.load(out / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files if k != "layout"}
    np.savez(out / "checkpoint.npz", **arrays)
    with pytest.raises(InvalidArgumentError, match="another layout"):
        run_experiment(cfg, out, resume=True)


def test_a_run_written_by_another_install_is_refused_then_continued_when_allowed(tmp_path, capsys):
    """Resuming a directory another pgexplore, JAX or jaxlib wrote names both versions and
    refuses; --allow-version-change continues it and the manifest keeps the earlier versions;
    a finished run re-prints with its status unchanged."""
    cfg = CFG.replace(algorithm="pg")
    out = tmp_path / "r"
    _interrupt_after_first_chunk(cfg, out)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["versions"]["jaxlib"] = "0.0.1"
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(InvalidArgumentError, match=r"jaxlib 0\.0\.1 there, .* here.*--allow-version-change"):
        run_experiment(cfg, out, resume=True)
    args = ["run", "--config", str(out / "config.toml"), "--out", str(out), "--resume"]
    assert main(args) == 2 and "--allow-version-change" in capsys.readouterr().err
    assert main([*args, "--allow-version-change"]) == 0
    after = json.loads((out / "manifest.json").read_text())
    assert after["status"] == "finished" and after["written_with"][0]["jaxlib"] == "0.0.1"
    assert main(args) == 0  # finished: re-prints, the status stays
    assert json.loads((out / "manifest.json").read_text())["status"] == "finished"


def test_result_files_are_strict_json(tmp_path):
    """No bare NaN or Infinity in a results directory's JSON, whatever the numbers: a run with
    no metrics has no V^pi, regret or error to give (null)."""
    out = tmp_path / "r"
    run_experiment(CFG.replace(algorithm="pg", episodes=100, metrics=False), out)
    for name in ("summary.json", "manifest.json"):
        text = (out / name).read_text()
        json.loads(text, parse_constant=lambda c, name=name: pytest.fail(f"{c} in {name}"))
    assert json.loads((out / "summary.json").read_text())["regret"] == [None] * CFG.runs
