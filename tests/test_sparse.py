"""MDPs as successor lists: construction, the exact solvers on the lists, runs on them."""

import json

import numpy as np
import pytest

from pgexplore.algorithms import RunConfig, run, summarize
from pgexplore.envs import crossroads
from pgexplore.errors import InvalidArgumentError, InvalidMDPError, PgexploreError
from pgexplore.exact import policy_iteration, policy_value, state_visitation
from pgexplore.exact import sparse as sparse_exact
from pgexplore.mdp import io
from pgexplore.mdp.io import load_mdp
from pgexplore.mdp.sparse import SparseMDP, sparse_from_dense, sparse_mdp


@pytest.mark.parametrize("spec", ["frozenlake:map=8x8", "random:n_states=30,n_actions=3,branching=4",
                                  "crossroads:depth=6", "taxi"])
def test_sparse_solvers_match_the_dense_ones(spec):
    dense = load_mdp(spec)
    sparse = sparse_from_dense(dense)
    g = dense.gamma
    sol = policy_iteration(dense, g)
    V, Q = sparse_exact.optimal_values(sparse, g)
    np.testing.assert_allclose(V, sol.V, atol=1e-8)
    np.testing.assert_allclose(Q, sol.Q, atol=1e-8)
    pi = np.random.default_rng(0).dirichlet(np.ones(dense.n_actions), size=dense.n_states)
    rho = np.full(dense.n_states, 1.0 / dense.n_states)
    np.testing.assert_allclose(rho @ sparse_exact.policy_values(sparse, pi, g),
                               policy_value(dense, pi, g, rho), atol=1e-8)
    np.testing.assert_allclose(sparse_exact.visitation(sparse, pi, g, rho),
                               state_visitation(dense, pi, g, rho), atol=1e-8)


def test_runs_on_successor_lists_equal_runs_on_the_dense_mdp():
    """The sampler reads the same lists either way, so the runs are the same; the exact
    numbers come from the other solvers, equal to float rounding."""
    dense = load_mdp("frozenlake:map=8x8")
    cfg = RunConfig(mdp="x", sampling="uniform", runs=3, episodes=300, checkpoint_every=300,
                    metrics_every=10)
    pd, sd, cd = run(cfg, dense)
    ps, ss, cs = run(cfg, sparse_from_dense(dense))
    np.testing.assert_array_equal(np.asarray(sd.own.theta), np.asarray(ss.own.theta))
    np.testing.assert_array_equal(cd["ret"], cs["ret"])
    np.testing.assert_allclose(cd["value"], cs["value"], atol=1e-6)
    np.testing.assert_allclose(summarize(pd, sd)["final_error"], summarize(ps, ss)["final_error"],
                               atol=1e-8)
    assert ps.mismatch == pytest.approx(pd.mismatch, rel=1e-6)


def test_a_large_transitions_file_loads_as_successor_lists(tmp_path, monkeypatch):
    dense = load_mdp("random:n_states=20,n_actions=2,branching=3,seed=4")
    rows = [[s, a, s2, dense.P[s, a, s2]] for s in range(20) for a in range(2) for s2 in range(20)
            if dense.P[s, a, s2] > 0]
    # one entry given in two parts (repeated entries add up)
    s, a, s2, p = rows.pop()
    rows += [[s, a, s2, p / 2], [s, a, s2, p / 2]]
    rewards = [[s, a, dense.r[s, a]] for s in range(20) for a in range(2)]
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"n_states": 20, "n_actions": 2, "gamma": 0.9, "transitions": rows,
                                "rewards": rewards, "terminal": [3]}))
    assert not isinstance(load_mdp(path), SparseMDP)  # small: dense, as before
    monkeypatch.setattr(io, "SPARSE_FROM_BYTES", 0)
    sparse = load_mdp(path)
    assert isinstance(sparse, SparseMDP) and sparse.succ.shape[:2] == (20, 2)
    g = 0.9
    dense_file = io.mdp_from_dict({"n_states": 20, "n_actions": 2, "gamma": 0.9,
                                   "P": dense.P.tolist(), "r": dense.r.tolist(), "terminal": [3]})
    V, _ = sparse_exact.optimal_values(sparse, g)
    np.testing.assert_allclose(V, policy_iteration(dense_file, g).V, atol=1e-8)
    path.write_text(json.dumps({"n_states": 20, "n_actions": 2, "transitions": [[0, 0, 25, 1.0]],
                                "rewards": []}))
    with pytest.raises(InvalidMDPError, match="transitions\\[0\\]: s' = 25 is out of range"):
        load_mdp(path)
    path.write_text(json.dumps({"n_states": 2, "n_actions": 1, "transitions": [[0, 0, 1, 1.0]],
                                "rewards": []}))
    with pytest.raises(InvalidMDPError, match="no successor for state 1, action 0"):
        load_mdp(path)


