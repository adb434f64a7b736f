"""A method defined here, outside the package, runs through the shared loop: registered by one
line, with the exact metrics, the counters and a results directory that resumes to the same
bytes (docs/architecture.md, "Adding a method")."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, run
from pgexplore.engine import registry
from pgexplore.engine.options import Num, check_fields, option
from pgexplore.engine.protocol import Built, EpisodeOut, Method
from pgexplore.engine.resets import NOISE_AXES, real_reset
from pgexplore.engine.schedule import Schedule, episode_horizons
from pgexplore.exact import policy_value, softmax
from pgexplore.policies import policy_cdf, softmax_policy
from pgexplore.sampling.models import Counters
from pgexplore.sampling.rollout import rollout_from_uniforms


@dataclass(frozen=True)
class ChaseConfig:
    """theta(s, a) += lr r(s, a) at every visited (s, a): a softmax that chases rewards."""

    lr: float = option(0.5, "step of theta toward the rewards seen", Num(0, lo_open=True))

    def __post_init__(self):
        check_fields(self)

    def resolved(self):
        return self


class ChaseState(NamedTuple):
    theta: jax.Array
    counters: Counters


def _init(static, params):
    return ChaseState(np.zeros((static.n_states, static.n_actions), np.float32),
                      Counters(np.zeros((), np.int32), np.zeros((), np.int32)))


def _episode(static, params, states, row, noise, n):
    env = params.env
    pi = jax.vmap(softmax_policy)(states.theta)
    s0 = real_reset(static, params, noise, n)

    def one(st, nz, p, s):
        traj = rollout_from_uniforms(env, policy_cdf(p), s, nz.u_action, nz.u_next)
        step = jnp.zeros_like(st.theta).at[traj.states, traj.actions].add(
            jnp.where(traj.valid, params.own * traj.rewards, 0.0))
        t = jnp.arange(traj.rewards.shape[0], dtype=jnp.float32)
        ret = (1.0 - env.gamma) * jnp.sum(env.gamma**t * traj.rewards)
        counters = Counters(st.counters.resets + 1, st.counters.steps + traj.length)
        return ChaseState(st.theta + step, counters), ret, traj.length

    states, ret, length = jax.vmap(one, in_axes=(0, NOISE_AXES, 0, 0))(states, noise, pi, s0)
    return states, EpisodeOut(ret, length, pi)


def _build(config, run, ctx):
    horizons = episode_horizons("practical", ctx.gamma, np.arange(run.episodes))  # H^n a call
    return Built(Schedule(horizons), None, jnp.float32(config.lr))


CHASE = Method(name="chase", config=ChaseConfig, init=_init, episode=_episode, build=_build,
               final_policy=softmax)


@pytest.fixture(autouse=True)
def chase():
    registry.register("chase", CHASE)  # the one registry line
    yield
    registry.REGISTRY.pop("chase")


CFG = dict(mdp="crossroads:depth=3", algorithm="chase", runs=3, episodes=120, checkpoint_every=50,
           seed=2)


def test_a_method_of_ones_own_runs_with_metrics_and_counters():
    program, states, curves = run(RunConfig(**CFG, lr=0.5))
    assert program.static.method is CHASE and program.config.options.lr == 0.5
    assert (np.asarray(states.own.counters.resets) == 120).all()
    assert curves["calls"][:, -1].tolist() == [120] * 3
    # the loop's metrics evaluate the method's pi_k: at the last episode, against float64
    theta = np.asarray(states.own.theta, np.float64)
    mdp = program.mdp
    err = [float(program.rho @ program.optimum.V) - policy_value(mdp, softmax(t), program.gamma, program.rho)
           for t in theta]
    assert np.isfinite(curves["error"]).any()
    # the loop's last metric point evaluates pi_k, the policy before the last update
    assert np.allclose(curves["error"][:, -1], err, atol=0.05)
    assert (theta >= 0).all() and theta.max() > 0  # rewards were seen and chased


def test_a_method_of_ones_own_resumes_to_the_same_bytes(tmp_path):
    from pgexplore.experiments.runner import run_experiment

    cfg = RunConfig(**CFG)
    run_experiment(cfg, tmp_path / "ref")
    calls = []

    def stop(done, total):
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, tmp_path / "cut", progress=stop)
    run_experiment(cfg, tmp_path / "cut", resume=True)
    for name in ("curves.parquet", "final.npz"):
        digest = [hashlib.sha256((tmp_path / d / name).read_bytes()).hexdigest() for d in ("ref", "cut")]
        assert digest[0] == digest[1], name
    a, b = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("ref", "cut"))
    assert {k: v for k, v in a.items() if k != "out"} == {k: v for k, v in b.items() if k != "out"}
    assert "lr = 0.5" in (tmp_path / "ref" / "config.toml").read_text()


def test_the_registry_line_puts_it_in_the_benchmark_the_help_and_the_toml_tables(tmp_path):
    """With no other edit the registered method is a benchmark column (``--only chase``; the
    grid's default columns are the registry's, less ``registry.NOT_BENCHMARKED``), has its
    option panel in ``run --help`` and its table in a written config.toml."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from pgexplore.engine.config import build, load_toml
    from pgexplore.experiments.matrix import QUICK_ROWS, select

    _, algorithms = select(QUICK_ROWS, ["chase"])
    assert algorithms == ("chase",)
    _, every = select(QUICK_ROWS, None)
    assert "chase" in every and "phased" not in every
    assert set(every) == set(registry.names()) - registry.NOT_BENCHMARKED
    # run's option panels are made when its module is imported: a fresh process, as a user's
    # code that registers its method before the command line starts
    script = ("import sys; sys.path.insert(0, 'tests'); import test_own_method as t; "
              "from pgexplore.engine import registry; registry.register('chase', t.CHASE); "
              "from pgexplore.cli import main; sys.exit(main(['run', '--help']))")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=Path(__file__).parents[1], env={**os.environ, "COLUMNS": "200"},
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "chase" in proc.stdout and "--lr" in proc.stdout
    from pgexplore.experiments.runner import run_experiment

    run_experiment(RunConfig(**{**CFG, "episodes": 10, "checkpoint_every": 10}), tmp_path / "r")
    text = (tmp_path / "r" / "config.toml").read_text()
    assert "[chase]" in text and build(load_toml(tmp_path / "r" / "config.toml")).options.lr == 0.5
