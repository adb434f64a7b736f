"""The finite-horizon episodic setting (``RunConfig.setting = "finite"``): episodes of exactly
H steps, a policy per step, values the H-step sum, measured against ``exact.horizon``."""

import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, prepare, run, summarize
from pgexplore.cli import main
from pgexplore.engine.driver import chunks, initial_states
from pgexplore.engine.metrics import stage_values
from pgexplore.engine.placement import run_keys
from pgexplore.envs import random_mdp
from pgexplore.errors import InvalidArgumentError
from pgexplore.exact.horizon import optimal_stages, policy_stages
from pgexplore.exact.solver import solver
from pgexplore.mdp.io import load_mdp
from pgexplore.mdp.sparse import sparse_from_dense

OSBAND = "riverswim:variant=osband"


@pytest.mark.parametrize("lists", [False, True])
def test_the_metric_is_backward_induction_of_each_plan(lists):
    """``engine.metrics.stage_values`` (float32, JAX) against ``exact.horizon.policy_stages``
    (float64, itself checked against a plain loop) for random non-stationary policies, on a
    dense MDP and on its successor lists, undiscounted and discounted."""
    mdp = random_mdp(n_states=7, n_actions=3, seed=4, gamma=0.9)
    mdp = sparse_from_dense(mdp) if lists else mdp
    succ, prob = solver(mdp).successors()
    rng = np.random.default_rng(0)
    H, R = 6, 3
    pis = rng.dirichlet(np.ones(3), size=(R, H, 7))
    for gamma in (1.0, 0.8):
        got = stage_values(jnp.asarray(succ), jnp.asarray(prob, jnp.float32),
                           jnp.asarray(mdp.r, jnp.float32), jnp.float32(gamma),
                           jnp.asarray(pis, jnp.float32), jnp.asarray(mdp.start, jnp.float32))
        want = [mdp.start @ policy_stages(mdp, pi, H, gamma)[0][0] for pi in pis]
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5)


def test_random_acts_uniformly_and_its_error_is_the_uniform_plans():
    """``random`` in the finite setting: every episode's error is the uniform policy's exact
    H-step error, and the H-step returns average to its value: 20 runs x 300 episodes, the
    mean within 4 standard errors (a two-sided 99.99% bound under the CLT), seed 3."""
    H = 12
    cfg = RunConfig(mdp=OSBAND, algorithm="random", setting="finite", horizon=H, runs=20,
                    episodes=300, seed=3)
    program, states, curves = run(cfg)
    mdp = load_mdp(OSBAND)
    V, _ = optimal_stages(mdp, H)
    Vu, _ = policy_stages(mdp, np.full((mdp.n_states, 2), 0.5), H)
    err = mdp.start @ (V[0] - Vu[0])
    np.testing.assert_allclose(curves["error"], err, rtol=1e-5)
    assert (curves["length"] == H).all() and (curves["calls"][:, -1] == 300).all()
    ret = curves["ret"].ravel()
    assert abs(ret.mean() - mdp.start @ Vu[0]) <= 4 * ret.std(ddof=1) / np.sqrt(ret.size)
    summary = summarize(program, states)
    np.testing.assert_allclose(summary["final_error"], err, rtol=1e-5)


def test_psrl_with_a_prior_on_the_true_model_acts_optimally_in_episode_1():
    """Counts 10^9 P(s'|s, a) in every pair before the first episode (a posterior concentrated
    on the true model): the H-step plan PSRL executes in episode 1 has error 0 (float32)."""
    cfg = RunConfig(mdp=OSBAND, algorithm="psrl", setting="finite", horizon=20, runs=3,
                    episodes=1, seed=0)
    program = prepare(cfg)
    states = initial_states(program, cfg.runs)
    prob = np.diff(np.asarray(program.params.env.succ_cdf, np.float64), axis=-1, prepend=0.0)
    counts = np.broadcast_to(np.float32(prob * 1e9), (cfg.runs, *prob.shape))
    own = states.own._replace(visits=jnp.asarray(counts.sum(-1)),
                              extra=states.own.extra._replace(trans=jnp.asarray(counts)))
    states = states._replace(own=own)
    (*_, rec), = list(chunks(program, states, run_keys(0, range(cfg.runs)), 0, 1))
    np.testing.assert_allclose(rec["value"][:, 0], float(program.params.v_star), rtol=1e-5)


def test_psrl_learns_osbands_riverswim_and_run_i_does_not_depend_on_r():
    cfg = RunConfig(mdp=OSBAND, algorithm="psrl", setting="finite", horizon=20, runs=3,
                    episodes=200, seed=1)
    program, states, curves = run(cfg)
    assert all(summarize(program, states)["solved"])
    _, _, one = run(cfg.replace(runs=1))
    for key in ("error", "ret", "regret", "calls"):
        np.testing.assert_array_equal(one[key][0], curves[key][0], err_msg=key)


@pytest.mark.parametrize("kw,message", [
    (dict(algorithm="pg", horizon=10), "has no finite-horizon form"),
    (dict(algorithm="psrl", horizon=10, acts="stationary"), "acts on the H-step plan"),
])
def test_a_method_without_a_finite_form_is_refused_naming_it(kw, message):
    with pytest.raises(InvalidArgumentError, match=message):
        prepare(RunConfig(mdp=OSBAND, setting="finite", **kw))


@pytest.mark.parametrize("args,message", [
    (["--setting", "finite"], "needs horizon = H"),
    (["--gamma", "1"], "gamma = 1.0 is outside [0, 1)"),
])
def test_the_command_line_refuses_a_setting_it_cannot_run(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["run", OSBAND, "--algorithm", "psrl", "--episodes", "5", *args,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not out.exists()


def test_the_command_line_runs_the_finite_setting_and_says_so(tmp_path, capsys):
    import json

    out = tmp_path / "out"
    assert main(["run", OSBAND, "--algorithm", "psrl", "--setting", "finite", "--horizon", "20",
                 "--episodes", "50", "--runs", "2", "--out", str(out), "--json"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["setting"] == "finite" and summary["horizon"] == 20
    V, _ = optimal_stages(load_mdp(OSBAND), 20)
    assert summary["v_star"] == pytest.approx(float(load_mdp(OSBAND).start @ V[0]), rel=1e-12)