def test_sparse_mdp_checks_name_the_entry():
    succ = np.zeros((2, 1, 2), int)
    with pytest.raises(InvalidMDPError, match=r"prob\[1, 0\] sums to 0.5"):
        sparse_mdp(succ, [[[0.5, 0.5]], [[0.25, 0.25]]], np.zeros((2, 1)))
    with pytest.raises(InvalidMDPError, match=r"succ\[0, 0\] names a state outside 0..1"):
        sparse_mdp(succ + np.array([[[0, 5]], [[0, 0]]]), np.full((2, 1, 2), 0.5), np.zeros((2, 1)))


def test_deep_crossroads_and_random_sparse_run_without_a_dense_kernel():
    deep = crossroads(depth=3000)
    assert isinstance(deep, SparseMDP) and deep.n_states == 3002
    V, _ = sparse_exact.optimal_values(deep, deep.gamma, tol=1e-12)
    assert V[0] == pytest.approx((1 - deep.gamma) * deep.gamma**3000, rel=1e-6)
    program, states, curves = run(RunConfig(mdp="random-sparse:n_states=3000,n_actions=3",
                                            runs=2, episodes=60, checkpoint_every=60,
                                            metrics_every=30))
    assert program.static.metrics == "sparse" and program.params.P.shape == (1, 1, 1)
    assert np.isfinite(summarize(program, states)["final_error"]).all()
    assert np.isfinite(curves["value"][:, -1]).all()


def test_explore_on_successor_lists_gives_the_dense_runs_records():
    """Algorithm 5 asks its MDP's solver (``exact.solver``) for its records, so the same MDP
    as successor lists gives the same final errors and exact records (within 1e-10)."""
    from pgexplore.mdp.sparse import sparse_from_dense

    cfg = RunConfig(mdp="crossroads:depth=4", algorithm="explore", runs=2, episodes=400,
                    explore_steps=2, estimate_episodes=5)
    dense = summarize(*run(cfg)[:2])
    lists = summarize(*run(cfg, sparse_from_dense(load_mdp("crossroads:depth=4")))[:2])
    np.testing.assert_allclose(lists["final_error"], dense["final_error"], atol=1e-10)
    for key in ("inner_ratio", "d_exact", "cover_min"):
        np.testing.assert_allclose(np.asarray(lists["exploration"][key], float),
                                   np.asarray(dense["exploration"][key], float), atol=1e-10)


def test_memory_refusal_still_names_the_size():
    """A dense MDP that does not fit is refused naming the bytes; successor lists have a size
    limit of their own, named too."""
    from pgexplore.mdp.checks import check_dense_size

    with pytest.raises(PgexploreError, match=r"needs a dense P of 7\.5 GiB"):
        check_dense_size(10_000, 10)
    with pytest.raises(PgexploreError, match="GiB"):
        load_mdp("random:n_states=20000,n_actions=4")
    with pytest.raises(PgexploreError, match="n_states = 20000000 is out of range"):
        load_mdp("random-sparse:n_states=20000000")


def test_sparse_distributions_by_index_name_the_bad_state():
    from pgexplore.exact import as_distribution
    from pgexplore.mdp.sparse import sparse_from_dense

    mdp = sparse_from_dense(load_mdp("crossroads:depth=3"))
    assert as_distribution(mdp, 2).tolist() == [0, 0, 1, 0, 0]
    with pytest.raises(InvalidArgumentError, match="state 9 is out of range"):
        as_distribution(mdp, 9)
    with pytest.raises(InvalidArgumentError, match="no state names"):
        as_distribution(mdp, "s1")
