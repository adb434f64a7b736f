"""The thesis' MDPs: structure as the examples describe it, and closed-form values."""

import numpy as np
import pytest

from pgexplore.envs import (
    REGISTRY,
    combination_lock,
    crossroads,
    make,
    multipath,
    recycling_robot,
    recycling_robot_levels,
)
from pgexplore.errors import InvalidArgumentError, SpecError
from pgexplore.exact import policy_iteration, policy_value


def test_every_builtin_builds_with_defaults():
    for name in REGISTRY:
        m = make(name)
        assert m.n_states >= 2 and m.gamma is not None


def test_recycling_robot_is_figure_1_5():
    a, b = 0.7, 0.4
    m = recycling_robot(alpha=a, beta=b, r_search=2.0, r_wait=1.0, r_rescue=0.0)
    high, low = 0, 1
    search, wait, recharge = 0, 1, 2
    expected = {(high, search): [a, 1 - a], (low, search): [1 - b, b], (high, wait): [1, 0],
                (low, wait): [0, 1], (high, recharge): [1, 0], (low, recharge): [1, 0]}
    for (s, act), row in expected.items():
        np.testing.assert_array_equal(m.P[s, act], row)
    np.testing.assert_array_equal(m.r, [[2, 1, 0], [2, 1, 0]])
    with pytest.raises(InvalidArgumentError, match=r"r_search = 1\.0 must exceed r_wait = 2\.0"):
        recycling_robot(r_search=1.0, r_wait=2.0)


def test_recycling_levels_closed_form_for_always_wait():
    m = recycling_robot_levels()
    # Waiting forever earns 0.1 per step: normalized value 0.1 in every live state.
    pi = np.full(5, 1)
    np.testing.assert_allclose([policy_value(m, pi, rho=s) for s in range(3)], 0.1)
    assert m.terminal_states == (3, 4)
    np.testing.assert_allclose(m.P[0, 0], [0.5, 0.5, 0, 0, 0])
    np.testing.assert_allclose(m.P[2, 0], [0, 0, 0.9, 0.1, 0])
    np.testing.assert_allclose(m.P[0, 2], [0, 0, 0, 0, 1])


def test_crossroads_good_action_and_layout_seed():
    m = crossroads(depth=4, good_action=2)
    for i in range(5):
        assert m.P[i, 2, i + 1] == 1.0
        for a in (0, 1, 3):
            assert m.P[i, a, 0] == 1.0
    assert m.r[4, 2] == 1.0 and m.r.sum() == 1.0
    m2 = crossroads(depth=4, layout_seed=3)
    good = m2.meta["good_actions"]
    assert crossroads(depth=4, layout_seed=3).meta["good_actions"] == good
    assert policy_iteration(m2).policy[:5].tolist() == good


def test_multipath_value_per_path_and_validation():
    m = multipath(lengths=(2, 6), rewards=(0.5, 1.0), gamma=0.9)
    assert m.n_states == 1 + 8 + 1
    for path, (n, rew) in enumerate(((2, 0.5), (6, 1.0))):
        pi = np.zeros(m.n_states, dtype=int)
        pi[0] = path
        assert policy_value(m, pi) == pytest.approx(0.1 * 0.9**n * rew)
    with pytest.raises(InvalidArgumentError, match="lengths\\[1\\] = 0"):
        multipath(lengths=(2, 0), rewards=(1.0, 1.0))


@pytest.mark.parametrize("trap", ["start", "dead"])
def test_combination_lock_structure(trap):
    H = 4
    m = combination_lock(horizon=H, rewards=(1.0, 0.5), trap=trap, layout_seed=1)
    g = m.gamma
    good = np.array(m.meta["good_actions"])
    assert m.n_states == 1 + 2 * H + 2 + (trap == "dead")
    V = policy_iteration(m).V
    # The better lock pays 1 after H + 1 steps.
    assert V[0] == pytest.approx((1 - g) * g**H * 1.0, rel=1e-12)
    # A wrong action at level 1 of lock 0 is a trap.
    wrong = (good[0, 0] + 1) % 4
    target = 0 if trap == "start" else m.state_index("dead")
    assert m.P[m.state_index("lock0_1"), wrong, target] == 1.0


def test_make_reports_unknown_parameters():
    with pytest.raises(SpecError, match="unknown parameter 'size'"):
        make("gridworld", size=3)
