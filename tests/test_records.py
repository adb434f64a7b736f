"""A per-episode metric is one declaration (docs/architecture.md, "Adding a metric"): a
``Record`` added to ``records.RECORDS`` is a curve of ``run``, a metric of curves.parquet (with
resume), and, labelled, a curve ``compare --metric`` plots."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, run
from pgexplore.engine import records
from pgexplore.engine.placement import chunk_program
from pgexplore.experiments import compare as comparing
from pgexplore.experiments.runner import read_results, run_experiment


def _entropy(view):
    """The mean over states of H(pi_k(.|s)) of the policies the metrics evaluate."""
    pi = view.out.pi
    return -jnp.sum(jnp.where(pi > 0, pi * jnp.log(pi), 0.0), axis=-1).mean(axis=-1)


ENTROPY = records.Record("entropy", _entropy, label="mean H(pi_k(.|s))")
TWICE = records.Record("twice_calls", lambda e: 2 * e.own.counters.resets, count=True)


@pytest.fixture
def declared(monkeypatch):
    """RECORDS with the two new lines. The jitted chunks (``placement.chunk_program``, one per
    static choice) are dropped before and after, so that no chunk traced without them (or
    with them) is reused; the suite's other compiled programs stay."""
    chunk_program.cache_clear()
    monkeypatch.setattr(records, "RECORDS", (*records.RECORDS, ENTROPY, TWICE))
    yield
    chunk_program.cache_clear()


CFG = dict(mdp="crossroads:depth=3", runs=2, episodes=40, checkpoint_every=15, seed=3)


def test_a_declared_record_is_a_curve_of_run(declared):
    program, _, curves = run(RunConfig(**CFG, algorithm="random"))
    # the uniform policy's entropy is log |A| in every state, at every episode
    assert curves["entropy"].shape == (2, 40)
    assert np.allclose(curves["entropy"], math.log(program.mdp.n_actions), rtol=1e-6)
    assert curves["twice_calls"].dtype == np.int32
    assert (curves["twice_calls"] == 2 * curves["calls"]).all()
    assert "entropy" in records.plotted()


def test_a_declared_record_reaches_the_results_file_and_compare(declared, tmp_path):
    out = tmp_path / "pg"
    config = RunConfig(**CFG, algorithm="pg")
    run_experiment(config, out)
    frame = read_results(out)
    names = set(frame.column("metric").to_pylist())
    assert {"entropy", "twice_calls", "error", "regret"} <= names
    program, _, curves = run(config)
    ent = curves["entropy"]
    assert np.allclose(ent[:, 0], math.log(program.mdp.n_actions), rtol=1e-6)  # theta = 0 at episode 0
    assert (ent[:, -1] < ent[:, 0]).all()  # pg moved off uniform
    got = np.array([v for m, v in zip(frame.column("metric").to_pylist(),
                                      frame.column("value").to_pylist(), strict=True)
                    if m == "entropy"])
    assert np.allclose(np.sort(got), np.sort(ent.reshape(-1).astype(np.float64)))
    found = comparing.compare([out])
    png = comparing.plot(found, "entropy", tmp_path / "entropy.png")
    assert png.stat().st_size > 0


def test_a_record_without_a_label_is_not_plotted(declared):
    assert "twice_calls" not in records.plotted()
    assert set(records.plotted()) >= {"error", "regret", "value"}
