"""Validation, absorbing terminal states, reward normalization and reachability."""

import numpy as np
import pytest

from pgexplore.errors import InvalidMDPError
from pgexplore.exact import evaluate_policy, policy_value
from pgexplore.mdp import FiniteMDP, normalize_rewards, restrict_to_reachable
from pgexplore.mdp.checks import row_sum_tolerance


def chain(S=3, A=2):
    P = np.zeros((S, A, S))
    for s in range(S):
        P[s, :, min(s + 1, S - 1)] = 1.0
    return P, np.ones((S, A))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda P, r: (P[0], r), "rank 3"),
        (lambda P, r: (np.zeros((0, 2, 0)), r), "zero states"),
        (lambda P, r: (np.zeros((3, 0, 3)), np.zeros((3, 0))), "zero actions"),
        (lambda P, r: (P[:, :, :2], r), "last axis"),
        (lambda P, r: (P, r[:, :1]), r"r has shape \(3, 1\)"),
        (lambda P, r: (_set(P, (1, 0, 2), -0.5, (1, 0, 1), 1.5), r), r"P\[1, 0, 2\] = -0.5"),
        (lambda P, r: (_set(P, (2, 1, 2), np.nan), r), r"P\[2, 1, 2\] = nan is not finite"),
        (lambda P, r: (_set(P, (0, 1, 1), np.inf), r), r"P\[0, 1, 1\] = inf"),
        (lambda P, r: (_set(P, (0, 1, 1), 0.9), r), r"P\[0, 1, :\] sums to 0.9"),
        (lambda P, r: (P, _set(r, (2, 0), np.nan)), r"r\[2, 0\] = nan"),
        (lambda P, r: (P, _set(r, (1, 1), -np.inf)), r"r\[1, 1\] = -inf"),
        (lambda P, r: (np.full((3, 2, 3), "x"), r), "must hold numbers"),
    ],
)
def test_malformed_arrays_name_the_entry(mutate, message):
    P, r = chain()
    P2, r2 = mutate(P.copy(), r.copy())
    with pytest.raises(InvalidMDPError, match=message):
        FiniteMDP(P2, r2)


def _set(a, idx, value, idx2=None, value2=None):
    a = a.copy()
    a[idx] = value
    if idx2 is not None:
        a[idx2] = value2
    return a


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"start": [0.5, 0.2, 0.2]}, "start sums to 0.9"),
        ({"start": [1.0, 0.0]}, r"start has shape \(2,\)"),
        ({"start": [1.2, -0.2, 0.0]}, r"start\[1\] = -0.2 is negative"),
        ({"gamma": 1.0}, r"gamma = 1.0 is outside \[0, 1\)"),
        ({"gamma": -0.1}, "outside"),
        ({"gamma": float("nan")}, "outside"),
        ({"state_names": ["a", "b"]}, "states has 2 entries, expected 3"),
        ({"state_names": ["a", "b", "a"]}, "states repeats 'a' \\(states 0 and 2\\)"),
        ({"action_names": ["x", "x"]}, "actions repeats 'x'"),
        ({"terminal": [5]}, "terminal state 5 is out of range"),
    ],
)
def test_malformed_metadata_is_refused(kwargs, message):
    P, r = chain()
    with pytest.raises(InvalidMDPError, match=message):
        FiniteMDP(P, r, **kwargs)


def test_row_tolerance_scales_with_states_and_dtype():
    assert row_sum_tolerance(1000) == pytest.approx(1000 * row_sum_tolerance(1))
    assert row_sum_tolerance(10, np.float32) > row_sum_tolerance(10, np.float64) * 1e8
    # A float32 row off by a few float32 ulps is accepted and renormalized exactly.
    P, r = chain()
    P32 = P.astype(np.float32)
    P32[0, 0, 1] = np.float32(1.0) + np.float32(2e-7)
    m = FiniteMDP(P32, r.astype(np.float32))
    assert m.P.dtype == np.float64 and np.all(m.P.sum(axis=2) == 1.0)
    P[0, 0, 1] = 1.0 + 1e-6
    with pytest.raises(InvalidMDPError, match=r"P\[0, 0, :\] sums to"):
        FiniteMDP(P, r)


def test_terminal_states_become_absorbing_with_zero_reward():
    P, r = chain()
    P[2] = np.nan  # a terminal row may be anything: it is replaced
    m = FiniteMDP(P, r, terminal=[2])
    assert np.all(m.P[2, :, 2] == 1.0) and np.all(m.r[2] == 0.0)
    assert m.terminal.tolist() == [False, False, True] and m.terminal_states == (2,)
    # Value with terminal at 2: collect 1 at t = 0 and t = 1 only.
    g = 0.5
    V = evaluate_policy(m, np.zeros(3, dtype=int), g).V
    assert V[0] == pytest.approx((1 - g) * (1 + g))


def test_arrays_are_read_only():
    P, r = chain()
    m = FiniteMDP(P, r)
    with pytest.raises(ValueError):
        m.P[0, 0, 0] = 1.0
    P[0, 0, 1] = 0.3  # the caller's array is not aliased
    assert m.P[0, 0, 1] == 1.0


def test_normalize_rewards_is_an_affine_map_of_every_value(rand_mdp):
    m = rand_mdp.replace(r=rand_mdp.r * 7 - 3)
    mn, lo, hi = normalize_rewards(m)
    assert mn.r.min() == pytest.approx(0) and mn.r.max() == pytest.approx(1)
    rng = np.random.default_rng(0)
    for _ in range(3):
        pi = rng.dirichlet(np.ones(m.n_actions), size=m.n_states)
        v, vn = policy_value(m, pi), policy_value(mn, pi)
        assert vn == pytest.approx((v - lo) / (hi - lo), abs=1e-12)


def test_restriction_keeps_visitable_states_and_maps_back():
    # 0 -> 1 -> 2 (absorbing); 3 unreachable, points to 0.
    P = np.zeros((4, 1, 4))
    P[0, 0, 1] = P[1, 0, 2] = P[2, 0, 2] = P[3, 0, 0] = 1.0
    r = np.array([[0.0], [1.0], [0.0], [5.0]])
    m = FiniteMDP(P, r, start=[1, 0, 0, 0], state_names=["a", "b", "c", "d"], gamma=0.9)
    sub, index = restrict_to_reachable(m)
    assert index.tolist() == [0, 1, 2] and sub.state_names == ("a", "b", "c")
    assert policy_value(sub, np.zeros(3, int)) == pytest.approx(policy_value(m, np.zeros(4, int)))
