"""pg-bonus: Algorithm 1 with a count-based exploration bonus c r_max / sqrt(n(s) + 1)."""

import json

import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, run, summarize
from pgexplore.engine.driver import advance, initial_states, run_keys
from pgexplore.engine.program import prepare
from pgexplore.errors import InvalidArgumentError
from pgexplore.methods.pg.bonus import count_bonus_reward


def test_bonus_reward_is_the_formula():
    r = np.array([[0.0, 1.0], [0.5, 0.0], [0.0, 0.0]], np.float32)
    counts = np.array([0.0, 3.0, 8.0], np.float32)
    terminal = np.array([False, False, True])
    got = np.asarray(count_bonus_reward(r, counts, terminal, np.float32(0.3)))
    want = r + np.array([0.3 / 1.0, 0.3 / 2.0, 0.0])[:, None]
    np.testing.assert_allclose(got, want, rtol=1e-6)


def _one_action_chain(path):
    """s0 -> s1 -> s2 -> s3 (terminal), one action, r(s2) = 1: every episode visits s0, s1, s2
    once, so after k episodes the counts are (k, k, k, 0)."""
    spec = {"n_states": 4, "n_actions": 1, "gamma": 0.9,
            "transitions": [[0, 0, 1, 1.0], [1, 0, 2, 1.0], [2, 0, 3, 1.0]],
            "rewards": [[2, 0, 1.0]], "start": [1, 0, 0, 0], "terminal": [3]}
    path.write_text(json.dumps(spec))
    return str(path)


def test_counts_are_the_visits_of_the_earlier_episodes_and_returns_the_mdps(tmp_path):
    cfg = RunConfig(mdp=_one_action_chain(tmp_path / "chain.json"), algorithm="pg-bonus",
                    runs=2, episodes=30, metrics=False)
    program = prepare(cfg)
    states, rec = advance(program, initial_states(program, 2), run_keys(0, range(2)), 0, 7)
    np.testing.assert_array_equal(np.asarray(states.own.counts), [[7, 7, 7, 0]] * 2)
    assert np.asarray(states.own.counts).sum(axis=1).tolist() == np.asarray(
        states.own.counters.steps).tolist()
    # the recorded return is the MDP's, (1 - gamma) gamma^2, not the bonus-laden one
    np.testing.assert_allclose(rec["ret"], 0.1 * 0.81, rtol=1e-5)


def test_pg_bonus_learns_crossroads_from_s0_where_plain_pg_does_not():
    cfg = RunConfig(mdp="crossroads:depth=10,layout_seed=2", algorithm="pg-bonus", runs=4,
                    episodes=2000, seed=3, metrics=False)
    assert cfg.resolved().options.step_rule == "rms" and cfg.resolved().options.minibatch == 4
    program, states, _ = run(cfg)
    assert sum(summarize(program, states)["solved"]) == 4
    program, states, _ = run(cfg.replace(algorithm="pg"))
    assert sum(summarize(program, states)["solved"]) == 0


def test_count_bonus_is_refused_for_other_algorithms():
    with pytest.raises(InvalidArgumentError, match=r"count_bonus = 0\.5 applies to algorithm pg-bonus"):
        RunConfig(algorithm="pg", count_bonus=0.5)
